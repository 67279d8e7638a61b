"""Time stepping of the isotropic homogeneous equation in d = 2, 3 (``kinetic run`` with
``[physics] dim = 2`` or ``3``).

Driven (tau finite), in real time t, the node masses m_k at the speeds v_k (sum m = n):

    dm/dt = B m + Q(m)        B the bath (linear, stiff: integrated exactly), Q the collisions,

by the second-order exponential Runge-Kutta step of the 1D solver (ETD-RK2,
:func:`kinetic.homogeneous.solver.etd_step`, with the matrices of :class:`PhiLadder`): dyadic
steps h = interval / 2^k, so every record time is hit exactly, and every steady state of the
discrete equations (:func:`kinetic.isotropic.steady.isotropic_state`) is a fixed point of the
step. The bath's energy rate is exact on the grid and Q conserves mass and energy but for the
dissipation, so at r = 1 the temperature follows T(t) = T_F + (T0 - T_F) exp(-2 t / tau) to
round-off.

Free cooling (tau = inf), in the scaled variables of the cooling state: the shape m_k on
c_k = v_k / v0 (v0^2 = T, sum m = 1, sum c^2 m = d) and ln T, in the scaled time
ds = Lambda n v0 dt,

    dm/ds = Q1(m) + zeta(m) A m,   zeta(m) = -(c^2 . Q1(m)) / (c^2 . A m),
    d ln T / ds = -zeta(m),

Q1 the collisions at unit density and Lambda = 1, A the dilation: the steady solve's
(:func:`kinetic.isotropic.operators.dilation_matrix`, central fluxes), upwind on the faces where
the density jumps by more than 10 between nodes or is below 1e-13 of the peak, and on their
neighbours (:meth:`IsotropicSolver.dilation`: a discontinuous start such as the uniform ball,
or a start whose tail is far thinner than the cooling state's, would make the central fluxes
ring negative). The right-hand side has no mass and no energy, so the step (Heun's, the ETD-RK2
step without a linear part) keeps sum m = 1 and sum c^2 m = d to round-off. The cooling state
of the direct solve is its fixed point (but at the edge of the range, where the upwind faces
act on the state's 1e-14 oscillation). Near it the explicit steps sit at their stability limit
and the products wander within the local error, in proportion to ``rtol``: measured at r = 0.9
in 3D over the last 30 records, a2 within 5.6e-7 of the direct solve's at rtol = 1e-4, 5.3e-8
at 1e-5 and 6.9e-9 at 1e-6 (zeta alike, relative), far below the grid error.
The real time of a step of size h is that of a constant mean rate
zeta_bar = (zeta(m_n) + zeta(A)) / 2: dt = h expm1(x) / (x Lambda n v0_n), x = zeta_bar h / 2,
and ln T falls by zeta_bar h; a step that would pass a record time is shortened to land on it.

Error control (both): the local error of the embedded first-order step, its weighted relative
L1 norm (:func:`error_norm`; for the cooling run with the error of ln T beside it) below
``rtol``; a step that leaves a negative mass above 1e-6 of the total is rejected. Nothing is
clipped: the negative mass (the far tail's, 1e-7 of the total at most in the measured runs)
is recorded and warned about above 1e-12. ``step_error_estimate`` sums the accepted steps'
norms. The grid error: the same run on the grid of half the speed intervals
(:meth:`IsotropicSolver.grid_errors`), the difference of every final product and the largest
difference of T and a2 over the records.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

from ..homogeneous.solver import MAX_LEVEL, PhiLadder, etd_step
from ..params import ParameterError, Parameters
from ..progress import _Progress
from .operators import (
    IsotropicCollision,
    SpeedGrid,
    bath_generator,
    check_dimension,
    dilation_fluxes,
    discrete_gaussian,
    energy_hat,
    flux_divergence,
    sphere_area,
)
from .steady import (
    NEGATIVE_ROUNDOFF,
    IsotropicState,
    OnSpeedGrid,
    _products,
    default_grid,
    expected_temperature,
)

#: the initial shapes of ``[initial] shape``: the Gaussian, or the uniform ball of the same T
SHAPES = ("gaussian", "uniform")
#: series recorded at every record
SERIES = ("t", "s", "temperature", "log_temperature", "a2", "cooling_rate", "dissipation",
          "energy_rate", "tail_mass_3", "tail_mass_4", "edge_ratio", "truncated",
          "negative_mass")
#: the most steps a run may need (estimated from the collision rate before it starts)
MAX_STEPS = 1e8
DEFAULT_RTOL = 1e-4
#: the negative mass, as a share of the total, that a step may leave (measured: the far tail's
#: oscillation stays below 1e-7 at the default grids; a discontinuous start is held to it by
#: shorter first steps)
NEGATIVE_TOL = 1e-6
#: the density, relative to the peak, below which the cooling run's dilation is upwind
DILATION_FLOOR = 1e-13
#: the ratio of neighbouring densities below which a face is a jump (upwind)
DILATION_JUMP = 0.1
#: the density at the edge, relative to the peak, above which the range cuts the tail (the
#: run's upwind edge faces leave up to 1e-8 there where the direct solve's state has 1e-14)
EDGE_WARNING = 1e-6
#: the smallest step, relative to the first, before a run gives up
STEP_FLOOR = 1e-10


def error_norm(error: np.ndarray, m: np.ndarray, v: np.ndarray, dim: int) -> float:
    """sum_k |e_k| w_k / sum_k |m_k| w_k, w_k = 1 + (v_k^2 / (d T))^2 with T that of m: a
    bound on the relative error of the mass and of <v^2> and <v^4>."""
    v2 = v ** 2
    mean2 = float(v2 @ m / m.sum())
    w = 1.0 + (v2 / mean2) ** 2
    return float(np.abs(error) @ w / (np.abs(m) @ w))


def uniform_ball(grid: SpeedGrid, temperature: float, density: float = 1.0) -> np.ndarray:
    """Node masses of the uniform ball |v| < R whose discrete <v^2> is d T exactly (R solved
    for; the continuum's is R = sqrt((d + 2) T)), mass ``density``; a2 = -2 / (d + 4)."""
    d = grid.dim
    x, w = np.polynomial.legendre.leggauss(8)

    def masses(R: float) -> np.ndarray:
        out = np.zeros(grid.nodes + 1)
        for k in range(grid.nodes + 1):
            for a, b in ((k - 1, k), (k, k + 1)):
                lo, hi = a * grid.h, min(b * grid.h, R)
                if a < 0 or b > grid.nodes or hi <= lo:
                    continue
                t = lo + (hi - lo) * 0.5 * (x + 1.0)
                out[k] += 0.5 * (hi - lo) * float((w * energy_hat(grid, k, t) * t ** (d - 1)).sum())
        return sphere_area(d) * out

    def excess(R: float) -> float:
        m = masses(R)
        return float(grid.v ** 2 @ m / m.sum()) - d * temperature

    R0 = math.sqrt((d + 2) * temperature)
    if 1.2 * R0 > grid.vmax or R0 < 4 * grid.h:
        raise ParameterError(f"the speed grid (vmax = {grid.vmax:g}, nv = {grid.nodes}) cannot "
                             f"hold the uniform ball of T = {temperature:g} (radius {R0:.3g})")
    R = brentq(excess, 0.8 * R0, 1.2 * R0, xtol=1e-15 * R0, rtol=1e-15, maxiter=200)
    m = masses(R)
    return density * m / m.sum()


@dataclass
class IsotropicRun(OnSpeedGrid):
    """A run of the isotropic equation: the last state, the series, the node masses at every
    record and the checkpoint from which a resumed run continues bit for bit. Free cooling:
    ``m`` is the scaled shape (sum 1, sum c^2 m = d) and T = exp(``log_temperature``)."""

    params: Parameters
    rule: str
    grid: SpeedGrid
    t: float
    s: float
    log_temperature: float
    m: np.ndarray
    series: dict
    snapshots: list
    interval: float
    rtol: float
    steps: int = 0
    rejected_steps: int = 0
    level: int = -1                 # driven: the dyadic level in use (-1: not yet chosen)
    h: float = float("nan")         # cooling: the next step in s
    step_error_estimate: float = 0.0
    wall_s: float = 0.0
    warnings: list = field(default_factory=list)
    grid_errors: dict = field(default_factory=dict)

    def state(self) -> IsotropicState:
        """The last record as an :class:`IsotropicState` (its products; cooling: scaled)."""
        st = IsotropicState(self.params, self.rule, self.grid, self.m.copy(), True, 0.0, 0)
        _products(st, _collision(self.params, self.rule, self.grid))
        st.cooling_rate = float(self.series["cooling_rate"][-1])
        return st

    def summary(self) -> dict:
        out = {k: float(v[-1]) for k, v in self.series.items()}
        out.update(dim=self.dim, rule=self.rule, nv=self.grid.nodes, vmax=self.grid.vmax,
                   steps=self.steps, rejected_steps=self.rejected_steps,
                   step_error_estimate=self.step_error_estimate, rtol=self.rtol,
                   records=len(self.series["t"]), wall_s=self.wall_s,
                   warnings=list(self.warnings), **self.params.to_dict())
        out.pop("kernel", None)
        out.update({f"{k}_error": v for k, v in self.grid_errors.items()})
        return out


def _collision(params: Parameters, rule: str, grid: SpeedGrid) -> IsotropicCollision:
    # the cooling run's Q1 is at Lambda = 1 (ds carries Lambda n v0)
    return IsotropicCollision(grid, params.r, rule,
                              1.0 if params.free_cooling else params.Lambda)


class IsotropicSolver:
    """Time stepping of the isotropic equation (module docstring).

    Parameters
    ----------
    params : the physics (the pair rate Lambda |g|; ``tau = inf``: free cooling, scaled).
    dim, rule : 2 or 3; ``"hard-spheres"`` or ``"random-direction"``.
    grid : the speed grid (default: :func:`kinetic.isotropic.steady.default_grid`, widened to
        hold the initial Gaussian of a driven run at ``temperature``).
    rtol : the local error per step.
    """

    def __init__(self, params: Parameters, dim: int, rule: str = "hard-spheres",
                 grid: SpeedGrid | None = None, rtol: float = DEFAULT_RTOL,
                 temperature: float | None = None) -> None:
        check_dimension(dim, rule)
        if params.kernel != "hard-rods":
            raise ParameterError(f"kernel = {params.kernel!r} is the 1D solver's; in dim = "
                                 f"{dim} the pair rate is Lambda |g| and the rule is rule")
        if not (0 < rtol < 1):
            raise ParameterError(f"rtol = {rtol!r} is invalid; valid range (0, 1)")
        if grid is None:
            grid = default_grid(params, dim, rule)
            if not params.free_cooling and temperature is not None:
                need = math.sqrt(2 * temperature * 14 * math.log(10))   # 1e-14 of the peak
                if need > grid.vmax:
                    grid = SpeedGrid(grid.nodes, need, dim)
        if grid.dim != dim:
            raise ParameterError(f"the grid has dim = {grid.dim}, the run dim = {dim}")
        self.params, self.dim, self.rule, self.grid, self.rtol = params, dim, rule, grid, rtol
        self.coll = _collision(params, rule, grid)
        self.v2 = grid.v ** 2
        if params.free_cooling:
            self.flux_central, self.flux_upwind = dilation_fluxes(grid)
        else:
            self.ladder = PhiLadder(bath_generator(grid, params.tau, params.T_F))

    # --- the initial state -------------------------------------------------------------------
    def initial_state(self, temperature: float | None = None,
                      shape: str = "gaussian") -> tuple[np.ndarray, float]:
        """(m, ln T) of the initial ``shape`` at ``temperature`` (default: the Gaussian closure's
        T of a driven state, 1 in free cooling); free cooling gives the scaled shape (T = 1)."""
        if shape not in SHAPES:
            raise ParameterError(f"shape = {shape!r} is invalid; valid values {', '.join(SHAPES)}")
        p = self.params
        if temperature is None:
            temperature = expected_temperature(p, self.dim, self.rule)
        if not (temperature > 0 and math.isfinite(temperature)):
            raise ParameterError(f"temperature = {temperature!r} is invalid; valid range (0, inf)")
        make = discrete_gaussian if shape == "gaussian" else uniform_ball
        if p.free_cooling:
            return make(self.grid, 1.0, 1.0), math.log(temperature)
        return make(self.grid, temperature, p.density), math.log(temperature)

    # --- the right-hand sides ----------------------------------------------------------------
    def cooling_rate(self, m: np.ndarray) -> float:
        """zeta(m) = -(c^2 . Q1(m)) / (c^2 . A m) of the scaled state (nan when driven)."""
        if not self.params.free_cooling:
            return float("nan")
        return self._scaled_rate(m)[1]

    def dilation(self, m: np.ndarray) -> np.ndarray:
        """A m: the steady solve's dilation, but upwind (positive) on the faces where the
        density of both nodes is below ``DILATION_FLOOR`` of the peak, or jumps between them by
        more than 1 / ``DILATION_JUMP``, and on their neighbours: a discontinuous start (the
        uniform ball) or a tail far thinner than the grid resolves. A smooth state, the
        cooling state above the floor included, has the central fluxes everywhere."""
        f = np.maximum(m / self.grid.shell, 0.0)
        lo, hi = np.minimum(f[:-1], f[1:]), np.maximum(f[:-1], f[1:])
        low = (hi < DILATION_FLOOR * float(f.max())) | (lo < DILATION_JUMP * hi)
        low[1:] |= low[:-1].copy()                 # and the faces next to a jump
        low[:-1] |= low[1:].copy()
        F = self.flux_central @ m
        if low.any():
            F[low] = self.flux_upwind[low] @ m
        return flux_divergence(F)

    def _scaled_rate(self, m: np.ndarray) -> tuple[np.ndarray, float]:
        Q, Am = self.coll(m), self.dilation(m)
        z = float(-(self.v2 @ Q) / (self.v2 @ Am))
        return Q + z * Am, z

    def _cooling_step(self, m: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, float,
                                                                 float]:
        """Heun's step in s: (m_new, error, zeta_bar, error of ln T)."""
        N0, z0 = self._scaled_rate(m)
        A = m + h * N0
        N1, z1 = self._scaled_rate(A)
        corr = 0.5 * h * (N1 - N0)
        return A + corr, corr, 0.5 * (z0 + z1), 0.5 * h * abs(z1 - z0)

    def _real_time(self, log_T: float, zbar: float, h: float) -> float:
        x = 0.5 * zbar * h
        grow = math.expm1(x) / x if x != 0.0 else 1.0
        return h * grow * math.exp(-0.5 * log_T) / (self.params.Lambda * self.params.density)

    def _landing(self, log_T: float, zbar: float, dt: float) -> float:
        """The step in s whose real time at the mean rate zbar is dt."""
        y = self.params.Lambda * self.params.density * math.exp(0.5 * log_T) * dt
        return y if zbar == 0.0 else 2.0 / zbar * math.log1p(0.5 * zbar * y)

    # --- records -----------------------------------------------------------------------------
    def _record(self, run: IsotropicRun) -> None:
        st = IsotropicState(self.params, self.rule, self.grid, run.m, True, 0.0, 0)
        _products(st, self.coll)
        p, d = self.params, self.dim
        T = math.exp(run.log_temperature) if p.free_cooling else st.temperature
        if p.free_cooling:
            z = self.cooling_rate(run.m)
            W = 0.5 * d * z * p.Lambda * p.density * T ** 1.5        # per particle, real units
            rate = -W
        else:
            z, W = float("nan"), st.dissipation
            rate = d * (p.T_F - T) / p.tau - W
        values = dict(t=run.t, s=run.s, temperature=T,
                      log_temperature=run.log_temperature if p.free_cooling else math.log(T),
                      a2=st.a2, cooling_rate=z, dissipation=W, energy_rate=rate,
                      tail_mass_3=st.tail_mass_3, tail_mass_4=st.tail_mass_4,
                      edge_ratio=st.edge_ratio, truncated=st.truncated,
                      negative_mass=st.negative_mass)
        for k in SERIES:
            run.series[k].append(float(values[k]))
        run.snapshots.append(run.m.copy())

    # --- the run -----------------------------------------------------------------------------
    def run(self, t_end: float, *, temperature: float | None = None, shape: str = "gaussian",
            interval: float | None = None, resume: IsotropicRun | None = None,
            on_output: Callable[[IsotropicRun], None] | None = None,
            progress: bool = False) -> IsotropicRun:
        """Integrate to the real time ``t_end`` from the initial ``shape`` at ``temperature``
        (or from ``resume``), recording every ``interval`` (default t_end / 100) and at t_end;
        ``on_output`` gets the run at every record (a checkpoint)."""
        wall0 = time.perf_counter()
        if not (t_end > 0 and math.isfinite(t_end)):
            raise ParameterError(f"t_end = {t_end!r} is invalid; valid range (0, inf)")
        if resume is not None:
            if resume.grid != self.grid or resume.params != self.params or \
                    resume.rule != self.rule:
                raise ParameterError("cannot resume: the stored run has other parameters, rule "
                                     "or grid")
            run = resume
            run.m = np.array(run.m, dtype=np.float64)
            interval = run.interval
            wall0 -= run.wall_s
        else:
            interval = t_end / 100.0 if interval is None else float(interval)
            if not (0 < interval <= t_end):
                raise ParameterError(f"interval = {interval!r} is invalid; valid range (0, "
                                     f"t_end = {t_end:g}]")
            m, log_T = self.initial_state(temperature, shape)
            run = IsotropicRun(self.params, self.rule, self.grid, 0.0, 0.0, log_T, m,
                               {k: [] for k in SERIES}, [], interval, self.rtol)
            self._record(run)
        if run.t >= t_end:
            return run
        self._check_cost(run, t_end)
        bar = _Progress(run.t, t_end, progress)
        k_out = math.floor(run.t / interval * (1 + 1e-12)) + 1
        while run.t < t_end - 1e-14 * t_end:
            next_out = min(k_out * interval, t_end)
            if self.params.free_cooling:
                self._cooling_segment(run, next_out)
            else:
                segment = next_out - run.t
                if abs(segment - interval) <= 1e-12 * interval:
                    segment = interval
                self._driven_segment(run, segment)
            run.t = next_out
            run.wall_s = time.perf_counter() - wall0
            self._record(run)
            bar.update(next_out)
            if on_output is not None:
                on_output(run)
            k_out += 1
        bar.close()
        if run.series["edge_ratio"][-1] > EDGE_WARNING:
            run.warnings.append(f"the density at vmax = {self.grid.vmax:g} is "
                                f"{run.series['edge_ratio'][-1]:.1e} of the peak: the range cuts "
                                "the tail (give a larger [grid] vmax)")
        if max(run.series["negative_mass"]) > NEGATIVE_ROUNDOFF:
            run.warnings.append(f"the far tail went negative (at most "
                                f"{max(run.series['negative_mass']):.1e} of the mass at a "
                                f"record, {run.series['negative_mass'][-1]:.1e} at the end)")
        run.wall_s = time.perf_counter() - wall0
        return run

    def _check_cost(self, run: IsotropicRun, t_end: float) -> None:
        nu = float(np.max(self.coll.rate @ np.abs(run.m)))
        p = self.params
        if p.free_cooling:       # s grows as (2 / zeta) ln(1 + zeta Lambda n v0 t / 2)
            z = max(self.cooling_rate(run.m), 0.0)
            y = p.Lambda * p.density * math.exp(0.5 * run.log_temperature) * (t_end - run.t)
            span = y if z == 0.0 else 2.0 / z * math.log1p(0.5 * z * y)
        else:
            span = t_end - run.t
        if span * nu / 2.0 > MAX_STEPS:
            raise ParameterError(f"t_end = {t_end:g} needs more than {MAX_STEPS:.0e} steps (the "
                                 f"collision step is bounded by 2 / nu_max = {2 / nu:.3g}); the "
                                 "steady or cooling state itself: kinetic steady --dim")

    def _accept(self, m: np.ndarray) -> bool:
        """A step is kept if m is finite and its negative mass is at most ``NEGATIVE_TOL`` of
        the total. Negative values are the far tail's: the dilation's central fluxes on a tail
        steeper than the grid resolves (or a discontinuous start) make it oscillate there.
        Nothing is clipped, so mass and energy stay exact; the negative mass is recorded and
        warned about above 1e-12."""
        if not np.all(np.isfinite(m)):
            return False
        return float(m.min()) >= 0.0 or float(-m[m < 0].sum()) <= NEGATIVE_TOL * float(m.sum())

    def _driven_segment(self, run: IsotropicRun, segment: float) -> None:
        """Dyadic steps segment / 2^level from one record to the next (the 1D solver's
        controller): finer on a rejected step, coarser by one where the position allows."""
        level = run.level
        if level < 0:
            nu = float(np.max(self.coll.rate @ run.m))
            level = max(0, math.ceil(math.log2(max(segment * nu, 1.0))))
        done, m = 0, run.m
        while done < (1 << level):
            h = math.ldexp(segment, -level)
            E, p1, p2 = self.ladder.get(segment, level)
            new, corr = etd_step(E, p1, p2, self.coll, m, h)
            err = error_norm(corr, m, self.grid.v, self.dim)
            if not (err <= self.rtol and self._accept(new)):
                run.rejected_steps += 1
                level += 1
                done *= 2
                if level > MAX_LEVEL or h < STEP_FLOOR * segment:
                    raise ParameterError(f"the step underflowed at t = {run.t:g}: the state "
                                         "cannot be kept non-negative")
                continue
            m = new
            done += 1
            run.steps += 1
            run.step_error_estimate += err
            if err < self.rtol / 8 and level > 0 and done % 2 == 0:
                level -= 1
                done //= 2
        run.m, run.level = m, level

    def _cooling_segment(self, run: IsotropicRun, t_next: float) -> None:
        """Steps in s from run.t to the real time t_next, the last one landing on it."""
        m, h = run.m, run.h
        first = 0.25 / float(np.max(self.coll.rate @ m))
        if not math.isfinite(h):
            h = first
        while run.t < t_next:
            new, corr, zbar, err_T = self._cooling_step(m, h)
            dt = self._real_time(run.log_temperature, zbar, h)
            landing = run.t + dt >= t_next * (1 - 1e-13)
            if landing:                     # land on t_next: a few fixed-point iterations
                for _ in range(8):
                    h = self._landing(run.log_temperature, zbar, t_next - run.t)
                    new, corr, zbar, err_T = self._cooling_step(m, h)
                    dt = self._real_time(run.log_temperature, zbar, h)
                    if abs(run.t + dt - t_next) <= 1e-13 * t_next:
                        break
            err = max(error_norm(corr, m, self.grid.v, self.dim), err_T)
            if not (err <= self.rtol and self._accept(new)):
                run.rejected_steps += 1
                h *= 0.5 if err <= self.rtol else max(0.2, 0.9 * math.sqrt(self.rtol / err))
                if h < STEP_FLOOR * first and not landing:
                    raise ParameterError(f"the step underflowed at t = {run.t:g}: the state "
                                         "cannot be kept non-negative")
                continue
            m = new
            run.steps += 1
            run.step_error_estimate += err
            run.s += h
            run.log_temperature -= zbar * h
            run.t = t_next if landing else run.t + dt
            grow = 2.0 if err == 0.0 else min(2.0, 0.9 * math.sqrt(self.rtol / err))
            if not landing or grow < 1.0:
                h *= grow
            elif math.isfinite(run.h):
                h = max(h, run.h)           # a landing step does not set the next step
            run.h = h
        run.m = m

    # --- the grid error ----------------------------------------------------------------------
    def grid_errors(self, run: IsotropicRun, temperature: float | None, shape: str,
                    t_end: float) -> dict:
        """The same run on the grid of half the intervals: |difference| of each final product,
        and the largest |difference| of T (relative) and a2 over the records."""
        half = IsotropicSolver(self.params, self.dim, self.rule, self.grid.halved(), self.rtol)
        other = half.run(t_end, temperature=temperature, shape=shape, interval=run.interval)
        out = {}
        for k in ("temperature", "a2", "cooling_rate", "dissipation", "tail_mass_3",
                  "tail_mass_4"):
            a, b = run.series[k][-1], other.series[k][-1]
            out[k] = abs(a - b) if math.isfinite(a) and math.isfinite(b) else float("nan")
        n = min(len(run.series["t"]), len(other.series["t"]))
        Ta, Tb = (np.asarray(x.series["log_temperature"][-n:]) for x in (run, other))
        aa, ab = (np.asarray(x.series["a2"][-n:]) for x in (run, other))
        out["temperature_max_relative"] = float(np.max(np.abs(np.expm1(Ta - Tb))))
        out["a2_max"] = float(np.max(np.abs(aa - ab)))
        return out
