"""Newton's method with constraint rows and a line search that never accepts a worse step: the
one copy shared by the driven steady state (:mod:`kinetic.homogeneous.steady`) and the cooling state
(:mod:`kinetic.homogeneous.cooling`)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..distribution import NEGATIVE_MASS_TOL, negative_mass


def newton(x0: np.ndarray, rate: Callable[[np.ndarray], np.ndarray],
           jacobian: Callable[[np.ndarray], np.ndarray],
           residual: Callable[[np.ndarray, np.ndarray], float],
           constrain: Callable[[np.ndarray, np.ndarray, np.ndarray], None],
           tol: float, max_iter: int, order: int = 2
           ) -> tuple[np.ndarray, bool, float, int, list, str]:
    """Solve rate(x) = 0 from x0.

    ``constrain(J, rhs, x)`` replaces, in place, the rows of the Newton system J dx = -F made
    redundant by the conservation laws with the constraints (e.g. the mass). The step is halved
    until ||F|| decreases, down to 1/1024; if it never does, the iteration stops and says so. The
    solution must be non-negative up to 1e-12 of its maximum (then clipped); at ``order`` 4
    (the grid's) it may carry a negative mass of up to
    :data:`kinetic.distribution.NEGATIVE_MASS_TOL`, which is kept (the solvers report it).
    Returns (x,
    converged, residual, iterations, residual history, message: why it stopped when it did not
    converge)."""
    x = np.array(x0, dtype=np.float64)
    F = rate(x)
    res = residual(x, F)
    history = [res]
    it = 0
    message = ""
    while res > tol and it < max_iter:
        it += 1
        J = jacobian(x)
        rhs = -F
        constrain(J, rhs, x)
        try:
            delta = np.linalg.solve(J, rhs)
        except np.linalg.LinAlgError:
            message = f"singular Jacobian at iteration {it}"
            break
        if not np.all(np.isfinite(delta)):
            message = f"non-finite Newton step at iteration {it}"
            break
        norm0 = np.linalg.norm(F)
        alpha = 1.0
        accepted = False
        while alpha >= 1.0 / 1024:
            x_try = x + alpha * delta
            F_try = rate(x_try)
            if np.linalg.norm(F_try) < norm0:
                accepted = True
                break
            alpha *= 0.5
        if not accepted:
            message = (f"the line search found no step that lowers the residual "
                       f"{res:.3g} (iteration {it})")
            break
        x, F = x_try, F_try
        res = residual(x, F)
        history.append(res)
        if not math.isfinite(res):
            message = f"non-finite residual at iteration {it}"
            break
    if order == 4:
        positive = bool(np.all(np.isfinite(x)) and negative_mass(x) <= NEGATIVE_MASS_TOL)
    else:
        positive = bool(np.min(x) >= -1e-12 * np.max(x))
    converged = bool(res <= tol and positive)
    if not converged and not message:
        message = (f"residual {res:.3g} after {it} iterations (target {tol:g})" if positive
                   else f"the solution has negative values (min {np.min(x):.3g}, negative mass "
                        f"{negative_mass(x):.3g})")
    if positive and order == 2:
        x = np.maximum(x, 0.0)
    return x, converged, res, it, history, message
