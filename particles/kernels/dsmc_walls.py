"""1D DSMC between walls at x = 0 and x = L (specular or thermal), with or without the bath.

Every step of length dt (the paper's Bird-like process of :mod:`.dsmc`, on a segment):

1. free flight x += v dt with the walls: a specular wall reverses v (x -> -x, or 2L - x); a
   thermal wall at T_w re-emits the particle into the box with |v| drawn from the
   flux-weighted half-Maxwellian |v| exp(-v^2 / 2 T_w) / T_w (|v| = sqrt(-2 T_w ln U)), for
   the rest of the step, so no particle is lost; a flight may meet several walls;
2. the exact Ornstein-Uhlenbeck update of v over dt (without a bath, tau = inf, nothing);
3. collisions: each particle k attempts with probability p_k = N_l(k) q_k with one of its
   N_l(k) candidates within distance l (chosen uniformly), accepted with probability
   |g| / g_max (hard rods) or 1 (Maxwell), where

       q_k = Lambda dt g_max / (2 A_k),    A_k = min(x_k + l, L) - max(x_k - l, 0)

   is the length of k's collision window inside the box. A pair then collides at the rate
   Lambda |g| (1/A_i + 1/A_j) / 2 per unit time: the Boltzmann rate Lambda |g| P(x, v')
   with the local density N_l / A, also within l of a wall (where a window of 2 l would
   count the density half). A candidate set for which g_max bounds |g| too loosely (p_k > 1)
   draws its partner with weights |g_kj| directly (the same law); only a true total above 1
   is clipped, counted and refused by the driver.

The particles are kept sorted by position (an insertion sort after the flights), so the
candidates of k are the contiguous indices back[k]..front[k] (two pointers). Labels are not
kept.
"""

import math

import numpy as np
from numba import njit

from .bath import ou_coefficients
from .rng import fill_standard_normal, fill_uniform, seed_state, uniform

SPECULAR = 0
THERMAL = 1


@njit(inline="always")
def _emit_speed(T, state):
    """|v| of a particle leaving a thermal wall at T (flux-weighted half-Maxwellian)."""
    return math.sqrt(-2.0 * T * math.log(1.0 - uniform(state)))


@njit(cache=True)
def flights_with_walls(x, v, dt, L, left, right, T_left, T_right, state, heat, hits):
    """Free flight of every particle over dt between the walls (module docstring, step 1).
    heat[w] += the energy wall w put in (re-emitted minus arriving v^2 / 2); hits[w] += the
    particles that reached wall w."""
    for k in range(x.shape[0]):
        vk = v[k]
        xk = x[k] + vk * dt
        while xk < 0.0 or xk > L:
            if xk < 0.0:
                hits[0] += 1.0
                if left == SPECULAR:
                    vk = -vk
                    xk = -xk
                else:
                    rest = xk / vk                   # time left after the hit (> 0)
                    w = _emit_speed(T_left, state)
                    heat[0] += 0.5 * (w * w - vk * vk)
                    vk = w
                    xk = w * rest
            else:
                hits[1] += 1.0
                if right == SPECULAR:
                    vk = -vk
                    xk = 2.0 * L - xk
                else:
                    rest = (xk - L) / vk
                    w = -_emit_speed(T_right, state)
                    heat[1] += 0.5 * (w * w - vk * vk)
                    vk = w
                    xk = L + w * rest
        x[k] = min(max(xk, 0.0), L)
        v[k] = vk


@njit(cache=True)
def _insertion_sort(x, v):
    for k in range(1, x.shape[0]):
        xk = x[k]
        if xk >= x[k - 1]:
            continue
        vk = v[k]
        m = k
        while m > 0 and x[m - 1] > xk:
            x[m] = x[m - 1]
            v[m] = v[m - 1]
            m -= 1
        x[m] = xk
        v[m] = vk


@njit(cache=True)
def segment_windows(x, l, back, front):
    """For sorted x: the particles at distance < l from x[k] are back[k]..k-1 and
    k+1..front[k] (two pointers, O(N))."""
    n = x.shape[0]
    bk = 0
    fr = 0
    for k in range(n):
        while x[k] - x[bk] >= l:
            bk += 1
        if fr < k:
            fr = k
        while fr + 1 < n and x[fr + 1] - x[k] < l:
            fr += 1
        back[k] = bk
        front[k] = fr


@njit(inline="always")
def _member(k, m, back_k):
    """The m-th candidate of k (skipping k itself)."""
    j = back_k + m
    return j + (j >= k)


@njit(cache=True)
def dsmc_walls_chunk(x, v, L, r, Lambda, hard_rods, l, tau, T_F, dt, n_steps, seed, left,
                     right, T_left, T_right, n_boxes, coll_box, stats):
    """``n_steps`` steps of the walls DSMC (module docstring) on x, v of shape (N,) (permuted
    in place into position order). stats: [0] collisions, [1] energy dissipated, [2] time
    integral of E (after each step), [3] attempts whose probability exceeded 1, [4] the
    largest p, [5] the step at which [3] first happened (the chunk returns at its end), [6]
    and [7] the heat put in by the walls at 0 and L, [8] and [9] the particles that reached
    them. coll_box counts collisions per box."""
    state = seed_state(seed)
    n = x.shape[0]
    back = np.empty(n, dtype=np.int64)
    front = np.empty(n, dtype=np.int64)
    noise = np.empty(n)
    draws = np.empty(n)
    heat = np.zeros(2)
    hits = np.zeros(2)
    decay, kick = ou_coefficients(dt, tau, T_F)
    box_scale = n_boxes / L
    for k in range(n):
        x[k] = min(max(x[k], 0.0), L)
    _insertion_sort(x, v)
    for _step in range(n_steps):
        heat[0] = heat[1] = hits[0] = hits[1] = 0.0
        flights_with_walls(x, v, dt, L, left, right, T_left, T_right, state, heat, hits)
        if kick > 0.0:
            fill_standard_normal(state, noise)
            for k in range(n):
                v[k] = v[k] * decay + kick * noise[k]
        _insertion_sort(x, v)
        lo = np.inf
        hi = -np.inf
        energy = 0.0
        for k in range(n):
            lo = min(lo, v[k])
            hi = max(hi, v[k])
            energy += 0.5 * v[k] * v[k]
        g_max = (hi - lo) if hard_rods else 1.0
        stats[6] += heat[0]
        stats[7] += heat[1]
        stats[8] += hits[0]
        stats[9] += hits[1]
        if not g_max > 0.0:
            stats[2] += energy * dt
            continue
        segment_windows(x, l, back, front)
        fill_uniform(state, draws)
        collisions = 0.0
        dissipated = 0.0
        for k in range(n):
            ncand = front[k] - back[k]
            if ncand <= 0:
                continue
            area = min(x[k] + l, L) - max(x[k] - l, 0.0)
            q = Lambda * dt * g_max / (2.0 * area)
            p = ncand * q
            j = k
            if hard_rods and p > 1.0:
                # g_max bounds |g| too loosely here: draw the partner with weights |g_kj|
                per_speed = q / g_max
                total = 0.0
                for m in range(ncand):
                    total += abs(v[k] - v[_member(k, m, back[k])])
                p = total * per_speed
                if p > stats[4]:
                    stats[4] = p
                if p > 1.0:
                    stats[3] += 1.0
                if draws[k] >= p:
                    continue
                target = draws[k] / per_speed
                for m in range(ncand):
                    j = _member(k, m, back[k])
                    target -= abs(v[k] - v[j])
                    if target < 0.0:
                        break
            else:
                if p > stats[4]:
                    stats[4] = p
                if draws[k] >= p:
                    continue
                j = _member(k, int(uniform(state) * ncand), back[k])
                if hard_rods and uniform(state) * g_max >= abs(v[k] - v[j]):
                    continue
            g = v[k] - v[j]
            kick_c = 0.5 * (1.0 + r) * g
            v[k] -= kick_c
            v[j] += kick_c
            loss = 0.25 * (1.0 - r * r) * g * g
            dissipated += loss
            collisions += 1.0
            coll_box[min(int(x[k] * box_scale), n_boxes - 1)] += 1
        stats[0] += collisions
        stats[1] += dissipated
        stats[2] += (energy - dissipated) * dt
        if stats[3] > 0.0:
            stats[5] = _step
            return
