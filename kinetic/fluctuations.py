"""Fluctuating kinetic theory: the linear noise approximation of the particle process whose mean
is the kinetic equation, and the structure factors it predicts.

The discrete kinetic equation is the mean of a Markov jump process of N particles on the
velocity cells (the particles' cell counts): the bath moves a particle to a neighbouring cell at
the rates of the discrete Fokker-Planck generator, a collision moves two (the pair rule, each
particle to one of two target cells with the tabulated weights; :mod:`kinetic.kernels.noise`),
streaming moves them in x. Around the homogeneous steady state its Gaussian fluctuations
(van Kampen's system-size expansion) obey, for the Fourier mode k of the cell counts,

    d dN_k / dt = L_k dN_k + xi_k,     <xi_k xi_k^H> = L B_k,

with L_k the linearised operator of :mod:`kinetic.linear` and B_k the sum over events of
rate x E[J J^T] of the jumps J (per unit length, L the system's length). The equal-time
covariance solves the Lyapunov equation L_k C + C L_k^H + B_k = 0 (C per unit length), and

    S(k) = 1^T C 1 / n,          F(k, t) = 1^T exp(L_k t) C 1 / n.

The collision window of DSMC (partners uniform within l of a particle) enters where the jumping
particle and the perturbed or noisy one are partners, not the same particle: the cross parts of
the Jacobian and of the noise carry the window's Fourier factor w(k) = sin(k l)/(k l); l = 0 is
local collisions (w = 1). For r = 1 the collisions only exchange velocities, nothing jumps, and
the gas is ideal: S(k) = 1 (the bath's noise and its drift satisfy detailed balance).

At k -> 0 the fluctuating hydrodynamics of the overdamped density mode gives the limit: the
current j relaxes at 1/tau, so d_t n = tau d_x^2 (c^2 n) - tau d_x xi_j with c^2 = d(n T_s)/dn and
the bath's momentum noise <xi_j xi_j> = 2 n T_F / tau (collisions conserve momentum and add
none; the pressure's fluctuations enter at order k^4), hence

    S(0) = T_F / c^2 = tau T_F / D,

with D the density branch's diffusion coefficient (:meth:`kinetic.linear.LinearizedFPB.
diffusion_coefficient`): 1 for the ideal gas, above 1 where the granular temperature falls with
the density (:func:`structure_factor_k0`).

The size parameter is the number of particles per mean free path (the Boltzmann-Grad limit), not
N: S(k) and F(k, t) are of order one, and their corrections to the mean (the next order of the
expansion) are of relative order one over the particles per mean free path.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from .grid import VelocityGrid
from .kernels.noise import collision_jacobian_parts_row, collision_noise_row
from .operators import BathOperator, CollisionOperator
from .params import ParameterError, Parameters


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
        if not (window >= 0 and math.isfinite(window)):
            raise ParameterError(f"window = {window!r} is invalid; valid range [0, inf)")
        if steady is None:
            from .steady import steady_state

            steady = steady_state(params, grid, error_estimate=False)
        self.params = params
        self.window = float(window)
        self.steady = steady
        self.grid = steady.grid
        self.P0 = steady.P
        dv = self.grid.dv
        self.counts = self.P0 * dv                 # particles per unit length in each cell
        self.density = float(self.counts.sum())
        coll = CollisionOperator(params, self.grid)
        nv = self.grid.nv
        self.J_self, self.J_cross = np.empty((nv, nv)), np.empty((nv, nv))
        collision_jacobian_parts_row(self.P0, *coll.tables, self.J_self, self.J_cross)
        self.B_self, self.B_cross = np.empty((nv, nv)), np.empty((nv, nv))
        collision_noise_row(self.P0, *coll.tables, dv, self.B_self, self.B_cross)
        self.L_bath = BathOperator(params, self.grid).dense()
        self.B_bath = bath_noise(self.L_bath, self.counts)

    def window_factor(self, k: float) -> float:
        """w(k) = sin(k l)/(k l), the average of exp(i k (x' - x)) over a partner uniform in
        (x - l, x + l); 1 for local collisions."""
        x = k * self.window
        return 1.0 if abs(x) < 1e-12 else math.sin(x) / x

    def operator(self, k: float) -> np.ndarray:
        """L_k with the window: -i k v + B + J_self + w(k) J_cross."""
        w = self.window_factor(k)
        return (self.L_bath + self.J_self + w * self.J_cross
                - 1j * k * np.diag(self.grid.v))

    def noise(self, k: float) -> np.ndarray:
        """B_k per unit length: the bath's and the collisions' (cross part times w(k))."""
        return self.B_bath + self.B_self + self.window_factor(k) * self.B_cross

    def covariance(self, k: float) -> np.ndarray:
        """C per unit length from L_k C + C L_k^H + B_k = 0 (k != 0: at k = 0 the mass is
        conserved and its fluctuation does not relax)."""
        if k == 0.0:
            raise ParameterError("k = 0: the total mass is conserved, its fluctuation is fixed "
                                 "by the ensemble, not by the dynamics")
        C = scipy.linalg.solve_continuous_lyapunov(self.operator(k), -self.noise(k))
        return 0.5 * (C + C.conj().T)

    def structure_factor(self, k: float) -> float:
        """S(k) = <|n_k|^2> / N."""
        C = self.covariance(k)
        return float(C.sum().real / self.density)

    def intermediate(self, k: float, times) -> np.ndarray:
        """F(k, t) / S(k) at the given times (expm over the successive intervals)."""
        C = self.covariance(k)
        L = self.operator(k)
        times = np.asarray(times, dtype=np.float64)
        order = np.argsort(times, kind="stable")
        x = C.sum(axis=1)                          # C 1
        total = x.sum()
        out = np.empty(times.size)
        t = 0.0
        for i in order:
            dt = times[i] - t
            if dt > 0:
                x = scipy.linalg.expm(L * dt) @ x
                t = times[i]
            out[i] = float((x.sum() / total).real)
        return out

    def decay_time(self, k: float, t_max: float | None = None) -> float:
        """The first time at which F(k, t)/S(k) falls to 1/e (bisection on a doubling bracket;
        inf if it has not fallen by t_max)."""
        L = self.operator(k)
        C1 = self.covariance(k).sum(axis=1)
        total = C1.sum()

        def f(t: float) -> float:
            return float(((scipy.linalg.expm(L * t) @ C1).sum() / total).real) - math.exp(-1)

        hi = 1.0 / max(abs(np.linalg.eigvals(L)).min(), 1e-12)
        t_max = 1e3 * hi if t_max is None else t_max
        lo = 0.0
        while f(hi) > 0:
            lo, hi = hi, 2 * hi
            if hi > t_max:
                return math.inf
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if f(mid) > 0:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-10 * hi:
                break
        return 0.5 * (lo + hi)

    def velocity_structure(self, k: float) -> dict:
        """The k-dependent temperature and momentum fluctuations per particle:
        <|sum_i v_i e^{-ikx_i}|^2>/N and <|sum_i (v_i^2 - T) e^{-ikx_i}|^2> / (N T^2)."""
        C = self.covariance(k)
        v = self.grid.v
        T = self.steady.temperature
        e = v * v - T
        return {"momentum": float((v @ C @ v).real / self.density),
                "energy": float((e @ C @ e).real / (self.density * T * T))}


def structure_factor_k0(params: Parameters, grid: VelocityGrid | None = None,
                        steady=None) -> float:
    """The fluctuating-hydrodynamics limit S(0) = tau T_F / D (module docstring)."""
    from .linear import LinearizedFPB

    D = LinearizedFPB(params, 0.0, grid, steady=steady).diffusion_coefficient()
    return params.tau * params.T_F / D

