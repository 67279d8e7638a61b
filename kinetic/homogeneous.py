"""Spatially homogeneous Fokker-Planck-Boltzmann equation, in time.

    dP/dt = L P + N(P),   L P = (1/tau) d(vP)/dv + (T_F/tau) d2P/dv2   (linear, stiff: implicit)
                          N(P) = Q(P, P)                                (bilinear: explicit)

Time integration: second-order exponential Runge-Kutta (ETD-RK2, Cox & Matthews 2002),

    A       = e^{hL} P_n + h phi1(hL) N(P_n)
    P_{n+1} = A + h phi2(hL) [N(A) - N(P_n)],

with e^{hL}, phi1, phi2 of the discrete bath matrix computed exactly (one augmented matrix
exponential per step size). The linear part is integrated exactly, so tau down to 1e-4 imposes
no step limit; every steady state of the discrete equations is a fixed point of the step, so the
long-time limit is the discrete steady state itself (not an O(h^2) neighbour, as with operator
splitting). The step size follows the collision frequency (h nu_max <= cfl); a step that would
make P negative anywhere is rejected and retried with h/2, so P stays non-negative.

Free cooling (tau = inf): L = 0 and the scheme is Heun's method (SSP-RK2) with h = cfl/nu_max
re-evaluated every step. As T -> 0 the grid is rescaled: whenever T has dropped by 4 the velocity
range is halved, the state is remapped with a mass-, momentum- and energy-exact two-point rule
(:func:`remap_to_grid`), so the number of cells per thermal speed stays within a factor of 2.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .grid import VelocityGrid
from .moments import moments
from .operators import BathOperator, CollisionOperator
from .params import ParameterError, Parameters

SERIES_KEYS = ("t", "density", "velocity", "temperature", "kurtosis", "dissipation",
               "energy_rate", "energy_balance_residual", "leakage")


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
    """Remap cell masses from ``grid`` to ``new_grid`` conserving mass, momentum and energy.

    Each cell mass is put on the two new cells around its (slightly contracted) velocity
    ``u + lam (v_k - u)`` with linear weights; lam <= 1 is found by bisection so that the
    second moment is exact (linear weights alone add the sub-cell variance). Mass beyond the
    new grid goes to its edge cells (it is the reported leakage).
    """
    m = P * grid.dv
    n = m.sum()
    u = (m * grid.v).sum() / n
    target = (m * grid.v ** 2).sum()
    v0 = new_grid.v[0]
    dv = new_grid.dv
    nv = new_grid.nv

    def place(lam: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = (u + lam * (grid.v - u) - v0) / dv
        x = np.clip(x, 0.0, nv - 1.0)
        k = np.minimum(np.floor(x).astype(np.int64), nv - 2)
        s = x - k
        return k, s, x

    def second_moment(lam: float) -> float:
        k, s, _ = place(lam)
        vk = new_grid.v[k]
        return float((m * ((1 - s) * vk ** 2 + s * (vk + dv) ** 2)).sum())

    lo, hi = 0.5, 1.0
    if second_moment(hi) > target:
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if second_moment(mid) > target:
                hi = mid
            else:
                lo = mid
            if hi - lo < 1e-16:
                break
    lam = 0.5 * (lo + hi)
    k, s, _ = place(lam)
    out = np.zeros(nv)
    np.add.at(out, k, (1 - s) * m)
    np.add.at(out, k + 1, s * m)
    return out / dv


@dataclass
class TimeSeriesResult:
    """Outcome of a time-dependent run: final state, moment time series, snapshots."""

    params: Parameters
    grid: VelocityGrid
    t: float
    P: np.ndarray
    series: dict[str, np.ndarray]
    snapshots: np.ndarray
    snapshot_vmax: np.ndarray
    steps: int = 0
    rejected_steps: int = 0
    rescalings: int = 0
    dt: float = float("nan")
    wall_s: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def v(self) -> np.ndarray:
        return self.grid.v

    def summary(self) -> dict[str, float]:
        last = {k: float(vals[-1]) for k, vals in self.series.items()}
        last.update(steps=self.steps, rejected_steps=self.rejected_steps,
                    rescalings=self.rescalings, wall_s=self.wall_s)
        return last


class HomogeneousSolver:
    """Time-dependent solver of the homogeneous equation (ETD-RK2, see the module docstring).

    Parameters
    ----------
    params : physical parameters; ``tau = inf`` runs free cooling with grid rescaling.
    grid : velocity grid (default :meth:`VelocityGrid.for_parameters`).
    dt : largest step; default ``cfl / nu_max`` of the initial state.
    cfl : h * nu_max bound for the automatic step.
    """

    def __init__(self, params: Parameters, grid: VelocityGrid | None = None,
                 dt: float | None = None, cfl: float = 0.5, parallel: bool = False):
        if dt is not None and not (dt > 0 and math.isfinite(dt)):
            raise ParameterError(f"dt = {dt!r} is invalid; valid range (0, inf)")
        if not (0 < cfl <= 1):
            raise ParameterError(f"cfl = {cfl!r} is invalid; valid range (0, 1]")
        self.params = params
        self.grid = grid if grid is not None else VelocityGrid.for_parameters(params)
        self.dt_max = dt
        self.cfl = cfl
        self.parallel = parallel
        self._set_grid(self.grid)

    def _set_grid(self, grid: VelocityGrid) -> None:
        self.grid = grid
        self.equation = HomogeneousFPB(self.params, grid, parallel=self.parallel)
        self._L = None if self.params.free_cooling else self.equation.bath.dense()
        self._phi_cache: dict[float, tuple[np.ndarray, ...]] = {}

    def initial_state(self, temperature: float | None = None) -> np.ndarray:
        """Gaussian at ``temperature`` (default: the expected granular temperature)."""
        T0 = self.params.expected_temperature() if temperature is None else temperature
        return self.grid.gaussian(self.params.density, T0)

    def _phis(self, h: float) -> tuple[np.ndarray, ...]:
        key = float(h)
        if key not in self._phi_cache:
            if len(self._phi_cache) > 4:
                self._phi_cache.pop(next(iter(self._phi_cache)))
            self._phi_cache[key] = phi_matrices(self._L, key)
        return self._phi_cache[key]

    def step(self, P: np.ndarray, h: float) -> np.ndarray:
        """One ETD-RK2 step of size h (Heun's method when there is no bath), for one row
        P[k] or a batch of independent rows P[row, k] (the local step of the phase-space
        solver)."""
        Q = self.equation.collision
        N0 = Q(P)
        if self._L is None:
            A = P + h * N0
            return A + 0.5 * h * (Q(A) - N0)
        E, phi1, phi2 = self._phis(h)
        if P.ndim == 1:
            A = E @ P + h * (phi1 @ N0)
            return A + h * (phi2 @ (Q(A) - N0))
        A = P @ E.T + h * (N0 @ phi1.T)
        return A + h * ((Q(A) - N0) @ phi2.T)

    def stable_dt(self, P: np.ndarray) -> float:
        """cfl / max collision frequency over all rows (capped by the user's dt)."""
        if self.params.r == 1.0:   # Q vanishes identically in 1D: no collisional limit
            nu = 0.0
        else:
            nu = self.equation.collision.max_frequency(P)
        h = self.cfl / nu if nu > 0 else math.inf
        if self.dt_max is not None:
            h = min(h, self.dt_max)
        if not math.isfinite(h):
            h = self.params.tau if not self.params.free_cooling else 1.0
        return h

    def run(self, t_end: float, P0: np.ndarray | None = None, *, t0: float = 0.0,
            interval: float | None = None, progress: bool | None = None,
            on_output: Callable[[TimeSeriesResult], None] | None = None,
            initial_series: dict[str, list] | None = None,
            initial_snapshots: tuple[list, list] | None = None,
            dt_start: float | None = None,
            grid_temperature: float | None = None,
            initial_counts: tuple[int, int, int] = (0, 0, 0)) -> TimeSeriesResult:
        """Integrate from t0 to t_end, recording diagnostics every ``interval``.

        ``on_output`` is called with the partial result at every output time (checkpoints).
        A resumed run passes the stored records (``initial_series``, ``initial_snapshots``),
        the step size (``dt_start``) and, for free cooling, the rescaling reference
        temperature (``grid_temperature``), and then continues exactly as the uninterrupted
        run would have.
        """
        if not (t_end > t0):
            raise ParameterError(f"t_end = {t_end!r} must exceed the start time {t0:g}")
        wall0 = time.perf_counter()
        P = self.initial_state() if P0 is None else np.array(P0, dtype=np.float64)
        if P.shape != (self.grid.nv,):
            raise ParameterError(f"initial state has shape {P.shape}, grid needs ({self.grid.nv},)")
        if np.any(P < 0) or not np.all(np.isfinite(P)):
            raise ParameterError("initial state must be finite and non-negative")
        if interval is None:
            interval = (t_end - t0) / 100.0
        if not (interval > 0):
            raise ParameterError(f"interval = {interval!r} is invalid; valid range (0, inf)")
        series = {k: list(initial_series[k]) for k in SERIES_KEYS} if initial_series else \
            {k: [] for k in SERIES_KEYS}
        snaps = list(initial_snapshots[0]) if initial_snapshots else []
        snap_vmax = list(initial_snapshots[1]) if initial_snapshots else []
        T_grid = moments(P, self.grid.v).temperature if grid_temperature is None \
            else grid_temperature
        counters = dict(zip(("steps", "rejected", "rescalings"), initial_counts, strict=True))

        def record(t: float) -> None:
            d = self.equation.diagnostics(P)
            series["t"].append(t)
            for k in SERIES_KEYS[1:]:
                series[k].append(d[k])
            snaps.append(P.copy())
            snap_vmax.append(self.grid.vmax)

        def result(t: float, h: float) -> TimeSeriesResult:
            return TimeSeriesResult(
                self.params, self.grid, t, P.copy(),
                {k: np.asarray(vals, dtype=np.float64) for k, vals in series.items()},
                _stack(snaps), np.asarray(snap_vmax), counters["steps"],
                counters["rejected"], counters["rescalings"], h,
                time.perf_counter() - wall0, {"grid_temperature": T_grid})

        if not series["t"]:
            record(t0)
        show = sys.stderr.isatty() if progress is None else progress
        bar = _Progress(t0, t_end, show)
        t = t0
        h = self.stable_dt(P) if dt_start is None else dt_start
        # output times are the multiples of ``interval`` (and t_end), also after a resume
        k_out = math.floor(t / interval * (1 + 1e-12)) + 1
        next_out = min(k_out * interval, t_end)
        while t < t_end - 1e-14 * max(1.0, abs(t_end)):
            if self._L is None:
                h = self.stable_dt(P)
            # equal steps that land on the next output time: one cached exponential per run
            remaining = next_out - t
            h_try = remaining / math.ceil(remaining / h * (1 - 1e-12))
            h_try = float(f"{h_try:.12g}")
            while True:
                P_new = self.step(P, h_try)
                if np.all(P_new >= 0.0) and np.all(np.isfinite(P_new)):
                    break
                counters["rejected"] += 1
                h_try *= 0.5
                h = min(h, h_try)
                if h_try < 1e-14 * max(1.0, t):
                    raise FloatingPointError(f"step size underflow at t = {t:g}")
            P = P_new
            t = next_out if abs(next_out - (t + h_try)) <= 1e-9 * h_try else t + h_try
            counters["steps"] += 1
            bar.update(t)
            if self._L is None and self.equation.diagnostics(P)["temperature"] < T_grid / 4:
                new_grid = VelocityGrid(self.grid.nv, self.grid.vmax / 2)
                P = remap_to_grid(P, self.grid, new_grid)
                self._set_grid(new_grid)
                T_grid /= 4
                counters["rescalings"] += 1
            if t == next_out:
                record(t)
                if on_output is not None:
                    on_output(result(t, h))
                k_out += 1
                next_out = min(k_out * interval, t_end)
        bar.close()
        return result(t, h)

    def run_to_steady_state(self, P0: np.ndarray | None = None, tol: float = 1e-10,
                            t_max: float | None = None) -> tuple[np.ndarray, float, float]:
        """Step until the relative residual is below ``tol`` (or t_max). Returns (P, t, res)."""
        if self.params.free_cooling:
            raise ParameterError("tau = inf has no steady state (free cooling)")
        P = self.initial_state() if P0 is None else np.array(P0, dtype=np.float64)
        h = self.stable_dt(P)
        if t_max is None:
            t_max = 1e4 * max(self.params.tau, 1.0 / (self.params.Lambda * self.params.density))
        t = 0.0
        res = self.equation.residual(P)
        k = 0
        while res > tol and t < t_max:
            P_new = self.step(P, h)
            if not np.all(P_new >= 0):
                h *= 0.5
                continue
            P = P_new
            t += h
            k += 1
            if k % 20 == 0:       # the residual costs about one collision evaluation
                res = self.equation.residual(P)
        return P, t, self.equation.residual(P)


def _stack(snaps: list) -> np.ndarray:
    return np.stack(snaps) if snaps else np.zeros((0, 0))


class _Progress:
    """Minimal progress bar over simulated time (tqdm when shown)."""

    def __init__(self, t0: float, t_end: float, show: bool):
        self.t0 = t0
        self.bar = None
        if show:
            from tqdm import tqdm
            self.bar = tqdm(total=t_end - t0, unit="t", file=sys.stderr,
                            bar_format="{l_bar}{bar}| {n:.3g}/{total:.3g} [{elapsed}<{remaining}]")

    def update(self, t: float) -> None:
        if self.bar is not None:
            self.bar.n = t - self.t0
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
