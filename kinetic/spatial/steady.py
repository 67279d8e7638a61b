"""Steady states of phase-space runs by stepping: the criterion, a py-pde tracker that ends a
run on it, the two-phase schedule that measures the step's error, and :func:`solve_steady`.

The criterion is the relative change of P per unit time between two records,

    change = ||P(t_k) - P(t_k-1)||_1 / (||P(t_k)||_1 (t_k - t_k-1)),

below a tolerance the user sets. A state that relaxes as exp(-t / t_relax) has
change ~ |P - P_steady| / (|P| t_relax): from two successive records t_relax = dt / ln(change
ratio), and the distance from the steady state is about t_relax times the last change
(``distance``, relative in L1).

The steady state of a split scheme is its step's fixed point, which differs from the steady
state of the discretised equation by the splitting error, which vanishes with h. So a steady
run has two phases: it steps at 2h until the criterion holds, then at h until it holds again
and for at least two relaxation times of the first phase (so that it has relaxed to the new
fixed point, not only slowed down). The difference of the two fixed points is the step error of
the final one (``step_error``): the package's convention for errors, an upper bound where the
error is monotone of order >= 1 in h. (Richardson's third of it, for order 2, is not safe here:
the local step's sub-steps follow their own error control, and the fixed point's error was
measured at order 1.2 between h = 0.22 and 0.44 in the walls model.) The default h is a quarter
of the mean collision time of the start (and a quarter of tau with a bath); without collisions
and bath the splitting is exact and one phase suffices.
"""

from __future__ import annotations

import math

import numpy as np
import pde
from pde.trackers.base import FinishedSimulation, TrackerBase

from ..operators import CollisionOperator
from ..params import ParameterError, Parameters
from .boundary import RING, Boundary

#: the final phase's split step, in mean collision times (and in units of tau)
STEADY_STEP_COLLISIONS = 0.25
#: the second phase runs for at least this many relaxation times of the first
RELAXATION_TIMES = 2.0


def relative_change(P: np.ndarray, previous: np.ndarray, dt: float) -> float:
    """||P - previous||_1 / (||P||_1 dt): the criterion (module docstring)."""
    return float(np.abs(P - previous).sum() / (np.abs(P).sum() * dt))


def relaxation_time(changes: list[tuple[float, float]]) -> float | None:
    """t_relax from the last two (t, change) records: dt / ln(c_prev / c_last), if the change
    fell; else None."""
    if len(changes) < 2:
        return None
    (t0, c0), (t1, c1) = changes[-2], changes[-1]
    if not (c0 > c1 > 0) or not t1 > t0:
        return None
    return (t1 - t0) / math.log(c0 / c1)


class SteadyStateTracker(TrackerBase):
    """Ends a py-pde run (FinishedSimulation) at the first record (every ``interval``) after
    ``min_time`` where :func:`relative_change` is below ``tol``. :attr:`info` holds
    ``reached``, ``residual`` (the last change), ``t``, ``tolerance``, ``relaxation_time`` and
    ``distance``; :attr:`changes` the (t, change) of every record."""

    def __init__(self, tol: float, interval: float, min_time: float = -math.inf):
        if not (0 < tol < 1) or not math.isfinite(tol):
            raise ParameterError(f"steady_tol = {tol!r} is invalid; valid range (0, 1)")
        super().__init__(interrupts=interval)
        self.min_time = min_time
        self.info = {"tolerance": float(tol), "reached": False, "residual": None, "t": None,
                     "relaxation_time": None, "distance": None}
        self.changes: list[tuple[float, float]] = []
        self._last: tuple[float, np.ndarray] | None = None

    def handle(self, field: pde.ScalarField, t: float) -> None:
        if self._last is not None and t > self._last[0]:
            change = relative_change(field.data, self._last[1], t - self._last[0])
            self.changes.append((float(t), change))
            tr = relaxation_time(self.changes)
            self.info.update(residual=change, t=float(t), relaxation_time=tr,
                             distance=None if tr is None else change * tr,
                             reached=change < self.info["tolerance"] and t >= self.min_time)
        self._last = (float(t), field.data.copy())
        if self.info["reached"]:
            raise FinishedSimulation(f"steady state: relative change of P per unit time "
                                     f"{self.info['residual']:.3g} < "
                                     f"{self.info['tolerance']:g}")


def steady_step(params: Parameters, grid: pde.CartesianGrid, P: np.ndarray) -> float | None:
    """The final phase's split step: STEADY_STEP_COLLISIONS mean collision times of P (and
    STEADY_STEP_COLLISIONS tau with a bath); None if neither applies (the splitting is then
    exact: r = 1 without a bath)."""
    from .phase_space import velocity_grid_of

    steps = []
    if params.r < 1.0:
        vg = velocity_grid_of(grid)
        nu = float((CollisionOperator(params, vg).frequency(P) * P).sum() / P.sum())
        if nu > 0:
            steps.append(STEADY_STEP_COLLISIONS / nu)
    if not params.free_cooling:
        steps.append(STEADY_STEP_COLLISIONS * params.tau)
    return min(steps) if steps else None


def observables(P: np.ndarray, grid: pde.CartesianGrid, params: Parameters) -> dict:
    """What the step error is measured on: E and W per particle, n(x), T(x)."""
    from ..moments import row_moments
    from .phase_space import velocity_grid_of

    vg = velocity_grid_of(grid)
    dx = float(grid.discretization[0])
    m = row_moments(P, vg.v)
    N = float(m["density"].sum() * dx)
    return {"energy": float((0.5 * vg.v ** 2 * P).sum() * vg.dv * dx / N),
            "dissipation": float(CollisionOperator(params, vg).dissipation(P).sum() * dx / N),
            "density": m["density"].tolist(), "temperature": m["temperature"].tolist()}


def step_errors(coarse: dict, fine: dict) -> dict:
    """The step error of the fine phase's fixed point: |fine - coarse| (module docstring),
    for E, W (``energy``, ``dissipation``) and, rms over x, for n and T (``density``,
    ``temperature``); ``*_profile``: per x cell."""
    out = {}
    for key in ("energy", "dissipation"):
        out[key] = abs(fine[key] - coarse[key])
    for key in ("density", "temperature"):
        d = np.abs(np.asarray(fine[key]) - np.asarray(coarse[key]))
        out[key] = float(np.sqrt(np.mean(d * d)))
        out[f"{key}_profile"] = d.tolist()
    return out


def solve_steady(params: Parameters, state: pde.ScalarField, *, t_max: float, tol: float,
                 interval: float, boundary: Boundary = RING, rtol: float = 1e-3,
                 step: float | None = None, trackers=()) -> tuple[pde.ScalarField, dict]:
    """The steady state by stepping in two phases (module docstring) with the shift
    transport: split steps of 2 ``step`` then ``step`` (default :func:`steady_step`),
    records every ``interval``, until the criterion holds or t = ``t_max``. Returns the state
    and ``info``: the last phase's criterion (``reached``, ``residual``, ``t``,
    ``relaxation_time``, ``distance``), ``t_final``, ``step``, ``step_error``
    (:func:`step_errors`; zeros where the splitting is exact), ``phases`` and ``steps``."""
    from .phase_space import FokkerPlanckBoltzmannPDE, StrangSplittingSolver

    h = step if step is not None else steady_step(params, state.grid, state.data)
    exact = h is None
    schedule = [None] if exact else [2.0 * h, h]
    eq = FokkerPlanckBoltzmannPDE(params, boundary=boundary)
    t0, steps, min_time, ends, trackers = 0.0, 0, -math.inf, [], list(trackers)
    info: dict = {}
    for phase, split in enumerate(schedule):
        tracker = SteadyStateTracker(tol, interval, min_time)
        solver = StrangSplittingSolver(eq, rtol=rtol, transport="shift", shift_step=split)
        controller = pde.Controller(solver, t_range=(t0, t_max), tracker=[*trackers, tracker])
        state = controller.run(state, dt=interval)
        steps += int(solver.info.get("steps", 0))
        info = dict(tracker.info)
        ends.append(observables(state.data, state.grid, params))
        t0 = info["t"] if info["reached"] else t_max
        if not info["reached"] or phase == len(schedule) - 1:
            break
        tr = info["relaxation_time"]
        min_time = t0 + RELAXATION_TIMES * (tr if tr is not None else t0)
    zero = {"energy": 0.0, "dissipation": 0.0, "density": 0.0, "temperature": 0.0}
    errors = step_errors(ends[0], ends[-1]) if len(ends) == 2 else (zero if exact else None)
    info.update(t_final=info["t"] if info["reached"] else t_max, step=h, steps=steps,
                phases=len(ends), step_error=errors, exact_splitting=exact)
    return state, info
