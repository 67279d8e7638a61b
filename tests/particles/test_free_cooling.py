"""Free cooling of the ring MD (tau = inf): Haff's law, the scaled time, the onset of
clustering, and the CLI's free-cooling summary."""

import json
import math

import numpy as np

from particles.cli import main
from particles.free_cooling import (
    CLUSTER_ONSET_INDEX,
    clustering_index,
    cooling_exponent,
    cooling_history,
    gaussian_cooling_rate,
    haff_temperature,
)
from particles.models import RingMD, RingParameters


def test_haff_law_solves_its_equation():
    """d ln T / dt = -zeta n sqrt(T), checked by central differences."""
    t = np.linspace(0.5, 50.0, 200)
    h = 1e-5
    rate, n = 0.57, 2.0
    T = haff_temperature(1.3, rate, n, t)
    dlnT = (np.log(haff_temperature(1.3, rate, n, t + h))
            - np.log(haff_temperature(1.3, rate, n, t - h))) / (2 * h)
    assert np.allclose(dlnT, -rate * n * np.sqrt(T), rtol=1e-7)
    # late times: T ~ t^-2, the exponent over the last decade of a long run
    t = np.geomspace(1.0, 1e6, 400)
    slope, err = cooling_exponent(t, haff_temperature(1.0, rate, n, t))
    assert abs(slope + 2.0) < 1e-4 and err < 1e-4


def test_index_of_an_ideal_gas_is_one():
    rng = np.random.default_rng(3)
    occ = np.stack([np.bincount(rng.integers(0, 100, 100000), minlength=100)
                    for _ in range(200)])
    index = clustering_index(occ)
    # Var / mean of a multinomial: 1 - 1/M; sample variance over M boxes: relative spread
    # sqrt(2 / M)
    assert abs(index.mean() - 0.99) < 4 * math.sqrt(2 / 100) / math.sqrt(200)
    assert index.max() < CLUSTER_ONSET_INDEX


def test_elastic_free_ring_keeps_its_temperature_and_counts_s():
    """r = 1: no cooling, so s = n sqrt(T0) t exactly and T / Haff = T0 / T_F."""
    p = RingParameters(n=500, length=250.0, r=1.0, tau=math.inf, T_F=2.0, dt_bath=0.5)
    sim = RingMD(p, seed=4)
    assert abs(sim.v.mean()) < 1e-15 * np.abs(sim.v).max()
    T0 = float(np.mean(sim.v ** 2))
    sim.run(20.0, 1.0, progress=False)
    rec = sim.records.arrays()
    hist = cooling_history(rec["t"], rec["energy"], p.density)
    assert np.allclose(hist["temperature"], T0, rtol=1e-12)
    assert abs(hist["scaled_time"][-1] - p.density * math.sqrt(T0) * 20.0) < 1e-10
    assert np.all(clustering_index(rec["occupancy"]) < CLUSTER_ONSET_INDEX)


def test_the_start_cools_at_the_gaussian_rate():
    """At t = 0 the gas is an ideal gas with Gaussian velocities: molecular chaos holds
    exactly, so the energy loss rate is n (1 - r^2) T^{3/2} / sqrt(pi) per particle and T
    follows Haff's law with zeta_G. Over t = 0.05 (0.06 collisions per particle) T0 - T(t)
    is Haff's within 4 standard errors over the seeds (about 0.6 % each at N = 5e5) plus 1 %
    for the correlations the collisions build in that time (measured below 0.5 %)."""
    t_end = 0.05
    ratios = []
    for seed in range(6):
        p = RingParameters(n=500000, length=500000.0, r=0.5, tau=math.inf, dt_bath=t_end)
        sim = RingMD(p, seed)
        T0 = float(np.mean(sim.v ** 2))
        sim.run(t_end, t_end, progress=False)
        haff = float(haff_temperature(T0, gaussian_cooling_rate(p.r), p.density, t_end))
        ratios.append((T0 - float(np.mean(sim.v ** 2))) / (T0 - haff))
    ratios = np.array(ratios)
    err = ratios.std(ddof=1) / math.sqrt(ratios.size)
    assert abs(ratios.mean() - 1.0) < 4 * err + 0.01, (ratios.mean(), err)


def test_cli_free_cooling_reports_histories_not_averages(tmp_path, capsys):
    out = tmp_path / "fc.h5"
    code = main(["ring", "--n", "2000", "--length", "2000", "--r", "0.7", "--tau", "inf",
                 "--t-end", "60", "--no-progress", "--json", "--out", str(out)])
    assert code == 0
    s = json.loads(capsys.readouterr().out)
    assert s["free_cooling"] is True
    for key in ("energy_balance_residual", "collision_rate_per_particle", "temperature_err",
                "d2_resolved_by_bath_step"):
        assert key not in s
    # the ring clusters and cools more slowly than Haff's law (1D MD: not molecularly chaotic)
    assert s["clustering_onset_t"] is not None and s["clustering_onset_s"] > 0
    assert s["temperature_over_haff"] > 1.5
    assert 0 < s["scaled_time"] < 60 * 2000 / 2000
    # most collisions inside the clusters are regularised: the summary says so
    assert s["regularised_collisions"] > 0.01 * s["collisions"]
    assert "temperature" in s["unresolved"]
