"""The stabilised local step (kinetic.kernels.stabiliser, homogeneous.stabilised_etd_step):
stable, positive and conservative at any step, the plain ETD-RK2 where h nu is small, every
fixed point kept; and the O(nv) loss frequency against its definition."""

import math

import numpy as np
import pytest

from kinetic import CollisionOperator, HomogeneousSolver, Parameters, VelocityGrid, steady_state


def rows_of(vg: VelocityGrid, count: int = 16, amplitude: float = 0.3) -> np.ndarray:
    """Rows far from equilibrium: density and temperature perturbed by +-amplitude."""
    x = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
    return np.array([(1 + amplitude * np.sin(a)) * vg.gaussian(1.0, 0.1 * (1 + amplitude
                                                                          * np.cos(a)))
                     for a in x])


def march(solver: HomogeneousSolver, P: np.ndarray, h: float, t: float) -> np.ndarray:
    for _ in range(round(t / h)):
        P = solver.step(P, h)
        if not np.all(np.isfinite(P)) or np.abs(P).max() > 1e3:
            return None
    return P


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
def test_loss_frequency_is_its_definition(kernel):
    """nu_k = Lambda dv sum_m P_m rate(|v_k - v_m|), summed directly, on random rows."""
    p = Parameters(kernel=kernel, Lambda=1.7)
    vg = VelocityGrid(40, 3.0)
    P = np.random.default_rng(3).random((5, 40))
    g = np.abs(vg.v[:, None] - vg.v[None, :])
    rate = g if kernel == "hard-rods" else (g > 0).astype(float)
    direct = 1.7 * vg.dv * P @ rate.T
    assert np.allclose(CollisionOperator(p, vg).frequency(P), direct, rtol=1e-13, atol=0)


def test_stable_at_steps_where_the_plain_step_overflows():
    """r = 0.7, tau = 100 on nv = 128 (nu_max = 2.8): at h = 2.5 (h nu_max = 7) the plain
    ETD-RK2 overflows; the stabilised step stays finite, non-negative up to round-off, and
    conserves the mass to round-off."""
    p = Parameters(r=0.7, tau=100.0)
    vg = VelocityGrid(128, p.expected_vmax())
    P0 = rows_of(vg)
    assert CollisionOperator(p, vg).max_frequency(P0) * 2.5 > 6
    assert march(HomogeneousSolver(p, vg), P0, 2.5, 100.0) is None
    P = march(HomogeneousSolver(p, vg, stabilised=True), P0, 2.5, 100.0)
    assert P is not None and P.min() >= -1e-14 * P.max()
    assert np.max(np.abs(P.sum(axis=1) / P0.sum(axis=1) - 1)) < 1e-13


def test_collisions_alone_conserve_mass_and_momentum_at_any_step():
    """No bath (tau = inf, unscaled): the damped collision step keeps mass and momentum of
    every row to round-off, at h nu_max = 40."""
    p = Parameters(r=0.4, tau=math.inf)
    vg = VelocityGrid(64, 4.0)
    P0 = rows_of(vg) * (1 + 0.5 * np.tanh(vg.v))[None, :]
    solver = HomogeneousSolver(p, vg, scaled_cooling=False, stabilised=True)
    h = 40.0 / CollisionOperator(p, vg).max_frequency(P0)
    P = march(solver, P0, h, 10 * h)
    assert np.max(np.abs(P.sum(axis=1) / P0.sum(axis=1) - 1)) < 1e-13
    scale = np.abs(P0 * vg.v).sum(axis=1)
    assert np.max(np.abs((P - P0) @ vg.v) / scale) < 1e-13


def test_every_fixed_point_is_kept():
    """The discrete steady state (Newton, residual ~1e-14) stays put under steps of h = 50
    (h nu_max = 140), as it does under the plain step at small h."""
    p = Parameters(r=0.7, tau=100.0)
    vg = VelocityGrid(128, p.expected_vmax())
    st = steady_state(p, vg).P
    P = march(HomogeneousSolver(p, vg, stabilised=True), st[None, :], 50.0, 500.0)
    assert np.max(np.abs(P[0] - st)) < 1e-10 * st.max()


def test_equals_the_plain_step_and_its_order_where_h_nu_is_small():
    """At h nu_max <= 0.4 the damping is below 1e-6 of the increment: the stabilised and the
    plain step agree far below their own error, and both converge at order 2."""
    p = Parameters(r=0.7, tau=100.0)
    vg = VelocityGrid(64, p.expected_vmax())
    P0 = rows_of(vg, 4)
    nu = CollisionOperator(p, vg).max_frequency(P0)
    plain, damped = HomogeneousSolver(p, vg), HomogeneousSolver(p, vg, stabilised=True)
    ref = march(plain, P0, 0.005, 4.0)
    errors = []
    for h in (0.4 / nu, 0.2 / nu, 0.1 / nu):
        h = 4.0 / math.ceil(4.0 / h)
        a, b = march(plain, P0, h, 4.0), march(damped, P0, h, 4.0)
        errors.append(np.abs(b - ref).max())
        assert np.abs(a - b).max() < 1e-3 * errors[-1]
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.7), (errors, orders)


def test_damping_of_a_row_without_spread_is_finite():
    """A row with all its mass in one cell (no spread: the mass-momentum system is singular)
    or no mass at all gets the damped increment without the correction, never NaN."""
    from kinetic.kernels import stabiliser

    v = np.linspace(-1.0, 1.0, 8)
    P = np.zeros((2, 8))
    P[0, 3] = 1.0
    inc = np.random.default_rng(0).normal(size=(2, 8))
    W = np.full((2, 8), 2.0)
    out = np.empty_like(inc)
    stabiliser.damp_conservative_rows(inc, W, P, v, out)
    assert np.all(np.isfinite(out)) and np.allclose(out, inc / 2.0)
