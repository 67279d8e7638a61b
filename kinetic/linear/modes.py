"""The linearised Fokker-Planck-Boltzmann operator: hydrodynamic modes, stability, response.

Around the homogeneous steady state P0 of given parameters, a perturbation
dP(x, v, t) = Re[dP_k(v, t) e^{i k x}] obeys d(dP_k)/dt = L_k dP_k with

    L_k dP = -i k v dP + B dP + J(P0) dP,      J(P0) dP = Q(P0, dP) + Q(dP, P0),

on the solvers' own velocity grid with their own discrete operators: B the bath
(:class:`kinetic.operators.BathOperator`, exponentially fitted flux form) and J the exact
Jacobian of the discrete collision integral (:meth:`CollisionOperator.jacobian`). The
phase-space solver's small-amplitude behaviour is therefore this operator's, up to the x
discretisation.

Facts any correct operator shows (and the tests check): at k = 0 the mass is conserved
(1^T L_0 = 0) and the null vector is dP_s/dn, the derivative of the family of steady states
with respect to the density (differentiate F(P_s(n)) = 0; P0 itself is the null vector only
without collisions, as Q is quadratic: L_0 P0 = Q(P0, P0)); momentum decays at 1/tau
(collisions conserve it, the bath's friction removes it); at r = 1 the collision term vanishes
and L_k is the Kramers operator, whose spectrum is -n/tau - T_F tau k^2, n = 0, 1, 2, ...
(Risken, The Fokker-Planck Equation, ch. 10). At small k the density branch is -D k^2 + O(k^4);
the exact D of the discrete operator is the second-order perturbation

    D = -(sum_v v psi dv) / (sum_v r0 dv),     L_0 psi = v r0,     r0 = dP_s/dn,

and the moment closure (continuity, the exact 1D momentum balance d_t j + d_x (n <v^2>) = -j/tau,
and the temperature slaved to the local density, T = T_s(n)) predicts D = tau d(n T_s(n))/dn,
exact at order k^2 (the heat flux and the shape enter at k^4).

Free cooling (tau = inf) has no steady state: there L_k is the operator of the homogeneous
cooling state in the cooling solver's scaled variables (:mod:`kinetic.linear.hcs`), with k in
units of the mean free path's inverse and eigenvalues in units of the collision frequency.

Time response (:meth:`LinearizedFPB.density_response`): exp(L_k t) applied to the initial
perturbation by ``scipy.linalg.expm`` over the successive time intervals, not by the
eigen-expansion: L_k is far from normal (streaming against a diffusion in v), its eigenvectors
are ill-conditioned at large k, and an expansion in them loses digits; the scaled and squared
Pade exponential does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..grid import VelocityGrid
from ..operators import BathOperator, CollisionOperator
from ..params import ParameterError, Parameters

MODE_NAMES = ("density", "momentum", "energy")


@dataclass
class Mode:
    """An eigenvalue of L_k with its right eigenvector and its overlaps with the hydrodynamic
    fields (density 1, momentum v, energy v^2 - T, each normalised), the largest naming it;
    ``kinetic`` when none exceeds 0.5."""

    eigenvalue: complex
    vector: np.ndarray
    overlaps: dict
    label: str


#: the largest round-off of the streaming term allowed, relative to the slowest relaxation rate
STREAMING_ROUNDOFF = 1e-6


def max_wavenumber(params: Parameters, grid: VelocityGrid, temperature: float) -> float:
    """The largest |k| whose spectrum double precision resolves: the eigenvalues of L_k carry
    an absolute round-off of about eps ||L_k|| >= eps |k| vmax, which must stay below
    ``STREAMING_ROUNDOFF`` times the slowest relaxation rate, min(1/tau, Lambda n sqrt(T))
    (the bath's and the collisions'), so that the sign of every growth rate is right."""
    rate = min(1.0 / params.tau, params.Lambda * params.density * math.sqrt(temperature))
    return STREAMING_ROUNDOFF * rate / (np.finfo(float).eps * grid.vmax)


class LinearizedFPB:
    """L_k at wavenumber ``k`` around the homogeneous steady state of ``params``.

    Parameters
    ----------
    params : physical parameters. Finite tau: around the steady state. tau = inf: around the
        homogeneous cooling state, in scaled variables (:mod:`kinetic.linear.hcs`).
    k : wavenumber (any real; L_{-k} is the complex conjugate of L_k); for tau = inf in units
        of 1/l, l = 1/(Lambda n).
    grid : velocity grid (default :meth:`VelocityGrid.for_parameters`; for tau = inf the
        cooling solver's scaled grid, :func:`kinetic.homogeneous.cooling.scaled_grid`).
    steady : a steady state already solved on that grid (it is reused, not recomputed); for
        tau = inf an :class:`kinetic.linear.hcs.HCSOperator`.
    base : B + J(P0) of that steady state (:func:`linear_base`), to share between many k.
    """

    def __init__(self, params: Parameters, k: float, grid: VelocityGrid | None = None,
                 steady=None, base: np.ndarray | None = None):
        if not math.isfinite(k):
            raise ParameterError(f"k = {k!r} is invalid; valid: a finite number")
        self.params = params
        self.k = float(k)
        if params.free_cooling:
            self._init_cooling(grid, steady)
            return
        if steady is None:
            from ..homogeneous.steady import steady_state

            steady = steady_state(params, grid, error_estimate=False)
        self.steady = steady
        self.grid = steady.grid
        self.P0 = steady.P
        k_max = max_wavenumber(params, self.grid, steady.temperature)
        if abs(self.k) > k_max:
            raise ParameterError(
                f"k = {self.k:g} is out of range; valid range |k| <= {k_max:.3g} (beyond it the "
                "round-off of the streaming term, eps |k| vmax, exceeds 1e-6 of the slowest "
                "relaxation rate min(1/tau, Lambda n sqrt(T)))")
        self.base = linear_base(params, self.grid, self.P0) if base is None else base
        self.temperature = steady.temperature

    def _init_cooling(self, grid: VelocityGrid | None, hcs) -> None:
        """tau = inf: L_k of the HCS (scaled variables: <c^2> = 1, so T = 1 here)."""
        from .hcs import hcs_operator

        self.steady = hcs if hcs is not None else hcs_operator(self.params, grid)
        self.grid = self.steady.grid
        self.P0 = self.steady.f
        self.base = self.steady.base
        self.temperature = 1.0
        rate = 0.5 * self.steady.zeta        # the slowest rates are of order zeta* / 2
        k_max = STREAMING_ROUNDOFF * rate / (np.finfo(float).eps * self.grid.vmax)
        if abs(self.k) > k_max:
            raise ParameterError(
                f"k = {self.k:g} is out of range; valid range |k| <= {k_max:.3g} / l (beyond "
                "it the round-off of the streaming term, eps |k| cmax, exceeds 1e-6 of "
                "zeta*/2)")

    @property
    def matrix(self) -> np.ndarray:
        """L_k as a dense complex matrix."""
        return self.base - 1j * self.k * np.diag(self.grid.v)

    def eigenvalues(self) -> np.ndarray:
        """All eigenvalues, sorted by decreasing real part."""
        w = scipy.linalg.eigvals(self.matrix, check_finite=False, overwrite_a=True)
        return w[np.argsort(-w.real, kind="stable")]

    def modes(self, count: int | None = None) -> list[Mode]:
        """The ``count`` least damped modes (all by default) with their labels.

        Driven gas: a mode is named by the overlap of its perturbation (right eigenvector)
        with the fields. HCS (tau = inf): by the overlap of its left eigenvector, the
        observable it carries, with those of L_0's three hydrodynamic modes (1, c and the
        temperature mode's; :meth:`kinetic.linear.hcs.HCSOperator.hydrodynamic_observables`),
        so each is named exactly at k = 0. The right eigenvector of the density mode there,
        f* + d(c f*)/dc, is mostly a temperature change (a denser gas collides and cools
        faster), so the right-eigenvector overlaps would misname it."""
        cooling = self.params.free_cooling
        if cooling:
            w, U, V = scipy.linalg.eig(self.matrix, left=True, check_finite=False)
        else:
            w, V = scipy.linalg.eig(self.matrix, check_finite=False)
        order = np.argsort(-w.real, kind="stable")[:count]
        v, dv = self.grid.v, self.grid.dv
        T = self.temperature
        fields = self.steady.hydrodynamic_observables() if cooling else (
            np.ones_like(v), v / math.sqrt(T), (v * v - T) / T)
        norms = [math.sqrt(float(np.sum(f * f * self.P0) * dv)) for f in fields]
        out = []
        for i in order:
            phi = V[:, i]
            if cooling:
                # an observable psi against a field f, in the metric of P0
                psi = U[:, i]
                size = math.sqrt(float(np.sum(np.abs(psi) ** 2 * self.P0) * dv))
                ov = {name: float(abs(np.sum(np.conj(psi) * f * self.P0) * dv) / (nf * size))
                      for name, f, nf in zip(MODE_NAMES, fields, norms, strict=True)}
            else:
                # the overlap of a perturbation with a field, in the metric of P0: a mode
                # whose perturbation dP = P0 f has overlap 1 with the field f
                size = math.sqrt(float(np.sum(np.abs(phi) ** 2 / self.P0) * dv))
                ov = {name: float(abs(np.sum(f * phi) * dv) / (nf * size))
                      for name, f, nf in zip(MODE_NAMES, fields, norms, strict=True)}
            best = max(ov, key=ov.get)
            out.append(Mode(complex(w[i]), phi, ov, best if ov[best] > 0.5 else "kinetic"))
        return out

    def density_response(self, times) -> np.ndarray:
        """n_k(t) / n_k(0) (complex) for dP(v, 0) = eps P0(v), i.e. dP(x, v, 0) = eps P0(v)
        cos(k x): the real part is the amplitude of the cos(kx) density mode, the imaginary
        part that of sin(kx). exp(L_k dt) by scipy's expm over the successive intervals (module
        docstring)."""
        times = np.asarray(times, dtype=np.float64)
        if times.ndim != 1 or np.any(times < 0) or not np.all(np.isfinite(times)):
            raise ParameterError("times must be finite and non-negative")
        order = np.argsort(times, kind="stable")
        L = self.matrix
        x = self.P0.astype(np.complex128)
        n0 = float(self.P0.sum())
        out = np.empty(times.size, dtype=np.complex128)
        t = 0.0
        for i in order:
            dt = times[i] - t
            if dt > 0:
                with np.errstate(over="ignore", invalid="ignore"):   # refused below
                    x = scipy.linalg.expm(L * dt) @ x
                t = times[i]
            out[i] = x.sum() / n0
        if not np.all(np.isfinite(out)):
            norm = float(np.abs(L).sum(axis=1).max())
            raise ParameterError(
                f"the density response is not representable at these times: exp(L_k t) "
                f"overflows with ||L_k|| = {norm:.3g} (the bath's rate T_F/(tau dv^2)); valid: "
                f"times t with ||L_k|| t below about 1e15, here t <= {1e15 / norm:.3g}")
        return out

    def null_vector(self) -> np.ndarray:
        """r0 = dP_s/dn, the k = 0 density mode, with unit mass (L_0 r0 = 0)."""
        if self.params.free_cooling:
            raise ParameterError("the density derivative of the steady state is for finite "
                                 "tau (the HCS's density mode mixes with its temperature)")
        return _solve_constrained(self.base, np.zeros(self.grid.nv), self.P0, 1.0 /
                                  self.grid.dv)

    def diffusion_coefficient(self) -> float:
        """D of the density branch, -D k^2 + O(k^4), from the exact second-order perturbation
        of the discrete operator (module docstring)."""
        v, dv = self.grid.v, self.grid.dv
        r0 = self.null_vector()
        # v r0 has no mass (r0 is even), so L0 psi = v r0 is solvable; psi is fixed up to a
        # multiple of r0, which does not change sum v psi (r0 is even): fix it by sum psi = 0
        psi = _solve_constrained(self.base, v * r0, self.P0, 0.0)
        return float(-(v * psi).sum() * dv / (r0.sum() * dv))


def _solve_constrained(L0: np.ndarray, rhs: np.ndarray, P0: np.ndarray,
                       mass: float) -> np.ndarray:
    """Solve L0 x = rhs with sum x = mass: L0 is singular (1^T L0 = 0, so one row is implied
    by the others); the peak row of P0 is replaced by the constraint."""
    A = L0.copy()
    b = np.array(rhs, dtype=np.float64)
    m = int(np.argmax(P0))
    A[m, :] = 1.0
    b[m] = mass
    return np.linalg.solve(A, b)


def linear_base(params: Parameters, grid: VelocityGrid, P0: np.ndarray) -> np.ndarray:
    """B + J(P0): the real, k-independent part of L_k."""
    B = BathOperator(params, grid).dense()
    J = CollisionOperator(params, grid).jacobian(P0)
    return B + J


def closure_diffusion(params: Parameters, grid: VelocityGrid | None = None,
                      relative_step: float = 1e-3) -> float:
    """The moment-closure prediction D = tau d(n T_s(n))/dn, T_s(n) the kinetic steady
    temperature at density n (central difference of two steady solves on the same grid)."""
    from dataclasses import replace

    from ..homogeneous.steady import steady_state

    grid = grid if grid is not None else VelocityGrid.for_parameters(params)
    n = params.density
    h = relative_step * n
    pressures = []
    for dn in (-h, h):
        p = replace(params, density=n + dn)
        st = steady_state(p, grid, error_estimate=False)
        pressures.append((n + dn) * st.temperature)
    return params.tau * (pressures[1] - pressures[0]) / (2 * h)


def kramers_eigenvalues(k: float, tau: float, T_F: float, count: int) -> np.ndarray:
    """Exact spectrum of the Kramers operator (r = 1): -n/tau - T_F tau k^2, n = 0, 1, ..."""
    return -np.arange(count) / tau - T_F * tau * k * k
