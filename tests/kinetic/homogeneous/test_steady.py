"""Direct steady-state solver: residual, energy balance, grid convergence, exact cases."""

import math
import warnings

import numpy as np
import pytest

from kinetic import Parameters, VelocityGrid, steady_state


def test_paper_parameters_default_grid():
    res = steady_state(Parameters())          # r = 0.7, tau = 100, T_F = 1, n = 1
    assert res.converged and res.method == "newton"
    assert res.residual < 1e-10
    assert abs(res.density - 1) < 1e-13 and abs(res.momentum) < 1e-12
    # energy balance (T_F - T)/tau = W with T and W computed independently from P
    assert abs(res.energy_balance_residual) < 1e-4
    assert res.leakage < 1e-12
    # the Gaussian closure is a good first guess, not the answer
    assert 0.05 < res.temperature < 0.2
    assert res.kurtosis > 3.0


def test_energy_balance_residual_shrinks_at_the_scheme_order():
    """The residual is the dissipation of the unresolved neighbour pairs, O(dv^4) for hard
    rods, plus the bath's O(dv^4) energy error (see kinetic.kernels); measured here."""
    p = Parameters(r=0.7, tau=10.0)
    vmax = VelocityGrid.for_parameters(p).vmax
    res = [abs(steady_state(p, VelocityGrid(nv, vmax)).energy_balance_residual)
           for nv in (32, 64, 128)]
    orders = np.log2(np.array(res[:-1]) / np.array(res[1:]))
    assert np.all(orders > 3.5), (res, orders)


def test_grid_convergence_second_order():
    """T and kurtosis converge at order 2 in dv (the O(dv^4) unresolved-pair term competes
    with the O(dv^2) shape error on coarse grids, so the order is measured from nv = 256)."""
    p = Parameters(r=0.5, tau=10.0)
    vmax = VelocityGrid.for_parameters(p).vmax
    T, K = [], []
    for nv in (256, 512, 1024):
        s = steady_state(p, VelocityGrid(nv, vmax))
        T.append(s.temperature)
        K.append(s.kurtosis)
    for q in (T, K):
        d = np.abs(np.diff(q))
        orders = np.log2(d[:-1] / d[1:])
        assert np.all((orders > 1.8) & (orders < 2.3)), (q, orders)


def test_maxwell_temperature_is_exact_closure():
    """For Maxwell molecules the energy equation closes: T = T_F / (1 + tau Lambda n (1-r^2)/4).
    The discrete deviation is the missing dissipation of unresolved pairs, O(dv^3)."""
    p = Parameters(r=0.5, tau=20.0, kernel="maxwell", density=0.7, Lambda=1.3)
    exact = p.expected_temperature()
    errs = []
    for nv in (64, 128, 256):
        s = steady_state(p, VelocityGrid(nv, VelocityGrid.for_parameters(p).vmax))
        errs.append(abs(s.temperature / exact - 1))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[-1] < 1e-3 and np.all(orders > 2.7), (errs, orders)


def test_elastic_limit_is_gaussian_at_tf():
    p = Parameters(r=1.0, tau=3.0, T_F=2.0)
    s = steady_state(p)
    G = s.grid.gaussian(1.0, 2.0)
    assert np.max(np.abs(s.P - G)) < 1e-12 * G.max()
    assert math.isclose(s.temperature, 2.0, rel_tol=1e-12)


@pytest.mark.parametrize("tau", [1e-4, 1e4])
def test_extreme_tau(tau):
    s = steady_state(Parameters(r=0.5, tau=tau))
    assert s.converged and s.residual < 1e-10
    assert abs(s.energy_balance_residual) < 1e-4


def test_fallback_to_time_stepping_is_reported():
    p = Parameters(r=0.7, tau=1.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = steady_state(p, VelocityGrid(64, 5.0), max_iter=0)
    assert any("fell back to time stepping" in str(w.message) for w in caught)
    assert s.method.startswith("time-stepping")
    assert s.residual <= 1e-9
    ref = steady_state(p, VelocityGrid(64, 5.0))
    assert np.max(np.abs(s.P - ref.P)) < 1e-7 * ref.P.max()


def test_maxwell_default_grid_energy_balance():
    s = steady_state(Parameters(kernel="maxwell"))
    assert s.converged and abs(s.energy_balance_residual) < 1e-4


def test_error_estimates_are_honest_at_strong_inelasticity():
    """r = 0.2 (odd pairs d = 1, 3 unresolved), tau = 100, default grid: the true error
    against a grid 8 times finer (same range) is within 3 times the estimate, and the estimate
    is not more than 10 times pessimistic (the grid error at nv = 2048 is below 2 % of that at
    256 for both, at order 2)."""
    p = Parameters(r=0.2, tau=100.0)
    st = steady_state(p)
    ref = steady_state(p, VelocityGrid(8 * st.grid.nv, st.grid.vmax), error_estimate=False)
    for value, error, exact in ((st.temperature, st.temperature_error, ref.temperature),
                                (st.kurtosis, st.kurtosis_error, ref.kurtosis)):
        true = abs(value - exact)
        assert true <= 3 * error and error <= 10 * true, (value, error, exact)


def test_accuracy_target_refines_until_met():
    p = Parameters(r=0.5, tau=10.0)
    st = steady_state(p, target=2e-4)
    assert st.converged and st.grid.nv > 256 and "refined" in st.message
    assert st.kurtosis_error / st.kurtosis <= 2e-4 and st.temperature_error / st.temperature <= 2e-4
    # a target beyond the cost bound is reported as not met
    st = steady_state(p, target=1e-9, nv_max=512)
    assert not st.converged and "not met" in st.message
