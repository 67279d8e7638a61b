"""Time-dependent homogeneous solver: order in time, fixed point, Haff's law, positivity."""

import math

import numpy as np
import pytest

from kinetic import HomogeneousSolver, Parameters, VelocityGrid, remap_to_grid, steady_state


def test_second_order_in_time():
    """Fixed steps (dt a dyadic fraction of the interval, rtol loose enough never to cut it):
    ETD-RK2 converges at order 2."""
    p = Parameters(r=0.5, tau=2.0)
    grid = VelocityGrid(96, 6.0)
    P0 = grid.gaussian(1.0, 1.0) * (1 + 0.3 * np.sin(grid.v))

    def final(dt):
        res = HomogeneousSolver(p, grid, dt=dt, rtol=0.9).run(1.0, P0, interval=1.0,
                                                               progress=False)
        assert res.dt == dt and res.rejected_steps == 0   # the requested step was used
        return res.P

    reference = final(2.0 ** -10)
    errors = [np.max(np.abs(final(dt) - reference)) for dt in (2.0 ** -5, 2.0 ** -6, 2.0 ** -7)]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.85) & (orders < 2.2)), (errors, orders)


def test_error_control_meets_its_tolerance_and_estimates_it():
    """A relaxation from a hot, skewed state: the error of T and the kurtosis against a run at
    rtol = 1e-9 shrinks with rtol, and the accumulated estimate bounds it."""
    p = Parameters(r=0.4, tau=3.0)
    grid = VelocityGrid(96, 7.0)
    P0 = grid.gaussian(1.0, 1.5) * (1 + 0.4 * np.tanh(grid.v))

    def run(rtol):
        return HomogeneousSolver(p, grid, rtol=rtol).run(6.0, P0, interval=1.0,
                                                          progress=False)

    ref = run(1e-9)
    errs = []
    for rtol in (1e-3, 1e-4, 1e-5):
        res = run(rtol)
        e = max(np.max(np.abs(res.series["temperature"] / ref.series["temperature"] - 1)),
                np.max(np.abs(res.series["kurtosis"] / ref.series["kurtosis"] - 1)))
        errs.append(e)
        assert e <= res.step_error_estimate, (rtol, e, res.step_error_estimate)
        assert abs(res.series["density"][-1] - 1.0) < 1e-13
    assert errs[0] > errs[1] > errs[2], errs
    assert errs[1] < 1e-3, errs


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
def test_long_time_limit_is_the_steady_state(kernel):
    p = Parameters(r=0.7, tau=1.0, kernel=kernel)
    grid = VelocityGrid(128, VelocityGrid.for_parameters(p).vmax)
    st = steady_state(p, grid)
    res = HomogeneousSolver(p, grid).run(60.0, interval=10.0, progress=False)
    assert np.max(np.abs(res.P - st.P)) < 1e-8 * np.max(st.P)
    # at the fixed point the error estimate vanishes: the last records take one step each
    assert res.dt == 10.0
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
        assert all(np.all(s >= 0) for s in res.snapshots)
        assert np.all(np.isfinite(res.series["temperature"]))
        assert abs(res.series["density"][-1] - 1.0) < 1e-12


def test_haff_law_with_the_cooling_state_rate():
    """Free cooling of hard rods approaches Haff's law T = 4 / (zeta* Lambda n t)^2 at late
    times, zeta* the cooling rate of the Newton cooling state (an independent solve)."""
    from kinetic.homogeneous.cooling import cooling_state

    p = Parameters(r=0.7, tau=math.inf)
    zeta = cooling_state(p, error_estimate=False).cooling_rate
    res = HomogeneousSolver(p).run(1e6, interval=1e5, progress=False)
    t, T = res.series["t"], res.series["temperature"]
    late = t >= 2e5
    assert np.max(np.abs(T[late] * (zeta * t[late]) ** 2 / 4 - 1)) < 1e-4
    slope = np.polyfit(np.log(t[late]), np.log(T[late]), 1)[0]
    assert abs(slope / -2.0 - 1) < 1e-4, slope
    assert np.max(np.abs(res.series["density"] - 1)) < 1e-12


def test_remap_heavy_tails_keeps_all_three_moments():
    """A state with power-law tails (c^-4, the Maxwell cooling state) and a mean velocity,
    remapped onto a wider, a finer and a coarser grid: mass, momentum and energy are exact.
    Onto a range that cannot hold its tail the remap refuses instead of clipping."""
    from kinetic import ParameterError

    g = VelocityGrid(400, 40.0)
    P = 1.3 * 2 / (np.pi * (1 + (g.v - 0.7) ** 2) ** 2)
    for g2 in (VelocityGrid(900, 60.0), VelocityGrid(800, 40.0), VelocityGrid(250, 41.0)):
        P2 = remap_to_grid(P, g, g2)
        for k in range(3):
            a = (g.v ** k * P).sum() * g.dv
            b = (g2.v ** k * P2).sum() * g2.dv
            assert abs(a - b) < 1e-12 * max(1.0, abs(a)), (g2, k, a, b)
        assert np.all(P2 >= 0)
    with pytest.raises(ParameterError, match="beyond the new range"):
        remap_to_grid(P, g, VelocityGrid(400, 20.0))


def test_bad_arguments():
    from kinetic import ParameterError
    with pytest.raises(ParameterError):
        HomogeneousSolver(Parameters(), dt=-1.0)
    with pytest.raises(ParameterError):
        HomogeneousSolver(Parameters()).run(-1.0)
    with pytest.raises(ParameterError):
        steady_state(Parameters(tau=math.inf))
