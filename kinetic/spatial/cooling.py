"""Free cooling on a ring in phase space: the clustering instability of the cooling state.

Variables: those of the homogeneous cooling solver (:mod:`kinetic.homogeneous.cooling`) with x kept,

    P(x, v, t) = (n / v0(t)) f(x, c, s),    c = v / v0,    ds = Lambda n v0 dt   (hard rods),

n the mean density of the ring and v0^2 one global scale for the whole ring, so that

    df/ds + l c df/dx = Q1(f, f) + zeta(s) A f,     d ln v0^2 / ds = -zeta_e(s),

with l = 1 / (Lambda n) the mean free path, Q1 the collision integral at unit density and
Lambda = 1 (bilinear: a row of density n(x)/n collides at its own rate), A = -(1/2) d(c .)/dc the
dilation (:mod:`kinetic.kernels.dilation`, each row with its own rough faces) and
mean_x int f dc = 1. ``zeta`` is one number for the ring: the rate that holds the ring's second
moment sum_x int c^2 f dc fixed exactly (streaming conserves it, collisions lower it, the dilation
raises it). ``zeta_e`` = 2 W1 / <c^2>, from the pair-rule dissipation W1 of every row, is the
rate at which the ring's kinetic energy falls; T(t) follows it. In a cluster the local
temperature falls far below the global one, so the local f narrows in c; where the flow carries
energy (u(x) != 0) the local thermal part is smaller than the global <c^2>.

Time stepping (:class:`PhaseCoolingSolver`): Strang splitting of free streaming at speed l c
(:func:`kinetic.kernels.transport.stream_rows`, any CFL) around the local step, by
:class:`kinetic.spatial.splitting.AdaptiveSplitting` (step doubling on the hydrodynamic fields). The
local step is the cooling solver's IMEX ARS(2,2,2) on every row at once (:class:`CoolingRows`:
collisions explicit, the dilation implicit, zeta solved in every stage so that the ring's second
moment is exact), in dyadic sub-steps controlled by its embedded error (max over the rows). The
homogeneous cooling state is a fixed point of both parts, so it is a fixed point of the run.
Only hard rods: the Maxwell model's s does not scale with v0, so its streaming speed would
change with s, and its cooling state has power-law tails that need cmax ~ 40.

Records keep s, t, ln v0^2, the energy and dissipation per particle, the global temperature
T = 2E (the ring's frame has no momentum), Haff's law from the same start, n(x), u(x), T(x), and
what the grid resolves: the narrowest local thermal width in cells of c and the width of the
densest cluster in cells of x (:func:`resolution`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..distribution import admissible_start
from ..grid import VelocityGrid
from ..homogeneous.cooling import DELTA, GAMMA, cooling_state
from ..homogeneous.cooling_run import real_time_of_step
from ..homogeneous.solver import admissible, tail_fraction
from ..kernels.dilation import apply_bands, dilation_bands, solve_bands
from ..operators import CollisionOperator
from ..params import ParameterError, Parameters
from .splitting import AdaptiveSplitting

#: the local thermal width (sqrt of the local scaled temperature over dc) below which a run
#: warns, and below which it stops: the c grid no longer resolves the coldest cluster
WARN_THERMAL_CELLS = 3.0
STOP_THERMAL_CELLS = 1.0
#: the densest cluster's width at half height (cells of x) below which a run warns
WARN_CLUSTER_CELLS = 4.0
#: rows lighter than this fraction of the mean density are not counted for the thermal width
#: (a void's temperature is not a property of any particle)
LIGHT_ROW = 1e-3
#: |ring momentum| / (mass sqrt(<c^2>)) above which it is removed at a record (round-off,
#: amplified by the dilation as exp(zeta s / 2))
MOMENTUM_ROUNDOFF = 1e-12
MAX_LEVEL = 60


@dataclass
class RowsStep:
    f: np.ndarray
    d_log_scale: float
    error: np.ndarray
    log_scale_error: float
    zeta: float


class CoolingRows:
    """df/ds = Q1(f) + zeta A f on every row of f[x, c], one zeta for all rows."""

    def __init__(self, params: Parameters, grid: VelocityGrid):
        if not params.free_cooling:
            raise ParameterError("the scaled cooling equation is for tau = inf")
        self.params = params
        self.grid = grid
        unit = Parameters(r=params.r, tau=math.inf, T_F=1.0, density=1.0, Lambda=1.0,
                          kernel=params.kernel)
        self.collision = CollisionOperator(unit, grid, parallel=True)
        self.c2 = grid.v ** 2 * grid.dv
        self.w4 = 1.0 + grid.v ** 4

    def bands(self, f: np.ndarray) -> np.ndarray:
        return dilation_bands(self.grid.nv, self.grid.vmax, f, self.grid.order)

    def zeta_energy(self, f: np.ndarray, Qf: np.ndarray | None = None) -> float:
        """2 sum_x W1(f_x) / sum_x <c^2>_x: the ring's d ln E / ds, W1 the pair-rule
        dissipation. From Q1(f) when it is given: the operator's own energy loss
        -sum (c^2/2) Q1 dc plus what its unresolved pairs cannot dissipate (the two add up to
        the pair rule's to round-off, :mod:`kinetic.kernels.collision`), in O(nv) per row
        instead of the pair rule's O(nv^2)."""
        if Qf is None:
            W = float(self.collision.dissipation(f).sum())
        else:
            W = float(-0.5 * (Qf @ self.c2).sum() + self.collision.missing_dissipation(f).sum())
        return 2.0 * W / float((f @ self.c2).sum())

    def zeta_shape(self, f: np.ndarray, Qf: np.ndarray, bands: np.ndarray) -> float:
        """The rate that holds the ring's second moment fixed: -(c^2 . Q1 f) / (c^2 . A f)."""
        return float(-(Qf @ self.c2).sum() / (apply_bands(bands, f) @ self.c2).sum())

    def _implicit(self, bands: np.ndarray, theta: float, b: np.ndarray, energy: float,
                  zeta0: float) -> tuple[np.ndarray, float]:
        """Y = b + theta zeta A Y with zeta such that sum c^2 . Y = energy (a fixed point in
        zeta, as the homogeneous solver's)."""
        target = energy - float((b @ self.c2).sum())
        zeta = zeta0
        for _ in range(30):
            Y = solve_bands(bands, theta * zeta, b)
            wY = float((apply_bands(bands, Y) @ self.c2).sum())
            new = target / (theta * wY) if wY != 0 else 0.0
            if abs(new - zeta) <= 1e-15 * max(abs(new), 1e-300):
                zeta = new
                break
            zeta = new
        return solve_bands(bands, theta * zeta, b), zeta

    def step(self, f: np.ndarray, h: float) -> RowsStep:
        """One ARS(2,2,2) step of size h in s on every row (the rows' dilation faces frozen at
        the start of the step), as :meth:`kinetic.homogeneous.cooling.CoolingEquation.step`."""
        bands = self.bands(f)
        energy = float((f @ self.c2).sum())
        Q1 = self.collision(f)
        zeta_1 = self.zeta_shape(f, Q1, bands)
        z1e = self.zeta_energy(f, Q1)
        b2 = f + h * GAMMA * Q1
        Y2, zeta_2 = self._implicit(bands, h * GAMMA, b2, energy, zeta_1)
        Q2 = self.collision(Y2)
        z2e = self.zeta_energy(Y2, Q2) if np.all(Y2 >= 0) else z1e
        AY2 = apply_bands(bands, Y2)
        b3 = f + h * (DELTA * Q1 + (1.0 - DELTA) * Q2) + h * (1.0 - GAMMA) * zeta_2 * AY2
        Y3, zeta_3 = self._implicit(bands, h * GAMMA, b3, energy, zeta_2)
        AY3 = apply_bands(bands, Y3)
        error = h * (1.0 - DELTA) * (Q2 - Q1) + h * (1.0 - GAMMA) * (zeta_2 * AY2 - zeta_3 * AY3)
        d_log_scale = -h * (DELTA * z1e + (1.0 - DELTA) * z2e)
        return RowsStep(Y3, d_log_scale, error, abs(h * (1.0 - DELTA) * (z2e - z1e)), zeta_3)

    def error_norm(self, st: RowsStep) -> float:
        """The largest row's weighted relative L1 error (mass to fourth moment, the cooling
        solver's norm), rows lighter than LIGHT_ROW of the mean counted at that floor; plus
        the scale's error."""
        num = np.abs(st.error) @ self.w4
        den = np.abs(st.f) @ self.w4
        den = np.maximum(den, LIGHT_ROW * float(den.mean()))
        return float(np.max(num / den)) + st.log_scale_error


@dataclass
class CoolingRingState:
    """Everything a run carries: f[x, c], the scaled time s, real time t, ln v0^2, the
    splitting controller's state and the counters (all of it goes into a checkpoint)."""

    f: np.ndarray
    s: float = 0.0
    t: float = 0.0
    log_scale: float = 0.0
    splitting: dict = field(default_factory=dict)
    counts: dict = field(default_factory=lambda: {"local_substeps": 0, "local_rejected": 0,
                                                  "local_error_sum": 0.0,
                                                  "momentum_removed": 0.0})


def resolution(f: np.ndarray, grid: VelocityGrid) -> dict:
    """What the grid resolves: the narrowest local thermal width sqrt(T_x) / dc over the rows
    that hold at least LIGHT_ROW of the mean density (in cells of c), and the width at half
    height of the densest cluster, (n - min n) >= (max n - min n) / 2 around the maximum of
    n (in cells of x, periodic)."""
    c, dc = grid.v, grid.dv
    m0 = f.sum(axis=1) * dc
    m1 = f @ c * dc
    m2 = f @ (c * c) * dc
    heavy = m0 >= LIGHT_ROW * m0.mean()
    T_local = m2[heavy] / m0[heavy] - (m1[heavy] / m0[heavy]) ** 2
    thermal = float(np.sqrt(max(float(T_local.min()), 0.0)) / dc)
    n = m0
    top = int(np.argmax(n))
    half = 0.5 * (n.max() + n.min())
    nx = n.size
    width = 1
    if n.max() > n.min():
        for direction in (1, -1):
            k = 1
            while k < nx and n[(top + direction * k) % nx] >= half:
                k += 1
            width += k - 1
    else:
        width = nx
    return {"thermal_width_cells": thermal, "cluster_width_cells": float(min(width, nx)),
            "max_density": float(n.max() / n.mean())}


class PhaseCoolingSolver:
    """Free cooling of a ring of ``length`` (physical units) in ``nx`` cells, on the scaled
    grid ``vgrid`` in c (module docstring). ``rtol`` bounds the splitting error (the step
    doubling of :class:`kinetic.spatial.splitting.AdaptiveSplitting`) and the local step's error."""

    def __init__(self, params: Parameters, length: float, nx: int, vgrid: VelocityGrid, *,
                 rtol: float = 1e-4):
        if not params.free_cooling:
            raise ParameterError("PhaseCoolingSolver is for tau = inf")
        if params.kernel != "hard-rods":
            raise ParameterError("phase-space free cooling is for hard rods (kernel = "
                                 "\"hard-rods\"): the Maxwell model's scaled time does not "
                                 "follow v0, and its cooling state has power-law tails")
        if not (0 < rtol < 1):
            raise ParameterError(f"rtol = {rtol!r} is invalid; valid range (0, 1)")
        self.params = params
        self.length = float(length)
        self.nx = int(nx)
        self.dx = self.length / self.nx
        self.grid = vgrid
        self.rtol = rtol
        self.mean_free_path = 1.0 / (params.Lambda * params.density)
        self.equation = CoolingRows(params, vgrid)
        self.x = (np.arange(self.nx) + 0.5) * self.dx

    # ------------------------------------------------------------------ initial states
    def cooling_state(self):
        """The discrete HCS on this c grid (the state every row starts from)."""
        return cooling_state(self.params, self.grid, error_estimate=False)

    def initial_state(self, *, temperature: float | None = None, mode: int | None = None,
                      amplitude: float = 0.0, random: float | None = None, seed: int = 0,
                      flow: float | None = None, band: int | None = None,
                      perturbation: np.ndarray | None = None) -> CoolingRingState:
        """The HCS in every cell times a density profile 1 + A sin(2 pi m x / L) or
        1 + eps xi(x) (xi uniform in [-1, 1], zero mean, from ``seed``), plus, with ``flow``,
        a random flow u(x) = flow xi'(x) (in thermal speeds, zero mean, independent of xi) as
        the first-order shift -u df*/dc, or plus a given ``perturbation`` of f[x, c]; the
        ring's temperature is ``temperature`` (default T_F). With ``band`` = M the random
        fields are instead sums of the ring's modes 1..M with normal amplitudes and uniform
        phases, scaled to the rms of the uniform ones (eps / sqrt 3): long waves only, whose
        splitting error is that of the hydrodynamic band (white noise down to the cell scale
        makes the first steps as short as its fastest kinetic modes)."""
        hcs = self.cooling_state()
        if not hcs.converged:
            raise ParameterError(f"the cooling state does not converge on this c grid "
                                 f"({hcs.message}); refine [grid] nv or widen vmax")
        fstar = hcs.f / (hcs.f.sum() * self.grid.dv)
        profile = np.ones(self.nx)
        if mode is not None:
            highest = (self.nx + 1) // 2 - 1
            if isinstance(mode, bool) or int(mode) != mode or not 1 <= mode <= highest:
                raise ParameterError(f"perturbation mode = {mode!r} is invalid; valid: "
                                     f"integer in [1, {highest}] (below nx/2 = "
                                     f"{self.nx / 2:g}: a higher mode aliases on the x grid)")
            profile = profile + amplitude * np.sin(2 * np.pi * int(mode) * self.x / self.length)
        if band is not None and (isinstance(band, bool) or int(band) != band or
                                 not 1 <= band <= self.nx // 2):
            raise ParameterError(f"perturbation band = {band!r} is invalid; valid: integer "
                                 f"in [1, nx/2 = {self.nx // 2}]")
        if random is not None:
            xi = self._random_field(np.random.default_rng(seed), band)
            profile = profile + random * xi
        f = profile[:, None] * fstar[None, :]
        if flow is not None:
            u = flow * self._random_field(np.random.default_rng([seed, 1]), band)
            slope = np.gradient(fstar, self.grid.dv)
            f = f - u[:, None] * slope[None, :]
        if perturbation is not None:
            f = f + perturbation
        if not admissible_start(f, self.grid.order):
            raise ParameterError("the perturbation makes f negative somewhere; reduce its "
                                 "amplitude")
        T0 = self.params.T_F if temperature is None else float(temperature)
        if not (T0 > 0 and math.isfinite(T0)):
            raise ParameterError(f"temperature = {T0!r} is invalid; valid range (0, inf)")
        m2 = float((f @ self.equation.c2).sum() / (f.sum() * self.grid.dv))
        return CoolingRingState(f=f, log_scale=math.log(T0 / m2))

    def _random_field(self, rng: np.random.Generator, band: int | None) -> np.ndarray:
        """Zero-mean noise: uniform in [-1, 1] per cell, or the ring's modes 1..band with
        normal amplitudes and uniform phases at the same rms (1 / sqrt 3)."""
        if band is None:
            xi = rng.uniform(-1.0, 1.0, self.nx)
            return xi - xi.mean()
        m = np.arange(1, int(band) + 1)
        amp = rng.normal(size=m.size)
        phase = rng.uniform(0.0, 2 * np.pi, m.size)
        xi = (amp[None, :] * np.cos(2 * np.pi * m[None, :] * self.x[:, None] / self.length
                                    + phase[None, :])).sum(axis=1)
        return xi / math.sqrt(np.mean(xi * xi) * 3.0)

    # ------------------------------------------------------------------ stepping
    def _controller(self, state: CoolingRingState) -> AdaptiveSplitting:
        counts = state.counts
        rtol = self.rtol
        eq = self.equation

        def local_step(f: np.ndarray, h: float, st: dict):
            lh = st.get("local_h")
            level = 0 if lh is None else max(0, math.ceil(math.log2(h / lh) - 1e-9))
            if level > 0 and st.get("local_grow", 0.0) >= 2.0:
                level -= 1
            pieces = []
            depth, pos = level, 0
            while pos < 2 ** depth:
                hh = math.ldexp(h, -level)
                res = eq.step(f, hh)
                positive = admissible(res.f, self.grid.order)
                err = eq.error_norm(res) if positive else math.inf
                if not err <= rtol:
                    counts["local_rejected"] += 1
                    level += 1 if not math.isfinite(err) else max(
                        1, math.ceil(math.log2(math.sqrt(err / rtol) / 0.9)))
                    if level > MAX_LEVEL:
                        raise FloatingPointError(
                            f"step size underflow at s = {st.get('s', 0.0):g}: the local step "
                            "cannot keep f non-negative within rtol")
                    if level > depth:
                        pos <<= level - depth
                        depth = level
                    continue
                f = res.f
                pieces.append((hh, res.d_log_scale))
                pos += 2 ** (depth - level)
                counts["local_substeps"] += 1
                counts["local_error_sum"] += err
                grow = 2.0 if err == 0 else 0.9 * math.sqrt(rtol / err)
                st["local_grow"] = grow
                if grow >= 2.0 and level > 0 and pos % 2 ** (depth - level + 1) == 0:
                    level -= 1
            st["local_h"] = math.ldexp(h, -level)
            return f, pieces

        def commit(pieces) -> None:
            for h, dlog in pieces:
                state.t += real_time_of_step(self.params, state.log_scale, dlog, h)
                state.log_scale += dlog
                state.s += h

        speed = self.mean_free_path * self.grid.v
        return AdaptiveSplitting(local_step, speed, self.dx, self.grid.dv, rtol,
                                 state=state.splitting,
                                 cfl_step=self.dx / (self.mean_free_path * self.grid.vmax),
                                 exact=self.params.r == 1.0, on_accept=commit)

    def advance(self, state: CoolingRingState, ds: float) -> CoolingRingState:
        """Advance the state by ds in s (in place; returned)."""
        if not ds > 0:
            return state
        s_target = state.s + ds
        ctrl = self._controller(state)
        f = ctrl.advance(np.ascontiguousarray(state.f), ds)
        state.splitting = ctrl.state
        state.s = s_target          # the committed pieces sum to ds up to round-off
        state.f = self._remove_momentum(f, state)
        return state

    def _remove_momentum(self, f: np.ndarray, state: CoolingRingState) -> np.ndarray:
        """The ring's frame has no momentum; round-off in it grows as exp(zeta s / 2). Above
        MOMENTUM_ROUNDOFF it is removed by the infinitesimal shift f + m1 df/dc of every row
        (the cooling solver's recentring)."""
        c, dc = self.grid.v, self.grid.dv
        mass = float(f.sum()) * dc
        m1 = float((f @ c).sum()) * dc / mass
        m2 = float((f @ (c * c)).sum()) * dc / mass
        if abs(m1) <= MOMENTUM_ROUNDOFF * math.sqrt(m2):
            return f
        df = np.empty_like(f)
        df[:, 1:-1] = f[:, 2:] - f[:, :-2]
        df[:, 0] = f[:, 1]
        df[:, -1] = -f[:, -2]
        state.counts["momentum_removed"] += abs(m1)
        return f + m1 * df / (2.0 * dc)

    # ------------------------------------------------------------------ records
    def record(self, state: CoolingRingState) -> dict:
        """The physical fields and the ring's numbers at this state."""
        p = self.params
        f, c, dc = state.f, self.grid.v, self.grid.dv
        v0sq = math.exp(state.log_scale)
        v0 = math.sqrt(v0sq)
        m0 = f.sum(axis=1) * dc
        m1 = f @ c * dc
        m2 = f @ (c * c) * dc
        mean_c2 = float(m2.sum() / m0.sum())
        energy = 0.5 * v0sq * mean_c2
        zeta_e = self.equation.zeta_energy(f)
        u = m1 / m0
        thermal = m2 / m0 - u * u
        return {"s": state.s, "t": state.t, "log_scale": state.log_scale,
                "energy": energy, "temperature": 2.0 * energy,
                "thermal_temperature": float(v0sq * (m0 * thermal).sum() / m0.sum()),
                "dissipation": zeta_e * energy * p.Lambda * p.density * v0,
                "cooling_rate": zeta_e,
                "mass": float(m0.sum() * self.dx), "momentum": float(m1.sum() * self.dx * v0),
                "density": p.density * m0, "velocity": v0 * u, "local_temperature":
                v0sq * thermal, "tail_fraction": float(tail_fraction(f, self.grid).max()),
                **resolution(f, self.grid)}


def haff_temperature(T0: float, cooling_rate: float, params: Parameters,
                     t: np.ndarray) -> np.ndarray:
    """Haff's law of the HCS from T0 at t = 0: T0 / (1 + zeta* Lambda n sqrt(T0) t / 2)^2,
    with zeta* the cooling state's rate (dT/dt = -zeta* Lambda n T^{3/2})."""
    return T0 / (1.0 + 0.5 * cooling_rate * params.Lambda * params.density
                 * math.sqrt(T0) * np.asarray(t)) ** 2
