"""Linear modes on the order-4 velocity grid: the exact Kramers spectrum at r = 1 at fourth
order, conservation at k = 0, and the cooling state's exact k -> 0 values and growth rate
against the order-2 operator's Richardson limit (an independent discretisation)."""

import math

import numpy as np
import pytest

from kinetic import Parameters, VelocityGrid
from kinetic.homogeneous.cooling import scaled_grid
from kinetic.linear.hcs import (
    exact_k0_eigenvalues,
    hcs_operator,
    k0_eigenvalues,
    largest_growth_rate,
)
from kinetic.linear.modes import LinearizedFPB, kramers_eigenvalues


def test_kramers_spectrum_at_r1_fourth_order():
    """r = 1: L_k is the Kramers operator, spectrum -n/tau - T_F tau k^2 (exact). The order-4
    bath's error falls about 16-fold per halving of dv, and 64 cells beat the order-2 grid's
    256 (test_linear: below 1e-3 there)."""
    p = Parameters(r=1.0, tau=1.0, T_F=1.0)
    vmax = VelocityGrid.for_parameters(p).vmax
    exact = kramers_eigenvalues(0.5, 1.0, 1.0, 6)
    errors = []
    for nv in (64, 128, 256):
        w = LinearizedFPB(p, 0.5, VelocityGrid(nv, vmax, 4)).eigenvalues()[:6]
        assert np.max(np.abs(w.imag)) < 1e-8
        errors.append(np.max(np.abs(w.real / exact - 1)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[0] < 1e-3 and np.all((orders > 3.5) & (orders < 4.5)), (errors, orders)


def test_k0_conservation_and_momentum_at_order_4():
    """1^T L_0 = 0 (the cubic pair rule and the flux-form bath keep mass exactly), the density
    branch at 0 and the momentum mode at -1/tau (collisions conserve momentum)."""
    p = Parameters(r=0.7, tau=5.0)
    op = LinearizedFPB(p, 0.0, VelocityGrid(96, VelocityGrid.for_parameters(p).vmax, 4))
    L = op.matrix.real
    scale = np.abs(L).max()
    assert np.max(np.abs(L.sum(axis=0))) < 1e-12 * scale
    assert abs(op.eigenvalues()[0]) < 1e-10 * scale
    mom = [m for m in op.modes(4) if m.label == "momentum"]
    assert len(mom) == 1 and abs(mom[0].eigenvalue.real * p.tau + 1) < 1e-3


@pytest.fixture(scope="module")
def hcs_ladders():
    """The r = 0.7 cooling state's operator: order 4 on half, one and two times its default
    grid (292 cells, twice the order-2 spacing), order 2 on its default 582 cells and twice
    that (for the Richardson limit in dc^2, an independent route)."""
    p = Parameters(r=0.7, tau=math.inf)
    g2, g4 = scaled_grid(p), scaled_grid(p, order=4)
    four = [hcs_operator(p, g4.with_cells(n)) for n in (g4.nv // 2 + g4.nv // 2 % 2, g4.nv,
                                                        2 * g4.nv)]
    two = [hcs_operator(p, g2.with_cells(n)) for n in (g2.nv, 2 * g2.nv)]
    return four, two


def test_hcs_k0_values_are_exact_at_order_4(hcs_ladders):
    """The density, momentum and temperature values at k = 0 (0, zeta/2, -zeta/2) rest on the
    discrete identities (conservation, the dilation's moments, the rank-two correction): they
    hold to round-off on the order-4 grid too."""
    op = hcs_ladders[0][1]
    values = k0_eigenvalues(op)
    exact = exact_k0_eigenvalues("hard-rods", op.zeta)
    for mode in ("density", "momentum", "temperature"):
        assert abs(values[mode] - exact[mode]) <= 1e-9 * op.zeta, mode


@pytest.mark.parametrize("k", [0.1, 0.3])
def test_hcs_growth_rate_is_fourth_order_and_meets_order_2_richardson(hcs_ladders, k):
    """The top growth rate at k l = 0.1 (shear, unstable) and 0.3 (stable), where the order-2
    operator converges cleanly at order 2 (successive differences fall 3.97-4.0x on 292 to
    2328 cells; at k l = 0.5 it shows order 3, so no Richardson at order 2 is made there):
    - order 4 converges at fourth order (the differences on 146, 292, 584 cells fall 12-20x);
    - its Richardson limit meets the order-2 one within 1e-5 zeta (the order-2 limit from 582
      and 1164 cells keeps an O(dc^4) term, measured at 1.2e-6 = 2.1e-6 zeta at k l = 0.3
      against 1164 and 2328 cells);
    - on its default grid the error is below its companion-grid estimate (the difference to
      nv/2) and at least 30x below the order-2 default grid's."""
    four, two = hcs_ladders
    zeta = four[1].zeta
    w4 = [largest_growth_rate(op, k) for op in four]
    w2 = [largest_growth_rate(op, k) for op in two]
    ratio = (w4[1] - w4[0]) / (w4[2] - w4[1])
    assert 12.0 < ratio < 20.0, (w4, ratio)
    limit4 = w4[2] + (w4[2] - w4[1]) / 15.0
    limit2 = w2[1] + (w2[1] - w2[0]) / 3.0
    assert abs(limit4 - limit2) < 1e-5 * zeta, (limit4, limit2)
    error4 = abs(w4[1] - limit4)
    assert error4 < abs(w4[1] - w4[0])
    assert 30.0 * error4 < abs(w2[0] - limit4), (error4, w2[0] - limit4)
