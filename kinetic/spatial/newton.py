"""Steady states between walls solved directly: pseudo-transient Newton on the semi-discrete
equation.

The steady state solves F(P) = 0 with F the right-hand side of
:class:`~kinetic.spatial.phase_space.FokkerPlanckBoltzmannPDE` (limited upwind streaming
between the walls, the bath, the collision integral). Each iteration takes an implicit Euler
step of the pseudo-time step dt (pseudo-transient continuation) with an approximate
Jacobian J,

    (I / dt - J) delta = F(P),    P <- P + delta,

where J holds the exact collision Jacobian of every x cell, the bath, and the *first-order*
upwind streaming with the walls (a
specular wall couples v to -v at the wall cell, a thermal wall the arriving columns to the
emitted ones: both inside the wall cell's block). J is block tridiagonal in x, with dense
nv x nv blocks on the diagonal and diagonal ones beside it, and a block Thomas sweep solves it
in O(nx nv^3). F and every part of J conserve mass; the step is projected on zero mass change,
delta - (sum delta / sum P) P, which removes the round-off of the solve (amplified by dt; it changes
nothing else), so the mass is kept to round-off. dt follows the residual (switched evolution
relaxation: dt x old residual / new residual, between x2 and x10 per iteration where the
residual fell, x1/2 where it rose; at most ``MAX_STEP`` collision times) and is cut by 4 for a
step that would make P negative or raise the residual tenfold. As dt grows the iteration becomes
a defect correction of the second-order residual by the first-order Jacobian, which converges
linearly (a rate of about 0.9 per iteration at the walls model's steady state; a Newton-Krylov
variant with the exact Jacobian-vector products was tried and cycled on the limiter's kinks).
Its fixed point is F(P) = 0 whatever J is.

The residual is ||F(P)||_1 / ||P||_1: the relative change of P per unit time, the quantity of
the stepping criterion (:mod:`kinetic.spatial.steady`), here of the semi-discrete equation
itself, with no splitting error.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pde
import scipy.linalg
from threadpoolctl import threadpool_limits

from ..distribution import admissible
from ..operators import BathOperator, CollisionOperator
from ..params import ParameterError, Parameters
from .boundary import Boundary

#: the first pseudo-time step, in mean collision times of the start
FIRST_STEP_COLLISIONS = 1.0
#: the pseudo-time step is never above this many mean collision times (beyond it the
#: iteration is Newton's method already)
MAX_STEP = 1e6
#: iterations before the approximate Jacobian is rebuilt at the current state
REBUILD_EVERY = 4


def streaming_jacobian(v: np.ndarray, dx: float, boundary: Boundary
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """First-order upwind free streaming between walls: (diagonal, lower, upper, wall at 0,
    wall at L). Cell i, column k: d P_ik / dt = -|v_k|/dx P_ik + lower_k P_(i-1)k +
    upper_k P_(i+1)k, plus, in the wall cells, the nv x nv blocks (inflow from the wall)."""
    if boundary.periodic:
        raise ParameterError("the direct steady solve is for walls; a ring's steady state is "
                             "homogeneous (kinetic steady)")
    speed = np.abs(v) / dx
    lower = np.where(v > 0, speed, 0.0)
    upper = np.where(v < 0, speed, 0.0)
    nv = v.size
    mirror = np.arange(nv)[::-1]
    emit = boundary.emission(v)
    walls = []
    for side, arriving, kind in ((0, v < 0, boundary.left), (1, v > 0, boundary.right)):
        W = np.zeros((nv, nv))
        leaving = ~arriving & (v != 0)
        if kind == "specular":
            rows = np.flatnonzero(leaving)
            W[rows, mirror[rows]] = speed[rows]
        else:
            W += np.outer(emit[side] / dx, np.where(arriving, np.abs(v), 0.0))
        walls.append(W)
    return -speed, lower, upper, walls[0], walls[1]


class BlockTridiagonal:
    """A = I / dt - J for the block-tridiagonal J of :func:`streaming_jacobian` (couplings
    ``lower`` to cell i - 1, ``upper`` to i + 1, both diagonal) plus the dense per-cell
    ``blocks``, factored once by a block Thomas sweep (an LAPACK LU per block):

        M_0 = A_00,  M_i = A_ii - A_i,i-1 G_i-1,  G_i = M_i^-1 A_i,i+1,

    with A_i,i-1 = -diag(lower), A_i,i+1 = -diag(upper)."""

    def __init__(self, blocks: np.ndarray, lower: np.ndarray, upper: np.ndarray, dt: float):
        nx, nv, _ = blocks.shape
        self.lower = lower
        self.factors = []
        self.gains = []
        eye = np.eye(nv) / dt
        gain = None
        for i in range(nx):
            M = eye - blocks[i]
            if gain is not None:
                M += lower[:, None] * gain
            lu = scipy.linalg.lu_factor(M, check_finite=False)
            self.factors.append(lu)
            if i < nx - 1:
                gain = -scipy.linalg.lu_solve(lu, np.diag(upper), check_finite=False)
                self.gains.append(gain)

    def solve(self, b: np.ndarray) -> np.ndarray:
        """x with A x = b (b, x of shape (nx, nv))."""
        nx = b.shape[0]
        g = np.empty_like(b)
        g[0] = scipy.linalg.lu_solve(self.factors[0], b[0], check_finite=False)
        for i in range(1, nx):
            g[i] = scipy.linalg.lu_solve(self.factors[i], b[i] + self.lower * g[i - 1],
                                         check_finite=False)
        x = np.empty_like(b)
        x[-1] = g[-1]
        for i in range(nx - 2, -1, -1):
            x[i] = g[i] - self.gains[i] @ x[i + 1]
        return x


def solve_steady_newton(params: Parameters, state: pde.ScalarField, boundary: Boundary, *,
                        tol: float, max_iter: int = 400, time_limit: float = math.inf,
                        progress=None) -> tuple[pde.ScalarField, dict]:
    """The steady state between walls by pseudo-transient Newton (module docstring), from
    ``state``, to ``||F||_1 / ||P||_1 < tol``. Returns the state and ``info``: ``reached``,
    ``residual``, ``iterations``, ``rejected``, ``history`` (the residual per accepted
    iteration) and ``message`` (why it stopped short)."""
    from .phase_space import FokkerPlanckBoltzmannPDE, velocity_grid_of

    if not (0 < tol < 1):
        raise ParameterError(f"steady_tol = {tol!r} is invalid; valid range (0, 1)")
    grid = state.grid
    vg = velocity_grid_of(grid)
    dx = float(grid.discretization[0])
    eq = FokkerPlanckBoltzmannPDE(params, boundary=boundary)
    rhs = eq.make_evolution_rate(state)
    collision = CollisionOperator(params, vg)
    bath = None if params.free_cooling else BathOperator(params, vg).dense()
    streaming = streaming_jacobian(vg.v, dx, boundary)
    P = np.array(state.data, dtype=np.float64)
    with threadpool_limits(1, user_api="blas"):
        return _iterate(grid, P, rhs, collision, bath, streaming, params, tol, max_iter,
                        time_limit, progress)


def _iterate(grid, P, rhs, collision, bath, streaming, params, tol, max_iter, time_limit,
             progress) -> tuple[pde.ScalarField, dict]:
    """The iteration of :func:`solve_steady_newton`, with one BLAS thread: the per-block
    LAPACK calls are small, and two threads on two cores beside numba's made a solve 2 to
    10 times slower (4.1 s against 7 to 44 s at nx = 32, nv = 256)."""
    from .phase_space import velocity_grid_of

    vg = velocity_grid_of(grid)
    dx = float(grid.discretization[0])
    diag, lower, upper, wall_left, wall_right = streaming
    mass = P.sum()

    def residual(F: np.ndarray, P: np.ndarray) -> float:
        return float(np.abs(F).sum() / np.abs(P).sum())

    F = rhs(P, 0.0)
    res = residual(F, P)
    history = [res]
    nu = float((collision.frequency(P) * P).sum() / P.sum()) if params.r < 1 else 0.0
    scale = FIRST_STEP_COLLISIONS / nu if nu > 0 else (params.tau if not params.free_cooling
                                                       else dx / vg.vmax)
    dt = scale
    it = rejected = factorisations = 0
    message = ""
    started = time.perf_counter()
    system, built_dt, age = None, math.nan, 0
    while res > tol:
        if it >= max_iter or time.perf_counter() - started > time_limit:
            message = (f"residual {res:.3g} after {it} iterations (target {tol:g})")
            break
        it += 1
        # J is rebuilt when dt has moved by more than 4x or it is old (its factorisation is
        # the costly part, O(nx nv^3); the residual is always the current one)
        if system is None or not 0.25 <= dt / built_dt <= 4.0 or age >= REBUILD_EVERY:
            blocks = np.empty((P.shape[0], vg.nv, vg.nv))
            for i in range(P.shape[0]):
                blocks[i] = collision.jacobian(P[i])
                blocks[i][np.diag_indices(vg.nv)] += diag
                if bath is not None:
                    blocks[i] += bath
            blocks[0] += wall_left
            blocks[-1] += wall_right
            system, built_dt, age = BlockTridiagonal(blocks, lower, upper, dt), dt, 0
            factorisations += 1
        age += 1
        delta = system.solve(F)
        delta -= (delta.sum() / P.sum()) * P          # zero mass change (module docstring)
        P_try = P + delta
        if not np.all(np.isfinite(P_try)) or not admissible(P_try, vg.order):
            rejected += 1
            dt *= 0.25
            if dt < 1e-12 * scale:
                message = "the pseudo-time step underflowed: no step keeps P non-negative"
                break
            continue
        F_try = rhs(P_try, 0.0)
        res_try = residual(F_try, P_try)
        if not res_try < 10.0 * res:
            rejected += 1
            dt *= 0.25
            continue
        growth = 0.5 if res_try >= res else (
            min(10.0, max(2.0, res / res_try)) if res_try > 0 else 10.0)
        dt = min(dt * growth, MAX_STEP * scale)
        P, F, res = P_try, F_try, res_try
        history.append(res)
        if progress is not None:
            progress(it, res)
    info = {"reached": bool(res <= tol), "residual": res, "tolerance": tol,
            "iterations": it, "rejected": rejected, "history": history,
            "factorisations": factorisations,
            "mass_change": float(P.sum() / mass - 1.0), "message": message,
            "wall_s": time.perf_counter() - started}
    return pde.ScalarField(grid, P), info
