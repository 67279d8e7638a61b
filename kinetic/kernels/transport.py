"""Free streaming d(vP)/dx on a periodic x grid, conservative and positivity-preserving.

Both kernels act on P[x, v] (rows are x cells, columns velocity cells) and use the monotonized
central (MC) limited slope

    s_i = minmod(2 (P_i - P_{i-1}), (P_{i+1} - P_{i-1}) / 2, 2 (P_{i+1} - P_i)).

* :func:`stream_rows` advances dP/dt + v dP/dx = 0 by one step: each column is shifted by
  c = v_k dt/dx cells, the integer part exactly (a periodic roll) and the fractional part
  a = c - floor(c) in [0, 1) by the limited upwind (MUSCL-Hancock) flux
  F_{i+1/2} = a (P_i + (1 - a) s_i / 2). Mass is conserved in every column exactly, so the
  momentum and energy of the whole ring are too; with a <= 1 the update is TVD, hence
  positive. Second order in smooth regions.
* :func:`streaming_rate_rows` is the semi-discrete rate -v dP/dx with the limited upwind face
  values, for py-pde's own time steppers.
"""

import math

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False)
def mc_slope(left, centre, right):
    dl = centre - left
    dr = right - centre
    if dl * dr <= 0.0:
        return 0.0
    s = 0.5 * (dl + dr)
    m = min(2.0 * abs(dl), 2.0 * abs(dr), abs(s))
    return m if s > 0.0 else -m


@njit(cache=True, fastmath=False)
def stream_rows(P, shift, out):
    """out = P advected by ``shift[k]`` cells in column k (periodic in x)."""
    nx, nv = P.shape
    col = np.empty(nx)
    flux = np.empty(nx)
    for k in range(nv):
        c = shift[k]
        m = math.floor(c)
        a = c - m
        for i in range(nx):
            col[i] = P[(i - m) % nx, k]
        if a == 0.0:
            for i in range(nx):
                out[i, k] = col[i]
            continue
        for i in range(nx):
            s = mc_slope(col[i - 1 if i > 0 else nx - 1], col[i], col[i + 1 if i < nx - 1 else 0])
            flux[i] = a * (col[i] + 0.5 * (1.0 - a) * s)
        for i in range(nx):
            out[i, k] = col[i] - flux[i] + flux[i - 1 if i > 0 else nx - 1]


@njit(cache=True, fastmath=False)
def streaming_rate_rows(P, v, dx, out):
    """out = -v dP/dx, limited upwind finite volumes, periodic in x."""
    nx, nv = P.shape
    face = np.empty(nx)
    for k in range(nv):
        vk = v[k]
        for i in range(nx):
            im = i - 1 if i > 0 else nx - 1
            ip = i + 1 if i < nx - 1 else 0
            if vk >= 0.0:
                face[i] = P[i, k] + 0.5 * mc_slope(P[im, k], P[i, k], P[ip, k])
            else:
                ipp = ip + 1 if ip < nx - 1 else 0
                face[i] = P[ip, k] - 0.5 * mc_slope(P[i, k], P[ip, k], P[ipp, k])
        for i in range(nx):
            im = i - 1 if i > 0 else nx - 1
            out[i, k] = -vk * (face[i] - face[im]) / dx
