"""Linear modes of the homogeneous cooling state (HCS): the operator of free cooling (tau = inf)
in the cooling solver's scaled variables, its exact k -> 0 values and the critical wavenumber.

Variables (:mod:`kinetic.homogeneous.cooling`): c = (v - u) / v0 with v0^2 = T (so <c^2> = 1), the
scaled time ds = Lambda n v0 dt for hard rods (ds = Lambda n dt for Maxwell molecules) and x in
units of the mean free path l = 1 / (Lambda n). A perturbation f* + dF e^{i k x} of the HCS f* obeys
d(dF)/ds = L_k dF with

    L_k = -i k c + J(f*) + zeta* A',

J(f*) the exact Jacobian of the discrete collision integral at unit density
(:meth:`kinetic.operators.CollisionOperator.jacobian`), A' the dilation -(1/2) d(c .)/dc of the
cooling solver with the momentum identity made exact
(:func:`kinetic.kernels.dilation.with_momentum_identity`) and zeta* the discrete HCS's shape
rate (the one that makes f* a fixed point: Q1(f*) + zeta* A f* = 0), held fixed: a k != 0
perturbation leaves the global temperature unchanged at first order. Eigenvalues are in units
of the collision frequency Lambda n v0(s) (hard rods) or Lambda n (Maxwell), k in units of 1/l.
For Maxwell molecules the streaming term is really -i k c v0(s) / v0(0) in these units (their
time unit does not scale with v0): the spectrum is then the instantaneous one, k measured in
units of 1 / (l v0(s) / v0(0)); its k -> 0 values are exact all the same.

Exact values at k = 0 (derived in the docstring of :func:`exact_k0_eigenvalues`):
density 0 and momentum zeta*/2 hold on the discrete operator to round-off; the temperature
value (-zeta*/2 for hard rods, 0 for Maxwell) rests on the scaling of Q, which the grid keeps
only to its order, so it holds within the grid error and converges at order 2 in dc.

The critical wavenumber k_c (:func:`critical_wavenumber`) is where the largest growth rate
crosses zero: modes with k < k_c grow (relative to the HCS, i.e. faster than the thermal
speed shrinks), those above decay. It is found by the secant method on the real top eigenvalue,
with the grid error |k_c(dc) - k_c(2 dc)| from the companion grid of twice the spacing (the
package's error convention).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..grid import VelocityGrid
from ..homogeneous.cooling import CoolingEquation, CoolingStateResult, cooling_state, scaled_grid
from ..kernels.dilation import with_momentum_identity
from ..params import ParameterError, Parameters

#: the largest growth rate counts as zero (the secant's target) below this fraction of zeta*
GROWTH_TOL = 1e-10


@dataclass
class HCSOperator:
    """The k-independent part J(f*) + zeta* A' of L_k, with the state it linearises around."""

    params: Parameters
    state: CoolingStateResult
    zeta: float                 # zeta*: the discrete HCS's shape rate
    base: np.ndarray
    _k0: tuple | None = field(default=None, init=False, repr=False)

    @property
    def grid(self) -> VelocityGrid:
        return self.state.grid

    @property
    def f(self) -> np.ndarray:
        return self.state.f

    P = f       # the state linearised around, by the name the steady states use

    def k0_modes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[int]]:
        """L_0's eigenvalues, left and right eigenvectors, and the indices of its density,
        momentum and temperature modes (:func:`hydrodynamic_indices`); one decomposition,
        kept (every k = 0 quantity of this module comes from it)."""
        if self._k0 is None:
            w, U, V = scipy.linalg.eig(self.base, left=True, check_finite=False)
            self._k0 = (w, U, V, hydrodynamic_indices(w, self.params.kernel, self.zeta))
        return self._k0

    def hydrodynamic_observables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The left eigenvectors of L_0's density, momentum and temperature modes (1 and c
        exactly; the temperature's from the eigen-decomposition), real, for naming modes."""
        _w, U, _v, idx = self.k0_modes()
        c = self.grid.v
        return np.ones_like(c), c.copy(), U[:, idx[2]].real

    def matrix(self, k: float) -> np.ndarray:
        """L_k = base - i k c (dense, complex)."""
        return self.base - 1j * k * np.diag(self.grid.v)

    def eigenvalues(self, k: float) -> np.ndarray:
        """All eigenvalues of L_k, sorted by decreasing real part."""
        w = scipy.linalg.eigvals(self.matrix(k), check_finite=False, overwrite_a=True)
        return w[np.argsort(-w.real, kind="stable")]


def hcs_operator(params: Parameters, grid: VelocityGrid | None = None,
                 state: CoolingStateResult | None = None) -> HCSOperator:
    """Solve the HCS on ``grid`` (default :func:`kinetic.homogeneous.cooling.scaled_grid`) unless
    ``state`` is given, and build J(f*) + zeta* A'."""
    if not params.free_cooling:
        raise ParameterError("the HCS operator is for tau = inf")
    if state is None:
        # the state's own error estimates are kinetic steady --tau inf's; the operator's
        # come from companion operators (critical_wavenumber, the tests)
        state = cooling_state(params, grid if grid is not None else scaled_grid(params),
                              error_estimate=False)
    if not state.converged:
        raise ParameterError(f"the HCS did not converge on this grid: {state.message}")
    eq = CoolingEquation(params, state.grid)
    f = state.f
    eq.set_dilation(f)
    zeta = eq.zeta_shape(f)
    A = with_momentum_identity(eq.A.toarray(), state.grid.v, f)
    return HCSOperator(params, state, zeta, eq.collision.jacobian(f) + zeta * A)


def exact_k0_eigenvalues(kernel: str, zeta: float) -> dict[str, float]:
    """The k = 0 values of the density, momentum and temperature modes.

    Mass: 1^T J = 0 and 1^T A = 0, so 1^T L_0 = 0: eigenvalue 0 (left eigenvector 1).
    Momentum: c^T J = 0 (collisions conserve it) and c^T A' = c^T / 2, so c^T L_0 =
    (zeta/2) c^T: eigenvalue zeta/2 (a uniform flow keeps its speed while v0 shrinks).
    Temperature: the HCS family f_a(c) = a f*(a c) (the HCS at another temperature, seen in
    these variables) gives the right eigenvector d f_a / da = d(c f*)/dc = -2 A f*. The
    dilation commutes with A, and Q scales as Q[f_a] = a^(-1) (Q[f*])_a for hard rods (kernel
    |g|) and Q[f_a] = (Q[f*])_a for Maxwell molecules. With Q[f*] = -zeta A f*, the rate of
    f_a is zeta (1 - 1/a) (A f*)_a (hard rods) or 0 (Maxwell); its derivative at a = 1 is
    zeta A f* = -(zeta/2) d f_a/da: eigenvalue -zeta/2 (hard rods; a hotter gas cools faster,
    so a temperature perturbation shrinks relative to the mean) or 0 (Maxwell).
    """
    return {"density": 0.0, "momentum": 0.5 * zeta,
            "temperature": -0.5 * zeta if kernel == "hard-rods" else 0.0}


def hydrodynamic_indices(w: np.ndarray, kernel: str, zeta: float) -> list[int]:
    """Indices in the eigenvalues ``w`` of L_0 of the density, momentum and temperature
    modes: in that order, each the nearest to its exact value among those not yet taken (for
    Maxwell molecules density and temperature share the value 0: the density takes the one
    nearest, exact to round-off, the temperature the next)."""
    taken: list[int] = []
    for value in exact_k0_eigenvalues(kernel, zeta).values():
        distance = np.abs(w - value)
        distance[taken] = np.inf
        taken.append(int(np.argmin(distance)))
    return taken


def k0_eigenvalues(op: HCSOperator) -> dict[str, float]:
    """The three hydrodynamic eigenvalues of L_0 (:func:`hydrodynamic_indices`)."""
    w, _u, _v, idx = op.k0_modes()
    return {name: float(w[i].real) for name, i in zip(("density", "momentum", "temperature"),
                                                         idx, strict=True)}


def momentum_mode_curvature(op: HCSOperator) -> float:
    """lambda_2 of the momentum (top) branch lambda(k) = zeta/2 + lambda_2 k^2 + O(k^4), by
    second-order perturbation theory of the discrete operator in the streaming term -i k c.

    The left eigenvector of the k = 0 mode is c exactly, its right eigenvector v (odd): the
    first order vanishes (c^T c v = 0 by parity); with phi the solution of
    (L_0 - zeta/2) phi = c v, c^T phi = 0 (solvable: c^T c v = 0), lambda_2 =
    (c^2)^T phi / (c^T v). It is what the Navier-Stokes order of hydrodynamics gives for this
    branch with the transport coefficients of this operator (Chapman-Enskog is exact to
    O(k^2) for the hydrodynamic modes), so sqrt(-(zeta/2) / lambda_2) is the hydrodynamic
    estimate of k_c (:func:`critical_wavenumber`)."""
    L0, c = op.base, op.grid.v
    lam0 = 0.5 * op.zeta
    _w, _u, V, idx = op.k0_modes()
    v = V[:, idx[1]].real
    n = c.size
    border = np.zeros((n + 1, n + 1))
    border[:n, :n] = L0 - lam0 * np.eye(n)
    border[:n, n] = v
    border[n, :n] = c
    rhs = np.concatenate((c * v, [0.0]))
    phi = np.linalg.solve(border, rhs)[:n]
    return float(np.sum(c * c * phi) / np.sum(c * v))


def largest_growth_rate(op: HCSOperator, k: float) -> float:
    """max Re lambda(L_k)."""
    return float(op.eigenvalues(k)[0].real)


def _secant_root(fn, k0: float, k1: float, tol: float, max_iter: int = 40) -> float:
    """Root of fn between the bracket k0 < k1 (fn(k0) > 0 > fn(k1)): regula falsi with the
    Illinois modification (robust and superlinear)."""
    f0, f1 = fn(k0), fn(k1)
    side = 0
    for _ in range(max_iter):
        k = k1 - f1 * (k1 - k0) / (f1 - f0)
        fk = fn(k)
        if abs(fk) <= tol or abs(k1 - k0) <= 1e-12 * k:
            return k
        if fk * f1 < 0:
            k0, f0 = k1, f1
            side = 0
        else:
            f0 = f0 * 0.5 if side == 1 else f0
            side = 1
        k1, f1 = k, fk
    return k1


def _critical_on(op: HCSOperator) -> float:
    """k_c on one grid: bracket from k = 0 (growth zeta/2) by doubling, then the root."""
    tol = GROWTH_TOL * op.zeta
    lo, hi = 0.0, 0.05
    while largest_growth_rate(op, hi) > 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > 1e3:
            raise ParameterError("no critical wavenumber below k = 1e3 / l: every mode grows")
    return _secant_root(lambda k: largest_growth_rate(op, k), lo, hi, tol)


@dataclass
class CriticalWavenumber:
    """k_c in units of 1/l, its grid error (|k_c(dc) - k_c(2 dc)|), zeta*, the grids and the
    hydrodynamic (Navier-Stokes order) estimate sqrt(-(zeta/2) / lambda_2)."""

    params: Parameters
    k_c: float
    k_c_error: float
    zeta: float
    nv: int
    cmax: float
    wall_s: float
    curvature: float = math.nan
    hydrodynamic_k_c: float = math.nan

    def summary(self) -> dict:
        return {"critical_wavenumber": self.k_c, "critical_wavenumber_error": self.k_c_error,
                "momentum_curvature": self.curvature,
                "hydrodynamic_critical_wavenumber": self.hydrodynamic_k_c,
                "zeta": self.zeta, "nv": self.nv, "cmax": self.cmax, "wall_s": self.wall_s,
                "units": "k in 1/l (l = 1/(Lambda n), the mean free path)",
                **self.params.to_dict()}


def critical_wavenumber(params: Parameters, grid: VelocityGrid | None = None, *,
                        op: HCSOperator | None = None,
                        error_estimate: bool = True) -> CriticalWavenumber:
    """The critical wavenumber of the HCS (module docstring) on ``grid`` (default: the
    cooling solver's), with its grid error from the grid of twice the spacing."""
    t0 = time.perf_counter()
    op = hcs_operator(params, grid) if op is None else op
    k_c = _critical_on(op)
    error = math.nan
    if error_estimate:
        g = op.grid
        coarse = hcs_operator(params, VelocityGrid(g.nv // 2 + g.nv // 2 % 2, g.vmax))
        error = abs(k_c - _critical_on(coarse))
    lam2 = momentum_mode_curvature(op)
    hydro = math.sqrt(-0.5 * op.zeta / lam2) if lam2 < 0 else math.inf
    return CriticalWavenumber(params, k_c, error, op.zeta, op.grid.nv, op.grid.vmax,
                              time.perf_counter() - t0, lam2, hydro)
