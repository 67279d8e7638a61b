"""Grid error estimates of phase-space runs (kinetic.spatial.errors): each estimate is not
smaller than the error measured against a run on a grid four times finer in x and twice in v
(errors there are 16 and at least 4 times smaller: orders 2 in x and >= 2 in v)."""

import numpy as np
import pytest

from kinetic import ParameterError, Parameters, VelocityGrid
from kinetic.spatial.errors import (
    companion_grids,
    companion_state,
    estimate_grid_errors,
    restrict_pairs,
    run_companion,
)
from kinetic.spatial.phase_space import phase_space_grid

P = Parameters(r=0.7, tau=10.0)
L, T_END, INTERVAL = 20.0, 6.0, 2.0


def case(nx: int, nv: int):
    grid = phase_space_grid(L, nx, VelocityGrid(nv, P.expected_vmax()))
    x = grid.axes_coords[0]
    return grid, 1 + 0.2 * np.sin(2 * np.pi * x / L) + 0.1 * np.cos(4 * np.pi * x / L)


@pytest.fixture(scope="module")
def estimates_and_errors():
    grid, profile = case(16, 32)
    run = run_companion(P, companion_state(P, profile, grid), T_END, INTERVAL, 1e-5, "shift")
    est = estimate_grid_errors(P, grid, profile, run, T_END, INTERVAL, 1e-5, "shift")
    fine, fine_profile = case(64, 64)
    ref = run_companion(P, companion_state(P, fine_profile, fine), T_END, INTERVAL, 1e-6,
                        "shift")
    n_ref = restrict_pairs(restrict_pairs(ref["density"]))
    actual = {"density": np.sqrt(np.mean((run["density"] - n_ref) ** 2, axis=1))}
    for key in ("energy", "dissipation"):
        actual[key] = np.abs(run[key] - ref[key])
    return est, actual


@pytest.mark.parametrize("key", ["density", "energy", "dissipation"])
def test_estimate_bounds_the_error_at_every_record(estimates_and_errors, key):
    est, actual = estimates_and_errors
    bound = est[f"{key}_error_x"] + est[f"{key}_error_v"]
    assert np.all(bound[1:] >= actual[key][1:]), (key, bound, actual[key])
    assert actual[key][1:].max() > 0


def test_each_direction_is_estimated():
    """Both directions carry an estimate; the x one falls with dx (nx 16 -> 32 at nv = 32)."""
    def x_error(nx):
        grid, profile = case(nx, 32)
        run = run_companion(P, companion_state(P, profile, grid), 4.0, 2.0, 1e-5, "shift")
        return estimate_grid_errors(P, grid, profile, run, 4.0, 2.0, 1e-5,
                                    "shift")["density_error_x"][-1]
    e16, e32 = x_error(16), x_error(32)
    assert 0 < e32 < e16 / 2.5, (e16, e32)


def test_grids_without_companions_are_named():
    with pytest.raises(ParameterError, match="nv >= 32"):
        companion_grids(case(16, 24)[0])
    with pytest.raises(ParameterError, match="even nx"):
        companion_grids(case(15, 32)[0])


def test_order4_estimate_bounds_the_error_at_every_record():
    """The same on the order-4 velocity grid (a range of 8 decades of the peak): the estimates
    (x at nv/2, v from nv/2) bound the error against the order-4 run four times finer in x and
    twice in v."""
    vmax = P.expected_vmax(8.0)

    def case4(nx: int, nv: int):
        grid = phase_space_grid(L, nx, VelocityGrid(nv, vmax, 4))
        x = grid.axes_coords[0]
        return grid, 1 + 0.2 * np.sin(2 * np.pi * x / L) + 0.1 * np.cos(4 * np.pi * x / L)

    grid, profile = case4(16, 48)          # (its v companion on 24 cells; 16 are too few)
    run = run_companion(P, companion_state(P, profile, grid), T_END, INTERVAL, 1e-5, "shift")
    est = estimate_grid_errors(P, grid, profile, run, T_END, INTERVAL, 1e-5, "shift")
    fine, fine_profile = case4(64, 96)
    ref = run_companion(P, companion_state(P, fine_profile, fine), T_END, INTERVAL, 1e-6,
                        "shift")
    actual = {"density": np.sqrt(np.mean(
        (run["density"] - restrict_pairs(restrict_pairs(ref["density"]))) ** 2, axis=1))}
    for key in ("energy", "dissipation"):
        actual[key] = np.abs(run[key] - ref[key])
    for key, a in actual.items():
        bound = est[f"{key}_error_x"] + est[f"{key}_error_v"]
        assert np.all(bound[1:] >= a[1:]), (key, bound, a)
        assert a[1:].max() > 0
