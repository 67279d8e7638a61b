"""Direct steady-state solve of the homogeneous equation, with its error estimate.

Solves the stationary discrete equations F(P) = L P + Q(P) = 0 with the mass fixed,
sum_k P_k dv = n, by Newton's method with the exact dense Jacobian J = L + dQ/dP (Q is
bilinear, so dQ/dP is exact and cheap). Sum_k F_k = 0 identically (mass conservation), so one
equation -- that of the peak cell -- is replaced by the mass constraint, which removes the
singular direction. A backtracking line search on ||F|| guards the iterations and never accepts
a step that does not lower it. If Newton fails, the solver falls back to time stepping
(:class:`HomogeneousSolver`, with its own bounds) and says so.

Error estimate: the same solve on the grid of half the cells (same range) gives
``temperature_error`` and ``kurtosis_error``, absolute estimates of the grid error of the
default or given grid: the difference between the two grids (3 times the Richardson estimate
at the scheme's order 2, and still an upper bound where the convergence is not yet asymptotic;
see :func:`_estimate_errors`); the share of the fourth moment in the outer tenth of the range
adds a truncation estimate; Newton's residual is far below both. With
a target (``target``, the CLI's ``--tol``) the grid is refined (nv doubled) until both relative
errors are below it, or the cost bound says it cannot be done (``converged`` is then false).
"""
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..distribution import NEGATIVE_MASS_TOL, negative_mass
from ..grid import (  # noqa: F401 (memory and refinement: public here too)
    MAX_NV,
    VelocityGrid,
    available_memory,
    check_memory,
    memory_needed,
    refinement,
)
from ..moments import moments
from ..params import ParameterError, Parameters
from .newton import newton
from .solver import HomogeneousFPB, HomogeneousSolver, tail_fraction

#: relative round-off of the granular temperature of a steady state (see SteadyStateResult)
ROUNDOFF_T = 1e-13


@dataclass
class SteadyStateResult:
    """A homogeneous steady state and its diagnostics.

    ``energy_balance_residual`` is [(T_F - T)/tau - W] / W with T (granular temperature) and
    W (pair-rule dissipation per particle) computed independently from P.
    ``energy_balance_roundoff`` is the round-off floor of that residual, ROUNDOFF_T T_F/(tau W):
    T carries a relative round-off of about 6e-14 (measured: the residual is 0.22 at
    tau = 1e-12 and 220 at tau = 1e-15, for r = 0.7, with W = 0.29), which the balance divides
    by tau W. A residual below its floor says that the balance holds to round-off.
    ``temperature_error`` and ``kurtosis_error`` are absolute estimates of the error of the
    reported values against the converged (continuum) solution (module docstring).
    ``negative_mass``: the share of the mass in negative values (:func:`kinetic.distribution.
    negative_mass`; 0 at order 2, whose states are non-negative).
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
    negative_mass: float = 0.0
    energy_balance_residual: float = float("nan")
    energy_balance_roundoff: float = float("nan")
    leakage: float = float("nan")
    tail_fraction: float = float("nan")
    temperature_error: float = float("nan")
    kurtosis_error: float = float("nan")
    error_target: float = float("nan")
    extrapolated: bool = False
    temperature_grid: float = float("nan")      # the grid's own values (extrapolated: the
    kurtosis_grid: float = float("nan")         # finest grid's)
    message: str = ""
    history: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    @property
    def v(self) -> np.ndarray:
        return self.grid.v

    def summary(self) -> dict:
        """The scalar results (the CLI's JSON)."""
        return {
            "temperature": self.temperature, "temperature_error": self.temperature_error,
            "kurtosis": self.kurtosis, "kurtosis_error": self.kurtosis_error,
            "density": self.density, "momentum": self.momentum,
            "dissipation": self.dissipation,
            "missing_dissipation": self.missing_dissipation,
            "negative_mass": self.negative_mass,
            "energy_balance_residual": self.energy_balance_residual,
            "energy_balance_roundoff": self.energy_balance_roundoff,
            "converged": self.converged, "residual": self.residual,
            "iterations": self.iterations, "method": self.method,
            "nv": self.grid.nv, "vmax": self.grid.vmax, "dv": self.grid.dv,
            "leakage": self.leakage, "tail_fraction": self.tail_fraction,
            "error_target": self.error_target, "extrapolated": self.extrapolated,
            "temperature_grid": self.temperature_grid, "kurtosis_grid": self.kurtosis_grid,
            "wall_s": self.wall_s,
            "message": self.message, "warnings": list(self.warnings),
            **{k: v for k, v in self.params.to_dict().items()},
        }


def _fill(result: SteadyStateResult, eq: HomogeneousFPB) -> SteadyStateResult:
    P, v = result.P, eq.grid.v
    m = moments(P, v)
    W = eq.collision.dissipation(P) / m.density
    result.temperature = result.temperature_grid = m.temperature
    result.kurtosis = result.kurtosis_grid = m.kurtosis
    result.density = m.density
    result.momentum = m.density * m.velocity
    result.dissipation = W
    result.missing_dissipation = eq.collision.missing_dissipation(P) / m.density
    result.negative_mass = negative_mass(P)
    p = eq.params
    result.energy_balance_residual = ((p.T_F - m.temperature) / p.tau - W) / W if W > 0 \
        else float("nan")
    result.energy_balance_roundoff = ROUNDOFF_T * p.T_F / (p.tau * W) if W > 0 \
        else float("nan")
    result.leakage = eq.grid.leakage(P)
    result.tail_fraction = float(tail_fraction(P, eq.grid).max())
    return result


def newton_steady_state(eq: HomogeneousFPB, P0: np.ndarray, tol: float = 1e-10,
                        max_iter: int = 40) -> tuple[np.ndarray, bool, float, int, list, str]:
    """Newton iteration for F(P) = 0 at fixed mass (:func:`kinetic.homogeneous.newton.newton`; the
    peak cell's equation, implied by the others, is replaced by the mass). Returns (P, converged,
    residual, its, residual history, message)."""
    dv = eq.grid.dv
    n = float(P0.sum() * dv)
    L = eq.bath.dense()

    def constrain(J: np.ndarray, rhs: np.ndarray, P: np.ndarray) -> None:
        m0 = int(np.argmax(P))
        J[m0, :] = dv
        rhs[m0] = n - P.sum() * dv

    return newton(P0, eq.rate, lambda P: L + eq.collision.jacobian(P), eq.residual,
                  constrain, tol, max_iter, eq.grid.order)


def unresolved_tail_message(share: float, grid: VelocityGrid) -> str:
    """Why an order-4 state with too much negative mass is refused."""
    return (f"order 4: the state on nv = {grid.nv} cells of [-{grid.vmax:.4g}, {grid.vmax:.4g}] "
            f"has a negative mass of {share:.2g} of its mass (at most {NEGATIVE_MASS_TOL:g} is "
            "accepted): its far tail falls too steeply for the cells; use more cells, a shorter "
            "range (vmax) or order 2")


def _solve(params: Parameters, grid: VelocityGrid, tol: float, initial: np.ndarray | None,
           max_iter: int, fallback: bool) -> SteadyStateResult:
    wall0 = time.perf_counter()
    eq = HomogeneousFPB(params, grid)
    if initial is None:
        P0 = grid.gaussian(params.density, params.expected_temperature())
    else:
        P0 = np.asarray(initial, dtype=np.float64)
        P0 = P0 * params.density / (P0.sum() * grid.dv)
    P, ok, res, its, hist, why = newton_steady_state(eq, P0, tol, max_iter)
    method, message = "newton", ""
    if not ok and grid.order == 4 and res <= tol:
        # the discrete steady state itself is not a distribution: time stepping cannot help
        message = unresolved_tail_message(negative_mass(P), grid)
    elif not ok and fallback:
        message = f"Newton failed ({why}); fell back to time stepping"
        warnings.warn(message, RuntimeWarning, stacklevel=3)
        solver = HomogeneousSolver(params, grid)
        P1, t, res1, stop = solver.run_to_steady_state(P0, tol=max(tol, 1e-9))
        P, ok, res, its2, hist2, why2 = newton_steady_state(eq, P1, tol, max_iter)
        hist += hist2
        its += its2
        method = "time-stepping+newton"
        message += f": {stop}"
        if not ok:
            P, res = P1, res1
            ok = res1 <= tol
            method = "time-stepping"
            message += f"; Newton from there: {why2}"
    elif not ok:
        message = f"Newton failed: {why}"
    result = SteadyStateResult(params, grid, P, ok, res, its, method,
                               time.perf_counter() - wall0, message=message, history=hist)
    _fill(result, eq)
    if not (result.temperature > 0 and math.isfinite(result.kurtosis)):
        result.converged = False
        result.message = (f"the grid does not resolve the state: T = {result.temperature:.3g} "
                          f"on cells of dv = {grid.dv:.3g} (expected T about "
                          f"{params.expected_temperature():.3g}); use a smaller vmax" +
                          (f" ({result.message})" if result.message else ""))
    return result


def steady_state(params: Parameters, grid: VelocityGrid | None = None, *,
                 tol: float = 1e-10, initial: np.ndarray | None = None,
                 max_iter: int = 40, fallback: bool = True, error_estimate: bool = True,
                 target: float | None = None, nv_max: int = 4096,
                 tail_tol: float = 1e-6, extrapolate: bool = False,
                 order: int = 2) -> SteadyStateResult:
    """Steady state of dP/dt = (1/tau) d(vP)/dv + (T_F/tau) d2P/dv2 + Q(P, P) at density n.

    Newton from a Gaussian at the expected granular temperature (or ``initial``) to a relative
    residual ``tol`` (see :meth:`HomogeneousFPB.residual`); if it fails, time stepping to the
    same residual, then Newton again from there, with a warning.

    ``error_estimate``: Richardson estimates of the grid error (module docstring).
    ``target``: refine (double nv) until the relative errors of T and the kurtosis are below
    it, within ``nv_max`` and the machine's memory. With the default grid, a range whose outer
    tenth holds more than ``tail_tol`` of the fourth moment is extended first (x1.5).
    ``extrapolate``: T and the kurtosis extrapolated in dv from the solves on nv, nv/2, nv/4
    (the fit X* + a dv^2 + b dv^3, :mod:`kinetic.homogeneous.extrapolation`), their errors the
    change of that fit one rung coarser (nv/8) plus the truncation; ``P`` and the energy
    balance are the finest grid's, ``temperature_grid`` and ``kurtosis_grid`` its own values.
    ``order``: of the default grid (2 or 4, :class:`kinetic.grid.VelocityGrid`; a given grid
    has its own). Order 4 is not extrapolated (the fit models order 2's error).
    """
    if params.free_cooling:
        raise ParameterError("tau = inf has no steady state; solve the cooling state "
                             "(kinetic.homogeneous.cooling.cooling_state) or run free cooling")
    if extrapolate and params.kernel == "maxwell":
        raise ParameterError("extrapolation is for hard rods (the Maxwell kernel's "
                             "unresolved-pair error is of order dv^3, outside its model)")
    if target is not None and not (0 < target < 1):
        raise ParameterError(f"target = {target!r} is invalid; valid range (0, 1)")
    if extrapolate and (grid.order if grid is not None else order) == 4:
        raise ParameterError("extrapolation models the order-2 error (dv^2 and dv^3 terms); "
                             "an order-4 grid is not extrapolated")
    wall0 = time.perf_counter()
    default_grid = grid is None
    grid = grid if grid is not None else VelocityGrid.for_parameters(params, order=order)
    check_memory(grid.nv)
    if extrapolate:
        from .extrapolation import ladder

        ladder(grid)                                # refuses a grid too coarse, up front
        error_estimate = True
    notes: list[str] = []
    refined: list[str] = []
    while True:
        result = _solve(params, grid, tol, initial, max_iter, fallback)
        if result.tail_fraction <= tail_tol or not default_grid or not result.converged:
            break
        wider = grid.with_cells(2 * math.ceil(0.75 * grid.nv), 1.5 * grid.vmax * (
            2 * math.ceil(0.75 * grid.nv)) / (1.5 * grid.nv))
        if wider.nv > nv_max:
            break
        notes.append(f"range extended from vmax = {grid.vmax:.4g} to {wider.vmax:.4g}: "
                     f"{result.tail_fraction:.2g} of the fourth moment was in its outer tenth")
        grid = wider
        initial = None
    while error_estimate:
        if extrapolate:
            _extrapolate(result, params, tol, max_iter, fallback)
        else:
            _estimate_errors(result, params, tol, max_iter, fallback)
        if target is None:
            break
        result.error_target = target
        if not result.converged:
            break
        rel = max(result.temperature_error / result.temperature,
                  result.kurtosis_error / result.kurtosis)
        if rel <= target:
            break
        finer, why = refinement(grid, rel, target, nv_max)
        if finer is None:
            result.converged, result.message = False, why
            break
        refined.append(why)
        grid = finer
        result = _solve(params, grid, tol, None, max_iter, fallback)
    if result.tail_fraction > tail_tol:
        notes.append(f"{result.tail_fraction:.2g} of the fourth moment lies in the outer tenth "
                     f"of the range (vmax = {grid.vmax:.4g}); increase vmax")
    result.warnings = notes + result.warnings
    if refined:
        result.message = "; ".join(refined + ([result.message] if result.message else []))
    result.wall_s = time.perf_counter() - wall0
    return result


def _estimate_errors(result: SteadyStateResult, params: Parameters, tol: float,
                     max_iter: int, fallback: bool) -> None:
    """|X(nv) - X(nv/2)| plus the truncation estimate (the outer tenth's share of the fourth
    moment, relative). For second-order convergence the difference is 3 times the Richardson
    estimate of the error; it stays an upper bound on grids that are not yet in the
    asymptotic regime, where two error terms of different order compete (measured: T at
    r = 0.2, tau = 100 on nv = 128, 256, 512, ... changes by 4.9e-6, 3.8e-6, 1.1e-6, 2.9e-7;
    the Richardson estimate at nv = 256 was 3.3 times too small)."""
    grid = result.grid
    if grid.nv < 32:
        return
    coarse = _solve(params, grid.with_cells(grid.nv // 2), tol, None, max_iter,
                    fallback)
    if not coarse.converged:
        result.warnings.append("the coarse-grid solve of the error estimate did not converge")
        return
    trunc = result.tail_fraction
    result.temperature_error = abs(result.temperature - coarse.temperature) + \
        trunc * result.temperature
    result.kurtosis_error = abs(result.kurtosis - coarse.kurtosis) + trunc * result.kurtosis


def _extrapolate(result: SteadyStateResult, params: Parameters, tol: float, max_iter: int,
                 fallback: bool) -> None:
    """T and the kurtosis extrapolated from the ladder of ``result.grid`` (see
    :func:`steady_state`), with their errors; unchanged, with a warning, if a coarse solve
    fails."""
    from .extrapolation import extrapolate, ladder

    if not result.converged:
        return
    grids = ladder(result.grid)
    products = [{"temperature": result.temperature, "kurtosis": result.kurtosis}]
    for g in grids[1:]:
        coarse = _solve(params, g, tol, None, max_iter, fallback)
        if not coarse.converged:
            result.warnings.append(f"the extrapolation's solve on nv = {g.nv} did not "
                                   "converge: T and the kurtosis are the grid's, with no error "
                                   "estimate")
            return
        products.append({"temperature": coarse.temperature, "kurtosis": coarse.kurtosis})
    values, errors = extrapolate(grids, products)
    trunc = result.tail_fraction
    result.extrapolated = True
    result.temperature, result.kurtosis = values["temperature"], values["kurtosis"]
    result.temperature_error = errors["temperature"] + trunc * result.temperature
    result.kurtosis_error = errors["kurtosis"] + trunc * result.kurtosis
