"""Free cooling runs in self-similar variables (:mod:`kinetic.homogeneous.cooling` has the
equation, its IMEX step and the HCS): error-controlled steps in the scaled time s, a c range that
follows the tails, T carried as ln v0^2, records, snapshots and a checkpoint from which a run
resumes bit for bit."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..distribution import admissible
from ..grid import VelocityGrid
from ..moments import tail_masses
from ..params import ParameterError, Parameters
from .cooling import (
    DEFAULT_NV_MAX,
    DEFAULT_RTOL,
    DEFAULT_TAIL_TOL,
    TAIL_BAND,
    CoolingEquation,
    CoolingError,
    StepResult,
    _error_norm,
    scaled_grid,
    tail_fractions,
)

COOLING_SERIES = ("t", "s", "density", "velocity", "temperature", "log_temperature",
                  "kurtosis", "dissipation", "cooling_rate", "missing_dissipation",
                  "tail_mass_3", "tail_mass_4", "tail_fraction", "nv", "vmax")


@dataclass
class CoolingCheckpoint:
    """Everything a resumed free-cooling run needs to continue as the uninterrupted one."""

    t: float
    s: float
    log_scale: float       # ln v0^2
    velocity: float        # u, the conserved mean velocity
    density: float
    f: np.ndarray
    grid: VelocityGrid
    h: float
    steps: int = 0
    rejected: int = 0
    extensions: int = 0
    error_sum: float = 0.0
    h_cap: float = math.inf      # the step bound learnt from rejected (non-positive) steps


def real_time_of_step(params: Parameters, log_scale: float, d_log_scale: float,
                      h: float) -> float:
    """Real time of a step of size h in s that starts at ln v0^2 = ``log_scale`` and changes
    it by ``d_log_scale``, linearly in s: dt = int ds / (Lambda n v0(s)) (hard rods),
    h / (Lambda n) (Maxwell)."""
    if params.kernel != "hard-rods":
        return h / (params.Lambda * params.density)
    zeta = -d_log_scale / h
    base = math.exp(-0.5 * log_scale) / (params.Lambda * params.density)
    x = 0.5 * zeta * h
    return base * h * (math.expm1(x) / x if abs(x) > 1e-12 else 1.0 + 0.5 * x)


class FreeCoolingSolver:
    """Free cooling in self-similar variables with error-controlled steps and a range that
    follows the tails.

    Parameters
    ----------
    params : physical parameters with tau = inf.
    grid : scaled grid in c (default :func:`scaled_grid`).
    rtol : local error tolerance per step (weighted norm, see :func:`_error_norm`).
    tail_tol : largest fraction of the mass, second or fourth moment allowed in the outer band
        (|c| > 0.9 cmax) before the range is extended (by whole cells: the old cells are kept
        exactly, so the extension conserves everything).
    nv_max : the cost bound; past it the range is no longer extended and the run says so in
        its ``warnings``.
    """

    def __init__(self, params: Parameters, grid: VelocityGrid | None = None, *,
                 rtol: float = DEFAULT_RTOL, tail_tol: float = DEFAULT_TAIL_TOL,
                 nv_max: int = DEFAULT_NV_MAX, dt: float | None = None):
        if not params.free_cooling:
            raise ParameterError("FreeCoolingSolver is for tau = inf")
        if not (0 < rtol < 1):
            raise ParameterError(f"rtol = {rtol!r} is invalid; valid range (0, 1)")
        if not (0 < tail_tol < 1):
            raise ParameterError(f"tail_tol = {tail_tol!r} is invalid; valid range (0, 1)")
        self.params = params
        self.grid = grid if grid is not None else scaled_grid(params)
        if nv_max < self.grid.nv:
            raise ParameterError(f"nv_max = {nv_max} is below the grid's nv = {self.grid.nv}")
        self.rtol = rtol
        self.tail_tol = tail_tol
        self.nv_max = int(nv_max)
        self.h_max = math.inf if dt is None else float(dt)
        self.equation = CoolingEquation(params, self.grid)

    # ------------------------------------------------------------ scale and time maps
    def _rate_factor(self, log_scale: float) -> float:
        """ds/dt at scale v0 = exp(log_scale/2)."""
        p = self.params
        if p.kernel == "hard-rods":
            return p.Lambda * p.density * math.exp(0.5 * log_scale)
        return p.Lambda * p.density

    def _dt_of_step(self, log_scale: float, d_log_scale: float, h: float) -> float:
        return real_time_of_step(self.params, log_scale, d_log_scale, h)

    def initial_state(self, temperature: float | None = None,
                      velocity: float = 0.0) -> CoolingCheckpoint:
        T0 = self.params.T_F if temperature is None else temperature
        f = self.grid.gaussian(1.0, 1.0)
        m2 = (self.equation.c2 @ f) / (f.sum() * self.grid.dv)
        return CoolingCheckpoint(0.0, 0.0, math.log(T0 / m2), velocity,
                                 self.params.density, f, self.grid, 0.05)

    def state_from_distribution(self, P: np.ndarray, vgrid: VelocityGrid) -> CoolingCheckpoint:
        """Scaled state of a physical P(v) on ``vgrid`` (exact remap of mass, momentum and
        energy onto the c grid; the range is extended first if P reaches beyond it)."""
        from ..distribution import remap_masses
        from ..moments import moments

        m = moments(P, vgrid.v)
        v0 = math.sqrt(m.temperature)
        x = (vgrid.v - m.velocity) / v0
        occupied = x[P > 0]
        reach = float(np.max(np.abs(occupied))) + vgrid.dv / v0
        grid = self.grid
        if reach > grid.vmax - grid.dv:
            grid = _extended(grid, reach + 2 * grid.dv)
        f = remap_masses(x, P * vgrid.dv / m.density, grid)
        self._set_grid(grid)
        m2 = (self.equation.c2 @ f) / (f.sum() * grid.dv)
        return CoolingCheckpoint(0.0, 0.0, math.log(m.temperature / m2), m.velocity,
                                 m.density, f, grid, 0.05)

    def _set_grid(self, grid: VelocityGrid) -> None:
        if grid != self.grid:
            self.grid = grid
            self.equation = CoolingEquation(self.params, grid)

    # ------------------------------------------------------------ the run
    def run(self, t_end: float, state: CoolingCheckpoint | None = None, *,
            interval: float | None = None, progress: bool | None = None,
            on_output: Callable[[CoolingRun], None] | None = None,
            initial_records: CoolingRun | None = None) -> CoolingRun:
        """Integrate from the state's t to t_end, recording every ``interval`` (multiples of
        it, and t_end). ``on_output`` receives the partial run at every record (checkpoints);
        a resumed run passes the stored records and continues exactly."""
        from ..progress import _Progress

        st = self.initial_state() if state is None else state
        self._set_grid(st.grid)
        if not (t_end > st.t):
            raise ParameterError(f"t_end = {t_end!r} must exceed the start time {st.t:g}")
        if interval is None:
            interval = (t_end - st.t) / 100.0
        if not (interval > 0 and math.isfinite(interval)):
            raise ParameterError(f"interval = {interval!r} is invalid; valid range (0, inf)")
        n_records = (t_end - st.t) / interval
        if n_records > 1e6:
            raise ParameterError(f"interval = {interval:g} asks for {n_records:.3g} records; "
                                 "at most 1e6")
        wall0 = time.perf_counter()
        run = initial_records if initial_records is not None else CoolingRun(self.params)
        run.rtol, run.tail_tol, run.nv_max = self.rtol, self.tail_tol, self.nv_max
        f = st.f.copy()
        t, s, log_scale = st.t, st.s, st.log_scale
        h = st.h
        counters = {"steps": st.steps, "rejected": st.rejected, "extensions": st.extensions}
        error_sum = st.error_sum
        h_cap = st.h_cap

        def checkpoint() -> CoolingCheckpoint:
            return CoolingCheckpoint(t, s, log_scale, st.velocity, st.density, f.copy(),
                                     self.grid, h, counters["steps"], counters["rejected"],
                                     counters["extensions"], error_sum, h_cap)

        if not run.records["t"]:
            run.record(self, checkpoint())
        show = sys.stderr.isatty() if progress is None else progress
        bar = _Progress(st.t, t_end, show)
        k_out = math.floor(t / interval * (1 + 1e-12)) + 1
        next_out = min(k_out * interval, t_end)
        eq = self.equation
        while t < t_end * (1 - 1e-14):
            h_try = min(h, self.h_max * self._rate_factor(log_scale))
            landing = False
            # does this step pass the next output time? then land on it exactly
            st_try = None
            for _ in range(8):
                st_try = eq.step(f, h_try)
                dt = self._dt_of_step(log_scale, st_try.d_log_scale, h_try)
                if t + dt <= next_out * (1 + 1e-13):
                    landing = abs(t + dt - next_out) <= 1e-12 * max(next_out, 1e-300)
                    break
                h_try = h_try * _land_fraction(self, log_scale, st_try, h_try, next_out - t)
                landing = True
            err = _error_norm(eq, st_try)
            ok_positive = admissible(st_try.f, eq.grid.order)
            if not ok_positive or err > self.rtol:
                counters["rejected"] += 1
                factor = 0.5 if not ok_positive else max(0.2, 0.9 * math.sqrt(self.rtol / err))
                h = h_try * factor
                if not ok_positive:       # the explicit collisions' stability bound, roughly
                    h_cap = 0.9 * h_try
                if h < 1e-12:
                    raise CoolingError(f"step size underflow at t = {t:.6g} (s = {s:.6g}): "
                                       "the scaled state cannot be kept non-negative")
                continue
            # accept
            f = eq.recentre(st_try.f)
            s += h_try
            t = next_out if landing else t + self._dt_of_step(log_scale, st_try.d_log_scale,
                                                              h_try)
            log_scale += st_try.d_log_scale
            error_sum += err
            counters["steps"] += 1
            grow = 2.0 if err == 0 else min(2.0, 0.9 * math.sqrt(self.rtol / err))
            h = max(h_try * grow, h) if landing else h_try * grow
            h_cap *= 1.05
            h = min(h, h_cap)
            bar.update(t)
            # follow the tails
            fr = tail_fractions(f, self.grid)
            if fr.max() > self.tail_tol:
                f = self._extend(f, run, t, fr, counters)
                eq = self.equation
            if t >= next_out * (1 - 1e-13):
                t = next_out
                run.record(self, checkpoint())
                if on_output is not None:
                    on_output(run)
                k_out += 1
                next_out = min(k_out * interval, t_end)
        bar.close()
        run.wall_s += time.perf_counter() - wall0
        run.checkpoint = checkpoint()
        return run

    def _extend(self, f: np.ndarray, run: CoolingRun, t: float, fr: np.ndarray,
                counters: dict) -> np.ndarray:
        """Extend the range by whole cells (1.5x) so that the old cells are kept as they
        are; past nv_max, warn once per doubling of the band's share instead."""
        grid = self.grid
        new_nv = 2 * math.ceil(1.5 * grid.nv / 2)
        if new_nv > self.nv_max:
            new_nv = self.nv_max - (self.nv_max % 2)
        if new_nv <= grid.nv:
            worst = float(fr.max())
            if worst > 2 * run.tail_warned:
                run.tail_warned = worst
                run.warn(f"t = {t:.6g}: the range cannot follow the tail at the cost bound "
                         f"nv_max = {self.nv_max} (cmax = {grid.vmax:.4g}): {fr[0]:.2g} of "
                         f"the mass, {fr[1]:.2g} of the energy and {fr[2]:.2g} of the fourth "
                         f"moment lie in the outer band |c| > {TAIL_BAND:g} cmax (tolerance "
                         f"{self.tail_tol:g}); raise nv_max")
            return f
        pad = (new_nv - grid.nv) // 2
        new_grid = grid.with_cells(new_nv, grid.vmax + pad * grid.dv)
        g = np.zeros(new_nv)
        g[pad:pad + grid.nv] = f
        self._set_grid(new_grid)
        counters["extensions"] += 1
        return g


def _land_fraction(solver: FreeCoolingSolver, log_scale: float, st: StepResult, h: float,
                   remaining: float) -> float:
    """Factor on h that makes the step's real time equal ``remaining`` (closed form with the
    step's mean cooling rate)."""
    p = solver.params
    if p.kernel != "hard-rods":
        return remaining * p.Lambda * p.density / h
    zeta = -st.d_log_scale / h
    base = math.exp(-0.5 * log_scale) / (p.Lambda * p.density)
    x = remaining / base
    if abs(zeta) * x < 1e-12:
        return x / h
    return (2.0 / zeta) * math.log1p(0.5 * zeta * x) / h


def _extended(grid: VelocityGrid, cmax: float) -> VelocityGrid:
    pad = math.ceil((cmax - grid.vmax) / grid.dv)
    return grid.with_cells(grid.nv + 2 * pad, grid.vmax + pad * grid.dv)


@dataclass
class CoolingRun:
    """A free-cooling run: records of the physical moments and of the scaled state."""

    params: Parameters
    records: dict = field(default_factory=lambda: {k: [] for k in COOLING_SERIES})
    snapshots: list = field(default_factory=list)        # scaled f per record
    snapshot_grids: list = field(default_factory=list)   # its c grid
    warnings: list = field(default_factory=list)
    tail_warned: float = 0.0
    wall_s: float = 0.0
    rtol: float = DEFAULT_RTOL
    tail_tol: float = DEFAULT_TAIL_TOL
    nv_max: int = DEFAULT_NV_MAX
    checkpoint: CoolingCheckpoint | None = None
    extra: dict = field(default_factory=dict)

    def warn(self, message: str) -> None:
        self.warnings.append(message)
        print(f"kinetic: warning: {message}", file=sys.stderr)

    def record(self, solver: FreeCoolingSolver, cp: CoolingCheckpoint) -> None:
        eq = solver.equation
        f, grid = cp.f, cp.grid
        dc = grid.dv
        n1 = f.sum() * dc
        m2 = (eq.c2 @ f) / n1
        m4 = (grid.v ** 4 * f).sum() * dc / n1
        log_T = cp.log_scale + math.log(m2)
        zeta_e = eq.zeta_energy(f)
        t3, t4 = tail_masses(f, grid)
        rate = solver._rate_factor(cp.log_scale)
        with np.errstate(over="ignore", under="ignore"):
            T = math.exp(log_T) if log_T > -745 else 0.0
            W = 0.5 * zeta_e * T * rate
        values = {"t": cp.t, "s": cp.s, "density": cp.density * n1, "velocity": cp.velocity,
                  "temperature": T, "log_temperature": log_T, "kurtosis": m4 / m2 ** 2,
                  "dissipation": W, "cooling_rate": zeta_e,
                  "missing_dissipation": eq.missing_fraction(f),
                  "tail_mass_3": t3, "tail_mass_4": t4,
                  "tail_fraction": float(tail_fractions(f, grid).max()),
                  "nv": grid.nv, "vmax": grid.vmax * math.exp(0.5 * cp.log_scale)}
        for k in COOLING_SERIES:
            self.records[k].append(values[k])
        self.snapshots.append(f.copy())
        self.snapshot_grids.append(grid)
        self.checkpoint = cp

    @property
    def series(self) -> dict[str, np.ndarray]:
        return {k: np.asarray(v, dtype=np.float64) for k, v in self.records.items()}

    @property
    def t(self) -> float:
        return float(self.records["t"][-1])

    def snapshot(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(v, P) of record i in physical units (P normalised to the density)."""
        c, f = self.snapshot_grids[i].v, self.snapshots[i]
        s = self.records
        v0 = math.exp(0.5 * (s["log_temperature"][i])) / math.sqrt(_m2(f, c))
        return s["velocity"][i] + v0 * c, s["density"][i] * f / (f.sum() * (c[1] - c[0])) / v0

    def scaled_snapshot(self, i: int) -> tuple[np.ndarray, np.ndarray]:
        """(c, f) of record i with c = (v - u)/sqrt(T): unit mass and variance."""
        c, f = self.snapshot_grids[i].v, self.snapshots[i]
        sd = math.sqrt(_m2(f, c))
        f = f / (f.sum() * (c[1] - c[0]))
        return c / sd, f * sd

    def summary(self) -> dict:
        last = {k: float(v[-1]) for k, v in self.series.items()}
        cp = self.checkpoint
        last.update(steps=cp.steps if cp else 0, rejected_steps=cp.rejected if cp else 0,
                    range_extensions=cp.extensions if cp else 0, wall_s=self.wall_s,
                    step_error_estimate=cp.error_sum if cp else 0.0,
                    rtol=self.rtol, tail_tol=self.tail_tol, nv_max=self.nv_max,
                    warnings=list(self.warnings))
        return last


def _m2(f: np.ndarray, c: np.ndarray) -> float:
    return float((c * c * f).sum() / f.sum())
