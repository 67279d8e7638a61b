"""The fourth-order velocity discretisation (VelocityGrid order = 4): the cubic pair rule, the
fourth-order bath and dilation. Conservation at round-off; the order against exact operators."""

import numpy as np
import pytest

from kinetic import BathOperator, CollisionOperator, Parameters, VelocityGrid
from kinetic.kernels.collision import placement_tables
from kinetic.kernels.dilation import dilation_matrix
from kinetic.params import ParameterError

RNG = np.random.default_rng(2026)


def random_state(nv):
    """An arbitrary non-negative row (no smoothness, zeros included, mass at both edges)."""
    P = RNG.random(nv) ** 3
    P[RNG.random(nv) < 0.2] = 0.0
    P[[0, 1, -2, -1]] = RNG.random(4)
    return P


def test_order_is_checked_and_kept_by_derived_grids():
    for bad in (3, 1, True, "4"):
        with pytest.raises(ParameterError, match="order"):
            VelocityGrid(64, 2.0, bad)
    g = VelocityGrid(64, 2.0, 4)
    assert g.with_cells(32).order == 4 and g.with_cells(32).vmax == 2.0
    assert g.to_dict()["order"] == 4 and VelocityGrid(64, 2.0).order == 2


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
@pytest.mark.parametrize("nv, vmax, r", [(16, 1.0, 0.5), (37, 3.3, 0.99), (128, 0.2, 0.3),
                                         (255, 7.0, 0.7), (64, 2.0, 0.05), (33, 2.0, 1.0)])
def test_cubic_rule_conserves_mass_momentum_and_dissipates_exactly(kernel, nv, vmax, r):
    """Every pair conserves mass and momentum and loses exactly (1 - r^2) g^2 / 4 per
    collision (the cubic weights reproduce 1, v, v^2 at the exact targets), edge pairs
    included: the energy rate is minus the pair-rule dissipation, with nothing missing."""
    grid = VelocityGrid(nv, vmax, 4)
    op = CollisionOperator(Parameters(r=r, kernel=kernel), grid)
    P = random_state(nv)
    Q = op(P)
    v, dv = grid.v, grid.dv
    scale = (op.frequency(P) * P).sum() * dv          # the loss rate: never round-off
    assert abs(Q.sum() * dv) <= 1e-13 * scale
    assert abs((v * Q).sum() * dv) <= 1e-13 * scale * vmax
    assert op.missing_dissipation(P) == 0.0
    assert abs(0.5 * (v * v * Q).sum() * dv + op.dissipation(P)) <= 1e-12 * scale * vmax ** 2


def test_cubic_tables_reproduce_the_exact_targets():
    """sum_s w_s (base + s)^m = t^m for m = 0..3 at every d (t = d (1 +- r) / 2, in cells
    relative to j); the outer weights are in [-0.0642, 0]."""
    r, nv = 0.63, 200
    active, hb, hw, lb, lw = placement_tables(nv, r, 4)
    d = np.arange(1, nv)
    for base, w, t in ((hb, hw, 0.5 * d * (1 + r)), (lb, lw, 0.5 * d * (1 - r))):
        cells = base[1:, None] + np.arange(4)[None, :]
        for m in range(4):
            assert np.allclose((w[1:] * cells ** m).sum(axis=1), t ** m, rtol=1e-12,
                               atol=1e-12 * nv ** m)
        assert np.all(w[1:, [0, 3]] <= 1e-15) and np.all(w[1:, [0, 3]] >= -0.0642)
    assert active[1:].all() and not active[0]


def test_cubic_jacobian_is_exact():
    """Q is bilinear: Q(P) = J(P) P / 2, and J is the derivative (edge pairs included)."""
    grid = VelocityGrid(40, 2.0, 4)
    op = CollisionOperator(Parameters(r=0.6), grid)
    P = random_state(40)
    J = op.jacobian(P)
    assert np.allclose(J @ P / 2, op(P), rtol=0, atol=1e-14 * np.abs(op(P)).max())
    e = RNG.standard_normal(40)
    fd = (op(P + 1e-3 * e) - op(P - 1e-3 * e)) / 2e-3
    assert np.allclose(J @ e, fd, rtol=0, atol=1e-9 * np.abs(fd).max())


def test_batch_rows_equal_single_rows_and_parallel():
    grid = VelocityGrid(48, 2.0, 4)
    rows = np.stack([random_state(48) for _ in range(5)])
    serial = CollisionOperator(Parameters(r=0.4), grid)(rows)
    parallel = CollisionOperator(Parameters(r=0.4), grid, parallel=True)(rows)
    single = np.stack([CollisionOperator(Parameters(r=0.4), grid)(p) for p in rows])
    assert np.array_equal(serial, single) and np.array_equal(serial, parallel)


def maxwell_gain_error(nv: int, order: int, r: float = 0.7) -> float:
    """Max error of Q at the centres for the unit Gaussian, Maxwell molecules, against the exact
    Q = N(0, (1 + r^2)/2) - N(0, 1): the post-collision velocity (1+r)/2 v + (1-r)/2 v' of two
    independent unit Gaussians is a Gaussian of that variance (Lambda = n = 1)."""
    grid = VelocityGrid(nv, 8.0, order)
    v = grid.v
    P = np.exp(-v * v / 2) / np.sqrt(2 * np.pi)
    s2 = (1 + r * r) / 2
    exact = np.exp(-v * v / (2 * s2)) / np.sqrt(2 * np.pi * s2) - P
    Q = CollisionOperator(Parameters(r=r, kernel="maxwell"), grid)(P)
    return float(np.abs(Q - exact).max())


def test_fourth_order_against_the_exact_maxwell_collision_integral():
    """Halving dv divides the order-4 error by about 16 (order 2: by about 4), and at 128
    cells the order-4 error is 30 times below the order-2 one."""
    e4 = [maxwell_gain_error(nv, 4) for nv in (64, 128, 256)]
    e2 = [maxwell_gain_error(nv, 2) for nv in (64, 128, 256)]
    orders4 = np.log2(np.array(e4[:-1]) / np.array(e4[1:]))
    orders2 = np.log2(np.array(e2[:-1]) / np.array(e2[1:]))
    assert np.all(orders4 > 3.7) and np.all(orders2 < 2.2)
    assert e4[1] < e2[1] / 30


@pytest.mark.parametrize("tau", [0.5, 100.0])
def test_fourth_order_bath_conserves_mass_and_is_fourth_order(tau):
    """Mass exact (flux form, zero outer fluxes); against the exact (1/tau)(P + v P' + T_F P'')
    of a Gaussian narrower than the bath's, the error falls 16-fold per halving of dv."""
    T_F, s = 1.0, 0.3
    errors = []
    for nv in (64, 128, 256):
        grid = VelocityGrid(nv, 4.0, 4)
        B = BathOperator(Parameters(r=0.7, tau=tau, T_F=T_F), grid)
        assert B.bands.shape == (5, nv)
        v = grid.v
        P = np.exp(-v * v / (2 * s))
        BP = B(P)
        assert abs(BP.sum()) <= 1e-13 * np.abs(BP).sum()
        assert abs(B(random_state(nv)).sum()) <= 1e-13 * np.abs(B(random_state(nv))).sum() + 1e-12
        exact = (P + v * (-v / s * P) + T_F * (v * v / s ** 2 - 1 / s) * P) / tau
        errors.append(np.abs(BP - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.7), orders


def test_fourth_order_dilation_identities_and_order():
    """sum (A f) dc = 0 exactly; against -(1/2)(c f)' of a Gaussian the error falls 16-fold
    per halving of dc."""
    errors = []
    for nv in (64, 128, 256):
        cmax = 8.0
        A = dilation_matrix(nv, cmax, order=4).toarray()
        dc = 2 * cmax / nv
        c = -cmax + (np.arange(nv) + 0.5) * dc
        f = np.exp(-c * c / 2)
        assert abs((A @ f).sum()) <= 1e-14 * np.abs(A @ f).sum()
        assert np.abs(np.diag(A, 3)).max() == 0 and np.abs(np.diag(A, -3)).max() == 0
        exact = -0.5 * (f - c * c * f)
        errors.append(np.abs(A @ f - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 3.7), orders
