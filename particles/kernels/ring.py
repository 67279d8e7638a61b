"""Event-driven MD of N point particles on a ring with a Langevin bath (Puglisi et al. 1998).

Positions are unwrapped and ordered, x_0 <= x_1 <= ... <= x_{N-1} <= x_0 + L (particles never
pass in 1D); pair p is (p, p+1), pair N-1 is (N-1, 0) across the seam. Each particle carries the
time of its last update (lazy positions). Between bath steps the motion is ballistic with exact
collisions taken from an indexed heap of the N pair-collision times: a collision touches two
particles, so only three keys change (O(log N) per collision).

Collision rule: g = v_i - v_j > 0 (approaching),
    v_i' = v_i - (1+r)/2 g,  v_j' = v_j + (1+r)/2 g   (momentum exact; energy loss (1-r^2)/4 g^2).
Regularisation of inelastic collapse: if g < delta the collision is elastic (velocities
exchanged). A bath step with more than ``max_collisions`` collisions stops the run (status 1).

Bath: every dt the exact Ornstein-Uhlenbeck update
    v <- v e^{-dt/tau} + sqrt(T_F (1-e^{-2dt/tau})) xi.
"""

import math

import numpy as np
from numba import njit

from .bath import ou_coefficients
from .heap import subset_build, subset_set

INF = np.inf


@njit(cache=True)
def _pair_time(p, now, x, v, tl, L):
    n = x.shape[0]
    i = p
    j = p + 1 if p + 1 < n else 0
    closing = v[i] - v[j]
    if closing <= 0.0:
        return INF
    xi = x[i] + v[i] * (now - tl[i])
    xj = x[j] + v[j] * (now - tl[j])
    if j == 0:
        xj += L
    gap = xj - xi
    if gap < 0.0:
        gap = 0.0
    return now + gap / closing


@njit(cache=True)
def collide(vi, vj, r, delta):
    """Post-collision velocities, the energy lost, and whether the collision was regularised
    (made elastic because g = vi - vj < delta)."""
    g = vi - vj
    if g < delta:
        return vj, vi, 0.0, True
    h = 0.5 * (1.0 + r) * g
    return vi - h, vj + h, 0.25 * (1.0 - r * r) * g * g, False


@njit(cache=True)
def ring_chunk(x, v, L, r, delta, tau, T_F, dt, n_steps, t0, noise, n_boxes,
               max_collisions, coll_box, stats):
    """Advance ``n_steps`` bath steps from time t0; ``noise[step, k]`` are the standard
    normals of the OU kicks (ignored, and may be empty, when tau = inf: then the chunk is a
    single ballistic segment with collisions).

    stats (in/out, accumulated): [0] collisions, [1] energy dissipated (total, not per
    particle), [2] time integral of E = sum v^2/2, [3] elastic (regularised) collisions,
    [4] max collisions in one bath step. coll_box[b] counts collisions in box b.
    Returns 0, or 1 when a bath step exceeded ``max_collisions`` (inelastic collapse).
    """
    n = x.shape[0]
    tl = np.full(n, t0)
    keys = np.empty(n)
    heap = np.empty(n, dtype=np.int64)
    pos = np.empty(n, dtype=np.int64)
    items = np.empty(n, dtype=np.int64)
    decay, kick = ou_coefficients(dt, tau, T_F)
    box = L / n_boxes
    energy = 0.0
    for k in range(n):
        energy += 0.5 * v[k] * v[k]
    t = t0
    segments = n_steps if kick > 0.0 else 1
    seg_dt = dt if kick > 0.0 else dt * n_steps
    for step in range(segments):
        # bath kick (exact OU) at the start of the step
        if kick > 0.0:
            energy = 0.0
            for k in range(n):
                v[k] = v[k] * decay + kick * noise[step, k]
                energy += 0.5 * v[k] * v[k]
        t_end = t0 + (step + 1) * seg_dt
        # only the pairs that collide within this step enter the heap
        m = 0
        for p in range(n):
            tp = _pair_time(p, t, x, v, tl, L)
            keys[p] = tp
            if tp < t_end:
                items[m] = p
                m += 1
        subset_build(keys, heap, pos, items, m)
        count = 0
        t_last = t
        while m > 0:
            p = heap[0]
            tc = keys[p]
            if tc >= t_end:
                break
            i = p
            j = p + 1 if p + 1 < n else 0
            x[i] += v[i] * (tc - tl[i])
            tl[i] = tc
            x[j] += v[j] * (tc - tl[j])
            tl[j] = tc
            stats[2] += energy * (tc - t_last)
            t_last = tc
            vi, vj, loss, regularised = collide(v[i], v[j], r, delta)
            energy += 0.5 * (vi * vi + vj * vj - v[i] * v[i] - v[j] * v[j])
            v[i] = vi
            v[j] = vj
            stats[1] += loss
            if regularised:
                stats[3] += 1.0
            xm = x[i] - L * math.floor(x[i] / L)
            b = int(xm / box)
            if b >= n_boxes:
                b = n_boxes - 1
            coll_box[b] += 1
            count += 1
            if count > max_collisions:
                stats[0] += count
                return 1
            # the pair now recedes (v_i' - v_j' = -r g or -g < 0): no further event
            m = subset_set(keys, heap, pos, m, p, INF, t_end)
            pm = p - 1 if p > 0 else n - 1
            m = subset_set(keys, heap, pos, m, pm, _pair_time(pm, tc, x, v, tl, L), t_end)
            pp = p + 1 if p + 1 < n else 0
            m = subset_set(keys, heap, pos, m, pp, _pair_time(pp, tc, x, v, tl, L), t_end)
        stats[2] += energy * (t_end - t_last)
        for k in range(n):
            x[k] += v[k] * (t_end - tl[k])
            tl[k] = t_end
        t = t_end
        stats[0] += count
        if count > stats[4]:
            stats[4] = count
    return 0
