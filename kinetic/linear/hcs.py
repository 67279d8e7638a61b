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

Exact values at k = 0 (derived in the docstring of :func:`exact_k0_eigenvalues`): density 0,
momentum zeta*/2 and temperature -zeta*/2 (hard rods; 0 for Maxwell). The first two hold on
the discrete operator by its conservation laws and the momentum identity; the temperature
value rests on the scaling of Q, which the grid keeps only to its order (O(dc^2)), and so does
the dilation's energy identity sum c^2 (A f*) dc = sum c^2 f* dc. For hard rods both are
restored exactly by a rank-two correction in the even sector (:func:`with_hcs_identities`,
O(dc^2), mass and momentum untouched). For Maxwell molecules they are broken by the truncated
c^-4 tail at O(1/cmax), not by dc, and are left as the grid has them.

Why it matters: a pure density perturbation f* e^{ikx} (what a user starts from) reaches the
growing momentum branch at O(k^2) through the pressure it carries, c^2 . (L_0 - zeta*/2)^-1 f*,
and in the continuum that coefficient vanishes: f* = (f* + v_T) - v_T is the density mode
minus the temperature mode v_T = d(c f*)/dc, and the pressure's first push (+1, while the
denser gas is as hot) and its later pull (-1, once it has cooled faster) cancel, 2/zeta* -
2/zeta* = 0. On the grid both identities fail at O(dc^2) and the cancellation with them: the
growing branch gets a spurious O(dc^2 k^2) amplitude, amplified by exp(zeta* s / 2). Measured
at r = 0.5, k l = 0.0942, s = 35: n_k(s)/n_k(0) = 7550, 639, 192, 90.7 at nv = 100, 200, 400,
798 without the correction (order 2, converging to 58.4 by Richardson from 400, 798, 1596);
134, 78.2, 60.5, 58.5 with it (order 3, limit 58.3), while the growth rate moves by 1e-5.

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
    dilation = eq.A.toarray()
    A = with_momentum_identity(dilation, state.grid.v, f)
    base = eq.collision.jacobian(f) + zeta * A
    if params.kernel == "hard-rods":
        # (Maxwell molecules: the truncated c^-4 tail, not dc, breaks these identities, at
        # O(1/cmax); they are left as the grid has them)
        base = with_hcs_identities(base, dilation, f, state.grid.v, zeta,
                                   exact_k0_eigenvalues(params.kernel, zeta)["temperature"])
    return HCSOperator(params, state, zeta, base)


def with_hcs_identities(L0: np.ndarray, A: np.ndarray, f: np.ndarray, c: np.ndarray,
                        zeta: float, lam_T: float) -> np.ndarray:
    """L_0' = L_0 + a m^T + b w^T, the k = 0 operator with the continuum's structure in the
    hydrodynamic even sector made exact (module docstring):

    * the temperature mode v_T' = v_T + kappa (c^2 - <c^2>) f*, v_T = -2 A f* the HCS
      family's direction, with kappa such that sum c^2 v_T' = -2 sum c^2 f* (the dilation's
      energy identity on f*);
    * L_0' f* = (zeta/2) v_T' (the fixed point's relation, with that v_T') and
      L_0' v_T' = lam_T v_T' (the scaling of Q: lam_T = -zeta/2 for hard rods, 0 for
      Maxwell molecules).

    m and w are moments dual to (f*, v_T') (m.f* = 1, m.v_T' = 0, w.f* = 0, w.v_T' = 1): the
    least-norm combinations of the raw moments 1, c^2, c^4 (c in thermal speeds; weights dc
    omitted, the grid is uniform); a = (zeta/2) v_T' - L_0 f*, b = lam_T v_T' - L_0 v_T'. Both
    corrections are even, O(dc^2) and of zero mass, so 1^T L_0' = 1^T L_0 = 0 and every odd
    vector (the momentum sector, c^T L_0' = c^T L_0) is left as it was. ``A`` is the plain
    dilation the HCS was solved with.

    Any duals remove the spurious O(k^2) amplitude; they differ in the O(dc^2) error left at
    O(k^4), and these converge best among those measured (the density response at r = 0.5,
    k l = 0.0942, s = 35 on nv = 200, 400, 798: 78.2, 60.5, 58.5, monotone, order 3, also at
    r = 0.2 and 0.7; duals in span{1, c^2} alone: 54.9, 55.3, 57.3, not monotone; L_0's own
    left eigenvectors: 42.3, 52.5, 56.6; the limit is 58.3)."""
    f = np.asarray(f, dtype=np.float64)
    c2 = c * c
    vT = -2.0 * (A @ f)
    shape = (c2 - float(c2 @ f) / float(f.sum())) * f        # even, zero mass
    kappa = (-2.0 * float(c2 @ f) - float(c2 @ vT)) / float(c2 @ shape)
    vTp = vT + kappa * shape
    moments = np.stack([np.ones_like(c), c2, c2 * c2])        # functionals on the cells
    dual = np.linalg.pinv(moments @ np.stack([f, vTp]).T)     # rows: the combinations
    m, w = dual @ moments                                      # m.f = 1, m.vT' = 0; w dual
    a = 0.5 * zeta * vTp - L0 @ f
    b = lam_T * vTp - L0 @ vTp
    return L0 + np.outer(a, m) + np.outer(b, w)


def small_k_density_response(zeta: float, lam_T: float, times) -> np.ndarray:
    """R2(s) of the density response n_k(s)/n_k(0) = 1 + k^2 R2(s) + O(k^4) of a pure density
    perturbation f* e^{ikx}: the linearised hydrodynamics of the cooling state at Euler order,
    exact at this order (k in 1/l, s the scaled time).

    By Dyson's expansion in the streaming -i k c, with 1^T L_0 = 0, c^T L_0 = (zeta/2) c^T and
    f* = v_n - v_T (the density mode minus the temperature mode, L_0 v_T = lam_T v_T, with the
    pressures c^2 . v_n = -1 and c^2 . v_T = -2 per unit density):

        R2(s) = - int_0^s ds1 int_0^s1 ds2 e^{(zeta/2)(s1 - s2)} (-1 + 2 e^{lam_T s2}).

    The density is moved by the flow (-i k j), the flow by the pressure gradient, and the
    pressure of the denser gas is first +1 (as hot), then -1 once it has cooled faster. For hard
    rods (lam_T = -zeta/2) the inner integral is (2/zeta)(1 - e^{-zeta s1/2}): no growth at
    this order, R2 = -(2/zeta)(s - (2/zeta)(1 - e^{-zeta s/2})); the unstable branch enters at
    O(k^4). For Maxwell molecules (lam_T = 0) it grows as e^{zeta s/2} already at O(k^2)."""
    s = np.asarray(times, dtype=np.float64)
    a = 0.5 * zeta
    b = lam_T - a
    if b == 0.0:
        raise ParameterError("lam_T = zeta/2: the temperature and momentum modes coincide")

    def int_exp(rate: float, upto: np.ndarray) -> np.ndarray:
        """int_0^upto e^{rate u} du."""
        return upto if rate == 0.0 else np.expm1(rate * upto) / rate

    # the inner integral is -(e^{a s1} - 1)/a + 2 (e^{lam_T s1} - e^{a s1}) / (lam_T - a),
    # so the outer one is a sum of int_exp
    outer = -(int_exp(a, s) - s) / a + 2.0 * (int_exp(lam_T, s) - int_exp(a, s)) / b
    return -outer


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
        coarse = hcs_operator(params, g.with_cells(g.nv // 2 + g.nv // 2 % 2))
        error = abs(k_c - _critical_on(coarse))
    lam2 = momentum_mode_curvature(op)
    hydro = math.sqrt(-0.5 * op.zeta / lam2) if lam2 < 0 else math.inf
    return CriticalWavenumber(params, k_c, error, op.zeta, op.grid.nv, op.grid.vmax,
                              time.perf_counter() - t0, lam2, hydro)
