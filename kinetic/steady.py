"""Direct steady-state solve of the homogeneous equation.

Solves the stationary discrete equations F(P) = L P + Q(P) = 0 with the mass fixed,
sum_k P_k dv = n, by Newton's method with the exact dense Jacobian J = L + dQ/dP (Q is
bilinear, so dQ/dP is exact and cheap). Sum_k F_k = 0 identically (mass conservation), so one
equation -- that of the peak cell -- is replaced by the mass constraint, which removes the
singular direction. A backtracking line search on ||F|| guards the first iterations. If Newton
fails, the solver falls back to time stepping (:class:`HomogeneousSolver`) and says so.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .grid import VelocityGrid
from .homogeneous import HomogeneousFPB, HomogeneousSolver
from .moments import moments
from .params import ParameterError, Parameters


@dataclass
class SteadyStateResult:
    """A homogeneous steady state and its diagnostics.

    ``energy_balance_residual`` is [(T_F - T)/tau - W] / W with T (granular temperature) and
    W (pair-rule dissipation per particle) computed independently from P.
    """

    params: Parameters
    grid: VelocityGrid
    P: np.ndarray
    converged: bool
    residual: float
    iterations: int
    method: str
    wall_s: float
    temperature: float = float("nan")
    kurtosis: float = float("nan")
    density: float = float("nan")
    momentum: float = float("nan")
    dissipation: float = float("nan")
    missing_dissipation: float = float("nan")
    energy_balance_residual: float = float("nan")
    leakage: float = float("nan")
    message: str = ""
    history: list = field(default_factory=list)

    @property
    def v(self) -> np.ndarray:
        return self.grid.v

    def summary(self) -> dict:
        """The scalar results (the CLI's JSON)."""
        return {
            "temperature": self.temperature, "kurtosis": self.kurtosis,
            "density": self.density, "momentum": self.momentum,
            "dissipation": self.dissipation,
            "missing_dissipation": self.missing_dissipation,
            "energy_balance_residual": self.energy_balance_residual,
            "converged": self.converged, "residual": self.residual,
            "iterations": self.iterations, "method": self.method,
            "nv": self.grid.nv, "vmax": self.grid.vmax, "dv": self.grid.dv,
            "leakage": self.leakage, "wall_s": self.wall_s, "message": self.message,
            **{k: v for k, v in self.params.to_dict().items()},
        }


def _fill(result: SteadyStateResult, eq: HomogeneousFPB) -> SteadyStateResult:
    P, v = result.P, eq.grid.v
    m = moments(P, v)
    W = eq.collision.dissipation(P) / m.density
    result.temperature = m.temperature
    result.kurtosis = m.kurtosis
    result.density = m.density
    result.momentum = m.density * m.velocity
    result.dissipation = W
    result.missing_dissipation = eq.collision.missing_dissipation(P) / m.density
    p = eq.params
    result.energy_balance_residual = ((p.T_F - m.temperature) / p.tau - W) / W if W > 0 \
        else float("nan")
    result.leakage = eq.grid.leakage(P)
    return result


def newton_steady_state(eq: HomogeneousFPB, P0: np.ndarray, tol: float = 1e-10,
                        max_iter: int = 40) -> tuple[np.ndarray, bool, float, int, list]:
    """Newton iteration for F(P) = 0 at fixed mass. Returns (P, converged, residual, its,
    residual history)."""
    grid = eq.grid
    n = float(P0.sum() * grid.dv)
    L = eq.bath.dense()
    P = np.array(P0, dtype=np.float64)
    F = eq.rate(P)
    res = eq.residual(P, F)
    history = [res]
    it = 0
    while res > tol and it < max_iter:
        it += 1
        J = L + eq.collision.jacobian(P)
        m0 = int(np.argmax(P))
        rhs = -F
        J[m0, :] = grid.dv
        rhs[m0] = n - P.sum() * grid.dv
        try:
            delta = np.linalg.solve(J, rhs)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(delta)):
            break
        norm0 = np.linalg.norm(F)
        alpha = 1.0
        while True:
            P_try = P + alpha * delta
            F_try = eq.rate(P_try)
            if np.linalg.norm(F_try) < norm0 or alpha < 1e-3:
                break
            alpha *= 0.5
        P, F = P_try, F_try
        res = eq.residual(P, F)
        history.append(res)
        if not math.isfinite(res):
            break
    converged = bool(res <= tol and np.min(P) >= -1e-12 * np.max(P))
    return P, converged, res, it, history


def steady_state(params: Parameters, grid: VelocityGrid | None = None, *,
                 tol: float = 1e-10, initial: np.ndarray | None = None,
                 max_iter: int = 40, fallback: bool = True) -> SteadyStateResult:
    """Steady state of dP/dt = (1/tau) d(vP)/dv + (T_F/tau) d2P/dv2 + Q(P, P) at density n.

    Newton from a Gaussian at the expected granular temperature (or ``initial``) to a relative
    residual ``tol`` (see :meth:`HomogeneousFPB.residual`); if it fails, time stepping to the same
    residual, then Newton again from there, with a warning.
    """
    if params.free_cooling:
        raise ParameterError("tau = inf has no steady state (free cooling); use `kinetic run`")
    wall0 = time.perf_counter()
    grid = grid if grid is not None else VelocityGrid.for_parameters(params)
    eq = HomogeneousFPB(params, grid)
    if initial is None:
        P0 = grid.gaussian(params.density, params.expected_temperature())
    else:
        P0 = np.asarray(initial, dtype=np.float64)
        P0 = P0 * params.density / (P0.sum() * grid.dv)
    P, ok, res, its, hist = newton_steady_state(eq, P0, tol, max_iter)
    method, message = "newton", ""
    if not ok and fallback:
        message = (f"Newton failed (residual {res:.3g} after {its} iterations); "
                   "fell back to time stepping")
        warnings.warn(message, RuntimeWarning, stacklevel=2)
        solver = HomogeneousSolver(params, grid)
        P1, t, res1 = solver.run_to_steady_state(P0, tol=max(tol, 1e-9))
        P, ok, res, its2, hist2 = newton_steady_state(eq, P1, tol, max_iter)
        hist += hist2
        its += its2
        method = "time-stepping+newton"
        message += f" to t = {t:.4g} (residual {res1:.3g})"
        if not ok:
            P, res = P1, res1
            ok = res1 <= tol
            method = "time-stepping"
    result = SteadyStateResult(params, grid, P, ok, res, its, method,
                               time.perf_counter() - wall0, message=message, history=hist)
    return _fill(result, eq)
