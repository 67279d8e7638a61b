"""Time-dependent homogeneous solver: order in time, fixed point, Haff's law, positivity."""

import math

import numpy as np
import pytest

from kinetic import HomogeneousSolver, Parameters, VelocityGrid, remap_to_grid, steady_state


def test_second_order_in_time():
    p = Parameters(r=0.5, tau=2.0)
    grid = VelocityGrid(96, 6.0)
    P0 = grid.gaussian(1.0, 1.0) * (1 + 0.3 * np.sin(grid.v))

    def final(dt):
        res = HomogeneousSolver(p, grid, dt=dt).run(1.0, P0, interval=1.0, progress=False)
        assert res.dt == dt and res.rejected_steps == 0   # the requested step was used
        return res.P

    reference = final(0.04 / 32)
    errors = [np.max(np.abs(final(dt) - reference)) for dt in (0.04, 0.02, 0.01)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.85) & (orders < 2.2)), (errors, orders)


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
def test_long_time_limit_is_the_steady_state(kernel):
    p = Parameters(r=0.7, tau=1.0, kernel=kernel)
    grid = VelocityGrid(128, VelocityGrid.for_parameters(p).vmax)
    st = steady_state(p, grid)
    res = HomogeneousSolver(p, grid).run(60.0, interval=10.0, progress=False)
    assert np.max(np.abs(res.P - st.P)) < 1e-8 * np.max(st.P)
    assert res.rejected_steps == 0
    # mass and the discrete energy balance along the way
    assert np.max(np.abs(res.series["density"] - 1.0)) < 1e-13
    rel = np.abs(res.series["energy_balance_residual"]) / res.series["dissipation"]
    assert np.max(rel) < 1e-3


def test_positive_and_stable_over_tau_range():
    for tau in (1e-4, 1e-2, 1e2, 1e4):
        p = Parameters(r=0.3, tau=tau)
        solver = HomogeneousSolver(p)
        res = solver.run(min(10 * tau, 20.0), solver.initial_state(), interval=None,
                         progress=False)
        assert np.all(res.snapshots >= 0)
        assert np.all(np.isfinite(res.series["temperature"]))
        assert abs(res.series["density"][-1] - 1.0) < 1e-12


def test_haff_law_exponent():
    p = Parameters(r=0.7, tau=math.inf)
    solver = HomogeneousSolver(p, VelocityGrid(128, 12.0))
    times = np.geomspace(1.0, 2e4, 60)
    # record on a logarithmic time axis via successive runs
    res = solver.run(2e4, interval=1e3, progress=False)
    t, T = res.series["t"], res.series["temperature"]
    late = t >= 2e3
    slope = np.polyfit(np.log(t[late]), np.log(T[late]), 1)[0]
    assert abs(slope / -2.0 - 1) < 0.02, slope
    assert res.rescalings >= 8          # the grid followed T down by > 4^8
    assert abs(res.series["density"][-1] - 1) < 1e-12
    assert res.series["leakage"].max() < 1e-8
    del times


def test_remap_conserves_mass_momentum_energy():
    g = VelocityGrid(64, 4.0)
    P = g.gaussian(1.3, 0.05, velocity=0.1)   # negligible mass beyond the new range
    g2 = VelocityGrid(64, 2.0)
    P2 = remap_to_grid(P, g, g2)
    for k in range(3):
        a = (g.v ** k * P).sum() * g.dv
        b = (g2.v ** k * P2).sum() * g2.dv
        assert abs(a - b) < 1e-12 * max(1.0, abs(a))
    assert np.all(P2 >= 0)


def test_bad_arguments():
    from kinetic import ParameterError
    with pytest.raises(ParameterError):
        HomogeneousSolver(Parameters(), dt=-1.0)
    with pytest.raises(ParameterError):
        HomogeneousSolver(Parameters()).run(-1.0)
    with pytest.raises(ParameterError):
        steady_state(Parameters(tau=math.inf))
