"""Free streaming d(vP)/dx, conservative and positivity-preserving: periodic rows and the
lines that walls make of them.

Every kernel acts on P[x, v] (rows are x cells, columns velocity cells) and uses the
monotonized central (MC) limited slope

    s_i = minmod(2 (P_i - P_{i-1}), (P_{i+1} - P_{i-1}) / 2, 2 (P_{i+1} - P_i)).

* :func:`shift_periodic` advances one periodic line (a velocity column of a ring, or the
  column pair that two specular walls join into a ring of twice the length) by c cells: the
  integer part exactly (a cyclic roll) and the fractional part a = c - floor(c) in [0, 1) by
  the limited upwind (MUSCL-Hancock) flux F_{i+1/2} = a (P_i + (1 - a) s_i / 2). The line's
  mass is conserved exactly; with a < 1 the update is TVD, hence positive. Second order in
  smooth regions.
* :func:`shift_open` is the same shift on an open line: nothing enters at its start (the
  caller deposits what a thermal wall emits), and what passes its end lands in the cells
  beyond it, where the caller reads it as the flux that reached the wall. Zero-gradient ghosts
  at both ends keep the slopes of the end cells inside the line (first order there).
* :func:`stream_rows` applies :func:`shift_periodic` to every column of a ring, and
  :func:`streaming_rate_rows` is the semi-discrete rate -v dP/dx with the limited upwind face
  values, for py-pde's own time steppers. Walls: :mod:`kinetic.kernels.walls`.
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
def shift_periodic(line, n, c, col, flux, out):
    """out[:n] = line[:n] shifted by c cells (any real c; periodic). ``col`` and ``flux``
    are scratch arrays of length >= n."""
    m = math.floor(c)
    a = c - m
    for i in range(n):
        col[i] = line[(i - m) % n]
    if a == 0.0:
        for i in range(n):
            out[i] = col[i]
        return
    for i in range(n):
        s = mc_slope(col[i - 1 if i > 0 else n - 1], col[i], col[i + 1 if i < n - 1 else 0])
        flux[i] = a * (col[i] + 0.5 * (1.0 - a) * s)
    for i in range(n):
        out[i] = col[i] - flux[i] + flux[i - 1 if i > 0 else n - 1]


@njit(cache=True, fastmath=False)
def shift_open(line, n, c, ext):
    """The open line line[:n] shifted by c >= 0 cells into ext[:n + floor(c) + 1]: ext[j] for
    j < n is the line's new content (nothing entered at its start), ext[n + q] the content of
    the q-th cell beyond its end. Returns floor(c). sum(ext) = sum(line) to round-off, and
    every entry is non-negative if the line is."""
    m = math.floor(c)
    a = c - m
    for j in range(n + m + 1):
        ext[j] = 0.0
    if a == 0.0:
        for i in range(n):
            ext[i + m] = line[i]
        return m
    for i in range(n):
        left = line[i - 1] if i > 0 else line[0]
        right = line[i + 1] if i < n - 1 else line[n - 1]
        f = a * (line[i] + 0.5 * (1.0 - a) * mc_slope(left, line[i], right))
        ext[i + m] += line[i] - f
        ext[i + m + 1] += f
    return m


@njit(cache=True, fastmath=False)
def stream_rows(P, shift, out):
    """out = P advected by ``shift[k]`` cells in column k (periodic in x)."""
    nx, nv = P.shape
    line = np.empty(nx)
    col = np.empty(nx)
    flux = np.empty(nx)
    res = np.empty(nx)
    for k in range(nv):
        for i in range(nx):
            line[i] = P[i, k]
        shift_periodic(line, nx, shift[k], col, flux, res)
        for i in range(nx):
            out[i, k] = res[i]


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
