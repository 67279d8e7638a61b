"""Independent references for the report: the 1D inelastic Maxwell model in free cooling, solved
exactly in Fourier space (no velocity grid, no collision table, nothing of ``kinetic``).

For Maxwell molecules a particle's velocity after a collision is q v + p w (p = (1-r)/2,
q = (1+r)/2, w an independent partner) at the rate Lambda n, so the characteristic function
phi(k, t) = <exp(i k v)> obeys, exactly,

    d phi(k)/dt = Lambda n [phi(q k) phi(p k) - phi(k)],

an equation that couples each k only to smaller ones (q, p < 1). It is integrated on a grid
uniform in ln k with a cubic spline for phi(q k), phi(p k) (below the grid the Taylor series in
the exact even moments, which obey a closed linear hierarchy), by classical RK4 in t; f(v, t)
is the cosine transform (1/pi) int_0^inf phi(k) cos(k v) dk by the trapezoid rule. The long-time
scaling solution is f(c) = 2 / (pi (1 + c^2)^2), phi = (1 + |k|) e^{-|k|} (Baldassarri, Marini
Bettolo Marconi and Puglisi, Europhys. Lett. 58, 14 (2002)).
"""

from __future__ import annotations

import math
from math import comb

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline


def maxwell_moments(r: float, t: np.ndarray, orders: int = 3, T0: float = 1.0) -> np.ndarray:
    """Even moments M_2, ..., M_{2 orders} at times t (Lambda n = 1) from a Gaussian at T0,
    from the closed hierarchy dM_2k/dt = sum_j C(2k, 2j) q^2j p^(2k-2j) M_2j M_(2k-2j) - M_2k."""
    p, q = (1 - r) / 2, (1 + r) / 2
    M0 = [T0 ** k * math.prod(range(1, 2 * k, 2)) for k in range(1, orders + 1)]

    def rhs(_t, M):
        M = np.concatenate([[1.0], M])
        return [sum(comb(2 * k, 2 * j) * q ** (2 * j) * p ** (2 * k - 2 * j) * M[j] * M[k - j]
                    for j in range(k + 1)) - M[k] for k in range(1, orders + 1)]

    t = np.atleast_1d(np.asarray(t, dtype=float))
    sol = solve_ivp(rhs, (0.0, max(float(t.max()), 1e-12)), M0, t_eval=np.sort(t),
                    rtol=1e-13, atol=1e-300, method="DOP853")
    out = np.empty((t.size, orders))
    out[np.argsort(t)] = sol.y.T
    return out


def maxwell_free_cooling(r: float, times, c: np.ndarray, T0: float = 1.0,
                         dt: float = 0.01, points_per_unit: float = 250.0) -> np.ndarray:
    """f(c, t) of free cooling from a Gaussian at T0, Lambda n = 1, in the scaled variable
    c = v / sqrt(T(t)) (unit mass and variance): one row per time in ``times``."""
    p, q = (1 - r) / 2, (1 + r) / 2
    times = np.asarray(times, dtype=float)
    t_end = float(times.max())
    T_end = T0 * math.exp(-2 * p * q * t_end)
    k_min, k_max = 1e-4 / math.sqrt(T0), 60.0 / math.sqrt(T_end)
    x = np.linspace(math.log(k_min), math.log(k_max),
                    int(points_per_unit * math.log(k_max / k_min)) + 1)
    k = np.exp(x)
    n_steps = int(math.ceil(t_end / dt))
    step = t_end / n_steps
    stage_times = np.unique(np.concatenate([np.arange(n_steps + 1) * step,
                                            (np.arange(n_steps) + 0.5) * step]))
    moments = dict(zip(np.round(stage_times, 12), maxwell_moments(r, stage_times, 3, T0),
                       strict=True))

    def phi_at(values: np.ndarray, kk: np.ndarray, t: float) -> np.ndarray:
        out = CubicSpline(x, values)(np.log(np.maximum(kk, k_min)))
        low = kk < k_min
        if np.any(low):
            M2, M4, M6 = moments[round(t, 12)]
            kl = kk[low]
            out[low] = 1 - M2 * kl ** 2 / 2 + M4 * kl ** 4 / 24 - M6 * kl ** 6 / 720
        return out

    def rhs(values: np.ndarray, t: float) -> np.ndarray:
        return phi_at(values, q * k, t) * phi_at(values, p * k, t) - values

    phi = np.exp(-0.5 * T0 * k ** 2)
    out = np.empty((times.size, c.size))
    t = 0.0
    targets = sorted(set(np.round(times / step).astype(int)))
    snapshots = {}
    if 0 in targets:
        snapshots[0] = phi.copy()
    for n in range(1, n_steps + 1):
        k1 = rhs(phi, t)
        k2 = rhs(phi + 0.5 * step * k1, t + 0.5 * step)
        k3 = rhs(phi + 0.5 * step * k2, t + 0.5 * step)
        k4 = rhs(phi + step * k3, t + step)
        phi = phi + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t = n * step
        if n in targets:
            snapshots[n] = phi.copy()
    for i, ti in enumerate(times):
        values = snapshots[int(round(ti / step))]
        sigma = math.sqrt(T0 * math.exp(-2 * p * q * ti))
        # cosine transform on a uniform k grid, fine enough for the largest |v| asked for
        v = c * sigma
        vmax = max(float(np.max(np.abs(v))), sigma)
        kk = np.linspace(0.0, 60.0 / sigma, int(60.0 / sigma / (0.25 / vmax)) + 2)
        ph = np.where(kk < k_min, 1.0, CubicSpline(x, values)(np.log(np.maximum(kk, k_min))))
        ph[kk > k_max] = 0.0
        w = np.full(kk.size, kk[1] - kk[0])
        w[0] = w[-1] = 0.5 * (kk[1] - kk[0])
        weights = ph * w
        fv = np.empty(v.size)
        for a in range(0, v.size, 256):              # in blocks: the cosine matrix is large
            fv[a:a + 256] = np.cos(np.outer(v[a:a + 256], kk)) @ weights / math.pi
        out[i] = fv * sigma
    return out


def maxwell_scaling_solution(c: np.ndarray) -> np.ndarray:
    """2 / (pi (1 + c^2)^2): unit mass and variance, tails c^-4."""
    return 2.0 / (math.pi * (1.0 + c * c) ** 2)
