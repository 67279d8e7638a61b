"""Grid error estimates of phase-space runs: the run against companions on coarser grids.

The discretisation errors of a run on (nx, nv) are estimated from two companion runs of the
same case, with the same transport, rtol and records:

* in v: the companion on (nx, nv/2) (cells of 2 dv, the same vmax);
* in x: the companion on (nx/2, nv/2) against the one on (nx, nv/2), the density of the
  finer one averaged over pairs of cells (the finite-volume restriction).

At each record the estimates are, for the density field, the root mean square over x of the
difference (in units of the number density; on the x grid of the coarser run), and for the
energy E = <v^2>/2 per particle and the dissipation W per particle the absolute difference:

    density_error_v = rms_x(n[nx, nv] - n[nx, nv/2]),
    density_error_x = rms_x(R n[nx, nv/2] - n[nx/2, nv/2])     (R: average of cell pairs),

and the same for E and W. Each is the package's convention for ``*_error``: the difference from
the grid of twice the spacing, an upper bound of the error of the finer grid where the
convergence is monotone of order >= 1 (for order 2 it is three times the Richardson estimate).
The x estimate is made at nv/2 (errors in x and v add to leading order, so the x error does
not depend on nv at that order); this makes the two companions cost about 1/4 + 1/8 of the run.

The companions start from the run's initial density profile n0(x) (pair-averaged for nx/2)
times the homogeneous steady state of their own velocity grid (or the Gaussian at the run's
initial temperature, between walls), which is how every configured initial state is built, so
they are the same case on a coarser grid, with the same walls. A run from a ``restart``
file keeps only the restart's density profile this way (its velocity structure is not carried
to the companions), and the summary says so.
"""

from __future__ import annotations

import math

import numpy as np
import pde

from ..distribution import admissible_start
from ..grid import VelocityGrid
from ..params import ParameterError, Parameters
from .boundary import RING, Boundary
from .phase_space import (
    FokkerPlanckBoltzmannPDE,
    MomentsTracker,
    StrangSplittingSolver,
    converged_homogeneous_state,
    default_dt,
    phase_space_grid,
    velocity_grid_of,
)

#: the per-record estimates stored in the file (``grid_errors/``) and maximised in the JSON
ERROR_SERIES = ("density_error_x", "density_error_v", "energy_error_x", "energy_error_v",
                "dissipation_error_x", "dissipation_error_v")


def restrict_pairs(a: np.ndarray) -> np.ndarray:
    """Average of neighbouring cell pairs along the last axis (an even number of cells)."""
    return 0.5 * (a[..., 0::2] + a[..., 1::2])


def companion_grids(grid: pde.CartesianGrid, boundary: Boundary = RING
                    ) -> tuple[pde.CartesianGrid, pde.CartesianGrid]:
    """The (nx, nv/2) and (nx/2, nv/2) grids of a run on ``grid``; ParameterError if they do
    not exist (odd counts, fewer than 16 velocity or 4 x cells)."""
    nx, nv = grid.shape
    if nx % 2 or nv % 2 or nv // 2 < 16 or nx // 2 < 4:
        raise ParameterError(f"grid errors need even nx >= 8 and nv >= 32 (here nx = {nx}, "
                             f"nv = {nv}); set [output] grid_errors = false")
    vg = velocity_grid_of(grid)
    length = float(grid.axes_bounds[0][1] - grid.axes_bounds[0][0])
    coarse_v = vg.with_cells(nv // 2)
    return (phase_space_grid(length, nx, coarse_v, boundary),
            phase_space_grid(length, nx // 2, coarse_v, boundary))


def companion_state(params: Parameters, profile: np.ndarray, grid: pde.CartesianGrid,
                    temperature: float | None = None) -> pde.ScalarField:
    """profile(x) (relative density, mean 1, on ``grid``'s x cells) times the Gaussian at
    ``temperature``, or the homogeneous steady state of ``grid``'s velocity grid (a Gaussian
    at T_F without a bath)."""
    vg = velocity_grid_of(grid)
    if temperature is not None:
        Pv = vg.gaussian(params.density, temperature)
    else:
        Pv = vg.gaussian(params.density, params.T_F) if params.free_cooling else \
            converged_homogeneous_state(params, vg)
    return pde.ScalarField(grid, profile[:, None] * Pv[None, :])


def run_companion(params: Parameters, state: pde.ScalarField, t_end: float, interval: float,
                  rtol: float, transport: str, dt: float | None = None,
                  cfl: float = 0.5, boundary: Boundary = RING) -> dict[str, np.ndarray]:
    """The companion's records (t, density per x cell, energy and dissipation per particle).
    ``dt`` and ``cfl`` as the run's ([run] dt, cfl; explicit transport): a given dt is used
    as it is (the CFL condition of the coarser grids is looser), the default is the
    companion's own CFL step, so the x companion refines at a fixed Courant number."""
    tracker = MomentsTracker(params, interrupts=interval, boundary=boundary)
    solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(params, boundary=boundary),
                                   rtol=rtol, transport=transport)
    if dt is None:
        dt = default_dt(params, state.grid, state.data, cfl)
    dt = interval / math.ceil(interval / dt * (1 - 1e-12))
    pde.Controller(solver, t_range=t_end, tracker=[tracker]).run(state, dt=dt)
    return tracker.series()


def grid_error_series(run: dict, fine_v: dict, coarse: dict) -> dict[str, np.ndarray]:
    """The per-record estimates (module docstring) from the run's records and the two
    companions' (dicts with t, density [record, x], energy, dissipation)."""
    count = min(len(run["t"]), len(fine_v["t"]), len(coarse["t"]))
    if not (np.allclose(run["t"][:count], fine_v["t"][:count], rtol=1e-9, atol=1e-9)
            and np.allclose(run["t"][:count], coarse["t"][:count], rtol=1e-9, atol=1e-9)):
        raise RuntimeError("the companion runs' records are not at the run's times")
    n = np.asarray(run["density"])[:count]
    n_v = np.asarray(fine_v["density"])[:count]
    n_xv = np.asarray(coarse["density"])[:count]

    def rms(d: np.ndarray) -> np.ndarray:
        return np.sqrt(np.mean(d * d, axis=1))

    out = {"density_error_v": rms(n - n_v),
           "density_error_x": rms(restrict_pairs(n_v) - n_xv)}
    for key in ("energy", "dissipation"):
        a, b, c = (np.asarray(s[key])[:count] for s in (run, fine_v, coarse))
        out[f"{key}_error_v"] = np.abs(a - b)
        out[f"{key}_error_x"] = np.abs(b - c)
    return out


def estimate_grid_errors(params: Parameters, grid: pde.CartesianGrid, profile: np.ndarray,
                         run: dict, t_end: float, interval: float, rtol: float,
                         transport: str, dt: float | None = None,
                         cfl: float = 0.5, boundary: Boundary = RING,
                         temperature: float | None = None) -> dict[str, np.ndarray]:
    """Run both companions from the initial density ``profile`` (relative, on the run's x
    cells) to ``t_end`` and return :func:`grid_error_series` against the run's records."""
    grid_v, grid_xv = companion_grids(grid, boundary)
    fine_v = run_companion(params, companion_state(params, profile, grid_v, temperature), t_end,
                           interval, rtol, transport, dt, cfl, boundary)
    coarse = run_companion(params, companion_state(params, restrict_pairs(profile), grid_xv,
                                                   temperature),
                           t_end, interval, rtol, transport, dt, cfl, boundary)
    return grid_error_series(run, fine_v, coarse)


# ------------------------------------------------------------------ free cooling on a ring
def cooling_initial_fields(f: np.ndarray, grid: VelocityGrid) -> dict[str, np.ndarray]:
    """The density and momentum fields of a scaled free-cooling state f[x, c] (per cell, the
    moments sum f dc and sum c f dc): what its companions start from."""
    return {"density": f.sum(axis=1) * grid.dv, "momentum": f @ grid.v * grid.dv}


def cooling_companion_state(solver, fields: dict[str, np.ndarray], temperature: float):
    """The companion's start on its own grids: the density field times its own cooling state
    plus the momentum field as the first-order shift -j df*/dc (the construction of
    :meth:`kinetic.spatial.cooling.PhaseCoolingSolver.initial_state`), at the run's
    temperature."""
    from .cooling import CoolingRingState

    hcs = solver.cooling_state()
    if not hcs.converged:
        raise ParameterError(f"the companion's cooling state does not converge on nv = "
                             f"{solver.grid.nv}: {hcs.message}")
    g = solver.grid
    fstar = hcs.f / (hcs.f.sum() * g.dv)
    slope = np.gradient(fstar, g.dv)
    f = fields["density"][:, None] * fstar[None, :] - fields["momentum"][:, None] * slope[None, :]
    if not admissible_start(f, g.order):
        raise ParameterError("the companion's start has negative values (the momentum "
                             "field's shift is too large for its grid)")
    m2 = float((f @ (g.v * g.v)).sum() / f.sum())
    return CoolingRingState(f=f, log_scale=math.log(temperature / m2))


class CoolingCompanion:
    """A companion free-cooling ring advanced record by record (:func:`estimate_cooling_grid_
    errors` steps its two companions alternately, so that a time budget stops both at the
    same record)."""

    def __init__(self, params: Parameters, length: float, nx: int, grid: VelocityGrid,
                 rtol: float, fields: dict, temperature: float):
        from .cooling import PhaseCoolingSolver

        self.solver = PhaseCoolingSolver(params, length, nx, grid, rtol=rtol)
        self.state = cooling_companion_state(self.solver, fields, temperature)
        self.records = [self.solver.record(self.state)]

    def advance_to(self, s: float) -> None:
        self.solver.advance(self.state, s - self.state.s)
        self.state.s = s
        self.records.append(self.solver.record(self.state))

    def series(self) -> dict[str, np.ndarray]:
        return {"t": np.array([r["s"] for r in self.records]),
                "density": np.array([r["density"] for r in self.records]),
                "energy": np.array([r["energy"] for r in self.records]),
                "dissipation": np.array([r["dissipation"] for r in self.records])}


def estimate_cooling_grid_errors(params: Parameters, length: float, nx: int, grid: VelocityGrid,
                                 rtol: float, fields: dict, temperature: float, run: dict,
                                 s_end: float, interval: float,
                                 budget: float = math.inf) -> dict[str, np.ndarray]:
    """The free-cooling ring's grid errors: its records against the companions (nx, nv/2)
    and (nx/2, nv/2) started from the same density and momentum fields (pair-averaged for
    nx/2), by :func:`grid_error_series` (``run``: t = s, density, energy, dissipation).
    ``budget``: the seconds the two may take together; the estimates then stop at the last
    record both reached (fewer records than the run's)."""
    import time

    deadline = time.perf_counter() + budget
    grid_v, _grid_xv = companion_grids(phase_space_grid(length, nx, grid))
    coarse_v = velocity_grid_of(grid_v)
    halved = {k: restrict_pairs(a) for k, a in fields.items()}
    pair = (CoolingCompanion(params, length, nx, coarse_v, rtol, fields, temperature),
            CoolingCompanion(params, length, nx // 2, coarse_v, rtol, halved, temperature))
    s = 0.0
    while s < s_end - 1e-9 * interval and time.perf_counter() < deadline:
        s = min((round(s / interval) + 1) * interval, s_end)
        for companion in pair:
            companion.advance_to(s)
    return grid_error_series(run, pair[0].series(), pair[1].series())
