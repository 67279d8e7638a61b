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


@njit(inline="always")
def pair_targets(d, hi_off, hi_w, lo_off, lo_w):
    """(a, wa, b, wb) of a pair of cells (j, j + d): the upper post-collision velocity lands
    in cells j + a and j + a + 1 (weights 1 - wa, wa), the lower in j + b and j + b + 1."""
    half = d >> 1
    return half + hi_off[d], hi_w[d], half + lo_off[d], lo_w[d]


@njit(cache=True, fastmath=False)
def collide_row(P, rate, active, hi_off, hi_w, lo_off, lo_w, Q, pair_rate):
    """Q = Q(P, P) for one velocity row (overwrites Q; ``pair_rate`` is scratch, len nv)."""
    nv = P.shape[0]
    for k in range(nv):
        Q[k] = 0.0
    for d in range(1, nv):
        if not active[d]:
            continue
        c = rate[d]
        m = nv - d
        for j in range(m):
            pair_rate[j] = c * P[j + d] * P[j]
        for j in range(m):
            Q[j] -= pair_rate[j]
        for j in range(m):
            Q[j + d] -= pair_rate[j]
        half = d >> 1
        a = half + hi_off[d]
        w = hi_w[d]
        w0 = 1.0 - w
        for j in range(m):
            Q[j + a] += w0 * pair_rate[j]
        for j in range(m):
            Q[j + a + 1] += w * pair_rate[j]
        b = half + lo_off[d]
        w = lo_w[d]
        w0 = 1.0 - w
        for j in range(m):
            Q[j + b] += w0 * pair_rate[j]
        for j in range(m):
            Q[j + b + 1] += w * pair_rate[j]


@njit(cache=True, fastmath=False)
def collision_rows(P, rate, active, hi_off, hi_w, lo_off, lo_w, Q):
    """Q[row] = Q(P[row], P[row]) for a batch of rows, serially."""
    scratch = np.empty(P.shape[1])
    for row in range(P.shape[0]):
        collide_row(P[row], rate, active, hi_off, hi_w, lo_off, lo_w, Q[row], scratch)


@njit(cache=True, fastmath=False, parallel=True)
def collision_rows_parallel(P, rate, active, hi_off, hi_w, lo_off, lo_w, Q):
    """As :func:`collision_rows`, rows shared between threads (for many rows)."""
    for row in prange(P.shape[0]):
        scratch = np.empty(P.shape[1])
        collide_row(P[row], rate, active, hi_off, hi_w, lo_off, lo_w, Q[row], scratch)


@njit(cache=True, fastmath=False)
def collision_jacobian_row(P, rate, active, hi_off, hi_w, lo_off, lo_w, J):
    """Dense Jacobian J[k, m] = dQ_k/dP_m of one row (overwrites J). Q is bilinear, so
    J(P) dP = Q(P, dP) + Q(dP, P) and Q(P) = J(P) P / 2."""
    nv = P.shape[0]
    J[:, :] = 0.0
    for d in range(1, nv):
        if not active[d]:
            continue
        c = rate[d]
        a, wa, b, wb = pair_targets(d, hi_off, hi_w, lo_off, lo_w)
        for j in range(nv - d):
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
                J[j + a, m] += (1.0 - wa) * g
                J[j + a + 1, m] += wa * g
                J[j + b, m] += (1.0 - wb) * g
                J[j + b + 1, m] += wb * g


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
