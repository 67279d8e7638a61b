"""Fluctuating kinetic theory: the linear noise approximation of the particle process whose mean
is the kinetic equation, and the structure factors it predicts.

The discrete kinetic equation is the mean of a Markov jump process of N particles on the
velocity cells (the particles' cell counts): the bath moves a particle to a neighbouring cell at
the rates of the discrete Fokker-Planck generator, a collision moves two (the pair rule, each
particle to one of two target cells with the tabulated weights; :mod:`kinetic.kernels.noise`),
streaming moves them in x. Around the homogeneous steady state its Gaussian fluctuations
(van Kampen's system-size expansion) obey, for the Fourier mode k of the cell counts,

    d dN_k / dt = L_k dN_k + xi_k,     <xi_k xi_k^H> = L B_k,

with L_k the linearised operator of :mod:`kinetic.linear.modes` and B_k the sum over events of
rate x E[J J^T] of the jumps J (per unit length, L the system's length). The equal-time
covariance solves the Lyapunov equation L_k C + C L_k^H + B_k = 0 (C per unit length), and

    S(k) = 1^T C 1 / n,          F(k, t) = 1^T exp(L_k t) C 1 / n.

The collision window of DSMC (partners uniform within l of a particle) enters where the jumping
particle and the perturbed or noisy one are partners, not the same particle: the cross parts of
the Jacobian and of the noise carry the window's Fourier factor w(k) = sin(k l)/(k l); l = 0 is
local collisions (w = 1). The velocities cross in a collision (the particle from the upper cell
takes the lower target), which matters only with a window: the particles keep their positions,
so at r = 1 a windowed collision swaps two velocities between x and x', a real jump of each
particle. The gas is still ideal at r = 1: swaps preserve the product of the Maxwellian and the
uniform positions, and with the bath's detailed balance S(k) = 1 at every k and window (with
local collisions nothing jumps at all).

At k -> 0 the fluctuating hydrodynamics of the overdamped density mode gives the limit: the
current j relaxes at 1/tau, so d_t n = tau d_x^2 (c^2 n) - tau d_x xi_j with c^2 = d(n T_s)/dn and
the bath's momentum noise <xi_j xi_j> = 2 n T_F / tau (collisions conserve momentum and add
none; the pressure's fluctuations enter at order k^4), hence

    S(0) = T_F / c^2 = tau T_F / D,

with D the density branch's diffusion coefficient (:meth:`kinetic.linear.modes.LinearizedFPB.
diffusion_coefficient`): 1 for the ideal gas, above 1 where the granular temperature falls with
the density (:func:`structure_factor_k0`).

The size parameter is the number of particles per mean free path (the Boltzmann-Grad limit), not
N: S(k) and F(k, t) are of order one, and their corrections to the mean (the next order of the
expansion) are of relative order one over the particles per mean free path.

The next order: the mean shift. The collision rate of a pair is quadratic in the densities, so
the mean of the jump process obeys the kinetic equation plus the collisions of the correlated
pairs: with h(v, v', s) the connected density of distinct pairs at separation s (the Fourier
transform of C_k - diag(counts): the covariance minus the self pairs of the Poisson part),
averaged over the partner's window,

    G(v, v') = int dk/2pi w(k) (C_k - diag(counts))    (a ring of length L: (1/L) sum over its
                                                         modes k = 2 pi m / L, m != 0),

the stationary mean is P0 + dP with (B + J(P0)) dP = -Q[G] and int dP dv = 0, Q[G] the
collision integral with the pair products P_i P_j replaced by G_ij (:meth:`FluctuatingFPB.
mean_shift`). C is of order n (the counts per unit length) and Q[G] of order Lambda n, against
Lambda n^2 for Q(P0, P0): at fixed Lambda n the relative shift falls as one over the particles per
unit length. Correlated pairs collide at smaller relative speeds, so they dissipate less and
the shift of T is positive. The k = 0 term of the ring (the fixed total N, a 1/N effect) is left
out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.optimize

from ..grid import VelocityGrid
from ..kernels.collision import collide_row
from ..kernels.noise import collision_jacobian_parts_row, collision_noise_row, require_order_2
from ..operators import BathOperator, CollisionOperator
from ..params import SCALE_MAX, ParameterError, Parameters


def bath_noise(L_bath: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Noise matrix of independent particles hopping between cells at the rates of the
    generator L_bath (columns: from, rows: to) with ``counts`` particles per cell:
    sum over k != k' of L[k', k] counts[k] (e_k' - e_k)(e_k' - e_k)^T, i.e. the symmetric
    part -(L diag(counts) + diag(counts) L^T) minus its diagonal deficit (exact)."""
    R = L_bath * counts[None, :]              # R[k', k]: rate of k -> k' hops
    np.fill_diagonal(R, 0.0)
    B = -(R + R.T)
    np.fill_diagonal(B, R.sum(axis=0) + R.sum(axis=1))
    return B


@dataclass
class MeanShift:
    """The mean shift of the particle process from the kinetic steady state (first order in one
    over the particles per mean free path).

    ``distribution_shift``: the shift of the mean distribution (units of P); ``temperature`` and
    ``kurtosis``: the kinetic values; ``temperature_shift`` (absolute) and ``kurtosis_shift``;
    ``quadrature_error``: estimates of the error of the k quadrature on the two shifts
    (``temperature``, ``kurtosis``); ``length``: the ring's length (None: the infinite line);
    ``modes``: the ring's modes summed one by one; ``wavenumbers``: the k evaluated."""

    distribution_shift: np.ndarray
    temperature: float
    kurtosis: float
    temperature_shift: float
    kurtosis_shift: float
    quadrature_error: dict = field(default_factory=dict)
    length: float | None = None
    modes: int = 0
    wavenumbers: int = 0

    @property
    def relative_temperature_shift(self) -> float:
        """dT / T."""
        return self.temperature_shift / self.temperature

    def summary(self) -> dict:
        return {"temperature": self.temperature, "kurtosis": self.kurtosis,
                "temperature_shift": self.temperature_shift,
                "relative_temperature_shift": self.relative_temperature_shift,
                "kurtosis_shift": self.kurtosis_shift,
                "quadrature_error": dict(self.quadrature_error), "length": self.length,
                "modes": self.modes, "wavenumbers": self.wavenumbers}


def checked_window(window) -> float:
    """DSMC's collision window l as a float in [0, SCALE_MAX] (ParameterError otherwise)."""
    try:
        ok = 0 <= float(window) <= SCALE_MAX
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ParameterError(f"window = {window!r} is invalid; valid range [0, {SCALE_MAX:g}]")
    return float(window)


def window_factor(k: float, window: float) -> float:
    """w(k) = sin(k l)/(k l), the average of exp(i k (x' - x)) over a partner uniform in
    (x - l, x + l); 1 for local collisions."""
    x = k * window
    return 1.0 if abs(x) < 1e-12 else math.sin(x) / x


#: the largest relative round-off of S(k) accepted (see FluctuatingFPB.min_wavenumber)
SK_ROUNDOFF = 1e-6


class FluctuatingFPB:
    """Structure factors of the particle process around the homogeneous steady state.

    Parameters
    ----------
    params : physical parameters (finite tau).
    grid : velocity grid (default :meth:`VelocityGrid.for_parameters`).
    window : DSMC's collision window l (0: local collisions, as in MD's limit).
    steady : a steady state already solved on that grid.
    """

    def __init__(self, params: Parameters, grid: VelocityGrid | None = None,
                 window: float = 0.0, steady=None):
        if params.free_cooling:
            raise ParameterError("fluctuations are around a driven steady state; tau = inf "
                                 "has none")
        window = checked_window(window)
        if steady is None:
            from ..homogeneous.steady import steady_state

            steady = steady_state(params, grid, error_estimate=False)
        self.params = params
        self.window = float(window)
        self.steady = steady
        self.grid = steady.grid
        require_order_2(self.grid)
        self.P0 = steady.P
        dv = self.grid.dv
        self.counts = self.P0 * dv                 # particles per unit length in each cell
        self.density = float(self.counts.sum())
        self.collision = coll = CollisionOperator(params, self.grid)
        nv = self.grid.nv
        self.J_self, self.J_cross = np.empty((nv, nv)), np.empty((nv, nv))
        collision_jacobian_parts_row(self.P0, *coll.tables, self.J_self, self.J_cross)
        self.B_self, self.B_cross = np.empty((nv, nv)), np.empty((nv, nv))
        collision_noise_row(self.P0, *coll.tables, dv, self.B_self, self.B_cross)
        self.L_bath = BathOperator(params, self.grid).dense()
        self.B_bath = bath_noise(self.L_bath, self.counts)
        self._covariances: dict[float, np.ndarray] = {}
        self._relaxations: dict[float, tuple] = {}

    def window_factor(self, k: float) -> float:
        return window_factor(k, self.window)

    def operator(self, k: float) -> np.ndarray:
        """L_k with the window: -i k v + B + J_self + w(k) J_cross."""
        w = self.window_factor(k)
        return (self.L_bath + self.J_self + w * self.J_cross
                - 1j * k * np.diag(self.grid.v))

    def noise(self, k: float) -> np.ndarray:
        """B_k per unit length: the bath's and the collisions' (cross part times w(k))."""
        return self.B_bath + self.B_self + self.window_factor(k) * self.B_cross

    def _eigen(self, k: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """L_k and its eigendecomposition L_k = V diag(lambda) V^{-1} (cached, the last k)."""
        key = float(k)
        if getattr(self, "_eigen_key", None) != key:
            L = self.operator(k)
            lam, V = np.linalg.eig(L)
            self._eigen_cache = (L, lam, V, np.linalg.inv(V))
            self._eigen_key = key
        return self._eigen_cache

    def covariance(self, k: float) -> np.ndarray:
        """C per unit length from L_k C + C L_k^H + B_k = 0 (k != 0: at k = 0 the mass is
        conserved and its fluctuation does not relax). Cached per k.

        Solved in the eigenbasis of L_k, C = V [(V^{-1} B V^{-H})_ab / -(lambda_a +
        conj(lambda_b))] V^H (one eigendecomposition, shared with F(k, t)); the residual of
        the Lyapunov equation is checked (relative 1e-9 of B), and where the eigenvectors are
        too ill-conditioned for it the Schur method (Bartels-Stewart) is used instead."""
        if k == 0.0:
            raise ParameterError("k = 0: the total mass is conserved, its fluctuation is fixed "
                                 "by the ensemble, not by the dynamics")
        key = float(k)
        if key not in self._covariances:
            L, lam, V, Vi = self._eigen(k)
            B = self.noise(k)
            inner = (Vi @ B @ Vi.conj().T) / -(lam[:, None] + lam.conj()[None, :])
            C = V @ inner @ V.conj().T
            residual = L @ C + C @ L.conj().T + B
            if not np.abs(residual).max() <= 1e-9 * np.abs(B).max():
                C = scipy.linalg.solve_continuous_lyapunov(L, -B)
            self._covariances = {key: 0.5 * (C + C.conj().T)}     # the last k only
        return self._covariances[key]

    def min_wavenumber(self) -> float:
        """The smallest |k| whose S(k) double precision resolves to 1e-6: the density mode
        relaxes at D k^2 while the Lyapunov solve carries a round-off of eps ||L_0||; their
        ratio, measured to bound the relative error of S(k) (0.2-0.7 times it at r = 0.5,
        0.7, 0.9 and tau = 1, 100, 0.01), is held below ``SK_ROUNDOFF``."""
        if not hasattr(self, "_k_min"):
            from ..linear.modes import LinearizedFPB

            D = LinearizedFPB(self.params, 0.0, self.grid, steady=self.steady
                              ).diffusion_coefficient()
            norm = float(np.abs(self.operator(0.0)).sum(axis=1).max())
            k_min = math.sqrt(np.finfo(float).eps * norm / (SK_ROUNDOFF * D)) \
                if D > 0 and math.isfinite(D) else math.inf
            # no rate at all above round-off (r = 1 and a bath slower than eps): nothing
            self._k_min = k_min if norm > 0 and k_min > 0 else math.inf
        return self._k_min

    def _check_k(self, k: float) -> float:
        from ..linear.modes import max_wavenumber

        try:
            k = float(k)
        except (TypeError, ValueError):
            raise ParameterError(f"k = {k!r} is not a number") from None
        k_min = self.min_wavenumber()
        k_max = max_wavenumber(self.params, self.grid, self.steady.temperature)
        if not k_min < k_max:
            raise ParameterError(
                "no wavenumber is resolved at these parameters: the relaxation rates are "
                f"below round-off (|k| would need {k_min:.3g} <= |k| <= {k_max:.3g})")
        if not (k_min <= abs(k) <= k_max):
            raise ParameterError(f"k = {k:g} is out of range; valid range {k_min:.3g} <= |k| "
                                 f"<= {k_max:.3g} (below it round-off swamps the density "
                                 "mode's rate D k^2, S(0) being structure_factor_k0; above "
                                 "it the streaming term's)")
        return k

    def structure_factor(self, k: float) -> float:
        """S(k) = <|n_k|^2> / N (|k| >= :meth:`min_wavenumber`)."""
        k = self._check_k(k)
        C = self.covariance(k)
        return float(C.sum().real / self.density)

    def _relaxation(self, k: float):
        """t -> F(k, t)/S(k) = 1^T exp(L_k t) C 1 / 1^T C 1 from one eigendecomposition of L_k
        (sum_j (1^T v_j) e^{lambda_j t} a_j, a = V^{-1} C 1), checked against expm at the
        slowest and the fastest time scales and two between (absolute 1e-5 of F/S, three
        orders below the statistical error of any measurement of it); where the eigenvectors
        are too ill-conditioned for that (at k v_max >> the collision rate) the function falls
        back to expm at each t."""
        key = float(k)
        if key in self._relaxations:
            return self._relaxations[key]
        x0 = self.covariance(k).sum(axis=1)
        L, lam, V, Vi = self._eigen(k)
        total = x0.sum()
        a = Vi @ x0
        w = V.sum(axis=0) * a / total

        def by_modes(t: float) -> float:
            return float((w * np.exp(lam * t)).sum().real)

        def by_expm(t: float) -> float:
            return float(((scipy.linalg.expm(L * t) @ x0).sum() / total).real)

        slow = 1.0 / max(np.abs(lam.real).min(), 1e-12)
        fast = 1.0 / max(np.abs(lam).max(), 1e-12)
        checks = (fast, math.sqrt(fast * slow), 0.1 * slow, slow)
        ok = all(abs(by_modes(t) - by_expm(t)) <= 1e-5 for t in checks)
        self._relaxations = {key: (by_modes if ok else by_expm, slow)}   # the last k only
        return self._relaxations[key]

    def intermediate(self, k: float, times) -> np.ndarray:
        """F(k, t) / S(k) at the given times."""
        f, _ = self._relaxation(self._check_k(k))
        return np.array([f(float(t)) if t > 0 else 1.0 for t in np.asarray(times, float)])

    def decay_time(self, k: float, t_max: float | None = None) -> float:
        """The first time at which F(k, t)/S(k) falls to 1/e (Brent's method on a doubling
        bracket from the slowest relaxation time down; inf if it has not fallen by t_max)."""
        F, slow = self._relaxation(self._check_k(k))

        def f(t: float) -> float:
            return F(t) - math.exp(-1)

        t_max = 1e3 * slow if t_max is None else t_max
        hi = min(1.0 / max(abs(k) * float(np.abs(self.grid.v).max()), 1e-12), slow)
        lo = 0.0
        while f(hi) > 0:
            lo, hi = hi, 2 * hi
            if hi > t_max:
                return math.inf
        return float(scipy.optimize.brentq(f, lo, hi, xtol=1e-12 * hi, rtol=1e-10))

    # ---------------------------------------------------------------- the mean shift
    def connected_pairs(self, k: float) -> np.ndarray:
        """w(k) Re(C_k - diag(counts)): the window-weighted Fourier transform of the connected
        density of distinct pairs (counts per unit length squared; even in k)."""
        C = self.covariance(k)
        return self.window_factor(k) * (C.real - np.diag(self.counts))

    def _scales(self) -> tuple[float, float]:
        """The slowest and the fastest wavenumber scales: the hydrodynamic width 1/(tau s) and
        the inverse mean free path nu/s (s the thermal speed, nu the mean collision
        frequency), ordered."""
        s = math.sqrt(self.steady.temperature)
        nu = float(self.collision.frequency(self.P0)
                   @ self.P0 * self.grid.dv / self.density)
        a, b = 1.0 / (self.params.tau * s), max(nu, 1e-300) / s
        return min(a, b), max(a, b)

    def _integral(self, k_lo: float, k_hi: float, per_decade: int
                  ) -> tuple[np.ndarray, np.ndarray, list[float]]:
        """int_{k_lo}^{k_hi} dk/2pi (both signs of k: 1/pi over k > 0) of the connected pairs,
        by the trapezoid rule in ln k, and the same with every second point (its difference
        estimates the error)."""
        n = max(2 * math.ceil(per_decade * math.log10(k_hi / k_lo) / 2), 4) + 1
        ks = np.exp(np.linspace(math.log(k_lo), math.log(k_hi), n))
        H = np.array([self.connected_pairs(k) * k for k in ks])
        u = np.log(ks)
        fine = scipy.integrate.trapezoid(H, u, axis=0) / math.pi
        coarse = scipy.integrate.trapezoid(H[::2], u[::2], axis=0) / math.pi
        return fine, coarse, ks.tolist()

    def pair_correlation(self, length: float | None = None, per_decade: int = 8,
                         modes: int = 32) -> tuple[np.ndarray, list[np.ndarray], int, int]:
        """G = int dk/2pi w(k) (C_k - diag(counts)) (counts per unit length squared) on the
        infinite line, or (1/L) sum_{m != 0} over the ring's modes k = 2 pi m / L. Returns
        (G, alternatives whose differences from G estimate the quadrature's errors (one per
        source: the trapezoid rule's, the midpoint rule's), the modes summed one by one, the
        wavenumbers evaluated).

        The integrand is flat below the hydrodynamic width k_h = 1/(tau s) and decays beyond
        the inverse mean free path: the line's integral runs over [1e-3, 1e3] times those
        scales in ln k (per_decade points per decade), plus [0, k_lo] at the integrand's value
        there. A ring's first ``modes`` modes are summed one by one (where the integrand may
        vary on the modes' spacing, when k_h L / 2 pi is of order one); beyond, the sum is the
        integral from the next half spacing on (the midpoint rule, whose error is estimated by
        the same comparison on the last half of the summed modes)."""
        slow, fast = self._scales()
        k_lo, k_hi = 1e-3 * slow, 1e3 * fast
        if length is None:
            fine, coarse, ks = self._integral(k_lo, k_hi, per_decade)
            flat = self.connected_pairs(k_lo) * k_lo / math.pi
            return fine + flat, [coarse + flat], 0, len(ks) + 1
        if not (length > 0 and math.isfinite(length)):
            raise ParameterError(f"length = {length!r} is invalid; valid range (0, inf)")
        spacing = 2 * math.pi / length
        by_mode = [self.connected_pairs(m * spacing) for m in range(1, modes + 1)]
        explicit = 2.0 * sum(by_mode) / length
        start = (modes + 0.5) * spacing
        if start >= k_hi:
            return explicit, [], modes, modes
        fine, coarse, ks = self._integral(start, k_hi, per_decade)
        # the midpoint rule's error on the last summed half: those modes one by one against
        # the integral over their cells
        half = modes // 2
        over_cells, _, _ = self._integral((half + 0.5) * spacing, start, per_decade)
        by_modes = 2.0 * sum(by_mode[half:]) / length
        G = explicit + fine
        return G, [explicit + coarse, G + over_cells - by_modes], modes, modes + 2 * len(ks)

    def collide_pairs(self, G: np.ndarray) -> np.ndarray:
        """Q[G]: the discrete collision integral with the pair products P_i P_j replaced by
        G_ij (G symmetric, units of P^2), from the bilinear kernel on the eigenvectors of G."""
        coll = self.collision
        lam, U = np.linalg.eigh(0.5 * (G + G.T))
        nv = self.grid.nv
        out = np.zeros(nv)
        q = np.empty(nv)
        scratch = np.empty(nv)
        for m in range(nv):
            if lam[m] != 0.0:
                collide_row(np.ascontiguousarray(U[:, m]), *coll.tables, q, scratch)
                out += lam[m] * q
        return out

    def shift_from_pairs(self, G: np.ndarray) -> tuple[np.ndarray, float, float]:
        """dP from (B + J(P0)) dP = -Q[G / dv^2], int dP dv = 0 (bordered with the null
        vector), and the shifts of T and of the kurtosis it makes."""
        dv = self.grid.dv
        nv = self.grid.nv
        L0 = self.L_bath + self.J_self + self.J_cross
        null = np.linalg.svd(L0)[2][-1]
        A = np.zeros((nv + 1, nv + 1))
        A[:nv, :nv] = L0
        A[:nv, nv] = null
        A[nv, :nv] = dv
        rhs = np.zeros(nv + 1)
        rhs[:nv] = -self.collide_pairs(G / (dv * dv))
        dP = np.linalg.solve(A, rhs)[:nv]
        v2 = self.grid.v ** 2
        m2 = float(v2 @ self.P0) * dv
        m4 = float((v2 * v2) @ self.P0) * dv
        dm2 = float(v2 @ dP) * dv
        dm4 = float((v2 * v2) @ dP) * dv
        K = m4 * self.density / (m2 * m2)
        return dP, dm2 / self.density, K * (dm4 / m4 - 2.0 * dm2 / m2)

    def mean_shift(self, length: float | None = None, per_decade: int = 8,
                   modes: int = 32) -> MeanShift:
        """The first-order mean shift of the particle process from the kinetic steady state
        (module docstring), on the infinite line or on a ring of the given length, with the
        quadrature's error estimate. Its grid error is that of S(k) (compare grids)."""
        G, alternatives, modes, nk = self.pair_correlation(length, per_decade, modes)
        dP, dT, dK = self.shift_from_pairs(G)
        err_T = err_K = 0.0
        for alt in alternatives:
            _, dT_alt, dK_alt = self.shift_from_pairs(alt)
            err_T += abs(dT - dT_alt)
            err_K += abs(dK - dK_alt)
        return MeanShift(distribution_shift=dP, temperature=self.steady.temperature,
                         kurtosis=self.steady.kurtosis,
                         temperature_shift=dT, kurtosis_shift=dK,
                         quadrature_error={"temperature": err_T, "kurtosis": err_K},
                         length=length, modes=modes, wavenumbers=nk)

    def velocity_structure(self, k: float) -> dict:
        """The k-dependent temperature and momentum fluctuations per particle:
        <|sum_i v_i e^{-ikx_i}|^2>/N and <|sum_i (v_i^2 - T) e^{-ikx_i}|^2> / (N T^2)."""
        C = self.covariance(self._check_k(k))
        v = self.grid.v
        T = self.steady.temperature
        e = v * v - T
        return {"momentum": float((v @ C @ v).real / self.density),
                "energy": float((e @ C @ e).real / (self.density * T * T))}


def structure_factor_k0(params: Parameters, grid: VelocityGrid | None = None,
                        steady=None) -> float:
    """The fluctuating-hydrodynamics limit S(0) = tau T_F / D (module docstring)."""
    from ..linear.modes import LinearizedFPB

    D = LinearizedFPB(params, 0.0, grid, steady=steady).diffusion_coefficient()
    return params.tau * params.T_F / D

