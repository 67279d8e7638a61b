"""DSMC of the paper's Bird-like process, in 1D on the ring, homogeneous, and 2D.

Every step of length dt: the bath moves each particle (x += v dt, then the exact OU update of v,
with normal deviates drawn by the caller's numpy Generator: ``noise[step, k, d]``);
then each particle i in turn attempts a collision with probability p_i, with a partner j drawn
uniformly among its N_l(i) candidates (within distance l; all other particles in the homogeneous
variant), accepted with probability |g_ij| / g_max (hard rods) or 1 (Maxwell).

Mapping to the kinetic equation: a pair (i, j) then collides at the rate
(p_i / N_l(i) + p_j / N_l(j)) acc(g) / dt. Choosing p_i = N_l(i) Lambda dt g_max / (2 A) (hard rods;
g_max -> 1 for Maxwell), with A the volume of the collision window (2 l in 1D, L homogeneous,
pi l^2 in 2D), gives each pair the rate Lambda |g| / A: the Boltzmann collision rate
Lambda |g| P(x, v') of eq. (6) with the local density N_l / A, exactly, for any N, in the limit
dt, l -> 0. p_i > 1 cannot be honoured: it is clipped and counted (``stats[3]``), and the
driver refuses such steps.

Collision rules: 1D v_i' - v_j' = -r (v_i - v_j); 2D v_i' - v_j' = r |v_i - v_j| e with e a random
unit vector; the centre of mass velocity is kept, so energy loss is (1-r^2)/4 g^2 in both.
"""

import math

import numpy as np
from numba import njit

from .bath import ou_coefficients


@njit(cache=True)
def _bath(x, v, dt, tau, T_F, L, move, normals):
    """Move (x += v dt, periodic) and apply the exact OU update with the given normals
    (``normals[k, d]``; unused, may be empty, without a bath)."""
    n = v.shape[0]
    decay, kick = ou_coefficients(dt, tau, T_F)
    for k in range(n):
        if move:
            for d in range(x.shape[1]):
                xk = x[k, d] + v[k, d] * dt
                if xk >= L:
                    xk -= L
                elif xk < 0.0:
                    xk += L
                if xk >= L or xk < 0.0:
                    xk = xk % L
                x[k, d] = xk
        if kick > 0.0:
            for d in range(v.shape[1]):
                v[k, d] = v[k, d] * decay + kick * normals[k, d]


@njit(cache=True)
def _gmax(v):
    """Upper bound of |v_i - v_j|: the spread per component, combined."""
    s = 0.0
    for d in range(v.shape[1]):
        lo = v[0, d]
        hi = v[0, d]
        for k in range(v.shape[0]):
            lo = min(lo, v[k, d])
            hi = max(hi, v[k, d])
        s += (hi - lo) ** 2
    return math.sqrt(s)


@njit(cache=True)
def _collide_pair(v, i, j, r, hard_rods, g_max, stats):
    dim = v.shape[1]
    g2 = 0.0
    for d in range(dim):
        g2 += (v[i, d] - v[j, d]) ** 2
    g = math.sqrt(g2)
    if hard_rods and np.random.random() * g_max >= g:
        return
    if dim == 1:
        h = 0.5 * (1.0 + r) * (v[i, 0] - v[j, 0])
        v[i, 0] -= h
        v[j, 0] += h
    else:
        phi = 2.0 * math.pi * np.random.random()
        ex = math.cos(phi)
        ey = math.sin(phi)
        cx = 0.5 * (v[i, 0] + v[j, 0])
        cy = 0.5 * (v[i, 1] + v[j, 1])
        v[i, 0] = cx + 0.5 * r * g * ex
        v[i, 1] = cy + 0.5 * r * g * ey
        v[j, 0] = cx - 0.5 * r * g * ex
        v[j, 1] = cy - 0.5 * r * g * ey
    stats[0] += 1.0
    stats[1] += 0.25 * (1.0 - r * r) * g2


@njit(cache=True)
def dsmc_homogeneous_chunk(v, L, r, Lambda, hard_rods, tau, T_F, dt, n_steps, seed, noise,
                           stats):
    """Mean-field DSMC (no positions). stats: [0] collisions, [1] energy dissipated,
    [2] time integral of E (sampled after each step), [3] clipped attempts, [4] max p."""
    np.random.seed(seed)
    n = v.shape[0]
    dummy = np.zeros((n, 1))
    for step in range(n_steps):
        _bath(dummy, v, dt, tau, T_F, L, False, noise[step] if noise.shape[0] else noise[0:0, 0])
        g_max = _gmax(v) if hard_rods else 1.0
        p = (n - 1) * Lambda * dt * g_max / (2.0 * L)
        if p > stats[4]:
            stats[4] = p
        if p > 1.0:
            stats[3] += 1.0
        for i in range(n):
            if np.random.random() >= p:
                continue
            j = int(np.random.random() * (n - 1))
            if j >= i:
                j += 1
            _collide_pair(v, i, j, r, hard_rods, g_max, stats)
        e = 0.0
        for k in range(n):
            for d in range(v.shape[1]):
                e += 0.5 * v[k, d] ** 2
        stats[2] += e * dt


@njit(cache=True)
def _cell_sort(x, L, n_cells, cell_start, order):
    """Counting sort of particles by cell (cell size L / n_cells), per dimension flattened."""
    n = x.shape[0]
    dim = x.shape[1]
    total = n_cells ** dim
    counts = np.zeros(total + 1, dtype=np.int64)
    cell_of = np.empty(n, dtype=np.int64)
    for k in range(n):
        c = 0
        for d in range(dim):
            cd = int(x[k, d] / L * n_cells)
            if cd >= n_cells:
                cd = n_cells - 1
            c = c * n_cells + cd
        cell_of[k] = c
        counts[c + 1] += 1
    for c in range(total):
        counts[c + 1] += counts[c]
    for c in range(total + 1):
        cell_start[c] = counts[c]
    fill = counts[:total].copy()
    for k in range(n):
        c = cell_of[k]
        order[fill[c]] = k
        fill[c] += 1
    return cell_of


@njit(cache=True)
def _min_image2(x, i, j, L):
    """Squared minimum-image distance (positions are kept in [0, L))."""
    s = 0.0
    half = 0.5 * L
    for d in range(x.shape[1]):
        dx = x[i, d] - x[j, d]
        if dx > half:
            dx -= L
        elif dx < -half:
            dx += L
        s += dx * dx
    return s


@njit(cache=True)
def dsmc_spatial_chunk(x, v, L, r, Lambda, hard_rods, l, tau, T_F, dt, n_steps, seed,
                       noise, n_boxes, coll_box, stats):
    """DSMC with positions on a ring (x.shape[1] == 1) or a periodic square (== 2).

    stats: [0] collisions, [1] energy dissipated, [2] time integral of E, [3] clipped
    attempts (p_i > 1), [4] max p_i seen. coll_box counts collisions per box (along x)."""
    np.random.seed(seed)
    n, dim = x.shape
    n_cells = max(1, int(L / l))
    if n_cells < 3:
        n_cells = 1
    total = n_cells ** dim
    cell_start = np.empty(total + 1, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    cand = np.empty(n, dtype=np.int64)
    area = 2.0 * l if dim == 1 else math.pi * l * l
    l2 = l * l
    for step in range(n_steps):
        _bath(x, v, dt, tau, T_F, L, True, noise[step] if noise.shape[0] else noise[0:0, 0])
        cell_of = _cell_sort(x, L, n_cells, cell_start, order)
        g_max = _gmax(v) if hard_rods else 1.0
        for i in range(n):
            # candidates within l (neighbouring cells, minimum image)
            ncand = 0
            c = cell_of[i]
            lo = -1 if n_cells > 1 else 0
            hi = 2 if n_cells > 1 else 1
            if dim == 1:
                for dc in range(lo, hi):
                    cc = (c + dc) % n_cells
                    for s in range(cell_start[cc], cell_start[cc + 1]):
                        j = order[s]
                        if j != i and _min_image2(x, i, j, L) < l2:
                            cand[ncand] = j
                            ncand += 1
            else:
                cx = c // n_cells
                cy = c % n_cells
                for dx in range(lo, hi):
                    for dy in range(lo, hi):
                        cc = ((cx + dx) % n_cells) * n_cells + (cy + dy) % n_cells
                        for s in range(cell_start[cc], cell_start[cc + 1]):
                            j = order[s]
                            if j != i and _min_image2(x, i, j, L) < l2:
                                cand[ncand] = j
                                ncand += 1
            if ncand == 0:
                continue
            p = ncand * Lambda * dt * g_max / (2.0 * area)
            if p > stats[4]:
                stats[4] = p
            if p > 1.0:
                stats[3] += 1.0
            if np.random.random() >= p:
                continue
            j = cand[int(np.random.random() * ncand)]
            before = stats[0]
            _collide_pair(v, i, j, r, hard_rods, g_max, stats)
            if stats[0] > before:
                b = int(x[i, 0] / L * n_boxes)
                if b >= n_boxes:
                    b = n_boxes - 1
                coll_box[b] += 1
        e = 0.0
        for k in range(n):
            for d in range(dim):
                e += 0.5 * v[k, d] ** 2
        stats[2] += e * dt
