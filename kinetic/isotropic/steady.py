"""Driven and cooling states of the isotropic homogeneous equation in d = 2, 3, solved directly.

Driven (tau finite): 0 = B m + Q(m) with sum_k m_k = n (B the bath, Q the collisions of
:mod:`kinetic.isotropic.operators`). Free cooling (tau = inf): the scaled state f(c),
c = v / v0 with v0^2 = T, solves 0 = Q(f) + zeta A f with sum_k f_k = 1 and sum_k c_k^2 f_k = d
(T = 1) with Q at unit density and Lambda = 1; zeta is the cooling rate per collision time,
dT/dt = -zeta Lambda n sqrt(T) T, and
Haff's law T(t) = T0 / (1 + zeta Lambda n sqrt(T0) t / 2)^2 follows.

Both are Newton solves with the exact Jacobian and the constraints bordered on (least squares
of a consistent system), from the Gaussian, with a line search that only accepts a lower
residual. The products, in d dimensions: T = <v^2> / d, the Sonine coefficient
a2 = d <v^4> / ((d + 2) <v^2>^2) - 1, the masses beyond 3 and 4 thermal speeds sqrt(T) (the
cumulative distribution linear between nodes), the dissipation W = -sum v^2 Q / 2 per particle,
and for the driven state the energy balance (d / tau)(T_F - T) = W (the bath's energy rate is
exact on the grid, so its residual is the solve's). Grid errors: the same solve on the grid of
half the intervals (the same range), the difference of each product. The range holds the state
to ``tail_floor`` of its peak density: a solve whose outermost density is above it is redone on
a range 1.3 times wider (up to ``MAX_WIDENINGS`` times).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..params import ParameterError, Parameters
from .operators import (
    IsotropicCollision,
    SpeedGrid,
    bath_generator,
    check_dimension,
    dilation_matrix,
    discrete_gaussian,
    energy_hat,
    gaussian_dissipation,
)

#: default speed intervals of the grid, per dimension (the grid error of a2 of the cooling state
#: at r = 0.9, |a2(nv) - a2(nv/2)|, at nv = 128: 3.0e-4 (hard disks), 6.6e-4 (random direction,
#: d = 2), 3.4e-4 (hard spheres), 9.8e-4 (random direction, d = 3))
DEFAULT_NODES = {2: 128, 3: 128}
#: the largest grid (the tables hold (nv + 1)^3 numbers: 1.1 GB at 512)
MAX_NODES = 512
#: negative mass below this share of the total is round-off and not warned about
NEGATIVE_ROUNDOFF = 1e-12
#: the state at the edge of the range, relative to its peak density, below which the range holds it
TAIL_FLOOR = 1e-12
#: how many times a solve widens its range to hold the tail
MAX_WIDENINGS = 4


class OnSpeedGrid:
    """What a state or a run on a speed grid (``grid``, ``params``) says of itself."""

    grid: SpeedGrid
    params: Parameters

    @property
    def dim(self) -> int:
        return self.grid.dim

    @property
    def cooling(self) -> bool:
        return self.params.free_cooling


@dataclass
class IsotropicState(OnSpeedGrid):
    """A driven (``cooling_rate`` nan) or cooling state of the isotropic equation, with its
    products and their grid errors (absolute: the difference from the half grid)."""

    params: Parameters
    rule: str
    grid: SpeedGrid
    m: np.ndarray
    converged: bool
    residual: float
    iterations: int
    wall_s: float = 0.0
    temperature: float = float("nan")
    a2: float = float("nan")
    cooling_rate: float = float("nan")
    dissipation: float = float("nan")
    energy_balance_residual: float = float("nan")
    tail_mass_3: float = float("nan")
    tail_mass_4: float = float("nan")
    edge_ratio: float = float("nan")
    truncated: float = float("nan")
    negative_mass: float = float("nan")
    errors: dict = field(default_factory=dict)
    message: str = ""
    warnings: list = field(default_factory=list)

    def density(self) -> np.ndarray:
        """f(v_k) at the nodes (P normalised to the number density; the cooling state to 1)."""
        return self.grid.density(self.m)

    def summary(self) -> dict:
        keys = ("temperature", "a2", "tail_mass_3", "tail_mass_4", "dissipation") + \
            (("cooling_rate",) if self.cooling else ("energy_balance_residual",))
        out = {k: getattr(self, k) for k in keys}
        out.update({f"{k}_error": self.errors.get(k, float("nan")) for k in keys
                    if k != "energy_balance_residual"})
        out.update({"dim": self.dim, "rule": self.rule, "nv": self.grid.nodes,
                    "vmax": self.grid.vmax, "edge_ratio": self.edge_ratio,
                    "truncated_collisions": self.truncated,
                    "negative_mass": self.negative_mass, "converged": self.converged,
                    "residual": self.residual, "iterations": self.iterations,
                    "wall_s": self.wall_s, "message": self.message,
                    "warnings": list(self.warnings), **self.params.to_dict()})
        out.pop("kernel", None)
        return out


def default_grid(params: Parameters, dim: int, rule: str, nv: int | None = None,
                 vmax: float | None = None) -> SpeedGrid:
    """The default speed grid: ``DEFAULT_NODES`` intervals on a range of 8 thermal speeds of
    the Gaussian estimate of T (the cooling state, T = 1: 8 + 7.5 (0.9 - r) for r < 0.9, at
    the same spacing), widened by the solve if needed; a
    driven state's range also holds 1.5 sqrt((d + 2) T_F), which the bath's discrete Gaussian
    needs (:func:`kinetic.isotropic.operators.discrete_gaussian`)."""
    nodes = DEFAULT_NODES[dim] if nv is None else nv
    if vmax is None and params.free_cooling:
        # the cooling state's exponential tail reaches further as r falls (measured: the
        # range that holds it to 1e-12 is 8.0, 9.3, 10.7, 12.3 at r = 0.9, 0.7, 0.5, 0.3),
        # at the spacing of 8 / DEFAULT_NODES
        vmax = 8.0 + 7.5 * max(0.0, 0.9 - params.r)
        if nv is None:
            nodes = int(round(nodes * vmax / 8.0))
    if vmax is None:
        T = expected_temperature(params, dim, rule)
        vmax = 8.0 * math.sqrt(T)
        if not params.free_cooling:
            bath = 1.5 * math.sqrt((dim + 2) * params.T_F)
            if bath > vmax * nodes / 16:
                raise ParameterError(
                    f"tau = {params.tau:g}: the state's temperature (about {T / params.T_F:.2g}"
                    f" T_F) is too far below the bath's for one grid of {nodes} speed intervals"
                    " that holds the bath's Gaussian (the state would get fewer than 16): "
                    "give a smaller tau or a larger --nv")
            vmax = max(vmax, bath)
    return SpeedGrid(nodes, vmax, dim)


def expected_temperature(params: Parameters, dim: int, rule: str) -> float:
    """T of the Gaussian closure (d / tau)(T_F - T) = W_Gauss(T); 1 in free cooling."""
    if params.free_cooling:
        return 1.0
    from scipy.optimize import brentq

    def f(T: float) -> float:
        return dim * (params.T_F - T) / params.tau - gaussian_dissipation(params, dim, rule, T)

    if params.r == 1.0:
        return params.T_F
    return float(brentq(f, 1e-300, params.T_F, xtol=1e-300, rtol=1e-14, maxiter=500))


def _products(state: IsotropicState, coll: IsotropicCollision) -> None:
    m, g = state.m, state.grid
    v2 = g.v ** 2
    n = m.sum()
    mean2 = float(v2 @ m / n)
    mean4 = float(v2 ** 2 @ m / n)
    d = g.dim
    state.temperature = mean2 / d
    state.a2 = d * mean4 / ((d + 2) * mean2 ** 2) - 1.0
    for c, key in ((3.0, "tail_mass_3"), (4.0, "tail_mass_4")):
        setattr(state, key, mass_beyond(g, m, c * math.sqrt(state.temperature)) / n)
    f = g.density(m)
    state.edge_ratio = float(abs(f[-1]) / np.abs(f).max())
    state.dissipation = coll.dissipation(m) / n
    state.truncated = coll.truncated(np.abs(m))
    state.negative_mass = float(-m[m < 0].sum() / n)
    p = state.params
    if not p.free_cooling:
        bath = d * (p.T_F - state.temperature) / p.tau
        state.energy_balance_residual = (bath - state.dissipation) / state.dissipation \
            if state.dissipation > 0 else float("nan")


def mass_beyond(grid: SpeedGrid, m: np.ndarray, speed: float) -> float:
    """The mass at speeds above ``speed``, each node's mass spread over its hat as the shell
    measure hat_k(v) v^(d-1) (the representation of :attr:`SpeedGrid.shell`)."""
    h, d = grid.h, grid.dim
    k = int(speed // h)
    if k >= grid.nodes:
        return 0.0
    x, w = np.polynomial.legendre.leggauss(8)
    total = float(m[k + 2:].sum())

    def share(node: int, lo: float, hi: float) -> float:
        t = lo + (hi - lo) * 0.5 * (x + 1.0)
        return float(0.5 * (hi - lo) * (w * energy_hat(grid, node, t) * t ** (d - 1)).sum())

    for node in (k, k + 1):
        if node > grid.nodes or m[node] == 0.0:
            continue
        pieces = [(a * h, b * h) for a, b in ((node - 1, node), (node, node + 1))
                  if a >= 0 and b <= grid.nodes]
        whole = sum(share(node, a, b) for a, b in pieces)
        part = sum(share(node, max(a, speed), b) for a, b in pieces if b > max(a, speed))
        total += float(m[node]) * part / whole
    return total


def _newton(residual_and_jacobian, x0: np.ndarray, tol: float, max_iter: int = 60
            ) -> tuple[np.ndarray, float, int, bool]:
    x = x0.copy()
    F, J, scale = residual_and_jacobian(x)
    res = np.abs(F).max() / scale
    for it in range(1, max_iter + 1):
        if res < tol:
            return x, res, it - 1, True
        dx = np.linalg.lstsq(J, -F, rcond=None)[0]
        step = 1.0
        while step > 1e-6:
            trial = x + step * dx
            Ft, Jt, st = residual_and_jacobian(trial)
            rt = np.abs(Ft).max() / st
            if rt < res:
                break
            step *= 0.5
        else:
            return x, res, it, False
        x, F, J, res = trial, Ft, Jt, rt
    return x, res, max_iter, res < tol


def _solve_on(params: Parameters, dim: int, rule: str, grid: SpeedGrid, tol: float,
              guess: np.ndarray | None = None) -> tuple[IsotropicState, IsotropicCollision]:
    # the cooling state's Q1 is at unit density and Lambda = 1 (zeta per unit Lambda n v0)
    coll = IsotropicCollision(grid, params.r, rule,
                              1.0 if params.free_cooling else params.Lambda)
    v2 = grid.v ** 2
    ones = np.ones(grid.nodes + 1)
    if params.free_cooling:
        A = dilation_matrix(grid)
        m0 = discrete_gaussian(grid, 1.0) if guess is None else guess[:-1]
        z0 = (-(v2 @ coll(m0)) / (v2 @ (A @ m0))) if guess is None else guess[-1]

        def rj(x):
            m, z = x[:-1], x[-1]
            F = np.concatenate([coll(m) + z * (A @ m), [m.sum() - 1.0, v2 @ m - dim]])
            J = np.zeros((grid.nodes + 3, grid.nodes + 2))
            J[:-2, :-1] = coll.jacobian(m) + z * A
            J[:-2, -1] = A @ m
            J[-2, :-1] = ones
            J[-1, :-1] = v2
            return F, J, max(float(np.abs(m * (coll.rate @ m)).max()), 1e-300)

        x, res, it, ok = _newton(rj, np.concatenate([m0, [z0]]), tol)
        m, zeta = x[:-1], float(x[-1])
    else:
        B = bath_generator(grid, params.tau, params.T_F)
        n = params.density
        m0 = discrete_gaussian(grid, expected_temperature(params, dim, rule), n) \
            if guess is None else guess

        def rj(x):
            F = np.concatenate([B @ x + coll(x), [x.sum() - n]])
            J = np.vstack([B + coll.jacobian(x), ones])
            return F, J, max(float(np.abs(x * (coll.rate @ x)).max()),
                             float(np.abs(np.diag(B) * x).max()), 1e-300)

        m, res, it, ok = _newton(rj, m0, tol)
        zeta = float("nan")
    state = IsotropicState(params, rule, grid, m, ok, float(res), it, cooling_rate=zeta)
    _products(state, coll)
    if not ok:
        state.message = f"Newton stopped at a relative residual {res:.2e} after {it} iterations"
    return state, coll


def _meets(state: IsotropicState, target: float) -> bool:
    e = state.errors
    if not e:
        return False
    rel = [e["temperature"] / state.temperature]
    if state.cooling:
        rel.append(e["cooling_rate"] / state.cooling_rate)
    return max(rel + [e["a2"]]) <= target


def _wider(state: IsotropicState, tail_floor: float) -> SpeedGrid:
    """A grid of the same spacing whose range reaches ``tail_floor``: ln f extrapolated
    linearly from the outer tenth of the range (at least 15 % wider)."""
    g = state.grid
    f = np.maximum(state.density(), 1e-300)
    k0 = int(0.9 * g.nodes)
    slope = (np.log(f[-1]) - np.log(f[k0])) / (g.v[-1] - g.v[k0])
    need = g.vmax * 1.15
    if slope < 0:
        need = max(need, g.vmax + 1.1 * math.log(tail_floor / state.edge_ratio) / slope)
    nodes = int(math.ceil(need / g.h))
    if nodes > MAX_NODES:
        raise ParameterError(f"the tail needs {nodes} speed intervals at this spacing (more "
                             f"than {MAX_NODES}): give a coarser --nv or a --vmax")
    return SpeedGrid(nodes, nodes * g.h, g.dim)


PRODUCTS = ("temperature", "a2", "cooling_rate", "tail_mass_3", "tail_mass_4", "dissipation")


def isotropic_state(params: Parameters, dim: int, rule: str = "hard-spheres",
                    grid: SpeedGrid | None = None, *, tol: float = 1e-11,
                    error_estimate: bool = True, tail_floor: float = TAIL_FLOOR,
                    target: float | None = None, nv_max: int = MAX_NODES) -> IsotropicState:
    """The driven steady state (finite tau) or the cooling state (tau = inf) in ``dim`` = 2 or 3
    velocity dimensions with the collision ``rule`` (module docstring), with grid errors.

    Parameters
    ----------
    params : the physics (``kernel`` must be ``"hard-rods"``: the pair rate Lambda |g|).
    dim, rule : 2 or 3; ``"hard-spheres"`` or ``"random-direction"``.
    grid : the speed grid (default :func:`default_grid`); the range is widened while the
        outermost density exceeds ``tail_floor`` of the peak.
    tol : Newton's relative residual target.
    error_estimate : solve on the half grid too and report the differences in ``errors``.
    target : if given, the grid is refined (the intervals doubled, the range kept) until the
        errors of T and zeta (relative) and of a2 (absolute) are below it, or ``nv_max`` is
        reached (then ``converged`` is false and ``message`` says so).
    """
    if target is not None:
        if not (0 < target < 1):
            raise ParameterError(f"tol = {target!r} is invalid; valid range (0, 1)")
        t0 = time.perf_counter()
        state = isotropic_state(params, dim, rule, grid, tol=tol, tail_floor=tail_floor)
        while not _meets(state, target):
            if state.grid.nodes * 2 > nv_max or not state.converged:
                state.converged = False
                state.message = (f"the grid error is above tol = {target:g} at nv = "
                                 f"{state.grid.nodes} (the next grid would pass nv-max = "
                                 f"{nv_max})")
                break
            state = isotropic_state(params, dim, rule,
                                    SpeedGrid(state.grid.nodes * 2, state.grid.vmax, dim),
                                    tol=tol, tail_floor=tail_floor)
        state.wall_s = time.perf_counter() - t0
        return state
    check_dimension(dim, rule)
    if params.kernel != "hard-rods":
        raise ParameterError(f"kernel = {params.kernel!r} is the 1D solver's; in dim = {dim} "
                             "the pair rate is Lambda |g| and the rule is --rule")
    t0 = time.perf_counter()
    grid = default_grid(params, dim, rule) if grid is None else grid
    if grid.dim != dim:
        raise ParameterError(f"the grid has dim = {grid.dim}, the solve dim = {dim}")
    for _ in range(MAX_WIDENINGS + 1):
        state, _coll = _solve_on(params, dim, rule, grid, tol)
        if state.edge_ratio <= tail_floor or not state.converged:
            break
        grid = _wider(state, tail_floor)
    if state.edge_ratio > tail_floor:
        state.warnings.append(f"the density at vmax = {grid.vmax:g} is {state.edge_ratio:.1e} "
                              f"of the peak (above {tail_floor:g}): the range cuts the tail")
    if error_estimate and state.converged:
        half, _ = _solve_on(params, dim, rule, grid.halved(), tol)
        for k in PRODUCTS:
            state.errors[k] = abs(getattr(state, k) - getattr(half, k))
        if not half.converged:
            state.warnings.append("the half grid's solve did not converge: no grid error")
            state.errors = {}
    if state.negative_mass > NEGATIVE_ROUNDOFF:
        state.warnings.append(f"the state has negative values (mass {state.negative_mass:.1e} "
                              "of the total)")
    state.wall_s = time.perf_counter() - t0
    return state
