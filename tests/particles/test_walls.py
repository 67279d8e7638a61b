"""Walls model: energy bookkeeping, ordering, and the elastic equilibrium at the wall
temperature."""

import numpy as np

from particles.analysis import summarize
from particles.models import WallsMD, WallsParameters
from particles.observables import blocking_error


def test_energy_books_balance_exactly_and_order_kept():
    p = WallsParameters(n=100, length=100.0, r=0.8, T=1.0)
    sim = WallsMD(p, seed=2)
    E0 = 0.5 * (sim.v ** 2).sum()
    sim.run(200.0, 1.0, snapshot_interval=5.0, progress=False)
    rec = sim.records.arrays()
    E1 = 0.5 * (sim.v ** 2).sum()
    injected = (rec["injection"] * p.n).sum()
    dissipated = (rec["dissipation"] * p.n).sum()
    assert abs((E1 - E0) - (injected - dissipated)) < 1e-10 * (E0 + injected)
    for x in sim.records.snap_x:
        assert np.all(np.diff(x) >= 0) and x[0] >= 0 and x[-1] <= p.length


def test_elastic_gas_equilibrates_at_wall_temperature():
    p = WallsParameters(n=50, length=50.0, r=1.0, T=2.0)
    sim = WallsMD(p, seed=1)
    sim.run(8000.0, 1.0, snapshot_interval=2.0, progress=False)
    T, dT = blocking_error(np.array([np.mean(v ** 2) for v in sim.records.snap_v[100:]]))
    assert abs(T - 2.0) < 4 * dT and dT < 0.1
    s = summarize(sim, t_equil=200.0)
    assert s["dissipation"] == 0.0
