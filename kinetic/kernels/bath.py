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


@njit(cache=True, fastmath=False)
def bath_rows(P, lower, diag, upper, out):
    """out[row] = B P[row] for a batch of rows (tridiagonal product)."""
    nrows, nv = P.shape
    for row in range(nrows):
        out[row, 0] = diag[0] * P[row, 0] + upper[0] * P[row, 1]
        for k in range(1, nv - 1):
            out[row, k] = (lower[k] * P[row, k - 1] + diag[k] * P[row, k]
                           + upper[k] * P[row, k + 1])
        out[row, nv - 1] = lower[nv - 1] * P[row, nv - 2] + diag[nv - 1] * P[row, nv - 1]


def bath_matrix(v: np.ndarray, T_F: float, tau: float) -> sparse.csr_matrix:
    """The same operator as a sparse matrix (rows act on a column vector P)."""
    lower, diag, upper = bath_coefficients(v, T_F, tau)
    return sparse.diags([lower[1:], diag, upper[:-1]], [-1, 0, 1], format="csr")
