"""``transport = "auto"``: the transport of a phase-space run, chosen by what each would cost.

Both transports take the same local bath + collision step (the homogeneous solver's ETD-RK2 on
every x cell, error-controlled at the run's ``rtol``); that step is nearly all of the work, so
the cost of a run is its number of local sub-steps. ``explicit`` streams with a fixed step
dt_e within vmax dt / dx <= 1 (the CFL step, bounded by the collision frequency), so it takes
ceil(dt_e / h_loc) sub-steps per dt_e, h_loc being the step that the local step needs at
``rtol``. ``shift`` streams at any CFL, with split steps h_s set by the splitting error at
``rtol`` (:mod:`kinetic.spatial.splitting`), so it takes ceil(h_s / h_loc) sub-steps per h_s,
plus its error estimates (one step of h_s against two of h_s / 2 every ``CHECK_EVERY`` steps).

:func:`choose_transport` measures both steps on the run's initial state, cheaply:

* h_loc: the stabilised local step alone on a sample of the x cells (``SAMPLE_ROWS``, the
  densest and the emptiest included) over a horizon of ``PROBE_CFL_STEPS`` CFL steps (at most a
  record interval), starting from the controller's first guess; h_loc is the step it ends on.
  Transients are fastest at the start, so this is the shortest step of the run: the choice
  errs towards explicit.
* h_s: one step-doubling estimate of the splitting error (the controller's own, on all cells)
  at a trial step of 2 AUTO_RATIO dt_e, scaled by the third-order law of the error of a
  second-order step, h = trial 0.9 (rtol / err)^(1/3); h_s is the longest dyadic part of the
  record interval within h (the controller's steps), at least dx / vmax (the shift's own
  floor). It is made only where h_loc could let shift pay.

Both counts are the controllers' dyadic ones: 2^ceil(log2(step / h_loc)) sub-steps a step.

It picks ``shift`` where explicit would take at least ``AUTO_RATIO`` times as many local
sub-steps, and ``explicit`` otherwise. The factor is not 1: at the same rtol a shift step has
the larger splitting error (the explicit step's is smaller by (h_s / dt_e)^2), so a gain of
less than 4 buys speed with accuracy. On the paper's scale (r = 0.7, tau = 100, L = 200,
nx = 512, nv = 128) the ratio is about 1.5 and explicit is the better transport at equal
accuracy (guide: kinetic, "Transport"); on the density wave at L = 20 and the same grid it is
about 6.

The probe costs about 1-2 % of a run of a few hundred CFL steps (the JSON's
``transport_choice.probe_wall_s``); its state is discarded, so the run is the same as one
asked for with the chosen transport.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np
import pde
from threadpoolctl import threadpool_limits

from ..homogeneous.solver import HomogeneousSolver
from ..params import Parameters
from .boundary import RING, Boundary
from .phase_space import FokkerPlanckBoltzmannPDE, StrangSplittingSolver, velocity_grid_of
from .splitting import CHECK_EVERY, splitting_error_norm

#: shift is chosen where explicit transport takes at least this many times its local sub-steps
AUTO_RATIO = 4.0
#: the local probe's horizon, in CFL steps (at most a record interval)
PROBE_CFL_STEPS = 64
#: x cells in the local probe (all of them on smaller grids)
SAMPLE_ROWS = 64


@dataclass(frozen=True)
class TransportChoice:
    """The transport that ``"auto"`` resolved to and why (:func:`choose_transport`)."""

    transport: str
    reason: str
    cfl_step: float
    local_step: float | None = None
    split_step: float | None = None
    explicit_substeps_per_time: float | None = None
    shift_substeps_per_time: float | None = None
    ratio: float | None = None
    probe_wall_s: float = 0.0

    def as_dict(self) -> dict:
        return asdict(self)


def _sample_rows(P: np.ndarray) -> np.ndarray:
    nx = P.shape[0]
    if nx <= SAMPLE_ROWS:
        return np.arange(nx)
    n = P.sum(axis=1)
    rows = np.linspace(0, nx - 1, SAMPLE_ROWS - 2).round().astype(int)
    return np.unique(np.concatenate([rows, [int(np.argmax(n)), int(np.argmin(n))]]))


def _dyadic(segment: float, step: float) -> float:
    """The longest segment / 2^k not longer than ``step``."""
    return math.ldexp(segment, -max(0, math.ceil(math.log2(segment / step) - 1e-9)))


def _dyadic_count(step: float, sub: float) -> int:
    """The sub-steps step / 2^k (k >= 0) of at most ``sub`` that make one step."""
    return 2 ** max(0, math.ceil(math.log2(step / sub) - 1e-9))


def local_step_need(params: Parameters, grid: pde.CartesianGrid, P: np.ndarray, rtol: float,
                    horizon: float) -> float:
    """The step h_loc that the stabilised local step needs at ``rtol`` on a sample of the x
    cells of P, after advancing them over ``horizon`` (module docstring); ``horizon`` itself
    where the whole horizon is one step."""
    vg = velocity_grid_of(grid)
    local = HomogeneousSolver(params, vg, rtol=rtol, scaled_cooling=False, stabilised=True)
    local.extend = False
    state = {"P": np.array(P[_sample_rows(P)], dtype=np.float64), "level": None,
             "error_sum": 0.0, "warned": 0.0, "t": 0.0}
    counts = {"steps": 0, "rejected": 0, "extensions": 0}
    with threadpool_limits(1, user_api="blas"):
        local._segment(state, horizon, counts, lambda message: None)
    return math.ldexp(horizon, -state["level"])


def split_step_need(params: Parameters, grid: pde.CartesianGrid, P: np.ndarray, rtol: float,
                    trial: float, local_step: float, boundary: Boundary = RING) -> float:
    """The split step at which the splitting error of one step is ``rtol``, from one
    step-doubling estimate at ``trial`` (the controller's norm, all cells; module docstring)."""
    vg = velocity_grid_of(grid)
    solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(params, boundary=boundary),
                                   rtol=rtol, transport="shift")
    controller, _ = solver._shift_controller(grid)
    controller.state["local_h"] = local_step
    P = np.ascontiguousarray(P, dtype=np.float64)
    with threadpool_limits(1, user_api="blas"):
        coarse = controller.strang(P, trial)
        fine = controller.strang(controller.strang(P, 0.5 * trial), 0.5 * trial)
    err = splitting_error_norm((fine - coarse) * (4.0 / 3.0), fine, vg.v, vg.dv)
    if not err > 0:
        return math.inf
    return trial * 0.9 * (rtol / err) ** (1.0 / 3.0)


def choose_transport(params: Parameters, grid: pde.CartesianGrid, P: np.ndarray, *,
                     rtol: float, interval: float, dt_explicit: float,
                     boundary: Boundary = RING) -> TransportChoice:
    """Resolve ``transport = "auto"`` for a run from state ``P`` with records every
    ``interval`` and explicit steps of ``dt_explicit`` (module docstring)."""
    started = time.perf_counter()
    dt_e = float(dt_explicit)
    vg = velocity_grid_of(grid)
    floor = float(grid.discretization[0]) / vg.vmax

    def done(transport: str, reason: str, **kw) -> TransportChoice:
        return TransportChoice(transport, reason, dt_e, probe_wall_s=time.perf_counter() -
                               started, **kw)

    if params.r == 1.0 and params.free_cooling:
        return done("shift", "the splitting is exact (r = 1, no bath): shift streams a whole "
                    "record interval in one step")
    if interval < AUTO_RATIO * dt_e:
        return done("explicit", f"the record interval {interval:.3g} is shorter than "
                    f"{AUTO_RATIO:g} CFL steps of {dt_e:.3g}: longer split steps cannot pay")
    horizon = min(interval, PROBE_CFL_STEPS * dt_e)
    h_loc = local_step_need(params, grid, P, rtol, horizon)
    n_e = _dyadic_count(dt_e, h_loc) / dt_e
    best_shift = max(min(h_loc, interval), floor)         # shift at best: one sub-step a step
    if n_e * best_shift < AUTO_RATIO:
        return done("explicit", f"the local step needs {h_loc:.3g} at rtol = {rtol:g}, the CFL "
                    f"step is {dt_e:.3g}: shift could take at most {n_e * best_shift:.2g}x "
                    f"fewer local sub-steps (below {AUTO_RATIO:g})", local_step=h_loc,
                    explicit_substeps_per_time=n_e)
    trial = min(interval, 2 * AUTO_RATIO * dt_e)
    h_split = split_step_need(params, grid, P, rtol, trial, h_loc, boundary)
    # the controller's steps: dyadic parts of the record interval, dyadic local sub-steps
    h_s = max(_dyadic(interval, min(h_split, interval)), floor)
    n_s = _dyadic_count(h_s, h_loc) / h_s * (1 + 2 / CHECK_EVERY)
    ratio = n_e / n_s
    kw = {"local_step": h_loc, "split_step": h_s, "explicit_substeps_per_time": n_e,
          "shift_substeps_per_time": n_s, "ratio": ratio}
    what = (f"the local step needs {h_loc:.3g} and the splitting {h_split:.3g} at rtol = "
            f"{rtol:g}, the CFL step is {dt_e:.3g}: shift takes {ratio:.2g}x fewer local "
            "sub-steps")
    if ratio >= AUTO_RATIO:
        return done("shift", f"{what} (at least {AUTO_RATIO:g})", **kw)
    return done("explicit", f"{what} (below {AUTO_RATIO:g})", **kw)
