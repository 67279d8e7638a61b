"""Event-driven MD of the Du-Li-Kadanoff walls model (PRL 74, 1268 (1995)), and of the same
gas between two thermal walls (Pasini and Cordero, PRE 63, 041302 (2001)).

N inelastic point particles on [0, L], no bulk bath. The wall at x = L is thermal at temperature
T: a particle hitting it leaves with v = -|w|, |w| drawn from the flux-weighted distribution
|w| exp(-w^2/2T)/T (so |w| = sqrt(-2 T ln U)). The wall at x = 0 reflects elastically
(``T_left = 0``) or is thermal at ``T_left`` > 0 in the same way. Same collision rule and
collapse regularisation (elastic below |g| = delta) as the ring. Heap items: pairs 0..N-2,
N-1 = the left wall, N = the right wall.
"""

import math

import numpy as np
from numba import njit

from .heap import heap_build, heap_update
from .ring import collide
from .rng import seed_state, uniform

INF = np.inf


@njit(cache=True)
def _event_time(item, now, x, v, tl, L):
    n = x.shape[0]
    if item == n - 1:                       # particle 0 reaching the left wall
        if v[0] >= 0.0:
            return INF
        x0 = x[0] + v[0] * (now - tl[0])
        return now + max(x0, 0.0) / (-v[0])
    if item == n:                           # particle N-1 reaching the right wall
        if v[n - 1] <= 0.0:
            return INF
        xe = x[n - 1] + v[n - 1] * (now - tl[n - 1])
        return now + max(L - xe, 0.0) / v[n - 1]
    i = item
    j = item + 1
    closing = v[i] - v[j]
    if closing <= 0.0:
        return INF
    gap = (x[j] + v[j] * (now - tl[j])) - (x[i] + v[i] * (now - tl[i]))
    return now + max(gap, 0.0) / closing


@njit(cache=True)
def walls_chunk(x, v, L, r, delta, T, t0, t1, seed, max_events, stats, T_left=0.0):
    """Advance from t0 to t1. stats (accumulated): [0] collisions, [1] energy dissipated,
    [2] time integral of E = sum v^2/2, [3] energy injected by the walls (both), [4] hits of
    the wall at L, [5] energy injected by the wall at 0 (0 if it is elastic), [6] hits of the
    wall at 0. Returns 0, or 1 when more than ``max_events`` events happened (collapse)."""
    state = seed_state(seed)
    n = x.shape[0]
    m = n + 1
    tl = np.full(n, t0)
    keys = np.empty(m)
    heap = np.empty(m, dtype=np.int64)
    pos = np.empty(m, dtype=np.int64)
    for item in range(m):
        keys[item] = _event_time(item, t0, x, v, tl, L)
    heap_build(keys, heap, pos)
    energy = 0.0
    for k in range(n):
        energy += 0.5 * v[k] * v[k]
    t_last = t0
    events = 0
    while True:
        item = heap[0]
        tc = keys[item]
        if tc >= t1:
            break
        stats[2] += energy * (tc - t_last)
        t_last = tc
        events += 1
        if events > max_events:
            return 1
        if item >= n - 1:
            k = 0 if item == n - 1 else n - 1
            x[k] += v[k] * (tc - tl[k])
            tl[k] = tc
            if item == n - 1:
                x[k] = 0.0
                stats[6] += 1
                if T_left > 0.0:
                    w = math.sqrt(-2.0 * T_left * math.log(1.0 - uniform(state)))
                    gain = 0.5 * (w * w - v[k] * v[k])
                    stats[3] += gain
                    stats[5] += gain
                    energy += gain
                    v[k] = w
                else:
                    v[k] = -v[k]
            else:
                x[k] = L
                w = -math.sqrt(-2.0 * T * math.log(1.0 - uniform(state)))
                stats[3] += 0.5 * (w * w - v[k] * v[k])
                energy += 0.5 * (w * w - v[k] * v[k])
                v[k] = w
                stats[4] += 1
            touched_lo = k - 1
            touched_hi = k
        else:
            i = item
            j = item + 1
            x[i] += v[i] * (tc - tl[i])
            tl[i] = tc
            x[j] += v[j] * (tc - tl[j])
            tl[j] = tc
            vi, vj, loss, _ = collide(v[i], v[j], r, delta)
            energy += 0.5 * (vi * vi + vj * vj - v[i] * v[i] - v[j] * v[j])
            v[i] = vi
            v[j] = vj
            stats[0] += 1
            stats[1] += loss
            touched_lo = i - 1
            touched_hi = j
        # pairs next to the touched particles, and the two wall events
        for q in range(max(touched_lo, 0), min(touched_hi, n - 2) + 1):
            heap_update(keys, heap, pos, q, _event_time(q, tc, x, v, tl, L))
        heap_update(keys, heap, pos, n - 1, _event_time(n - 1, tc, x, v, tl, L))
        heap_update(keys, heap, pos, n, _event_time(n, tc, x, v, tl, L))
    stats[2] += energy * (t1 - t_last)
    for k in range(n):
        x[k] += v[k] * (t1 - tl[k])
        tl[k] = t1
    return 0
