"""DSMC between walls and the walls MD with a second thermal wall: energy books, positions
in the box, the collisionless equilibria (exact at r = 1), the emission law, refusals."""

import math

import numpy as np
import pytest

from particles.analysis import summarize
from particles.kernels.dsmc_walls import flights_with_walls
from particles.kernels.rng import seed_state
from particles.models import (
    DSMC,
    DSMCParameters,
    ParticleParameterError,
    WallsMD,
    WallsParameters,
)
from particles.observables import blocking_error, segment_profiles


def walls_dsmc(**kw) -> DSMCParameters:
    base = dict(n=2000, length=2.0, r=0.8, tau=math.inf, T_F=1.0, Lambda=2.0 / 2000,
                mode="1d", left="specular", right="thermal", right_temperature=1.0,
                dt=0.01, l=0.05)
    base.update(kw)
    return DSMCParameters(**base)


def test_energy_books_balance_exactly_and_particles_stay_in_the_box():
    p = walls_dsmc(left="thermal", left_temperature=3.0)
    sim = DSMC(p, seed=4)
    E0 = 0.5 * (sim.v ** 2).sum()
    sim.run(20.0, 1.0, snapshot_interval=1.0, progress=False)
    rec = sim.records.arrays()
    E1 = 0.5 * (sim.v ** 2).sum()
    injected = (rec["injection"] * p.n).sum()
    dissipated = (rec["dissipation"] * p.n).sum()
    assert abs((E1 - E0) - (injected - dissipated)) < 1e-9 * (E0 + injected)
    assert rec["injection_left"].sum() != 0.0 and rec["injection"].sum() != 0.0
    for x in sim.records.snap_x[1:]:            # (the first: the unsorted initial state)
        assert np.all(np.diff(x[:, 0]) >= 0) and x.min() >= 0 and x.max() <= p.length


def test_elastic_gas_between_thermal_walls_has_the_collisionless_temperature():
    """r = 1: collisions only exchange velocities, so the steady state is the collisionless
    one: n uniform, T = sqrt(T_L T_R) = 2 in every bin (T_L = 1, T_R = 4)."""
    p = walls_dsmc(r=1.0, left="thermal", left_temperature=1.0, right_temperature=4.0,
                   T_F=2.0, n=4000, Lambda=0.05 / 2000, l=0.01)
    sim = DSMC(p, seed=7)
    sim.run(200.0, 1.0, snapshot_interval=0.5, progress=False)
    keep = [k for k, t in enumerate(sim.records.snap_t) if t >= 20.0]
    prof = segment_profiles([sim.records.snap_x[k] for k in keep],
                            [sim.records.snap_v[k] for k in keep], p.length, 4)
    assert np.all(np.abs(prof["T"] - 2.0) < 4 * prof["T_err"] + 1e-3), prof
    n = prof["n"] * p.length / p.n
    assert np.all(np.abs(n - 1.0) < 4 * prof["n_err"] * p.length / p.n + 1e-3), n
    s = summarize(sim, 20.0)
    assert s["dissipation"] == 0.0
    # the hot wall heats, the cold wall cools, and they balance
    assert s["injection_right"] > 0 > s["injection_left"]
    assert abs(s["injection"]) < 4 * s["injection_err"]


def test_walls_model_dsmc_at_r1_is_the_wall_maxwellian():
    p = walls_dsmc(r=1.0, right_temperature=2.0, T_F=0.5)
    sim = DSMC(p, seed=2)
    sim.run(300.0, 1.0, snapshot_interval=0.5, progress=False)
    temps = np.array([np.mean(v ** 2) for v in sim.records.snap_v[100:]])
    T, dT = blocking_error(temps)
    assert abs(T - 2.0) < 4 * dT and dT < 0.05


def test_thermal_wall_emits_the_flux_weighted_half_maxwellian():
    """Particles that all reach the wall at x = 0 within the step come back with
    |v| ~ |v| exp(-v^2/2T) / T: <v> = sqrt(pi T / 2), <v^2> = 2 T."""
    n = 200000
    x = np.full(n, 1e-9)
    v = np.full(n, -1.0)
    heat, hits = np.zeros(2), np.zeros(2)
    flights_with_walls(x, v, 1e-6, 1.0, 1, 0, 1.5, 1.0, seed_state(3), heat, hits)
    assert hits[0] == n and np.all(v > 0)
    assert abs(v.mean() - math.sqrt(math.pi * 1.5 / 2)) < 4 * v.std() / math.sqrt(n)
    assert abs((v ** 2).mean() - 3.0) < 4 * (v ** 2).std() / math.sqrt(n)
    assert abs(heat[0] - 0.5 * ((v ** 2).sum() - n)) < 1e-6 * heat[0]
    assert np.all((x >= 0) & (x <= 1e-5))


def test_walls_md_between_two_thermal_walls():
    """The Pasini-Cordero geometry: at r = 1 the MD (velocity exchanges) is collisionless,
    T = sqrt(T_L T_R); the energy books balance with both walls."""
    p = WallsParameters(n=40, length=40.0, r=1.0, T=4.0, left="thermal", T_left=1.0)
    sim = WallsMD(p, seed=3)
    sim.run(6000.0, 1.0, snapshot_interval=1.0, progress=False)
    T, dT = blocking_error(np.array([np.mean(v ** 2) - np.mean(v) ** 2
                                     for v in sim.records.snap_v[200:]]))
    assert abs(T - 2.0) < 4 * dT and dT < 0.05
    s = summarize(sim, 200.0)
    assert s["injection_right"] > 0 > s["injection_left"]
    q = WallsParameters(n=30, length=30.0, r=0.8, T=2.0, left="thermal", T_left=1.0)
    sim = WallsMD(q, seed=5)
    E0 = 0.5 * (sim.v ** 2).sum()
    sim.run(100.0, 1.0, progress=False)
    rec = sim.records.arrays()
    E1 = 0.5 * (sim.v ** 2).sum()
    assert abs((E1 - E0) - (rec["injection"] - rec["dissipation"]).sum() * q.n) < 1e-9 * (
        E0 + rec["injection"].sum() * q.n + 1)


@pytest.mark.parametrize("kw, named", [
    ({"left": "specular", "right": "periodic"}, "periodic"),
    ({"left": "sticky"}, "left"),
    ({"left": "thermal"}, "left"),
    ({"right_temperature": -1.0}, "right temperature"),
    ({"mode": "2d"}, "1d"),
    ({"left": "specular", "right": "specular", "right_temperature": 1.0}, "right temperature"),
])
def test_dsmc_walls_refusals(kw, named):
    with pytest.raises(ParticleParameterError, match=named):
        walls_dsmc(**kw)


def test_walls_md_refusals():
    with pytest.raises(ParticleParameterError, match="left"):
        WallsParameters(left="thermal")
    with pytest.raises(ParticleParameterError, match="left"):
        WallsParameters(left="sticky")
    with pytest.raises(ParticleParameterError, match="left"):
        WallsParameters(T_left=1.0)
