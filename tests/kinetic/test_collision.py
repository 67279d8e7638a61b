"""The collision operator: conservation at round-off, exact energy, r = 1, convergence."""

import numpy as np
import pytest
from scipy import integrate

from kinetic import CollisionOperator, Parameters, VelocityGrid
from kinetic.kernels.collision import redistribution_tables

RNG = np.random.default_rng(12345)


def random_state(nv):
    """An arbitrary non-negative row (no smoothness, zeros included)."""
    P = RNG.random(nv) ** 3
    P[RNG.random(nv) < 0.2] = 0.0
    return P


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
@pytest.mark.parametrize("nv, vmax, r", [(16, 1.0, 0.5), (37, 3.3, 0.99), (128, 0.2, 0.3),
                                         (255, 7.0, 0.7), (64, 2.0, 0.05)])
def test_mass_momentum_conserved_energy_exact(kernel, nv, vmax, r):
    grid = VelocityGrid(nv, vmax)
    op = CollisionOperator(Parameters(r=r, kernel=kernel), grid)
    P = random_state(nv)
    Q = op(P)
    v, dv = grid.v, grid.dv
    scale = np.abs(Q).sum() * dv
    assert abs(Q.sum() * dv) <= 1e-13 * scale
    assert abs((v * Q).sum() * dv) <= 1e-13 * scale * vmax
    # energy: the operator dissipates exactly the pair-rule loss minus that of the unresolved
    # pairs (which are left unchanged); it never heats
    energy_rate = 0.5 * (v * v * Q).sum() * dv
    W, W_missing = op.dissipation(P), op.missing_dissipation(P)
    assert 0.0 <= W_missing <= W
    assert abs(energy_rate + (W - W_missing)) <= 1e-12 * scale * vmax ** 2
    assert energy_rate <= 1e-14 * scale * vmax ** 2


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
def test_no_numerical_heating_at_r099(kernel):
    """Linear redistribution heats by up to dv^2/4 per collision, which at r = 0.99 rivals the
    physical loss (1 - r^2)/4 g^2; the energy-exact rule does not heat at all."""
    grid = VelocityGrid(64, 4.0)
    p = Parameters(r=0.99, kernel=kernel)
    op = CollisionOperator(p, grid)
    P = grid.gaussian(1.0, 1.0)
    energy_rate = 0.5 * (grid.v ** 2 * op(P)).sum() * grid.dv
    W, W_missing = op.dissipation(P), op.missing_dissipation(P)
    assert abs(energy_rate + W - W_missing) < 1e-13 * W
    # unresolved pairs are only neighbours; their share is of order (dv/sigma)^3 or ^4
    order = 4 if kernel == "hard-rods" else 3
    assert W_missing / W < (grid.dv / 1.0) ** order


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
def test_elastic_collisions_do_nothing(kernel):
    grid = VelocityGrid(101, 5.0)
    op = CollisionOperator(Parameters(r=1.0, kernel=kernel), grid)
    P = random_state(101)
    Q = op(P)
    loss = op.frequency(P) * P
    assert np.max(np.abs(Q)) <= 1e-14 * np.max(loss)


def test_redistribution_weights_positive_and_inside_pair():
    for r in (0.05, 0.3, 0.7, 0.99, 1.0):
        active, hi_o, hi_w, lo_o, lo_w = redistribution_tables(200, r)
        d = np.arange(200)[active]
        assert np.all((hi_w[active] >= 0) & (hi_w[active] <= 1))
        assert np.all((lo_w[active] >= 0) & (lo_w[active] <= 1))
        base = d // 2   # with j = 0
        assert np.all(base + hi_o[active] >= 0) and np.all(base + hi_o[active] + 1 <= d)
        assert np.all(base + lo_o[active] >= 0) and np.all(base + lo_o[active] + 1 <= d)
        # only neighbours are left unchanged (odd d > 1 with r d < 1 get the best positive
        # placement, whose mean is exact)
        inactive = np.arange(1, 200)[~active[1:]]
        assert list(inactive) == ([] if r == 1.0 else [1])


def test_batch_rows_equal_single_rows_and_parallel():
    grid = VelocityGrid(48, 2.0)
    p = Parameters(r=0.6)
    P = np.stack([random_state(48) for _ in range(5)])
    serial = CollisionOperator(p, grid)(P)
    par = CollisionOperator(p, grid, parallel=True)(P)
    for row in range(5):
        assert np.array_equal(serial[row], CollisionOperator(p, grid)(P[row]))
    assert np.allclose(par, serial, rtol=0, atol=1e-15 * np.abs(serial).max())


def test_jacobian_is_exact():
    grid = VelocityGrid(40, 2.0)
    op = CollisionOperator(Parameters(r=0.6), grid)
    P = random_state(40)
    J = op.jacobian(P)
    Q = op(P)
    assert np.max(np.abs(J @ P / 2 - Q)) < 1e-14 * np.max(np.abs(Q))
    dP = random_state(40)
    eps = 1e-3   # Q is quadratic: the central difference is exact up to round-off
    fd = (op(P + eps * dP) - op(P - eps * dP)) / (2 * eps)
    assert np.max(np.abs(fd - J @ dP)) < 1e-10 * np.max(np.abs(J @ dP))


def test_dissipation_of_gaussian_matches_closed_form():
    for kernel in ("hard-rods", "maxwell"):
        p = Parameters(r=0.6, kernel=kernel, density=1.7, Lambda=0.8)
        grid = VelocityGrid(256, 8.0)
        P = grid.gaussian(p.density, 0.9)
        W = CollisionOperator(p, grid).dissipation(P) / p.density
        assert abs(W / p.gaussian_dissipation(0.9) - 1) < 1e-4


def _exact_collision_integral(v, r, T):
    def gaussian(w):
        return np.exp(-w * w / (2 * T)) / np.sqrt(2 * np.pi * T)
    def gain_integrand(w):
        return gaussian(w) * gaussian((2 * v - (1 - r) * w) / (1 + r)) * abs(w - v)
    gain = integrate.quad(gain_integrand, -12, 12, points=[v], limit=200, epsabs=1e-14)[0]
    gain *= 4 / (1 + r) ** 2
    loss = gaussian(v) * integrate.quad(lambda w: gaussian(w) * abs(w - v), -12, 12, points=[v],
                                 limit=200, epsabs=1e-14)[0]
    return gain - loss


def test_second_order_convergence_in_dv():
    """Q of a Gaussian against the paper's integral (eq. 6) by adaptive quadrature."""
    r, T = 0.7, 1.0
    errors = []
    vs = np.linspace(-2.5, 2.5, 11)
    exact = np.array([_exact_collision_integral(v, r, T) for v in vs])
    for nv in (64, 128, 256):
        grid = VelocityGrid(nv, 8.0)
        P = grid.gaussian(1.0, T)
        Q = CollisionOperator(Parameters(r=r), grid)(P)
        errors.append(np.max(np.abs(np.interp(vs, grid.v, Q) - exact)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.8), (errors, orders)


def test_max_frequency_is_the_maximum_of_frequency():
    for kernel in ("hard-rods", "maxwell"):
        grid = VelocityGrid(50, 3.0)
        op = CollisionOperator(Parameters(kernel=kernel, Lambda=0.7), grid)
        P = np.stack([random_state(50) for _ in range(4)])
        nu = op.frequency(P)
        if kernel == "hard-rods":
            assert abs(op.max_frequency(P) - nu.max()) < 1e-13 * nu.max()
        else:
            assert nu.max() <= op.max_frequency(P) * (1 + 1e-14) <= nu.max() * 1.2


def test_support_frequency_is_max_over_the_support():
    for kernel in ("hard-rods", "maxwell"):
        grid = VelocityGrid(60, 3.0)
        op = CollisionOperator(Parameters(kernel=kernel), grid)
        P = np.stack([grid.gaussian(1.0, 0.2, velocity=u) for u in (-0.5, 0.0, 0.7)])
        nu = op.frequency(P)
        support = P > 1e-10 * P.max(axis=1, keepdims=True)
        assert abs(op.support_frequency(P) - nu[support].max()) < 1e-13 * nu.max()
