"""DSMC: exact collisions, the rate mapping to the kinetic equation (Maxwell cooling law),
the elastic Gaussian, 2D, and the p <= 1 guard."""

import math

import numpy as np
import pytest

from particles.models import DSMC, DSMCParameters, ParticleParameterError
from particles.observables import blocking_error, kurtosis, pooled_kurtosis, temperature


@pytest.mark.parametrize("mode", ["1d", "homogeneous", "2d"])
def test_no_bath_momentum_exact_energy_booked(mode):
    length = 100.0 if mode != "2d" else 20.0
    p = DSMCParameters(n=400, length=length, r=0.6, tau=math.inf, mode=mode, dt=0.02)
    sim = DSMC(p, seed=3)
    P0 = sim.v.sum(axis=0)
    E0 = 0.5 * (sim.v ** 2).sum()
    sim.run(5.0, 0.5, progress=False)
    rec = sim.records.arrays()
    assert sim.counters["collisions"] > 500
    assert np.max(np.abs(sim.v.sum(axis=0) - P0)) < 1e-12 * np.abs(sim.v).sum()
    dissipated = (rec["dissipation"] * p.n * 0.5).sum()
    assert abs(E0 - 0.5 * (sim.v ** 2).sum() - dissipated) < 1e-11 * E0


def test_maxwell_cooling_rate_matches_exact_moment_equation():
    """Homogeneous Maxwell DSMC without a bath: d<v^2>/dt = -Lambda n (1-r^2)/2 <v^2> exactly
    (also at finite N, with zero total momentum), so E(t) = E0 exp(-Lambda n (1-r^2) t / 2).
    The time-step bias of the per-step process is O(rate dt) = 0.2 %."""
    r, Lambda, n, N = 0.5, 1.0, 1.0, 4000
    exact = Lambda * n * (1 - r * r) / 2
    rates = []
    for seed in range(4):
        p = DSMCParameters(n=N, length=N / n, r=r, tau=math.inf, Lambda=Lambda,
                           kernel="maxwell", mode="homogeneous", dt=0.005)
        sim = DSMC(p, seed=seed)
        sim.v -= sim.v.mean(axis=0)
        sim.run(3.0, 0.1, progress=False)
        rec = sim.records.arrays()
        # interval averages of E: fit log E against the interval mid-times
        rates.append(-np.polyfit(rec["t"] - 0.05, np.log(rec["energy"]), 1)[0])
    mean = np.mean(rates)
    sem = np.std(rates, ddof=1) / math.sqrt(len(rates))
    assert abs(mean - exact) < 4 * sem + 0.005 * exact, (mean, sem, exact)
    assert sem < 0.02 * exact


@pytest.mark.parametrize("mode", ["1d", "homogeneous", "2d"])
def test_elastic_dsmc_is_gaussian_at_tf(mode):
    length = 500.0 if mode != "2d" else 22.0
    p = DSMCParameters(n=500, length=length, r=1.0, tau=2.0, T_F=0.7, mode=mode)
    sim = DSMC(p, seed=8)
    sim.run(100.0, 1.0, snapshot_interval=1.0, progress=False)
    vs = sim.records.snap_v[10:]
    T, dT = blocking_error(np.array([temperature(v, 0.0) for v in vs]))
    dK = blocking_error(np.array([kurtosis(v, 0.0) for v in vs]))[1]
    assert abs(T - 0.7) < 4 * dT + 0.7 * p.dt / p.tau
    assert abs(pooled_kurtosis(vs, 0.0) - 3.0) < 4 * dK


def test_rate_mapping_1d_equals_homogeneous_at_uniform_density():
    """With positions and a uniform density the 1D DSMC collision rate per particle is that
    of the mean-field variant: Lambda n <|g|> (both from the same rate mapping)."""
    rates = {}
    for mode in ("1d", "homogeneous"):
        p = DSMCParameters(n=2000, length=2000.0, r=1.0, tau=1.0, mode=mode, l=3.0)
        sim = DSMC(p, seed=1).run(50.0, 1.0, progress=False)
        rec = sim.records.arrays()
        rates[mode] = blocking_error(rec["collisions"][5:] / (p.n * 1.0))
    # elastic Gaussian at T_F = 1: a pair collides at rate Lambda |g| / L, so there are
    # Lambda n <|g|> / 2 collision events per particle and unit time, with g ~ N(0, 2)
    expected = 0.5 * 1.0 * math.sqrt(2.0) * math.sqrt(2 / math.pi)
    for mode, (m, e) in rates.items():
        assert abs(m - expected) < 4 * e + 0.02 * expected, (mode, m, e, expected)


def test_probability_above_one_is_refused():
    p = DSMCParameters(n=100, length=10.0, r=0.5, tau=100.0, mode="homogeneous", dt=1.0)
    with pytest.raises(ParticleParameterError, match="reduce dt"):
        DSMC(p, seed=0).run(5.0, 1.0, progress=False)


def test_reproducible_by_seed():
    p = DSMCParameters(n=300, length=300.0, r=0.7, tau=10.0)
    a = DSMC(p, seed=4).run(10.0, 1.0, progress=False)
    b = DSMC(p, seed=4).run(10.0, 1.0, progress=False)
    assert np.array_equal(a.v, b.v) and np.array_equal(a.x, b.x)


@pytest.mark.parametrize("kw", [dict(mode="3d"), dict(kernel="x"), dict(dt=-1.0),
                                dict(tau=1.0, dt=1.0), dict(l=0.0), dict(n=1)])
def test_bad_parameters(kw):
    with pytest.raises(ParticleParameterError):
        DSMCParameters(**kw)


def test_2d_energy_balance_counts_both_components():
    """In 2D the bath injects d T_F per particle: W = (2 T_F - 2E) / tau."""
    from particles.analysis import summarize

    p = DSMCParameters(n=1000, length=31.6, r=0.5, tau=5.0, mode="2d", dt=0.02)
    sim = DSMC(p, seed=2).run(300.0, 1.0, snapshot_interval=5.0, progress=False)
    s = summarize(sim, 50.0)
    assert abs(s["energy_balance_residual"]) < 4 * s["energy_balance_residual_err"] + 0.01
    assert s["d2_fit_range"][0] == pytest.approx(p.l)


def test_probability_above_one_is_refused_before_anything_moves():
    """A cold gas heated by a hot bath: the collision probability crosses 1 after some steps.
    The run stops with an error at the start of the failing step: t counts the completed
    steps and x, v equal those of an identical run stopped there."""
    p = DSMCParameters(n=1000, length=1000.0, r=0.7, tau=1.0, T_F=100.0, mode="homogeneous",
                       dt=0.05)
    sim = DSMC(p, seed=4)
    sim.v *= 0.01
    v_start = sim.v.copy()
    with pytest.raises(ParticleParameterError, match="state is kept at that time"):
        sim.run(1.0, 1.0, progress=False)
    done = round(sim.t / p.dt)
    assert 0 < done < 20 and sim.t == done * p.dt
    twin = DSMC(p, seed=4)
    twin.v[...] = v_start
    twin.run(sim.t, 1.0, progress=False)
    assert np.array_equal(twin.v, sim.v) and np.array_equal(twin.x, sim.x)
    # a first step already above 1: nothing moves at all
    hot = DSMC(DSMCParameters(n=1000, length=1000.0, r=0.7, tau=1.0, T_F=100.0,
                              mode="homogeneous", dt=0.5), seed=1)
    x0, v0 = hot.x.copy(), hot.v.copy()
    with pytest.raises(ParticleParameterError):
        hot.run(1.0, 1.0, progress=False)
    assert hot.t == 0.0 and np.array_equal(hot.x, x0) and np.array_equal(hot.v, v0)


def test_ring_rescale_holds_the_variance_and_conserves_momentum():
    """1D free cooling with --rescale: after every step the velocity variance is T_F (to
    round-off) and the mean velocity (momentum) is that of the start; the gas still cools
    (energy dissipated > 0) and the cooling rate is that of the homogeneous rescaled DSMC at
    the same step within errors: with 100 particles per mean free path (Lambda = 0.01) the
    pair correlations that a window of partners builds are a 1 % effect, and the ring starts
    as an ideal gas (to s = Lambda n sqrt(T_F) t = 2.8, short of the instability)."""
    p = DSMCParameters(n=4000, length=4000.0, r=0.7, tau=math.inf, T_F=2.0, mode="1d",
                       rescale=True, Lambda=0.01)
    sim = DSMC(p, seed=3)
    u0 = float(sim.v.mean())
    sim.run(2.0, 0.5, progress=False)
    assert float(np.var(sim.v)) == pytest.approx(2.0, rel=1e-12)
    assert float(sim.v.mean()) == pytest.approx(u0, abs=1e-12)
    rings = [DSMC(p, seed=s).run(200.0, 10.0, progress=False) for s in range(6)]
    homo = DSMCParameters(n=4000, length=4000.0, r=0.7, tau=math.inf, T_F=2.0,
                          mode="homogeneous", rescale=True, Lambda=0.01)
    means = []
    for group in (rings, [DSMC(homo, seed=s).run(200.0, 10.0, progress=False)
                          for s in range(6)]):
        W = np.array([np.mean(sim.records.dissipation) for sim in group])
        means.append((W.mean(), W.std(ddof=1) / math.sqrt(W.size)))
    (a, da), (b, db) = means
    assert a > 0 and abs(a - b) <= 3 * math.hypot(da, db)


def test_rescale_refused_in_2d_and_with_a_bath():
    with pytest.raises(ParticleParameterError):
        DSMCParameters(mode="2d", tau=math.inf, rescale=True)
    with pytest.raises(ParticleParameterError):
        DSMCParameters(mode="1d", tau=10.0, rescale=True)
