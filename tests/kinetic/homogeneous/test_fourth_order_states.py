"""Steady and cooling states on the order-4 velocity grid: against independent references (the
order-2 grid's extrapolation), the error estimates against finer grids, the negative mass."""

import math

import numpy as np
import pytest

from kinetic import Parameters, VelocityGrid
from kinetic.distribution import NEGATIVE_MASS_TOL
from kinetic.homogeneous.cooling import cooling_state, scaled_grid
from kinetic.homogeneous.steady import steady_state
from kinetic.params import ParameterError


def test_driven_state_against_the_order2_extrapolation():
    """r = 0.7, tau = 100: the order-4 kurtosis on 256 cells within 2e-5 of the order-2
    three-grid extrapolation from 1600 cells (an independent discretisation; its own error is
    below 1e-6), where the order-2 grid on 256 cells errs by 2.5e-3; its estimate bounds the
    error against the order-4 grid of twice the cells."""
    p = Parameters(r=0.7, tau=100.0)
    ref = steady_state(p, VelocityGrid.for_parameters(p, nv=1600), extrapolate=True)
    assert ref.kurtosis_error < 1e-6
    st = steady_state(p, VelocityGrid.for_parameters(p, nv=256, order=4))
    assert st.converged and st.negative_mass == 0.0 and st.missing_dissipation == 0.0
    assert abs(st.kurtosis - ref.kurtosis) < 2e-5
    fine = steady_state(p, VelocityGrid.for_parameters(p, nv=512, order=4),
                        error_estimate=False)
    assert abs(st.kurtosis - fine.kurtosis) <= st.kurtosis_error
    assert abs(st.temperature - fine.temperature) <= st.temperature_error
    # the energy balance holds to the operators' accuracy: dissipation is exact per pair
    assert abs(st.energy_balance_residual) < 1e-6


@pytest.mark.parametrize("r", [0.1, 0.7])
def test_cooling_state_estimate_bounds_the_error_against_a_finer_grid(r):
    """The default order-4 grid: converged, non-negative up to round-off, its reported kurtosis
    and cooling-rate errors at least the difference from the order-4 grid of twice the cells."""
    p = Parameters(r=r, tau=math.inf)
    st = cooling_state(p, order=4)
    assert st.converged and st.grid.order == 4 and st.negative_mass < 1e-15
    g = st.grid
    fine = cooling_state(p, g.with_cells(2 * g.nv), error_estimate=False)
    assert abs(st.kurtosis - fine.kurtosis) <= st.kurtosis_error
    assert abs(st.cooling_rate - fine.cooling_rate) <= st.cooling_rate_error


def test_order4_refuses_extrapolation_and_a_grid_with_negative_mass():
    p = Parameters(r=0.7, tau=100.0)
    with pytest.raises(ParameterError, match="order-2 error"):
        steady_state(p, VelocityGrid.for_parameters(p, nv=1024, order=4), extrapolate=True)
    with pytest.raises(ParameterError, match="order-2 error"):
        cooling_state(Parameters(r=0.7, tau=math.inf), scaled_grid(
            Parameters(r=0.7, tau=math.inf), nv=1024, order=4), extrapolate=True)
    # 24 cells of the default range (14 decades of the peak): the far tail falls too steeply
    st = steady_state(p, VelocityGrid.for_parameters(p, nv=24, order=4), error_estimate=False)
    assert not st.converged and "shorter range" in st.message and st.negative_mass > 1e-8
    # the same cells on 8 decades hold a non-negative state
    st = steady_state(p, VelocityGrid(24, p.expected_vmax(8.0), 4), error_estimate=False)
    assert st.converged and np.all(st.P >= 0)


def test_an_order_4_state_with_negative_tail_values_starts_a_run():
    """The order-4 steady state on 40 cells of the default range carries about 1e-12 of its
    mass in negative tail values (within NEGATIVE_MASS_TOL): the time stepper accepts it as a
    start, which the order-2 start check (no negative value) refused; a start beyond the bound
    is still refused."""
    from kinetic.homogeneous.solver import HomogeneousSolver

    p = Parameters(r=0.7, tau=100.0)
    g = VelocityGrid(40, p.expected_vmax(), 4)
    s = steady_state(p, g, error_estimate=False)
    assert s.P.min() < 0 and 0 < s.negative_mass <= NEGATIVE_MASS_TOL
    out = HomogeneousSolver(p, g).run(1.0, P0=s.P)
    assert abs(out.series["temperature"][-1] / s.temperature - 1) < 1e-6   # it stays put
    bad = s.P.copy()
    bad[0] = -1e-6 * s.P.max()
    with pytest.raises(ParameterError, match="order 4"):
        HomogeneousSolver(p, g).run(1.0, P0=bad)
