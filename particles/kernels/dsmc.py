"""DSMC of the paper's Bird-like process, in 1D on the ring, homogeneous, and 2D.

Every step of length dt: the bath moves each particle (x += v dt, then the exact OU update of v,
with normals from the kernel's own generator, :mod:`.rng`); then each particle i in turn
attempts a collision with probability p_i, with a partner j drawn uniformly among its N_l(i)
candidates (within distance l; all other particles in the homogeneous variant), accepted with
probability |g_ij| / g_max (hard rods) or 1 (Maxwell).

Mapping to the kinetic equation: a pair (i, j) then collides at the rate
(p_i / N_l(i) + p_j / N_l(j)) acc(g) / dt. Choosing p_i = N_l(i) Lambda dt g_max / (2 A) (hard rods;
g_max -> 1 for Maxwell), with A the volume of the collision window (2 l in 1D, L homogeneous,
pi l^2 in 2D), gives each pair the rate Lambda |g| / A: the Boltzmann collision rate
Lambda |g| P(x, v') of eq. (6) with the local density N_l / A, exactly, for any N, in the limit
dt, l -> 0. p_i > 1 cannot be honoured: it is clipped and counted (``stats[3]``), and the
driver refuses such steps.

The 1D ring keeps its particles sorted by position (an insertion sort after each move: O(N)
for the few neighbours that pass each other in a step), so the candidates of every particle are
a contiguous run of the sorted array: a step costs O(N), and the particles attempt in the order
of their positions. Cells of width l / 2 bound that run by an index range, from which one
uniform names the partner (see :func:`dsmc_ring_chunk`); two pointers count the exact windows
where the bound is too loose. Particle labels are therefore not kept in 1D (the arrays are
permuted in place). 2D uses cell lists.

Speed: the random numbers of a step are drawn in bulk (:func:`.rng.fill_standard_normal`,
:func:`.rng.fill_uniform`, the generator state in registers), the attempts of a step are
gathered without a branch per particle, and a rejected 1D pair gets a zero kick instead of a
branch. The attempt order and the law are those of the process as stated.

Collision rules: 1D v_i' - v_j' = -r (v_i - v_j); 2D v_i' - v_j' = r |v_i - v_j| e with e a random
unit vector; the centre of mass velocity is kept, so energy loss is (1-r^2)/4 g^2 in both.
"""

import math

import numpy as np
from numba import njit

from .bath import ou_coefficients
from .rng import fill_standard_normal, fill_uniform, seed_state, uniform


@njit(cache=True)
def _bath_pass(x, v, dt, tau, T_F, move, state, spread, noise):
    """x += v dt (unwrapped; the caller wraps), then the exact OU update of v, with the normals
    drawn in bulk into ``noise`` (length N), component by component. Returns the kinetic
    energy sum v^2 / 2 after the update; spread[d] = max - min of v[:, d]."""
    n, dim = v.shape
    decay, kick = ou_coefficients(dt, tau, T_F)
    energy = 0.0
    for d in range(dim):
        if kick > 0.0:
            fill_standard_normal(state, noise)
        lo = np.inf
        hi = -np.inf
        for k in range(n):
            if move:
                x[k, d] += v[k, d] * dt
            vk = v[k, d]
            if kick > 0.0:
                vk = vk * decay + kick * noise[k]
                v[k, d] = vk
            energy += 0.5 * vk * vk
            lo = min(lo, vk)
            hi = max(hi, vk)
        spread[d] = hi - lo
    return energy


@njit(inline="always")
def _g_max(spread):
    """Upper bound of |v_i - v_j| from the spread per component."""
    s = 0.0
    for d in range(spread.shape[0]):
        s += spread[d] ** 2
    return math.sqrt(s)


@njit(inline="always")
def _collide_rods(v, i, j, attempt, r, hard_rods, g_max, u):
    """1D: if ``attempt`` and the pair is accepted (u g_max < |g| for hard rods, always for
    Maxwell; u uniform in [0, 1)), v_i' - v_j' = -r (v_i - v_j). Without a branch: a rejected
    pair gets a zero kick and keeps its velocities exactly. Returns (energy dissipated,
    1.0 if it collided else 0.0)."""
    g = v[i] - v[j]
    # & and | on booleans, not `and`/`or`: the short circuit would be a branch on the data
    collided = np.float64(attempt & ((not hard_rods) | (u * g_max < abs(g))))
    kick = 0.5 * (1.0 + r) * g * collided
    v[i] -= kick
    v[j] += kick
    return 0.25 * (1.0 - r * r) * g * g * collided, collided


@njit(inline="always")
def _relative_speed(v, i, j):
    """|v_i - v_j| of 2D velocities."""
    return math.sqrt((v[i, 0] - v[j, 0]) ** 2 + (v[i, 1] - v[j, 1]) ** 2)


@njit(inline="always")
def _collide_disks(v, i, j, r, hard_rods, g_max, state, stats):
    """2D: accept (probability |g| / g_max for hard disks, 1 for Maxwell), then
    v_i' - v_j' = r |g| e with e a random unit vector. Returns the energy dissipated (0 if
    rejected)."""
    g2 = (v[i, 0] - v[j, 0]) ** 2 + (v[i, 1] - v[j, 1]) ** 2
    g = math.sqrt(g2)
    if hard_rods and g > g_max:
        # a pair made faster by an earlier collision of this step (a random orientation can
        # leave the bounding box of the step's velocities): its acceptance saturates at 1
        stats[6] += 1.0
    if hard_rods and uniform(state) * g_max >= g:
        return 0.0
    phi = 2.0 * math.pi * uniform(state)
    ex = math.cos(phi)
    ey = math.sin(phi)
    cx = 0.5 * (v[i, 0] + v[j, 0])
    cy = 0.5 * (v[i, 1] + v[j, 1])
    v[i, 0] = cx + 0.5 * r * g * ex
    v[i, 1] = cy + 0.5 * r * g * ey
    v[j, 0] = cx - 0.5 * r * g * ex
    v[j, 1] = cy - 0.5 * r * g * ey
    loss = 0.25 * (1.0 - r * r) * g2
    stats[0] += 1.0
    stats[1] += loss
    return loss


@njit(inline="always")
def _track_probability(p, stats):
    if p > stats[4]:
        stats[4] = p
    if p > 1.0:
        stats[3] += 1.0


@njit(cache=True)
def dsmc_homogeneous_chunk(v, L, r, Lambda, hard_rods, tau, T_F, dt, n_steps, seed, stats,
                           rescale=False):
    """Mean-field DSMC (no positions; ``v`` of shape (N,)): every particle attempts with
    p = (N-1) Lambda dt g_max / (2 L) against a uniformly chosen other particle, in the order
    of the labels. stats: [0] collisions, [1] energy dissipated, [2] time integral of E
    (sampled after each step), [3] attempts whose probability exceeded 1, [4] max p, [5] the
    index of the step at which that happened (the chunk returns at the end of that step, and
    the caller restores the state of its start), [6] (2D) pairs faster than the step's g_max
    bound.

    ``rescale`` (free cooling, tau = inf): after every step the velocities are dilated about
    their mean back to the variance T_F, v -> u + lambda (v - u). The dynamics of the shape is
    then that of the scaled equation (for hard rods a dilation only changes the time unit;
    Maxwell rates do not depend on the scale), at a fixed ratio of the step to the collision
    time; the energy it restores is the dissipation, so the records hold W at T = T_F."""
    state = seed_state(seed)
    n = v.shape[0]
    dummy = np.zeros((1, 1))
    v2 = v.reshape((n, 1))
    spread = np.zeros(1)
    noise = np.empty(n)
    draws = np.empty(n)
    attempt_i = np.empty(n, dtype=np.int64)
    partner_draws = np.empty(n)
    accept_draws = np.zeros(n)
    for _step in range(n_steps):
        energy = _bath_pass(dummy, v2, dt, tau, T_F, False, state, spread, noise)
        g_max = _g_max(spread) if hard_rods else 1.0
        p = (n - 1) * Lambda * dt * g_max / (2.0 * L)
        _track_probability(p, stats)
        fill_uniform(state, draws)            # one per particle: does it attempt?
        n_attempts = 0
        for i in range(n):                    # gathered without a branch per particle
            attempt_i[n_attempts] = i
            n_attempts += draws[i] < p
        fill_uniform(state, partner_draws[:n_attempts])
        if hard_rods:
            fill_uniform(state, accept_draws[:n_attempts])
        collisions = 0.0
        dissipated = 0.0
        for a in range(n_attempts):
            i = attempt_i[a]
            j = int(partner_draws[a] * (n - 1))
            j += np.int64(j >= i)             # skip i itself (arithmetic: a coin toss)
            loss, collided = _collide_rods(v, i, j, True, r, hard_rods, g_max,
                                           accept_draws[a])
            dissipated += loss
            collisions += collided
        stats[0] += collisions
        stats[1] += dissipated
        stats[2] += (energy - dissipated) * dt
        if stats[3] > 0.0:                    # a probability above 1: stop at this step
            stats[5] = _step
            return
        if rescale:
            rescale_velocities(v, T_F)


@njit(cache=True)
def rescale_velocities(v, T_F):
    """Dilate the velocities about their mean back to the variance T_F (free cooling in
    scaled variables: the global thermal speed is held fixed)."""
    n = v.shape[0]
    mean = 0.0
    for i in range(n):
        mean += v[i]
    mean /= n
    var = 0.0
    for i in range(n):
        var += (v[i] - mean) ** 2
    var /= n
    if var > 0.0:
        lam = np.sqrt(T_F / var)
        for i in range(n):
            v[i] = mean + lam * (v[i] - mean)


@njit(cache=True)
def _insertion_sort(x, v):
    """Sort (x, v) by x in place; O(N + number of inversions)."""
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
def _sort_by_position(x, v, L):
    """Wrap x into [0, L) and sort (x, v) by position (a stable argsort)."""
    for k in range(x.shape[0]):
        if x[k] < 0.0 or x[k] >= L:
            x[k] = x[k] % L
    order = np.argsort(x, kind="mergesort")
    xs = x[order]
    vs = v[order]
    x[:] = xs
    v[:] = vs


@njit(cache=True)
def _wrap_sorted(x, v, L, scratch_x, scratch_v):
    """Bring sorted, slightly unwrapped positions back to [0, L) and keep them sorted."""
    n = x.shape[0]
    if x[0] >= 0.0 and x[n - 1] < L:
        return
    if x[0] < -L or x[n - 1] >= 2.0 * L:         # a particle crossed the ring in one step
        _sort_by_position(x, v, L)
        return
    head = 0                                      # leading x < 0: they move to the end
    while head < n and x[head] < 0.0:
        head += 1
    tail = 0                                      # trailing x >= L: they move to the front
    while tail < n - head and x[n - 1 - tail] >= L:
        tail += 1
    m = 0
    for k in range(n - tail, n):
        scratch_x[m] = x[k] - L
        scratch_v[m] = v[k]
        m += 1
    for k in range(head, n - tail):
        scratch_x[m] = x[k]
        scratch_v[m] = v[k]
        m += 1
    for k in range(head):
        scratch_x[m] = x[k] + L
        scratch_v[m] = v[k]
        m += 1
    x[:] = scratch_x
    v[:] = scratch_v
    _insertion_sort(x, v)                         # the wrapped ones may interleave


@njit(cache=True)
def _bucket_sort(x, v, L, scratch_x, scratch_v, counts):
    """Wrap x into [0, L) and sort (x, v) by position in O(N) whatever the disorder: a counting
    sort into N equal buckets, then an insertion sort for the order inside each bucket."""
    n = x.shape[0]
    for b in range(n + 1):
        counts[b] = 0
    scale = n / L
    for k in range(n):
        xk = x[k]
        if xk < 0.0 or xk >= L:
            xk = xk % L
            x[k] = xk
        b = min(int(xk * scale), n - 1)
        counts[b + 1] += 1
    for b in range(n):
        counts[b + 1] += counts[b]
    for k in range(n):
        b = min(int(x[k] * scale), n - 1)
        slot = counts[b]
        counts[b] = slot + 1
        scratch_x[slot] = x[k]
        scratch_v[slot] = v[k]
    x[:] = scratch_x
    v[:] = scratch_v
    _insertion_sort(x, v)


@njit(cache=True)
def sort_ring(x, v, L):
    """Wrap x into [0, L) and sort (x, v) by position (once per chunk; O(N) if sorted)."""
    for k in range(x.shape[0]):
        if x[k] < 0.0 or x[k] >= L or (k > 0 and x[k] < x[k - 1]):
            _sort_by_position(x, v, L)
            return


@njit(cache=True)
def ring_windows(x, L, l, back, front):
    """For positions x sorted in [0, L) on a ring: the particles at distance < l from x[k]
    (minimum image) are the indices back[k]..k-1 and k+1..front[k], taken modulo N
    (back[k] > k - N, front[k] < k + N). Two pointers that only move forward: O(N)."""
    n = x.shape[0]
    fr = 0
    bk = 0
    while bk - 1 > -n and x[0] - (x[bk - 1 + n] - L) < l:
        bk -= 1
    for k in range(n):
        if fr < k:
            fr = k
        while fr + 1 < k + n:
            e = fr + 1
            xe = x[e] if e < n else x[e - n] + L
            if xe - x[k] >= l:
                break
            fr = e
        while True:
            xb = x[bk] if bk >= 0 else x[bk + n] - L
            if x[k] - xb < l:
                break
            bk += 1
        back[k] = bk
        front[k] = fr


@njit(cache=True)
def ring_cell_ranges(x, L, n_cells, reach, cell_of, counts, first):
    """Cells of width w = L / n_cells on the sorted ring (x in [0, L)): cell_of[k] is the cell
    of x[k], and first[e] the index of the first particle of cell e - reach, for
    e = 0..n_cells + 2 reach, in extended indexing: cells before 0 and after n_cells - 1 are
    the ring's cells again with their indices shifted by -N and +N. If w >= l / reach and
    n_cells >= 2 reach + 1, every particle within l of x[k] (minimum image) has exactly one
    extended index in [first[c], first[c + 2 reach + 1]), c = cell_of[k], and so does k."""
    n = x.shape[0]
    inv_width = n_cells / L
    for c in range(n_cells):
        counts[c] = 0
    for k in range(n):
        c = min(int(x[k] * inv_width), n_cells - 1)
        cell_of[k] = c
        counts[c] += 1
    start = 0
    for c in range(n_cells):
        first[reach + c] = start
        start += counts[c]
    first[reach + n_cells] = n
    for e in range(reach):
        first[e] = first[e + n_cells] - n
    for c in range(n_cells + 1, n_cells + reach + 1):
        first[reach + c] = first[reach + c - n_cells] + n


CELL_REACH = 2      # cells per collision range l in the 1D cell sampler


@njit(cache=True)
def dsmc_ring_chunk(x, v, L, r, Lambda, hard_rods, l, tau, T_F, dt, n_steps, seed,
                    n_boxes, coll_box, stats, direct=True, rescale=False):
    """1D DSMC on the ring with positions (contiguous ``x``, ``v`` of shape (N,), permuted in
    place into position order). The candidates of particle k are the particles at distance
    < l (minimum image): indices back..k-1 and k+1..front of the sorted ring.

    The process asks that k attempts with p_k = N_l(k) q, q = Lambda dt g_max / (2A), with a
    partner uniform among its N_l(k) candidates: each candidate j is chosen with probability q,
    exclusively. Two exact samplers of that law:
    - windows: count N_l(k) with two pointers (:func:`ring_windows`), then draw as stated;
    - cells (the default; ``direct=False`` forces windows, for tests): cells of width
      >= l / CELL_REACH (:func:`ring_cell_ranges`) give each k an index range of M_k >= N_l(k)
      others that holds all its candidates. One uniform u gives m = floor(u / q); for m < M_k,
      k attempts with the m-th particle of the range if it is within l. Every candidate then
      has probability q, exclusively, and no window needs counting. This needs M_k q <= 1 for
      every k, checked each step (else that step uses windows); the attempts are gathered
      without a branch per particle, so only the M_k q N draws that name someone cost more.

    stats as :func:`dsmc_homogeneous_chunk` ([4]: in the cell sampler the bound max M_k q);
    coll_box counts collisions per box. ``rescale`` (free cooling, tau = inf): after every step
    the velocities are dilated globally back to the variance T_F
    (:func:`rescale_velocities`), so the ring runs in the scaled variables of the cooling
    state: the global thermal speed is fixed and Lambda n sqrt(T_F) t is the scaled time s."""
    state = seed_state(seed)
    n = x.shape[0]
    x2 = x.reshape((n, 1))
    v2 = v.reshape((n, 1))
    sort_ring(x, v, L)
    spread = np.zeros(1)
    back = np.empty(n, dtype=np.int64)
    front = np.empty(n, dtype=np.int64)
    area = 2.0 * l
    scratch_x = np.empty(n)
    scratch_v = np.empty(n)
    counts = np.empty(n + 1, dtype=np.int64)
    noise = np.empty(n)
    draws = np.empty(n)
    # cells of width >= l / CELL_REACH, at most N of them; too few for the cell sampler
    # (n_cells < 2 CELL_REACH + 1: the range would wrap onto itself) means windows
    n_cells = min(int(CELL_REACH * L / l), n)
    cells = direct and n_cells >= 2 * CELL_REACH + 1
    cell_of = np.empty(n, dtype=np.int64)
    first = np.empty(n_cells + 2 * CELL_REACH + 1, dtype=np.int64)
    attempt_k = np.empty(n, dtype=np.int64)
    attempt_j = np.empty(n, dtype=np.int64)
    accept_draws = np.zeros(n)
    box_scale = n_boxes / L
    for _step in range(n_steps):
        energy = _bath_pass(x2, v2, dt, tau, T_F, True, state, spread, noise)
        if spread[0] * dt * n > 4.0 * L:
            # particles cross many neighbours per step (a dense gas with a small Lambda):
            # the insertion sort would cost O(N x crossings); bucket sort instead
            _bucket_sort(x, v, L, scratch_x, scratch_v, counts)
        else:
            _insertion_sort(x, v)
            _wrap_sorted(x, v, L, scratch_x, scratch_v)
        g_max = _g_max(spread) if hard_rods else 1.0
        rate = Lambda * dt * g_max / (2.0 * area)
        if rate <= 0.0:                       # all velocities equal: no collision changes them
            stats[2] += energy * dt
            continue
        fill_uniform(state, draws)            # one per particle: its attempt
        if cells:
            ring_cell_ranges(x, L, n_cells, CELL_REACH, cell_of, counts, first)
            # particle k names index first[c] + floor(u / q) of its range (skipping itself)
            # if that is inside the range; gathered without a branch per particle
            inv_rate = 1.0 / rate
            widest = 0
            n_attempts = 0
            for k in range(n):
                c = cell_of[k]
                low = first[c]
                others = first[c + 2 * CELL_REACH + 1] - low - 1
                widest = max(widest, others)
                scaled = min(draws[k] * inv_rate, others)
                attempt_k[n_attempts] = k
                attempt_j[n_attempts] = low + int(scaled)
                n_attempts += scaled < others
            if widest * rate <= 1.0:
                _track_probability(widest * rate, stats)
                if hard_rods:
                    fill_uniform(state, accept_draws[:n_attempts])
                collisions = 0.0
                dissipated = 0.0
                for a in range(n_attempts):
                    k = attempt_k[a]
                    j = attempt_j[a]
                    j += np.int64(j >= k)         # skip k itself (arithmetic: a coin toss)
                    turns = np.int64(j >= n) - np.int64(j < 0)   # extended index -> ring
                    j -= turns * n
                    shift = turns * L
                    near = abs(x[j] + shift - x[k]) < l
                    loss, collided = _collide_rods(v, k, j, near, r, hard_rods, g_max,
                                                   accept_draws[a])
                    dissipated += loss
                    collisions += collided
                    coll_box[_box_of(x[k], box_scale, n_boxes)] += int(collided)
                stats[0] += collisions
                stats[1] += dissipated
                stats[2] += (energy - dissipated) * dt
                if rescale:
                    rescale_velocities(v, T_F)
                continue
        ring_windows(x, L, l, back, front)
        collisions = 0.0
        dissipated = 0.0
        for k in range(n):
            ahead = front[k] - k
            behind = k - back[k]
            ncand = ahead + behind
            if ncand == 0:
                continue
            if ncand > n - 1:                     # the window covers the whole ring
                ncand = n - 1
            covers = ncand == n - 1
            p = ncand * rate
            if hard_rods and p > 1.0:
                # g_max bounds |g| too loosely for this particle (a dense cluster with small
                # relative velocities): draw its partner with weights |g_kj| directly, which
                # is the same law, probability q |g_kj| / g_max for each candidate; only a
                # true total p > 1 is clipped
                per_speed = rate / g_max
                total = 0.0
                for m in range(ncand):
                    j = _window_member(k, m, back[k], behind, covers, n)
                    total += abs(v[k] - v[j])
                p = total * per_speed
                _track_probability(p, stats)
                if draws[k] >= p:
                    continue
                target = draws[k] / per_speed     # uniform in [0, total)
                j = k
                for m in range(ncand):
                    j = _window_member(k, m, back[k], behind, covers, n)
                    target -= abs(v[k] - v[j])
                    if target < 0.0:
                        break
                loss, collided = _collide_rods(v, k, j, True, r, False, g_max, 0.0)
            else:
                _track_probability(p, stats)
                if draws[k] >= p:
                    continue
                j = _window_member(k, int(uniform(state) * ncand), back[k], behind, covers, n)
                u = uniform(state) if hard_rods else 0.0
                loss, collided = _collide_rods(v, k, j, True, r, hard_rods, g_max, u)
            dissipated += loss
            collisions += collided
            coll_box[_box_of(x[k], box_scale, n_boxes)] += int(collided)
        stats[0] += collisions
        stats[1] += dissipated
        stats[2] += (energy - dissipated) * dt
        if stats[3] > 0.0:                    # a probability above 1: stop at this step
            stats[5] = _step
            return
        if rescale:
            rescale_velocities(v, T_F)


@njit(inline="always")
def _window_member(k, m, back_k, behind, covers, n):
    """The m-th candidate (0 <= m < N_l) of particle k in the window of :func:`ring_windows`:
    back_k..k-1, then k+1..front_k, modulo N; all of k+1..k+N-1 when the window covers the
    ring."""
    j = k + 1 + m if covers else back_k + m + (1 if m >= behind else 0)
    if j >= n:
        j -= n
    elif j < 0:
        j += n
    return j


@njit(inline="always")
def _box_of(xk, box_scale, n_boxes):
    """The box (of n_boxes = box_scale L along x) that holds xk in [0, L)."""
    return min(int(xk * box_scale), n_boxes - 1)


@njit(cache=True)
def _cell_sort(x, L, n_cells, cell_start, order):
    """Counting sort of the particles by square cell (side L / n_cells)."""
    n = x.shape[0]
    total = n_cells * n_cells
    counts = np.zeros(total + 1, dtype=np.int64)
    cell_of = np.empty(n, dtype=np.int64)
    for k in range(n):
        cx = min(int(x[k, 0] / L * n_cells), n_cells - 1)
        cy = min(int(x[k, 1] / L * n_cells), n_cells - 1)
        c = cx * n_cells + cy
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


@njit(inline="always")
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
def dsmc_plane_chunk(x, v, L, r, Lambda, hard_rods, l, tau, T_F, dt, n_steps, seed,
                     n_boxes, coll_box, stats):
    """2D DSMC in the periodic square of side L, with cell lists of side >= l.

    stats as :func:`dsmc_homogeneous_chunk`; coll_box counts collisions per box along x."""
    state = seed_state(seed)
    n = x.shape[0]
    n_cells = max(1, int(L / l))
    if n_cells < 3:
        n_cells = 1
    cell_start = np.empty(n_cells * n_cells + 1, dtype=np.int64)
    order = np.empty(n, dtype=np.int64)
    cand = np.empty(n, dtype=np.int64)
    spread = np.zeros(2)
    area = math.pi * l * l
    l2 = l * l
    box_scale = n_boxes / L
    lo = -1 if n_cells > 1 else 0
    hi = 2 if n_cells > 1 else 1
    noise = np.empty(n)
    for _step in range(n_steps):
        energy = _bath_pass(x, v, dt, tau, T_F, True, state, spread, noise)
        for k in range(n):
            for d in range(2):
                xk = x[k, d]
                if xk >= L:
                    xk -= L
                elif xk < 0.0:
                    xk += L
                if xk >= L or xk < 0.0:
                    xk = xk % L
                x[k, d] = xk
        cell_of = _cell_sort(x, L, n_cells, cell_start, order)
        g_max = _g_max(spread) if hard_rods else 1.0
        for i in range(n):
            ncand = 0
            c = cell_of[i]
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
            rate = Lambda * dt * g_max / (2.0 * area)
            p = ncand * rate
            before = stats[0]
            if hard_rods and p > 1.0:
                # as in 1D: g_max bounds |g| too loosely here, so draw the partner with
                # weights |g_ij| directly (the same law); only a true p > 1 is clipped
                per_speed = rate / g_max
                total = 0.0
                for m in range(ncand):
                    total += _relative_speed(v, i, cand[m])
                p = total * per_speed
                _track_probability(p, stats)
                u = uniform(state)
                if u >= p:
                    continue
                target = u / per_speed
                j = cand[ncand - 1]
                for m in range(ncand):
                    target -= _relative_speed(v, i, cand[m])
                    if target < 0.0:
                        j = cand[m]
                        break
                energy -= _collide_disks(v, i, j, r, False, g_max, state, stats)
            else:
                _track_probability(p, stats)
                if uniform(state) >= p:
                    continue
                j = cand[int(uniform(state) * ncand)]
                energy -= _collide_disks(v, i, j, r, hard_rods, g_max, state, stats)
            if stats[0] > before:
                coll_box[_box_of(x[i, 0], box_scale, n_boxes)] += 1
        stats[2] += energy * dt
        if stats[3] > 0.0:                    # a probability above 1: stop at this step
            stats[5] = _step
            return
