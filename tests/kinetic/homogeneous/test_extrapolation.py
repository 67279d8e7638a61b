"""Extrapolation in dv of the cooling and driven states' products
(kinetic.homogeneous.extrapolation): the fit is exact on its model, the state itself is the
finest grid's, the cooling state's extrapolation on nv = 1600 beats the plain grid of twice the
cells against a finer extrapolation and its error covers that, the driven state's too against
independent grids, and what it cannot do is refused in one line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kinetic import ParameterError, Parameters, VelocityGrid
from kinetic.homogeneous.cooling import cooling_state, scaled_grid
from kinetic.homogeneous.extrapolation import extrapolate, fit, ladder
from kinetic.homogeneous.steady import steady_state


def test_fit_is_exact_on_its_model():
    dv = np.array([0.01, 0.02, 0.04])
    x = 3.5 - 12.0 * dv ** 2 + 800.0 * dv ** 3
    assert fit(dv, x) == pytest.approx(3.5, abs=1e-12)
    grids = ladder(VelocityGrid(1600, 20.0))
    assert [g.nv for g in grids] == [1600, 800, 400, 200]
    products = [{"x": 1.0 + 5 * g.dv ** 2 - 7 * g.dv ** 3, "bad": math.nan} for g in grids]
    values, errors = extrapolate(grids, products)
    assert values["x"] == pytest.approx(1.0, abs=1e-13) and errors["x"] < 1e-12
    assert math.isnan(values["bad"]) and math.isnan(errors["bad"])


@pytest.fixture(scope="module")
def r05():
    """The nv = 1600 extrapolation at r = 0.5, and the plain solves on 800, 1600, 3200 cells."""
    p = Parameters(r=0.5, tau=math.inf)
    vmax = scaled_grid(p).vmax
    plain = {nv: cooling_state(p, VelocityGrid(nv, vmax), error_estimate=False)
             for nv in (800, 1600, 3200)}
    return cooling_state(p, VelocityGrid(1600, vmax), extrapolate=True), plain


def test_the_state_is_the_finest_grids(r05):
    ex, plain = r05
    assert ex.extrapolated and not plain[1600].extrapolated
    np.testing.assert_array_equal(ex.f, plain[1600].f)
    assert ex.kurtosis_grid == plain[1600].kurtosis
    assert ex.f.sum() * ex.grid.dv == pytest.approx(1.0, abs=1e-12)
    assert ex.summary()["extrapolated"] is True


def test_extrapolation_beats_twice_the_cells_and_its_error_covers_it(r05):
    """Against the extrapolation from the plain nv = 3200, 1600, 800 solves (the finer ladder):
    the nv = 1600 extrapolation's kurtosis and cooling rate are within their reported errors,
    which are below 1e-4 relative, and closer than the plain nv = 3200 grid's values."""
    ex, plain = r05
    dv = np.array([plain[nv].grid.dv for nv in (3200, 1600, 800)])
    for key in ("kurtosis", "cooling_rate"):
        x = np.array([getattr(plain[nv], key) for nv in (3200, 1600, 800)])
        reference = fit(dv, x)
        value, error = getattr(ex, key), getattr(ex, key + "_error")
        assert abs(value - reference) <= error, key
        assert error / value < 1e-4, key
        assert abs(value - reference) < abs(x[0] - reference), key


def test_refusals():
    p = Parameters(r=0.5, tau=math.inf)
    with pytest.raises(ParameterError, match="nv >= 512"):
        cooling_state(p, VelocityGrid(256, 20.0), extrapolate=True)
    with pytest.raises(ParameterError, match="hard rods"):
        cooling_state(Parameters(r=0.5, tau=math.inf, kernel="maxwell"), extrapolate=True)
    with pytest.raises(ParameterError, match="nv >= 512"):
        steady_state(Parameters(), extrapolate=True)           # the default grid: 256 cells
    with pytest.raises(ParameterError, match="hard rods"):
        steady_state(Parameters(kernel="maxwell"), VelocityGrid(512, 3.0), extrapolate=True)


def test_driven_state_at_the_papers_parameters():
    """r = 0.7, tau = 100 from nv = 512: T and the kurtosis against the same fit through
    independent solves on 1536, 768, 384 cells (no grid in common) within the reported error,
    which is at least 50 times below the plain grid's estimate for the kurtosis; P is the plain
    grid's."""
    p = Parameters(r=0.7, tau=100.0)
    vmax = VelocityGrid.for_parameters(p).vmax
    ex = steady_state(p, VelocityGrid(512, vmax), extrapolate=True)
    plain = steady_state(p, VelocityGrid(512, vmax))
    np.testing.assert_array_equal(ex.P, plain.P)
    assert ex.extrapolated and ex.kurtosis_grid == plain.kurtosis
    ref = [steady_state(p, VelocityGrid(nv, vmax), error_estimate=False)
           for nv in (1536, 768, 384)]
    dv = np.array([s.grid.dv for s in ref])
    for key in ("temperature", "kurtosis"):
        reference = fit(dv, np.array([getattr(s, key) for s in ref]))
        assert abs(getattr(ex, key) - reference) <= getattr(ex, key + "_error"), key
    assert ex.kurtosis_error < plain.kurtosis_error / 50
