"""Spatially homogeneous Fokker-Planck-Boltzmann equation, in time.

    dP/dt = L P + N(P),   L P = (1/tau) d(vP)/dv + (T_F/tau) d2P/dv2   (linear, stiff: implicit)
                          N(P) = Q(P, P)                                (bilinear: explicit)

Time integration: second-order exponential Runge-Kutta (ETD-RK2, Cox & Matthews 2002),

    A       = e^{hL} P_n + h phi1(hL) N(P_n)          (exponential Euler, first order)
    P_{n+1} = A + h phi2(hL) [N(A) - N(P_n)],

with e^{hL}, phi1, phi2 of the discrete bath matrix computed exactly. The linear part is
integrated exactly, so tau down to 1e-4 imposes no step limit; every steady state of the
discrete equations is a fixed point of the step (there A = P_n and the correction vanishes), so
the long-time limit is the discrete steady state itself.

Error control: P_{n+1} - A = h phi2 [N(A) - N(P_n)] is the local error of the embedded
first-order solution, an estimate (upper, as the second-order solution is propagated) of the
step's error. Its norm (:func:`error_norm`) weights each cell by 1 + ((v - u)^2 / T)^2, so it
bounds the relative error of the mass, the temperature and the fourth moment. A step is accepted
when the norm is below ``rtol``; the next step follows the usual h (rtol/err)^(1/2) rule. Step
sizes are dyadic fractions of the output interval, h = interval / 2^k, so that the exponentials
of the few sizes in use are computed once (larger ones from smaller by the doubling relations of
e^z, phi1 and phi2, :class:`PhiLadder`) and every output time is hit exactly. A step that would
make P negative anywhere is rejected and halved; the run stops with a clear error when the step
underflows.

Free cooling (tau = inf) runs in self-similar variables (:mod:`kinetic.homogeneous.cooling`); this
module's solver hands it over.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..distribution import (  # noqa: F401 (public here too)
    NEGATIVE_MASS_TOL,
    ROUNDOFF,
    ROUNDOFF_MASS,
    RemapError,
    admissible,
    admissible_start,
    clip_roundoff,
    remap_masses,
    tail_fraction,
)
from ..grid import VelocityGrid
from ..kernels import stabiliser
from ..moments import moments
from ..operators import BathOperator, CollisionOperator
from ..params import ParameterError, Parameters
from ..progress import _Progress  # noqa: F401

SERIES_KEYS = ("t", "density", "velocity", "temperature", "kurtosis", "dissipation",
               "energy_rate", "energy_balance_residual", "missing_dissipation", "tail_mass_3",
               "tail_mass_4", "tail_fraction", "leakage", "nv", "vmax")


class HomogeneousFPB:
    """The discrete right-hand side F(P) = L P + Q(P) and its diagnostics.

    ``L`` is the bath operator (:class:`BathOperator`), ``Q`` the energy-exact collision
    operator (:class:`CollisionOperator`).
    """

    def __init__(self, params: Parameters, grid: VelocityGrid, parallel: bool = False):
        self.params = params
        self.grid = grid
        self.collision = CollisionOperator(params, grid, parallel=parallel)
        self.bath = BathOperator(params, grid)

    def rate(self, P: np.ndarray) -> np.ndarray:
        """dP/dt = L P + Q(P)."""
        return self.bath(P) + self.collision(P)

    def diagnostics(self, P: np.ndarray) -> dict[str, float]:
        """Moments, W per particle, dE/dt of the discrete equation and the energy-balance
        residual dE/dt - [(T_F - 2E)/tau - W] (E = <v^2>/2 per particle).

        W is the pair-rule dissipation (:meth:`CollisionOperator.dissipation`), computed
        independently of the discrete operator's redistribution."""
        v, dv = self.grid.v, self.grid.dv
        m = moments(P, v)
        W = self.collision.dissipation(P) / m.density
        dEdt = float((0.5 * v * v * self.rate(P)).sum() * dv / m.density)
        p = self.params
        bath = 0.0 if p.free_cooling else (p.T_F - 2 * m.energy) / p.tau
        return {"density": m.density, "velocity": m.velocity, "temperature": m.temperature,
                "kurtosis": m.kurtosis, "dissipation": W, "energy_rate": dEdt,
                "energy_balance_residual": dEdt - (bath - W),
                "missing_dissipation": self.collision.missing_dissipation(P) / m.density / W
                if W > 0 else 0.0,
                "leakage": self.grid.leakage(P)}

    def residual(self, P: np.ndarray, F: np.ndarray | None = None) -> float:
        """Relative steady-state residual: max_k |F_k| over max_k of the largest single term
        (bath outflow |L_kk| P_k plus collisional loss nu_k P_k)."""
        if F is None:
            F = self.rate(P)
        scale = np.max((np.abs(self.bath.diag) + self.collision.frequency(P)) * np.abs(P))
        return float(np.max(np.abs(F)) / scale)


def phi_matrices(L: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """e^{hL}, phi1(hL), phi2(hL) from one exponential of the augmented matrix
    [[hL, I, 0], [0, 0, I], [0, 0, 0]] (phi1(z) = (e^z-1)/z, phi2(z) = (e^z-1-z)/z^2)."""
    n = L.shape[0]
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n] = h * L
    M[:n, n:2 * n] = np.eye(n)
    M[n:2 * n, 2 * n:] = np.eye(n)
    X = scipy.linalg.expm(M)
    mats = [X[:n, :n].copy(), X[:n, n:2 * n].copy(), X[:n, 2 * n:].copy()]
    # 1^T L = 0 (mass conservation) implies column sums 1, 1 and 1/2; restore them exactly
    # on the diagonal so that mass does not drift by the expm round-off at every step
    for M_k, target in zip(mats, (1.0, 1.0, 0.5), strict=True):
        M_k[np.diag_indices(n)] += target - M_k.sum(axis=0)
    return mats[0], mats[1], mats[2]










def remap_to_grid(P: np.ndarray, grid: VelocityGrid, new_grid: VelocityGrid) -> np.ndarray:
    """Remap cell values from ``grid`` to ``new_grid``, mass, momentum and energy exact (see
    :func:`remap_masses`; a :class:`RemapError` if that is impossible)."""
    return remap_masses(grid.v, np.asarray(P, dtype=np.float64) * grid.dv, new_grid)


@dataclass
class TimeSeriesResult:
    """Outcome of a driven time-dependent run: final state, moment series, snapshots.

    ``snapshots[i]`` is P at record i on ``snapshot_grids[i]`` (the range may have been
    extended during the run; :meth:`snapshot` returns (v, P)). ``step_error_estimate`` is the
    sum of the accepted steps' local error norms: an upper estimate of the relative error of
    the moments up to the fourth that the time stepping has made.
    """

    params: Parameters
    grid: VelocityGrid
    t: float
    P: np.ndarray
    series: dict[str, np.ndarray]
    snapshots: list
    snapshot_grids: list
    steps: int = 0
    rejected_steps: int = 0
    range_extensions: int = 0
    dt: float = float("nan")
    level: int = 0
    wall_s: float = 0.0
    step_error_estimate: float = 0.0
    rtol: float = 0.0
    warnings: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)

    @property
    def v(self) -> np.ndarray:
        return self.grid.v

    def snapshot(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(v, P) of record i."""
        return self.snapshot_grids[i].v, self.snapshots[i]

    def summary(self) -> dict:
        last = {k: float(vals[-1]) for k, vals in self.series.items()}
        last.update(steps=self.steps, rejected_steps=self.rejected_steps,
                    range_extensions=self.range_extensions, wall_s=self.wall_s,
                    step_error_estimate=self.step_error_estimate, rtol=self.rtol,
                    warnings=list(self.warnings))
        return last


DEFAULT_RTOL = 1e-4
#: fraction of the mass, second or fourth moment allowed in the outer tenth of the range
DEFAULT_TAIL_TOL = 1e-6
DEFAULT_NV_MAX = 4096


def error_norm(error: np.ndarray, P: np.ndarray, v: np.ndarray) -> float:
    """Weighted relative L1 norm of a local error, max over rows:

        sum_k |e_k| (1 + ((v_k - u)^2 / T)^2)  /  sum_k P_k (1 + ((v_k - u)^2 / T)^2),

    u and T those of each row of P: a bound on the relative error of the mass and of the
    second and fourth central moments."""
    P2 = np.atleast_2d(P)
    E2 = np.atleast_2d(error)
    n = P2.sum(axis=1, keepdims=True)
    u = (P2 * v).sum(axis=1, keepdims=True) / n
    T = (P2 * (v - u) ** 2).sum(axis=1, keepdims=True) / n
    w = 1.0 + ((v - u) ** 2 / T) ** 2
    return float(np.max((np.abs(E2) * w).sum(axis=1) / (np.abs(P2) * w).sum(axis=1)))





class PhiLadder:
    """e^{hL}, phi1(hL), phi2(hL) for the dyadic steps h = segment / 2^k of one or more
    segment lengths. Levels that are multiples of ``BASE`` get one augmented exponential each
    (:func:`phi_matrices`); the levels between come from the next base level by the doubling
    relations

        e^{2z} = (e^z)^2,  phi1(2z) = (e^z + 1) phi1(z) / 2,
        phi2(2z) = ((e^z + 1) phi2(z) + phi1(z)) / 4,

    with the exact column sums (1, 1, 1/2: mass conservation) restored after each doubling.
    The recipe for a level never depends on which levels were used before, so a resumed run
    computes bit for bit the matrices of the uninterrupted one."""

    BASE = 4

    def __init__(self, L: np.ndarray, max_entries: int = 24):
        self.L = L
        self.max_entries = max_entries
        self.cache: dict[tuple[float, int], tuple[np.ndarray, ...]] = {}
        self.exponentials = 0

    def get(self, segment: float, level: int) -> tuple[np.ndarray, ...]:
        key = (float(segment), int(level))
        if key in self.cache:
            self.cache[key] = self.cache.pop(key)       # most recently used last
            return self.cache[key]
        if not np.any(self.L):                          # no bath: e^0 = I, phi1 = I, phi2 = I/2
            eye = np.eye(self.L.shape[0])
            mats = (eye, eye, 0.5 * eye)
        elif level % self.BASE == 0:
            mats = phi_matrices(self.L, math.ldexp(segment, -level))
            self.exponentials += 1
        else:
            mats = _double(*self.get(segment, level + 1))
        self.cache[key] = mats
        while len(self.cache) > self.max_entries:
            self.cache.pop(next(iter(self.cache)))
        return mats


def _double(E: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> tuple[np.ndarray, ...]:
    I = np.eye(E.shape[0])
    Ep = E + I
    mats = [E @ E, 0.5 * (Ep @ p1), 0.25 * (Ep @ p2 + p1)]
    n = E.shape[0]
    for M_k, target in zip(mats, (1.0, 1.0, 0.5), strict=True):
        M_k[np.diag_indices(n)] += target - M_k.sum(axis=0)
    return mats[0], mats[1], mats[2]


#: rows of a batch stepped together (:meth:`HomogeneousSolver.step_with_error`)
ROW_BLOCK = 1024

#: the most steps a run accepts (1e8 steps take about a day on the smallest grid)
MAX_STEPS = 1e8

#: dyadic levels beyond this would underflow segment / 2^level for any representable segment
MAX_LEVEL = 2100




def etd_step(E: np.ndarray, phi1: np.ndarray, phi2: np.ndarray, Q: Callable, P: np.ndarray,
             h: float) -> tuple[np.ndarray, np.ndarray]:
    """One ETD-RK2 step for one row P[k] or a batch P[row, k]; returns (P_new, error) with
    error = P_new - A, A the exponential-Euler (first-order) solution."""
    N0 = Q(P)
    if P.ndim == 1:
        A = E @ P + h * (phi1 @ N0)
        corr = h * (phi2 @ (Q(A) - N0))
    else:
        A = P @ E.T + h * (N0 @ phi1.T)
        corr = h * ((Q(A) - N0) @ phi2.T)
    return A + corr, corr


def stabilised_etd_step(E: np.ndarray, phi1: np.ndarray, phi2: np.ndarray,
                        equation: HomogeneousFPB, P: np.ndarray,
                        h: float) -> tuple[np.ndarray, np.ndarray]:
    """ETD-RK2 with the explicit collisions stabilised for h nu_max > 2
    (:mod:`kinetic.kernels.stabiliser`): with F = L P + Q(P) and D the damping (divide by
    W = 1 + h nu s(h nu / Z0) per cell, then restore the increment's mass and momentum),

        A       = P + h phi1(hL) D[F(P)]        = e^{hL} P + h phi1 (Q(P) + D[F] - F)
        P_{n+1} = A + h phi2(hL) D[Q(A) - Q(P)],

    which is the plain step where h nu << Z0 (second order), keeps every fixed point, conserves
    mass exactly and is stable at any h. Rows P[row, k]; returns (P_new, error) as
    :func:`etd_step`."""
    rows = np.ascontiguousarray(np.atleast_2d(P), dtype=np.float64)
    v = equation.grid.v
    nu = equation.collision.frequency(rows)
    W = np.empty_like(rows)
    stabiliser.damping_weights(nu, h, W)
    N0 = equation.collision(rows)
    F0 = N0 + equation.bath(rows)
    damped = np.empty_like(rows)
    stabiliser.damp_conservative_rows(F0, W, rows, v, damped)
    A = rows @ E.T + h * ((N0 + (damped - F0)) @ phi1.T)
    dN = equation.collision(A) - N0
    stabiliser.damp_conservative_rows(dN, W, rows, v, damped)
    corr = h * (damped @ phi2.T)
    out = A + corr
    return (out[0], corr[0]) if P.ndim == 1 else (out, corr)


class HomogeneousSolver:
    """Time-dependent solver of the homogeneous equation (ETD-RK2 with error control, see the
    module docstring); ``tau = inf`` is handed to
    :class:`kinetic.homogeneous.cooling_run.FreeCoolingSolver` (then ``grid`` is the scaled grid in
    thermal speeds).

    Parameters
    ----------
    params : physical parameters.
    grid : velocity grid (default :meth:`VelocityGrid.for_parameters`).
    dt : largest step (default: no bound but the output interval).
    rtol : local error tolerance per step (:func:`error_norm`).
    tail_tol : largest fraction of the mass, second or fourth moment allowed in the outer
        tenth of the range before the range is extended (by whole cells, exactly).
    nv_max : cost bound for range extensions; past it the run warns instead.
    scaled_cooling : with tau = inf, hand the run to the scaled free-cooling solver (True);
        False keeps the unscaled equation (no bath: ETD-RK2 is then Heun's method), which is
        what the phase-space solver's local step needs.
    stabilised : use :func:`stabilised_etd_step`, stable at any step (the phase-space
        solver's shift transport); the default plain ETD-RK2 needs h nu_max <= 2.
    """

    def __init__(self, params: Parameters, grid: VelocityGrid | None = None,
                 dt: float | None = None, rtol: float = DEFAULT_RTOL, *,
                 tail_tol: float = DEFAULT_TAIL_TOL, nv_max: int = DEFAULT_NV_MAX,
                 parallel: bool = False, scaled_cooling: bool = True,
                 stabilised: bool = False):
        if dt is not None and not (dt > 0 and math.isfinite(dt)):
            raise ParameterError(f"dt = {dt!r} is invalid; valid range (0, inf)")
        if not (0 < rtol < 1):
            raise ParameterError(f"rtol = {rtol!r} is invalid; valid range (0, 1)")
        if not (0 < tail_tol < 1):
            raise ParameterError(f"tail_tol = {tail_tol!r} is invalid; valid range (0, 1)")
        self.params = params
        self.dt_max = dt
        self.rtol = rtol
        self.tail_tol = tail_tol
        self.nv_max = int(nv_max)
        self.parallel = parallel
        self.stabilised = stabilised
        self.extend = True        # follow the tails by extending the range (not in phase space)
        self.cooling = None
        if params.free_cooling and scaled_cooling:
            from .cooling_run import FreeCoolingSolver
            self.cooling = FreeCoolingSolver(params, grid, rtol=rtol, tail_tol=tail_tol,
                                             nv_max=nv_max, dt=dt)
            self.grid = self.cooling.grid
            return
        self._set_grid(grid if grid is not None else VelocityGrid.for_parameters(params))

    def _set_grid(self, grid: VelocityGrid) -> None:
        self.grid = grid
        self.equation = HomogeneousFPB(self.params, grid, parallel=self.parallel)
        self.ladder = PhiLadder(self.equation.bath.dense())

    def initial_state(self, temperature: float | None = None) -> np.ndarray:
        """Gaussian at ``temperature`` (default: the expected granular temperature)."""
        if self.cooling is not None:
            raise ParameterError("free cooling starts from FreeCoolingSolver.initial_state")
        T0 = self.params.expected_temperature() if temperature is None else temperature
        return self.grid.gaussian(self.params.density, T0)

    def step(self, P: np.ndarray, h: float, segment: float | None = None,
             level: int = 0) -> np.ndarray:
        """One ETD-RK2 step of size h = segment / 2^level (for one row or a batch of rows)."""
        return self.step_with_error(P, h, segment, level)[0]

    def step_with_error(self, P: np.ndarray, h: float, segment: float | None = None,
                        level: int = 0) -> tuple[np.ndarray, np.ndarray]:
        if self.cooling is not None:
            raise ParameterError(
                "free cooling steps in scaled variables (kinetic.homogeneous.cooling)")
        seg = h if segment is None else segment
        E, phi1, phi2 = self.ladder.get(seg, level)
        if self.stabilised and self.params.r < 1.0:
            def one(rows):
                return stabilised_etd_step(E, phi1, phi2, self.equation, rows, h)
        else:
            def one(rows):
                return etd_step(E, phi1, phi2, self.equation.collision, rows, h)
        if P.ndim == 1 or P.shape[0] <= ROW_BLOCK:
            return one(P)
        # rows in blocks: the step's temporaries of a block stay in the cache (at nx = 32768,
        # nv = 128 whole-array temporaries made the cost per cell 1.5x that at nx = 3277)
        out, err = np.empty_like(P), np.empty_like(P)
        for start in range(0, P.shape[0], ROW_BLOCK):
            block = slice(start, start + ROW_BLOCK)
            out[block], err[block] = one(P[block])
        return out, err

    def first_level(self, P: np.ndarray, segment: float) -> int:
        """Level of a cautious first step, h nu_max ~ 0.1, below dt."""
        nu = self.equation.collision.support_frequency(P) if self.params.r < 1.0 else 0.0
        h = 0.1 / nu if nu > 0 else segment
        if self.dt_max is not None:
            h = min(h, self.dt_max)
        return max(0, math.ceil(math.log2(segment / h))) if h < segment else 0

    def run(self, t_end: float, P0=None, *, t0: float = 0.0,
            interval: float | None = None, progress: bool | None = None,
            on_output: Callable | None = None, resume: TimeSeriesResult | None = None):
        """Integrate from t0 to t_end, recording diagnostics every ``interval`` (at its
        multiples and at t_end). ``on_output`` gets the partial result at every record
        (checkpoints); ``resume`` continues a stored run exactly as the uninterrupted run.
        Free cooling: see :meth:`kinetic.homogeneous.cooling_run.FreeCoolingSolver.run` (P0 is then
        a :class:`~kinetic.homogeneous.cooling_run.CoolingCheckpoint` or None)."""
        if self.cooling is not None:
            return self.cooling.run(t_end, P0, interval=interval, progress=progress,
                                    on_output=on_output, initial_records=resume)
        wall0 = time.perf_counter()
        if resume is not None:
            t0, P = resume.t, np.array(resume.P, dtype=np.float64)
            if resume.grid != self.grid:
                self._set_grid(resume.grid)
        else:
            P = self.initial_state() if P0 is None else np.array(P0, dtype=np.float64)
        if not (t_end > t0):
            raise ParameterError(f"t_end = {t_end!r} must exceed the start time {t0:g}")
        if P.shape != (self.grid.nv,):
            raise ParameterError(f"initial state has shape {P.shape}, grid needs ({self.grid.nv},)")
        if not admissible_start(P, self.grid.order):
            raise ParameterError("initial state must be finite and non-negative" + (
                "" if self.grid.order == 2 else f" (order 4: up to {NEGATIVE_MASS_TOL:g} of its "
                "mass in negative values)"))
        if interval is None:
            interval = (t_end - t0) / 100.0
        if not (interval > 0 and math.isfinite(interval)):
            raise ParameterError(f"interval = {interval!r} is invalid; valid range (0, inf)")
        if (t_end - t0) / interval > 1e6:
            raise ParameterError(f"interval = {interval:g} asks for "
                                 f"{(t_end - t0) / interval:.3g} records; at most 1e6")
        if self.params.r < 1.0 and math.isfinite(t_end):
            # collisions are explicit: no step is stable beyond h nu_max = 2
            nu = self.equation.collision.max_frequency(P)
            least = (t_end - t0) * nu / 2.0
            if least > MAX_STEPS:
                raise ParameterError(
                    f"t_end = {t_end:g} needs more than {MAX_STEPS:.0e} steps (the collision "
                    f"step is bounded by 2/nu_max = {2.0 / nu:.3g}); valid: t_end - t0 <= "
                    f"{MAX_STEPS * 2.0 / nu:.3g} (the steady state itself: kinetic steady)")
        if resume is not None:
            series = {k: list(resume.series[k]) for k in SERIES_KEYS}
            snaps, grids = list(resume.snapshots), list(resume.snapshot_grids)
            counts = dict(steps=resume.steps, rejected=resume.rejected_steps,
                          extensions=resume.range_extensions)
            error_sum, warns, level = resume.step_error_estimate, list(resume.warnings), \
                resume.level
        else:
            series = {k: [] for k in SERIES_KEYS}
            snaps, grids = [], []
            counts = dict(steps=0, rejected=0, extensions=0)
            error_sum, warns, level = 0.0, [], None
        state = {"P": P, "t": t0, "level": level, "error_sum": error_sum, "warned": 0.0}

        def record() -> None:
            d = self.equation.diagnostics(state["P"])
            t3, t4 = tail_masses_of(state["P"], self.grid)
            d.update(t=state["t"], tail_mass_3=t3, tail_mass_4=t4, nv=self.grid.nv,
                     vmax=self.grid.vmax,
                     tail_fraction=float(tail_fraction(state["P"], self.grid).max()))
            for k in SERIES_KEYS:
                series[k].append(d[k])
            snaps.append(state["P"].copy())
            grids.append(self.grid)

        def result() -> TimeSeriesResult:
            lev = state["level"] or 0
            return TimeSeriesResult(
                self.params, self.grid, state["t"], state["P"].copy(),
                {k: np.asarray(vals, dtype=np.float64) for k, vals in series.items()},
                list(snaps), list(grids), counts["steps"], counts["rejected"],
                counts["extensions"], math.ldexp(interval, -lev), lev,
                time.perf_counter() - wall0, state["error_sum"], self.rtol, warns)

        def warn(message: str) -> None:
            warns.append(message)
            print(f"kinetic: warning: {message}", file=sys.stderr)

        if not series["t"]:
            record()
        show = sys.stderr.isatty() if progress is None else progress
        bar = _Progress(t0, t_end, show)
        k_out = math.floor(t0 / interval * (1 + 1e-12)) + 1
        while state["t"] < t_end - 1e-14 * max(1.0, abs(t_end)):
            seg_start = state["t"]
            next_out = min(k_out * interval, t_end)
            segment = next_out - seg_start
            if abs(segment - interval) <= 1e-12 * interval:
                segment = interval                     # one ladder for all full segments
            self._segment(state, segment, counts, warn)
            state["t"] = next_out
            bar.update(next_out)
            record()
            if on_output is not None:
                on_output(result())
            k_out += 1
        bar.close()
        return result()

    def _segment(self, state: dict, segment: float, counts: dict, warn: Callable) -> None:
        """Advance state from a record to the next, over ``segment``, in dyadic steps
        segment / 2^level: the position is an integer count of the finest step in use, the
        level grows (finer) whenever the controller asks, and shrinks by one only where the
        position is a multiple of the coarser step, so the segment ends exactly."""
        P = state["P"]
        level = state["level"]
        if level is None:
            level = self.first_level(P, segment)
        min_level = 0
        if self.dt_max is not None and self.dt_max < segment:
            min_level = math.ceil(math.log2(segment / self.dt_max) - 1e-12)
        level = max(level, min_level)
        depth = level                 # the position counts steps of segment / 2^depth
        pos = 0
        while pos < 2 ** depth:
            h = math.ldexp(segment, -level)
            P_new, err_vec = self.step_with_error(P, h, segment, level)
            positive = admissible(P_new, self.grid.order)
            err = error_norm(err_vec, P_new, self.grid.v) if positive else math.inf
            if not positive or err > self.rtol:
                counts["rejected"] += 1
                drop = 1 if not positive else max(1, math.ceil(
                    math.log2(math.sqrt(err / self.rtol) / 0.9)))
                level += drop
                # the step is too small once it no longer moves t (a level cap would be
                # wrong: a segment of 1e298 starts near level 990)
                if level > MAX_LEVEL or \
                        math.ldexp(segment, -level) < 1e-14 * max(1.0, state["t"]):
                    why = ("non-negative within rtol" if self.grid.order == 2 else
                           f"within rtol with a negative mass of at most {NEGATIVE_MASS_TOL:g} "
                           "(order 4: the far tail falls too steeply for the cells; use more "
                           "cells, a shorter range or order 2)")
                    raise FloatingPointError(
                        f"step size underflow at t = {state['t'] + segment * pos / 2 ** depth:g}"
                        f" (h = {math.ldexp(segment, -level):.3g}): the step cannot keep P "
                        + why)
                if level > depth:
                    pos <<= level - depth
                    depth = level
                continue
            P = P_new
            pos += 2 ** (depth - level)
            counts["steps"] += 1
            state["error_sum"] += err
            grow = 2.0 if err == 0 else 0.9 * math.sqrt(self.rtol / err)
            state["grow"] = grow        # the last accepted step's (callers may coarsen on it)
            if grow >= 2.0 and level > min_level and pos % 2 ** (depth - level + 1) == 0:
                level -= 1
            # follow the tails
            frac = tail_fraction(P, self.grid)
            if frac.max() > self.tail_tol:
                P = self._extend(P, frac, state, counts, warn)
        state["P"] = P
        state["level"] = level

    def _extend(self, P: np.ndarray, frac: np.ndarray, state: dict, counts: dict,
                warn: Callable) -> np.ndarray:
        """Extend the range by whole cells (x1.5; the old cells are kept as they are, so it
        is exact); past nv_max warn instead (once per doubling of the band's share)."""
        grid = self.grid
        new_nv = min(2 * math.ceil(0.75 * grid.nv) + (grid.nv % 2), self.nv_max)
        pad = (new_nv - grid.nv) // 2 if self.extend else 0
        if pad <= 0:
            if frac.max() > 2 * state["warned"]:
                state["warned"] = float(frac.max())
                why = f"the cost bound nv_max = {self.nv_max}" if self.extend else \
                    "a fixed grid"
                warn(f"t = {state['t']:.6g}: the range cannot follow the tail with {why} "
                     f"(vmax = {grid.vmax:.4g}): {frac[0]:.2g} of the "
                     f"mass, {frac[1]:.2g} of the energy and {frac[2]:.2g} of the fourth moment "
                     f"lie in the outer band |v| > 0.9 vmax (tolerance {self.tail_tol:g})")
            return P
        new_grid = grid.with_cells(grid.nv + 2 * pad, grid.vmax + pad * grid.dv)
        out = np.zeros(new_grid.nv)
        out[pad:pad + grid.nv] = P
        self._set_grid(new_grid)
        counts["extensions"] += 1
        return out

    def run_to_steady_state(self, P0: np.ndarray | None = None, tol: float = 1e-10,
                            t_max: float | None = None,
                            max_steps: int = 100000) -> tuple[np.ndarray, float, float, str]:
        """Step until the relative residual is below ``tol``, or t_max, or max_steps, or a
        step-size underflow. Returns (P, t, residual, why it stopped)."""
        if self.params.free_cooling:
            raise ParameterError("tau = inf has no steady state (free cooling)")
        P = self.initial_state() if P0 is None else np.array(P0, dtype=np.float64)
        if t_max is None:
            t_max = 1e4 * max(self.params.tau, 1.0 / (self.params.Lambda * self.params.density))
        segment = max(self.params.tau, 1.0 / (self.params.Lambda * self.params.density))
        level = self.first_level(P, segment)
        t = 0.0
        res = self.equation.residual(P)
        steps = 0
        while res > tol:
            if t >= t_max:
                return P, t, res, f"stopped at t_max = {t_max:.3g} with residual {res:.3g}"
            if steps >= max_steps:
                return P, t, res, f"stopped after {steps} steps with residual {res:.3g}"
            if level > 60:
                return P, t, res, f"step size underflow at t = {t:.3g} (residual {res:.3g})"
            h = math.ldexp(segment, -level)
            P_new, err_vec = self.step_with_error(P, h, segment, level)
            if not admissible(P_new, self.grid.order) or \
                    error_norm(err_vec, P_new, self.grid.v) > self.rtol:
                level += 1
                continue
            P = P_new
            t += h
            steps += 1
            if level > 0 and error_norm(err_vec, P, self.grid.v) < 0.2 * self.rtol:
                level -= 1
            if steps % 10 == 0:       # the residual costs about one collision evaluation
                res = self.equation.residual(P)
        return P, t, res, f"reached residual {res:.3g} at t = {t:.4g} in {steps} steps"


def tail_masses_of(P: np.ndarray, grid: VelocityGrid) -> tuple[float, float]:
    """Mass fractions beyond 3 and 4 standard deviations (see
    :func:`kinetic.moments.tail_masses`)."""
    from ..moments import tail_masses

    t3, t4 = tail_masses(P, grid)
    return t3, t4


