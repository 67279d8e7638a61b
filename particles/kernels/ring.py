"""Event-driven MD of N point particles on a ring with a Langevin bath (Puglisi et al. 1998).

Positions are unwrapped and ordered, x_0 <= x_1 <= ... <= x_{N-1} <= x_0 + L (particles never
pass in 1D); pair p is (p, p+1), pair N-1 is (N-1, 0) across the seam. Each particle carries the
time of its last update (lazy positions). Between bath steps the motion is ballistic with exact
collisions taken from a tournament tree of the N pair-collision times (:mod:`.tournament`): a
collision touches two particles, so only the three adjacent keys change, restored by one
climb of the tree (O(log N) per collision).

Collision rule: g = v_i - v_j > 0 (approaching),
    v_i' = v_i - (1+r)/2 g,  v_j' = v_j + (1+r)/2 g   (momentum exact; energy loss (1-r^2)/4 g^2).
Regularisation of inelastic collapse: if g < delta the collision is elastic (velocities
exchanged). A bath step with more than ``max_collisions`` collisions stops the run (status 1).

Collision speeds: each collision's approach speed g is counted in an octave of g / speed_unit
(:func:`speed_octave`), and those below ``grazing_speed`` separately. The count of these
grazing collisions is not a property of the model: it grows by a near constant amount per
octave of delta and moves with dt (noise-driven accumulation of bounces near contact, see
:mod:`particles.models`); the count above it is step-independent.

Bath (multirate): the exact Ornstein-Uhlenbeck update over a time s,
    v <- v e^{-s/tau} + sqrt(T_F (1-e^{-2s/tau})) xi,
with xi from the kernel's generator (:mod:`.rng`) seeded once per chunk. Every particle is
kicked at the start of each bath step dt for the time since its own last kick. A bath step has
``substeps`` sub-steps of h = dt / substeps: from its first collision in a step on, a particle
is also kicked at each later sub-step time of that step, each kick for the bath of the
sub-steps since its last one; the bath of the sub-steps before the one it first collided in is
kept for the next step's kick. So every particle gets the bath of all the time it lived, the
particles in clusters (which collide again within a step) get it every h, and isolated ones
every dt. With substeps = 1 this is the global step (every particle kicked every dt).
"""

import math

import numpy as np
from numba import njit

from .bath import ou_coefficients
from .rng import fill_standard_normal, seed_state, standard_normal
from .tournament import tree_build, tree_leaves, tree_set_neighbours, tree_set_range

INF = np.inf


@njit(inline="always")
def _pair_time(p, now, x, v, tl, L):
    """Collision time of pair p (particles p, p+1) after time ``now``, or inf if it recedes.
    Written without branches on the data: whether a pair approaches is a coin toss that a
    branch would mispredict half the time."""
    n = x.shape[0]
    i = p
    j = p + 1 if p + 1 < n else 0
    closing = v[i] - v[j]
    xi = x[i] + v[i] * (now - tl[i])
    xj = x[j] + v[j] * (now - tl[j])
    seam = L if j == 0 else 0.0
    gap = max(xj + seam - xi, 0.0)
    t = now + gap / closing
    return t if closing > 0.0 else INF


@njit(inline="always")
def _step_pair_time(gap, closing, now, horizon):
    """Collision time of a pair at the start of a bath step (all positions current), or inf
    if it does not collide within ``horizon``: only keys below the step's end are ever used,
    and every key is recomputed at the next step. Without branches, as :func:`_pair_time`."""
    gap = max(gap, 0.0)
    t = now + gap / closing
    return t if closing > 0.0 and gap < closing * horizon else INF


@njit(inline="always")
def collide(vi, vj, r, delta):
    """Post-collision velocities, the energy lost, and whether the collision was regularised
    (made elastic because g = vi - vj < delta)."""
    g = vi - vj
    if g < delta:
        return vj, vi, 0.0, True
    h = 0.5 * (1.0 + r) * g
    return vi - h, vj + h, 0.25 * (1.0 - r * r) * g * g, False


#: octaves of the collision-speed spectrum: bin 0 holds g / unit < 2^-SPEED_OCTAVE_OFFSET, bin
#: b in 1 .. SPEED_OCTAVES - 2 holds [2^(b - 1 - offset), 2^(b - offset)), the last bin the rest
SPEED_OCTAVES = 40
SPEED_OCTAVE_OFFSET = 34


@njit(inline="always")
def speed_octave(g, speed_unit):
    """The spectrum bin of approach speed g > 0 (see SPEED_OCTAVES): frexp's exponent e,
    g / unit in [2^(e-1), 2^e), shifted and clipped."""
    _m, e = math.frexp(g / speed_unit)
    return min(max(e + SPEED_OCTAVE_OFFSET, 0), SPEED_OCTAVES - 1)


@njit(inline="always")
def _ou_tables(dt, substeps, tau, T_F):
    """(decay, kick) of the exact OU update over q dt / substeps, q = 0 .. substeps."""
    h = dt / substeps
    decay = np.empty(substeps + 1)
    kick = np.empty(substeps + 1)
    for q in range(substeps + 1):
        decay[q], kick[q] = ou_coefficients(q * h, tau, T_F)
    return decay, kick


@njit(cache=True, error_model="numpy")     # x / 0 -> inf: the pair times divide freely
def ring_chunk(x, v, L, r, delta, tau, T_F, dt, n_steps, t0, seed, n_boxes,
               max_collisions, coll_box, stats, grazing_speed, speed_unit, speed_hist,
               substeps, pending):
    """Advance ``n_steps`` bath steps of length dt from time t0, the OU kicks drawn from a
    generator seeded with ``seed`` (when tau = inf there is no bath and the chunk is a single
    ballistic segment with collisions).

    Bath: the multirate kicks of the module docstring, ``substeps`` sub-steps per step.
    ``pending`` (in/out, int64) holds each particle's bath not yet given, in sub-steps, at the
    chunk's start and end (it is kicked for that at the next step's start): 1 .. substeps.

    stats (in/out, accumulated): [0] collisions, [1] energy dissipated (total, not per
    particle), [2] time integral of E = sum v^2/2, [3] elastic (regularised) collisions,
    [4] max collisions in one bath step, [5] grazing collisions (approach speed below
    ``grazing_speed``), [6] sub-step kicks. coll_box[b] counts collisions in box b,
    speed_hist[b] those in speed octave b (:func:`speed_octave` of g / ``speed_unit``).
    Returns 0, or 1 when a bath step exceeded ``max_collisions`` (inelastic collapse).
    """
    n = x.shape[0]
    tl = np.full(n, t0)
    keys = np.empty(n)
    leaves = tree_leaves(n)
    node_key = np.empty(2 * leaves)
    node_item = np.empty(2 * leaves, dtype=np.int64)
    state = seed_state(seed)
    noise = np.empty(n)
    decay, kick = _ou_tables(dt, substeps, tau, T_F)
    bath = kick[substeps] > 0.0
    h = dt / substeps
    # sub-step bookkeeping: the sub-step index of each particle's last kick in this step, and
    # the particles that collided in it (in the order of their first collision)
    last_kick = np.zeros(n, dtype=np.int64)
    deferred = np.zeros(n, dtype=np.int64)
    active = np.zeros(n, dtype=np.bool_)
    active_list = np.empty(n, dtype=np.int64)
    n_active = 0
    # the global step (one sub-step) once every particle's pending bath is one step: the
    # kicks then take the scalar (decay, kick) and there is no bookkeeping to do
    uniform = substeps == 1
    for k in range(n):
        if pending[k] != 1:
            uniform = False
    decay_1, kick_1 = decay[substeps], kick[substeps]
    inv_length = 1.0 / L
    energy = 0.0
    for k in range(n):
        energy += 0.5 * v[k] * v[k]
    t = t0
    dissipated = 0.0          # accumulated locally: stores to stats would alias x and v
    energy_integral = 0.0
    elastic = 0.0
    grazing = 0.0
    sub_kicks = 0.0
    segments = n_steps if bath else 1
    seg_dt = dt if bath else dt * n_steps
    n_sub = substeps if bath else 1
    for step in range(segments):
        # bath kick (exact OU) at the start of the step, and the pairs (k-1, k) that collide
        # within it, in one pass (positions are current: tl = t for every particle)
        t_end = t0 + (step + 1) * seg_dt
        horizon = t_end - t
        if bath:
            fill_standard_normal(state, noise)
            energy = 0.0
            if uniform:
                for k in range(n):
                    v[k] = v[k] * decay_1 + kick_1 * noise[k]
            else:
                for k in range(n):
                    q = pending[k]
                    v[k] = v[k] * decay[q] + kick[q] * noise[k]
            for k in range(n):
                energy += 0.5 * v[k] * v[k]
            for k in range(1, n):
                keys[k - 1] = _step_pair_time(x[k] - x[k - 1], v[k - 1] - v[k], t, horizon)
        else:
            for k in range(1, n):
                keys[k - 1] = _step_pair_time(x[k] - x[k - 1], v[k - 1] - v[k], t, horizon)
        keys[n - 1] = _step_pair_time(x[0] + L - x[n - 1], v[n - 1] - v[0], t, horizon)
        tree_build(keys, n, node_key, node_item)
        count = 0
        t_last = t
        for sub in range(1, n_sub + 1):
            t_sub = t + sub * h if sub < n_sub else t_end
            while True:
                p = node_item[1]
                tc = node_key[1]
                if tc >= t_sub:
                    break
                i = p
                j = p + 1 if p + 1 < n else 0
                x[i] += v[i] * (tc - tl[i])
                tl[i] = tc
                x[j] += v[j] * (tc - tl[j])
                tl[j] = tc
                energy_integral += energy * (tc - t_last)
                t_last = tc
                g = v[i] - v[j]
                speed_hist[speed_octave(g, speed_unit)] += 1
                if g < grazing_speed:
                    grazing += 1.0
                vi, vj, loss, regularised = collide(v[i], v[j], r, delta)
                energy += 0.5 * (vi * vi + vj * vj - v[i] * v[i] - v[j] * v[j])
                v[i] = vi
                v[j] = vj
                dissipated += loss
                if regularised:
                    elastic += 1.0
                turns = x[i] * inv_length
                b = int((turns - math.floor(turns)) * n_boxes)
                if b >= n_boxes:
                    b = n_boxes - 1
                coll_box[b] += 1
                count += 1
                if count > max_collisions:
                    stats[0] += count
                    _add_totals(stats, dissipated, energy_integral, elastic, grazing, sub_kicks)
                    return 1
                if n_sub > 1:
                    # from its first collision in the step on, a particle is kicked at every
                    # sub-step time; the bath of the sub-steps before the one it collided in
                    # is deferred to the step's end (the global step's place for it: a large
                    # kick right after a collision, while the pair is still close, would make
                    # it collide again)
                    if not active[i]:
                        active[i] = True
                        active_list[n_active] = i
                        n_active += 1
                        deferred[i] += sub - 1 - last_kick[i]
                        last_kick[i] = sub - 1
                    if not active[j]:
                        active[j] = True
                        active_list[n_active] = j
                        n_active += 1
                        deferred[j] += sub - 1 - last_kick[j]
                        last_kick[j] = sub - 1
                # the pair now recedes (v_i' - v_j' = -r g or -g < 0): no further event
                pm = p - 1 if p > 0 else n - 1
                pp = p + 1 if p + 1 < n else 0
                tree_set_neighbours(node_key, node_item, p, n, _pair_time(pm, tc, x, v, tl, L),
                                    INF, _pair_time(pp, tc, x, v, tl, L))
            if sub < n_sub and n_active > 0:
                energy_integral += energy * (t_sub - t_last)
                t_last = t_sub
                energy += _kick_active(x, v, tl, L, t_sub, sub, decay, kick, state, last_kick,
                                       active_list[:n_active], node_key, node_item)
                sub_kicks += n_active
        energy_integral += energy * (t_end - t_last)
        for k in range(n):
            x[k] += v[k] * (t_end - tl[k])
            tl[k] = t_end
        if bath and not uniform:
            for k in range(n):
                pending[k] = n_sub - last_kick[k] + deferred[k]
                last_kick[k] = 0
                deferred[k] = 0
            for q in range(n_active):
                active[active_list[q]] = False
            n_active = 0
            uniform = n_sub == 1          # every pending bath is now the one step
        t = t_end
        stats[0] += count
        if count > stats[4]:
            stats[4] = count
    _add_totals(stats, dissipated, energy_integral, elastic, grazing, sub_kicks)
    return 0


@njit(inline="always")
def _add_totals(stats, dissipated, energy_integral, elastic, grazing, sub_kicks):
    """Add a chunk's local totals to ``stats`` (see :func:`ring_chunk`)."""
    stats[1] += dissipated
    stats[2] += energy_integral
    stats[3] += elastic
    stats[5] += grazing
    stats[6] += sub_kicks


@njit(cache=True, error_model="numpy")
def _kick_active(x, v, tl, L, t_sub, sub, decay, kick, state, last_kick, members, node_key,
                 node_item):
    """Kick the particles ``members`` (each once) at the sub-step time t_sub (sub-step
    ``sub``) for the time since their last kick, and restore their pairs' keys: pairs k-1 and
    k of each member k, one climb of the tree per run of members that follow each other in
    ring order (the two particles of a collision are such a run). Returns the change of
    E = sum v^2 / 2."""
    n = x.shape[0]
    m = node_key.shape[0] // 2
    change = 0.0
    for q in range(members.shape[0]):
        k = members[q]
        x[k] += v[k] * (t_sub - tl[k])
        tl[k] = t_sub
        since = sub - last_kick[k]
        old = v[k]
        v[k] = old * decay[since] + kick[since] * standard_normal(state)
        change += 0.5 * (v[k] * v[k] - old * old)
        last_kick[k] = sub
    q = 0
    count = members.shape[0]
    while q < count:
        lo = members[q] - 1
        hi = members[q]
        while q + 1 < count and members[q + 1] == hi + 1:
            q += 1
            hi = members[q]
        if lo < 0:                   # particle 0's left pair is the seam pair n - 1
            node_key[m + n - 1] = _pair_time(n - 1, t_sub, x, v, tl, L)
            tree_set_range(node_key, node_item, n - 1, n - 1)
            lo = 0
        for pair in range(lo, hi + 1):
            node_key[m + pair] = _pair_time(pair, t_sub, x, v, tl, L)
        tree_set_range(node_key, node_item, lo, hi)
        q += 1
    return change
