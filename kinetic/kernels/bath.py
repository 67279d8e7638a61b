"""Fokker-Planck bath operator in flux form (Scharfetter-Gummel / Chang-Cooper exponential
fitting), with zero flux through the outer faces.

Continuous operator (per row):  B[P] = (1/tau) d(vP)/dv + (T_F/tau) d2P/dv2 = -dJ/dv,
with J = -(v P + T_F dP/dv)/tau.  Discretely, on face f between cells k = f and k + 1,

    J_f = (D/dv) [ Bern(-w_f) P_k - Bern(w_f) P_{k+1} ],   w_f = -v_f dv / T_F,  D = c T_F / tau,
    dP_k/dt = (J_{k-1/2} - J_{k+1/2}) / dv,                Bern(w) = w / (e^w - 1) > 0.

Properties, all exact on the grid:
* mass conservation (flux form, J = 0 on the two outer faces);
* positivity: the operator is an M-matrix generator (off-diagonals >= 0, columns sum to 0), so
  exp(t B) is a non-negative, mass-preserving matrix for every t >= 0;
* the sampled Gaussian P_k ~ exp(-v_k^2 / 2 T_F) is its null vector: J_f = 0 exactly because
  Bern(-w)/Bern(w) = e^w = exp(-(v_{k+1}^2 - v_k^2) / 2 T_F).

Energy consistency: expanding Bern to O(w^2), the discrete energy rate of the plain scheme is
``(1 - dv^2 / 4 T_F) (T_F - <v^2>) / tau + O(dv^4)`` per particle. The factor
``c = 1 / (1 - dv^2 / 4 T_F)`` multiplying the whole operator (it leaves the null vector
unchanged) makes the discrete energy balance d<v^2>/dt = 2 (T_F - <v^2>) / tau hold to O(dv^4).

The coefficients are computed once (:func:`bath_coefficients`); :func:`bath_rows` applies them
to a batch of rows and :func:`bath_matrix` assembles the same tridiagonal matrix.

Fourth order (:func:`bath_bands` with ``order = 4``, for centre values P_k = P(v_k)): the same
flux form, dP_k/dt = (H_{k+1/2} - H_{k-1/2}) / (tau dv) with H = v P + T_F dP/dv on the faces
at fourth order,

    H_{k+1/2} = (-F_{k-1} + 7 F_k + 7 F_{k+1} - F_{k+2}) / 12                      (F = v P)
              + T_F (P_{k-1} - 15 P_k + 15 P_{k+1} - P_{k+2}) / (12 dv),

so that the difference is the five-point derivative of v P plus T_F times the five-point second
derivative (error O(dv^4) at every cell). The first and last interior faces take the
second-order face values (F_k + F_{k+1})/2 + T_F (P_{k+1} - P_k)/dv, the outer faces zero flux:
mass is conserved exactly. The operator is pentadiagonal and not an M-matrix (its outer bands
are negative where the diffusion dominates), so exp(t B) is not guaranteed non-negative; the
Gaussian at T_F is its null vector to O(dv^4), not exactly, and no energy factor is needed (its
energy rate is exact to O(dv^4) already).

Both orders are applied as bands (:func:`bath_bands`, :func:`bath_band_rows`): ``bands[h + o,
k]`` is the coefficient of P_{k+o} in dP_k/dt, o = -h .. h (h = 1 or 2).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import sparse


def bernoulli(w: np.ndarray) -> np.ndarray:
    """Bern(w) = w / (e^w - 1), with Bern(0) = 1, accurate for all w."""
    w = np.asarray(w, dtype=np.float64)
    out = np.ones_like(w)
    nz = w != 0.0
    out[nz] = w[nz] / np.expm1(w[nz])
    return out


def energy_consistency_factor(dv: float, T_F: float) -> float:
    """c = 1 / (1 - dv^2 / (4 T_F)) (see the module docstring)."""
    x = dv * dv / (4.0 * T_F)
    if x >= 0.5:
        from ..params import ParameterError

        raise ParameterError(f"dv = {dv:g} is too coarse for T_F = {T_F:g} (need dv^2 < 2 T_F:"
                             f" nv > {2.0 / math.sqrt(2.0 * T_F):.3g} vmax)")
    return 1.0 / (1.0 - x)


def bath_coefficients(v: np.ndarray, T_F: float, tau: float) -> tuple[np.ndarray, ...]:
    """Tridiagonal coefficients (lower, diag, upper) of the bath operator on centres ``v``.

    ``dP_k/dt = lower[k] P_{k-1} + diag[k] P_k + upper[k] P_{k+1}``; lower[0] = upper[-1] = 0.
    For tau = inf all three are zero.
    """
    nv = v.shape[0]
    lower = np.zeros(nv)
    upper = np.zeros(nv)
    diag = np.zeros(nv)
    if math.isinf(tau):
        return lower, diag, upper
    dv = float(v[1] - v[0])
    faces = 0.5 * (v[1:] + v[:-1])
    w = -faces * dv / T_F
    D = energy_consistency_factor(dv, T_F) * T_F / tau
    to_upper = D / dv**2 * bernoulli(-w)   # coefficient of P_k in J_f / dv  (k -> k+1)
    to_lower = D / dv**2 * bernoulli(w)    # coefficient of P_{k+1} in -J_f / dv (k+1 -> k)
    # dP_k/dt = J_{k-1}/dv - J_k/dv
    upper[:-1] = to_lower                  # P_{k+1} feeds k through face k
    lower[1:] = to_upper                   # P_{k-1} feeds k through face k-1
    diag[:-1] -= to_upper
    diag[1:] -= to_lower
    return lower, diag, upper


def fourth_order_bands(v: np.ndarray, T_F: float, tau: float) -> np.ndarray:
    """The five bands of the fourth-order bath (module docstring), shape (5, nv)."""
    nv = v.shape[0]
    dv = float(v[1] - v[0])
    # H[f] on the interior face f between cells f - 1 and f (f = 1 .. nv - 1), as the
    # coefficients of P_{f-2} .. P_{f+1}
    H = np.zeros((nv + 1, nv))
    for f in range(1, nv):
        if 2 <= f <= nv - 2:
            cells = np.arange(f - 2, f + 2)
            H[f, cells] = (np.array([-1.0, 7.0, 7.0, -1.0]) / 12.0 * v[cells]
                           + T_F * np.array([1.0, -15.0, 15.0, -1.0]) / (12.0 * dv))
        else:
            H[f, f - 1] = 0.5 * v[f - 1] - T_F / dv
            H[f, f] = 0.5 * v[f] + T_F / dv
    B = (H[1:] - H[:-1]) / (tau * dv)
    bands = np.zeros((5, nv))
    for o in range(-2, 3):
        k = np.arange(max(0, -o), min(nv, nv - o))
        bands[2 + o, k] = B[k, k + o]
    return bands


def bath_bands(v: np.ndarray, T_F: float, tau: float, order: int = 2) -> np.ndarray:
    """The bath operator as bands (module docstring): three (order 2, the exponentially fitted
    scheme of :func:`bath_coefficients`) or five (order 4). All zero for tau = inf."""
    if order == 2:
        return np.stack(bath_coefficients(v, T_F, tau))
    if order != 4:
        raise ValueError(f"order = {order!r}: the bath is of order 2 or 4")
    if math.isinf(tau):
        return np.zeros((5, v.shape[0]))
    return fourth_order_bands(v, T_F, tau)


@njit(cache=True, fastmath=False)
def bath_band_rows(P, bands, out):
    """out[row] = B P[row] for a batch of rows, B as bands (:func:`bath_bands`). Each band is
    one pass over contiguous slices (vectorised; the sum over the bands runs from the lowest,
    as the tridiagonal product lower P[k-1] + diag P[k] + upper P[k+1] does)."""
    nrows, nv = P.shape
    nb = bands.shape[0]
    h = nb // 2
    if nb == 3:                   # order 2: the tridiagonal product in one fused pass
        lower, diag, upper = bands[0], bands[1], bands[2]
        for row in range(nrows):
            out[row, 0] = diag[0] * P[row, 0] + upper[0] * P[row, 1]
            for k in range(1, nv - 1):
                out[row, k] = (lower[k] * P[row, k - 1] + diag[k] * P[row, k]
                               + upper[k] * P[row, k + 1])
            out[row, nv - 1] = lower[nv - 1] * P[row, nv - 2] + diag[nv - 1] * P[row, nv - 1]
        return
    for row in range(nrows):
        dst_row = out[row]
        src_row = P[row]
        dst_row[:] = 0.0
        for b in range(nb):
            off = b - h
            k0 = max(0, -off)
            k1 = min(nv, nv - off)
            coef = bands[b, k0:k1]
            src = src_row[k0 + off:k1 + off]
            dst = dst_row[k0:k1]
            for k in range(k1 - k0):
                dst[k] += coef[k] * src[k]


def bath_matrix(v: np.ndarray, T_F: float, tau: float, order: int = 2) -> sparse.csr_matrix:
    """The same operator as a sparse matrix (rows act on a column vector P)."""
    return band_matrix(bath_bands(v, T_F, tau, order))


def band_matrix(bands: np.ndarray) -> sparse.csr_matrix:
    """The sparse matrix of :func:`bath_bands`' layout."""
    h = bands.shape[0] // 2
    nv = bands.shape[1]
    diagonals = [bands[h + o, max(0, -o):min(nv, nv - o)] for o in range(-h, h + 1)]
    return sparse.diags(diagonals, list(range(-h, h + 1)), format="csr")
