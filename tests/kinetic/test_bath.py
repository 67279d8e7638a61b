"""The bath operator: conservation, positivity, exact discrete Gaussian, energy consistency,
and the exact Ornstein-Uhlenbeck relaxation of the variance."""

import math

import numpy as np
import pytest
import scipy.linalg

from kinetic import BathOperator, HomogeneousSolver, Parameters, VelocityGrid, moments


@pytest.mark.parametrize("tau", [1e-4, 1.0, 1e4])
def test_mass_conserved_and_m_matrix(tau):
    grid = VelocityGrid(90, 6.0)
    op = BathOperator(Parameters(tau=tau, T_F=1.3), grid)
    A = op.dense()
    assert np.all(A - np.diag(np.diag(A)) >= 0)            # off-diagonals >= 0
    assert np.max(np.abs(A.sum(axis=0))) <= 1e-13 * np.max(np.abs(A))   # columns sum to 0
    P = np.random.default_rng(1).random(90)
    assert abs(op(P).sum()) <= 1e-13 * np.abs(op(P)).sum()
    E = scipy.linalg.expm(0.37 * tau * A)
    assert np.min(E) >= -1e-14                               # exp(tL) is non-negative


def test_sampled_gaussian_at_tf_is_exact_null_vector():
    grid = VelocityGrid(128, 7.0)
    op = BathOperator(Parameters(tau=0.01, T_F=1.7), grid)
    G = op.steady_state(2.0)
    assert np.max(np.abs(op(G))) <= 1e-13 * np.max(np.abs(op.diag) * G)


def test_energy_rate_fourth_order():
    """d<v^2>/dt of the discrete operator against 2 (T_F - <v^2>)/tau, for a non-Gaussian P."""
    T_F, tau = 1.0, 2.0
    errors = []
    for nv in (32, 64, 128):
        grid = VelocityGrid(nv, 8.0)
        v = grid.v
        P = np.exp(-v ** 2 / 0.6) * (1 + 0.5 * np.cos(2 * v)) + 0.3 * np.exp(-(v - 1) ** 2)
        op = BathOperator(Parameters(tau=tau, T_F=T_F), grid)
        n = P.sum() * grid.dv
        rate = (v * v * op(P)).sum() * grid.dv / n
        m2 = (v * v * P).sum() * grid.dv / n
        errors.append(abs(rate - 2 * (T_F - m2) / tau))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.7), (errors, orders)


@pytest.mark.parametrize("tau", [1e-4, 1.0, 1e4])
def test_ornstein_uhlenbeck_variance_relaxation(tau):
    """Collisions off (r = 1): T(t) = T_F + (T0 - T_F) exp(-2t/tau), with steps far beyond tau."""
    T_F, T0 = 1.0, 0.25
    p = Parameters(r=1.0, tau=tau, T_F=T_F)
    grid = VelocityGrid(200, 8.0)
    solver = HomogeneousSolver(p, grid, dt=tau / 4)
    P0 = grid.gaussian(1.0, T0)
    res = solver.run(2.0 * tau, P0, interval=0.25 * tau, progress=False)
    exact = T_F + (T0 - T_F) * np.exp(-2 * res.series["t"] / tau)
    assert np.max(np.abs(res.series["temperature"] - exact)) < 2e-6
    assert all(np.all(s >= 0) for s in res.snapshots)


def test_stiff_bath_takes_any_step():
    """tau = 1e-4 with dt = 1e4 tau: one step lands on the Gaussian at T_F."""
    p = Parameters(r=1.0, tau=1e-4)
    grid = VelocityGrid(128, 8.0)
    solver = HomogeneousSolver(p, grid, dt=1.0)
    P = solver.step(grid.gaussian(1.0, 0.2), 1.0)
    assert np.all(P >= 0)
    # ||h L|| ~ 1e6 here: scaling and squaring in expm leaves ~1e-11 relative error
    assert math.isclose(moments(P, grid.v).temperature, 1.0, rel_tol=1e-9)
