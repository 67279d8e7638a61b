"""Inelastic Boltzmann collision integral on a uniform velocity grid, exactly conservative.

Discretisation
--------------
A pair of cells (i, j), i > j, d = i - j, collides at the rate (per unit time, in units of dP/dt)

    R_ij = rate_d P_i P_j,    rate_d = Lambda |v_i - v_j| dv  (hard rods)  or  Lambda dv (Maxwell),

which is the loss term ``Lambda P(v) int P(v') |v - v'| dv'`` of the paper's eq. (6) by the
midpoint rule. The pair rule sends the upper particle to ``V + r g/2`` and the lower one to
``V - r g/2`` (V the pair's centre of mass, g = v_i - v_j; this is u -> ((1+r)u + (1-r)v')/2).

The post-collision mass is put on the two cells around a target velocity with linear weights.
Linear weights alone keep mass and momentum but add the sub-cell variance ``s(1-s) dv^2`` of a
two-point distribution: numerical heating. Here the two targets are instead contracted
symmetrically towards V, to ``V +- y dv``, with y chosen so that the *second moment* of the two
two-point distributions equals that of the exact post-collision velocities:

    y^2 + s(y) (1 - s(y)) = (r d / 2)^2,          s(y) = frac(position of V + y dv).

The left side is continuous, non-decreasing and piecewise *linear* in y (the y^2 cancels), so y
is explicit in each cell segment. The contracted targets stay in the cell segment of the exact
ones, so the weights are in [0, 1] (positivity) and each pair conserves mass, momentum and energy
exactly; the post-collision spread then equals the physical one. The only pairs for which this
is impossible are those with odd d and r d < 1 (for r > 1/3 only neighbours, d = 1; for
r < 1/3 every odd d < 1/r): their centre of mass sits on a cell face, and no positive
distribution on cell centres with its mean on a face has a spread below dv^2/4, while the exact
post-collision spread (r d dv/2)^2 is smaller. Those pairs get the best positive placement
instead: each particle goes to its exact target V +- r d dv/2 with linear weights on the two
cells beside the face (spread dv^2/4, mean exact). Neighbours (d = 1) are already in that
configuration, so they are left unchanged. The energy these pairs cannot dissipate is, per
collision, ``(1 - r^2 d^2) dv^2 / 4`` (:func:`unresolved_excess`); in total it is of relative
order (dv/sigma)^4 (hard rods) or (dv/sigma)^3 (Maxwell) and is computed exactly by
:func:`missing_dissipation_rows`. (Leaving the odd pairs with d > 1 unchanged, as earlier
versions did, removed every collision of separation d < 1/r at r < 1/3: at r = 0.1 a band of
ten cells, which made the kurtosis converge non-monotonically in nv.)

Everything that depends only on (nv, r) -- targets and weights, per d -- is tabulated once by
:func:`redistribution_tables`; the kernels are then pure gathers and scatters.

Conventions: P is normalised to the number density (sum_k P_k dv = n); Lambda = 1 for point
particles. fastmath is off: conservation is tested at round-off.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

HARD_RODS = 0
MAXWELL = 1
KERNEL_CODES = {"hard-rods": HARD_RODS, "maxwell": MAXWELL}


def redistribution_tables(nv: int, r: float) -> tuple[np.ndarray, ...]:
    """Energy-exact two-point targets for every pair separation d = i - j (1 <= d < nv).

    Returns ``(active, hi_offset, hi_weight, lo_offset, lo_weight)`` with, for a pair (i, j),
    i = j + d and ``base = j + d // 2``: the upper particle goes to cells ``base + hi_offset[d]``
    (weight ``1 - hi_weight[d]``) and ``base + hi_offset[d] + 1`` (weight ``hi_weight[d]``), the
    lower one likewise with ``lo_*``. ``active[d]`` is False where the pair is left unchanged.
    Targets never leave [j, i], so the cells are always inside the grid.
    """
    active = np.zeros(nv, dtype=np.bool_)
    hi_off = np.zeros(nv, dtype=np.int64)
    lo_off = np.zeros(nv, dtype=np.int64)
    hi_w = np.zeros(nv)
    lo_w = np.zeros(nv)
    for d in range(1, nv):
        p = d & 1
        half = 0.5 * p                       # fractional position of V (0 or 1/2)
        spread = r * 0.5 * d                 # exact |V - v'| in cells
        if r == 1.0:
            y = spread
        else:
            seg = math.floor(half + spread)  # cell segment holding the exact target
            a = half - seg
            if a == 0.5:                     # odd d with r d < 1: V on a face, spread < 1/2
                if d == 1:                   # the best placement is the pair itself
                    continue
                y = spread                   # exact mean, spread dv^2/4 (see module doc)
            else:
                y = (spread * spread - a * (1.0 - a)) / (1.0 - 2.0 * a)
                y = min(max(y, 0.0), spread)
        active[d] = True
        t_hi = half + y                      # relative to base, >= 1/2 -> ceil - 1 >= 0
        k_hi = math.ceil(t_hi) - 1
        hi_off[d] = k_hi
        hi_w[d] = t_hi - k_hi
        t_lo = half - y                      # <= 1/2 -> floor + 1 <= d - d//2
        k_lo = math.floor(t_lo)
        lo_off[d] = k_lo
        lo_w[d] = t_lo - k_lo
    return active, hi_off, hi_w, lo_off, lo_w


def unresolved_excess(nv: int, r: float) -> np.ndarray:
    """Energy a pair of separation d cannot dissipate on the grid, per collision, in units of
    dv^2: ``(1 - r^2 d^2)/4`` for odd d with r d < 1 (spread dv^2/4 on the grid against the
    exact (r d dv / 2)^2 per particle), 0 for every other d."""
    d = np.arange(nv, dtype=np.float64)
    excess = np.where((d % 2 == 1) & (r * d < 1.0), 0.25 * (1.0 - (r * d) ** 2), 0.0)
    excess[0] = 0.0
    return excess


def pair_rates(nv: int, dv: float, Lambda: float, kernel: str) -> np.ndarray:
    """rate_d for d = 0..nv-1 (see module docstring); rate_0 is irrelevant (no change)."""
    d = np.arange(nv, dtype=np.float64)
    if KERNEL_CODES[kernel] == HARD_RODS:
        return Lambda * d * dv * dv
    return np.full(nv, Lambda * dv)


def placement_tables(nv: int, r: float, order: int = 2) -> tuple[np.ndarray, ...]:
    """The post-collision placement of every pair separation d as stencils, for the kernels.

    Returns ``(active, hi_base, hi_w, lo_base, lo_w)``: for a pair (j, j + d) the upper
    particle's post-collision mass goes to cells ``j + hi_base[d] + s`` with weights
    ``hi_w[d, s]`` (s = 0 .. W - 1), the lower one's likewise; ``active[d]`` is False where
    the pair is left unchanged.

    * ``order = 2``: the energy-exact two-point rule of :func:`redistribution_tables` (W = 2,
      weights in [0, 1], the targets inside [j, j + d]);
    * ``order = 4``: each exact post-collision velocity t (in cells, relative to j) goes to
      the four cells floor(t) - 1 .. floor(t) + 2 with the weights of cubic Lagrange
      interpolation (W = 4). They reproduce 1, v, v^2 and v^3 at t, so every pair conserves
      mass, momentum and the exact post-collision energy, with no unresolved pairs (every d is
      active), and the gain is accurate to O(dv^4); the outer two weights are negative (at
      most 0.0642 in size), so positivity is not guaranteed (see :func:`cubic_weights`).
      Pairs whose stencil would leave the grid (at most two per d at each end) are placed by
      :func:`edge_stencil` in the kernels.
    """
    if order == 2:
        active, hi_off, hi_w, lo_off, lo_w = redistribution_tables(nv, r)
        half = np.arange(nv) // 2
        return (active, half + hi_off, np.stack([1.0 - hi_w, hi_w], axis=1),
                half + lo_off, np.stack([1.0 - lo_w, lo_w], axis=1))
    if order != 4:
        raise ValueError(f"order = {order!r}: the velocity discretisation is of order 2 or 4")
    active = np.ones(nv, dtype=np.bool_)
    active[0] = False
    bases, weights = [], []
    for sign in (1.0, -1.0):
        base = np.zeros(nv, dtype=np.int64)
        w = np.zeros((nv, 4))
        for d in range(1, nv):
            k0, w[d] = cubic_stencil(0.5 * d * (1.0 + sign * r))
            base[d] = k0
        bases.append(base)
        weights.append(w)
    return active, bases[0], weights[0], bases[1], weights[1]


def cubic_weights(s: float) -> np.ndarray:
    """Cubic Lagrange weights of a point at s in [0, 1) on the nodes -1, 0, 1, 2: they sum to
    1 and reproduce s, s^2 and s^3; the outer two are <= 0 (-s (1 - s)(2 - s)/6 and
    -s (1 - s)(1 + s)/6)."""
    return np.array([-s * (s - 1.0) * (s - 2.0) / 6.0, (s + 1.0) * (s - 1.0) * (s - 2.0) / 2.0,
                     -(s + 1.0) * s * (s - 2.0) / 2.0, (s + 1.0) * s * (s - 1.0) / 6.0])


def cubic_stencil(t: float) -> tuple[int, np.ndarray]:
    """(first cell, four weights) of a point t (in cells) on the cells floor(t) - 1 ..
    floor(t) + 2. A t within 1e-12 of a cell centre is put on it (weights 0, 1, 0, 0)."""
    k = math.floor(t + 1e-12)
    s = max(t - k, 0.0)
    if s < 1e-12:
        s = 0.0
    return k - 1, cubic_weights(s)


@njit(cache=True, fastmath=False)
def edge_stencil(t, nv, out):
    """Cubic Lagrange weights of a point t (absolute cell position) on the four consecutive
    cells nearest to it inside the grid: fills ``out`` (4 weights) and returns the first
    cell. Inside the grid the cells are floor(t) - 1 .. floor(t) + 2, as in the tables."""
    k0 = math.floor(t + 1e-12) - 1
    if k0 < 0:
        k0 = 0
    if k0 > nv - 4:
        k0 = nv - 4
    for a in range(4):
        w = 1.0
        for b in range(4):
            if b != a:
                w *= (t - (k0 + b)) / (a - b)
        out[a] = w
    return k0


@njit(cache=True, fastmath=False)
def stencil_range(d, nv, hi_base, lo_base, width):
    """[j0, j1): the pairs (j, j + d) whose two stencils lie inside the grid."""
    low = min(hi_base[d], lo_base[d])
    high = max(hi_base[d], lo_base[d]) + width - 1
    j0 = max(0, -low)
    j1 = min(nv - d, nv - high)
    return j0, max(j0, j1)


@njit(cache=True, fastmath=False)
def place_edge_pair(Q, j, d, r, R, nv, w4):
    """Add the gain R of the pair (j, j + d) whose stencil leaves the grid (order 4): each
    post-collision velocity on the four cells nearest to it inside the grid."""
    for sign in (1.0, -1.0):
        k0 = edge_stencil(j + 0.5 * d * (1.0 + sign * r), nv, w4)
        for a in range(4):
            Q[k0 + a] += w4[a] * R


@njit(cache=True, fastmath=False)
def _stencil_position(w):
    """The position (relative to the stencil's second cell) that cubic weights w encode:
    sum_a w_a (a - 1) (the weights reproduce the first moment)."""
    return -w[0] + w[2] + 2.0 * w[3]


@njit(cache=True, fastmath=False)
def restitution_of(hi_base, hi_w):
    """r as the order-4 tables encode it (d = 2: the upper target is 1 + r cells above j); 0
    for order 2, whose pairs never leave the grid."""
    if hi_w.shape[1] != 4:
        return 0.0
    return hi_base[2] + 1 + _stencil_position(hi_w[2]) - 1.0


@njit(cache=True, fastmath=False)
def collide_row(P, rate, active, hi_base, hi_w, lo_base, lo_w, Q, pair_rate):
    """Q = Q(P, P) for one velocity row (overwrites Q; ``pair_rate`` is scratch, len nv).
    The tables are :func:`placement_tables`' (the stencil width is that of ``hi_w``).

    Every pass over the pairs of one separation d is written on contiguous slices (the
    loss of both partners, then each stencil cell's gain): LLVM vectorises those loops,
    where the same loops on offset indices ran about twice as long."""
    nv = P.shape[0]
    width = hi_w.shape[1]
    w4 = np.empty(4)
    r = restitution_of(hi_base, hi_w)
    Q[:] = 0.0
    for d in range(1, nv):
        if not active[d]:
            continue
        c = rate[d]
        m = nv - d
        pr = pair_rate[:m]
        lower = P[:m]
        upper = P[d:]
        for j in range(m):
            pr[j] = c * upper[j] * lower[j]
        q = Q[:m]
        for j in range(m):
            q[j] -= pr[j]
        q = Q[d:]
        for j in range(m):
            q[j] -= pr[j]
        j0, j1 = stencil_range(d, nv, hi_base, lo_base, width)
        inside = pr[j0:j1]
        n = j1 - j0
        for s in range(width):
            a = hi_base[d] + s + j0
            w = hi_w[d, s]
            q = Q[a:a + n]
            for j in range(n):
                q[j] += w * inside[j]
        for s in range(width):
            b = lo_base[d] + s + j0
            w = lo_w[d, s]
            q = Q[b:b + n]
            for j in range(n):
                q[j] += w * inside[j]
        for j in range(j0):
            place_edge_pair(Q, j, d, r, pr[j], nv, w4)
        for j in range(j1, m):
            place_edge_pair(Q, j, d, r, pr[j], nv, w4)


@njit(cache=True, fastmath=False)
def collision_rows(P, rate, active, hi_base, hi_w, lo_base, lo_w, Q):
    """Q[row] = Q(P[row], P[row]) for a batch of rows, serially."""
    scratch = np.empty(P.shape[1])
    for row in range(P.shape[0]):
        collide_row(P[row], rate, active, hi_base, hi_w, lo_base, lo_w, Q[row], scratch)


@njit(cache=True, fastmath=False, parallel=True)
def collision_rows_parallel(P, rate, active, hi_base, hi_w, lo_base, lo_w, Q):
    """As :func:`collision_rows`, rows shared between threads (for many rows)."""
    for row in prange(P.shape[0]):
        scratch = np.empty(P.shape[1])
        collide_row(P[row], rate, active, hi_base, hi_w, lo_base, lo_w, Q[row], scratch)


@njit(cache=True, fastmath=False)
def _jacobian_column(J, m, g, i, j, width, cells, weights):
    """Add the pair (j, i = j + d)'s part of column m of dQ/dP (g = the pair's rate over
    P_m): both partners lose g, each stencil cell gains its weight times g."""
    J[i, m] -= g
    J[j, m] -= g
    for p in range(2):
        for s in range(width):
            J[cells[p, s], m] += weights[p, s] * g


@njit(cache=True, fastmath=False)
def collision_jacobian_row(P, rate, active, hi_base, hi_w, lo_base, lo_w, J):
    """Dense Jacobian J[k, m] = dQ_k/dP_m of one row (overwrites J). Q is bilinear, so
    J(P) dP = Q(P, dP) + Q(dP, P) and Q(P) = J(P) P / 2. The stencils come from the tables
    inside the grid (found once per separation d) and from :func:`edge_stencil` for the
    pairs whose stencil would leave it (order 4)."""
    nv = P.shape[0]
    J[:, :] = 0.0
    width = hi_w.shape[1]
    r = restitution_of(hi_base, hi_w)
    cells = np.zeros((2, 4), dtype=np.int64)
    weights = np.zeros((2, 4))
    for d in range(1, nv):
        if not active[d]:
            continue
        c = rate[d]
        j0, j1 = stencil_range(d, nv, hi_base, lo_base, width)
        a = hi_base[d]
        b = lo_base[d]
        for j in range(j0, j1):
            i = j + d
            for col in range(2):
                if col == 0:
                    m = i
                    g = c * P[j]
                else:
                    m = j
                    g = c * P[i]
                J[i, m] -= g
                J[j, m] -= g
                for s in range(width):
                    J[j + a + s, m] += hi_w[d, s] * g
                for s in range(width):
                    J[j + b + s, m] += lo_w[d, s] * g
        for j in range(nv - d):
            if j0 <= j < j1:
                continue
            for p in range(2):
                sign = 1.0 if p == 0 else -1.0
                k0 = edge_stencil(j + 0.5 * d * (1.0 + sign * r), nv, weights[p])
                for s in range(4):
                    cells[p, s] = k0 + s
            _jacobian_column(J, j + d, c * P[j], j + d, j, 4, cells, weights)
            _jacobian_column(J, j, c * P[j + d], j + d, j, 4, cells, weights)


@njit(cache=True, fastmath=False)
def collision_frequency_rows(P, v, Lambda, kernel, nu):
    """Loss frequency nu_k = Lambda int P(v') rate(|v_k - v'|) dv' (rate = |g| or 1), in
    O(nv) per row: for hard rods nu_k = Lambda dv [v_k (S0_below - S0_above) - (S1_below -
    S1_above)] with S0, S1 the sums of P and v P over the cells below and above k; for Maxwell
    molecules nu_k = Lambda dv (sum P - P_k)."""
    nrows, nv = P.shape
    dv = v[1] - v[0]
    for row in range(nrows):
        total0 = 0.0
        total1 = 0.0
        for m in range(nv):
            total0 += P[row, m]
            total1 += v[m] * P[row, m]
        below0 = 0.0
        below1 = 0.0
        for k in range(nv):
            p = P[row, k]
            if kernel == HARD_RODS:
                above0 = total0 - below0 - p
                above1 = total1 - below1 - v[k] * p
                nu[row, k] = Lambda * dv * (v[k] * (below0 - above0) - (below1 - above1))
            else:
                nu[row, k] = Lambda * dv * (total0 - p)
            below0 += p
            below1 += v[k] * p


@njit(cache=True, fastmath=False)
def dissipation_rows(P, v, Lambda, r, kernel, W):
    """Collisional energy loss per unit length and time, from the pair rule directly:

        W n = (Lambda/2) (1-r^2)/4 sum_{i,j} P_i P_j rate(|g_ij|) g_ij^2 dv^2,

    independently of the redistribution tables. Divide by n for the loss per particle."""
    nrows, nv = P.shape
    dv = v[1] - v[0]
    pref = 0.5 * Lambda * (1.0 - r * r) / 4.0 * dv * dv
    for row in range(nrows):
        s = 0.0
        for i in range(nv):
            si = 0.0
            for j in range(nv):
                g = abs(v[i] - v[j])
                if kernel == HARD_RODS:
                    si += P[row, j] * g * g * g
                else:
                    si += P[row, j] * g * g
            s += P[row, i] * si
        W[row] = pref * s


@njit(cache=True, fastmath=False)
def missing_dissipation_rows(P, v, Lambda, kernel, excess, W_missing):
    """Dissipation per unit length that the unresolved pairs (odd d, r d < 1) cannot carry out
    on the grid: sum over pairs of their collision rate times ``excess[d] dv^2`` (see
    :func:`unresolved_excess`). The operator dissipates exactly W - W_missing."""
    nrows, nv = P.shape
    dv = v[1] - v[0]
    for row in range(nrows):
        s = 0.0
        for d in range(1, nv):
            if excess[d] == 0.0:
                continue
            g = d * dv
            rate = g if kernel == HARD_RODS else 1.0
            pairs = 0.0
            for j in range(nv - d):
                pairs += P[row, j] * P[row, j + d]
            s += rate * excess[d] * pairs
        W_missing[row] = Lambda * dv ** 4 * s
