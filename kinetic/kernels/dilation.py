"""The dilation operator of free cooling in self-similar variables, on a uniform grid.

In the variable c = (v - u) / v0(t) (v0 the thermal speed), free cooling adds the term

    A f = -(1/2) d(c f)/dc                                     (times the cooling rate zeta),

a dilation: the distribution spreads outward in c while v0 shrinks. It is discretised in flux
form, F_i = c_i f_i (face i between cells i-1 and i), with upwind-biased face values of the
kappa family (van Leer 1985): for c_i > 0,

    f_i^face = f_{i-1} + (1 + kappa)/4 (f_i - f_{i-1}) + (1 - kappa)/4 (f_{i-1} - f_{i-2}),

mirrored for c_i < 0. In the bulk kappa = 0 (Fromm's scheme); in the outer band
|c| > 0.8 cmax kappa = -1 (linear upwind). Both are second order. Measured on the hard-rod HCS
(r = 0.7, kurtosis against dc = 0.1, 0.05, 0.025): linear upwind alone errs by -0.032, -0.0095,
-0.0023, a central flux by +0.033, +0.0084, +0.0021, Fromm by -0.0035, -0.0005, -0.0001. The
outer band is linear upwind because the flow there is outward and its spurious root (about
1/3 per cell, positive) decays towards the edge, whereas Fromm's (-4.2) and the central scheme's
(-1) oscillate and the zero-flux edge would excite them. Where the profile is not smooth at the
scale of a cell (a face value outside [f_up / 2, 2 f_up], e.g. the front of a tail entering the
empty cells of a freshly extended range), the face takes the first-order upwind value f_up, so
that no face value is ever negative; the solvers make this choice from the state at the start
of a step. Both outer faces carry zero flux (mass is conserved exactly; what reaches the edge
stays in the edge cell, and the solvers watch that band).

Discrete identities (all exact): sum_k (A f)_k dc = 0 (mass); the energy functional
sum_k c_k^2 (A f)_k dc = w . f with w = A^T (c^2 dc) (linear in f; the solvers fix the cooling
rate with it so that the second moment is held exactly).

The momentum identity of the continuum, sum_k c_k (A f)_k dc = (1/2) sum_k c_k f_k dc, holds in
the bulk (the face weights of every kappa sum to the cell's c), not where kappa or the upwind
side changes, at rough faces, or at the zero-flux edges. :func:`with_momentum_identity` restores
it exactly by a rank-one odd term that vanishes on every even f (the linear modes of the HCS
use it: their momentum eigenvalue is then zeta / 2 to round-off).

The operator is a 5-band matrix; :func:`dilation_matrix` returns it as a scipy sparse matrix and
:func:`banded_form` in the layout of ``scipy.linalg.solve_banded`` (l = u = 2).

Fourth order (``order = 4``, for centre values f_k = f(c_k)): central face values
F_i = c_i (-f_{i-2} + 7 f_{i-1} + 7 f_i - f_{i+1}) / 12, so that (F_{i+1} - F_i)/dc is the
five-point derivative of c f (error O(dc^4)); the first and last interior faces take the
average of their two cells, the outer faces zero flux. No face switches to upwind, so the
operator is the same for every state and not guaranteed to keep f non-negative (the solvers
report negative values); it is still a 5-band matrix, with the same mass and energy identities.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange
from scipy import sparse

#: kappa of the bulk and of the outer band, and where the band begins (fraction of cmax)
KAPPA_BULK = 0.0
KAPPA_EDGE = -1.0
EDGE_BAND = 0.8


def central_face_weights(nv: int, cmax: float, f: np.ndarray | None = None
                         ) -> tuple[np.ndarray, ...]:
    """The faces of the fourth-order A (module docstring) in :func:`face_weights`' layout, with
    four cells per face (i - 2 .. i + 1; the clipped cells of the two edge faces carry weight
    0). The face flux combines the cells' products c_k f_k, so the cells' velocities are in
    the weights and the returned face velocities are 1. The weights take the rows' shape of
    ``f`` if it is given (no face switches)."""
    dc = 2.0 * cmax / nv
    i = np.arange(1, nv)
    cells = np.clip(np.stack([i - 2, i - 1, i, i + 1]), 0, nv - 1)
    share = np.tile(np.array([-1.0, 7.0, 7.0, -1.0])[:, None] / 12.0, (1, nv - 1))
    edge = (i == 1) | (i == nv - 1)
    share[:, edge] = np.array([0.0, 0.5, 0.5, 0.0])[:, None]
    c_cells = -cmax + (cells + 0.5) * dc
    weights = share * c_cells
    if f is not None:
        shape = np.asarray(f).shape[:-1] + (nv - 1,)
        weights = np.stack([np.broadcast_to(w, shape) for w in weights])
    return i, np.ones(nv - 1), cells, weights


def face_weights(nv: int, cmax: float, f: np.ndarray | None = None,
                 order: int = 2) -> tuple[np.ndarray, ...]:
    """The faces of A (module docstring): ``(i, c, cells, weights)`` with i the interior face
    indices 1..nv-1, c their velocities, ``cells`` the (3, nv-1) downwind, upwind and second
    upwind cell of each face and ``weights`` their (3, ..., nv-1) weights. With a state f (one
    row, or rows of shape (nrows, nv)) the faces where it is not smooth at the cell scale take
    the upwind value; the weights then have the rows' shape. ``order = 4``: the central faces
    of :func:`central_face_weights`."""
    if order == 4:
        return central_face_weights(nv, cmax, f)
    dc = 2.0 * cmax / nv
    i = np.arange(1, nv)                              # interior faces; F_0 = F_nv = 0
    c = -cmax + i * dc
    c[np.abs(c) < 1e-12 * dc] = 0.0
    right = c > 0
    kappa = np.where(np.abs(c) < EDGE_BAND * cmax, KAPPA_BULK, KAPPA_EDGE)
    down = 0.25 * (1.0 + kappa)                       # downwind cell
    up2 = -0.25 * (1.0 - kappa)                       # second upwind cell
    up1 = 1.0 - down - up2                            # upwind cell
    k_down = np.where(right, i, i - 1)
    k_up1 = np.where(right, i - 1, i)
    k_up2 = np.clip(np.where(right, i - 2, i + 1), 0, nv - 1)
    if f is not None:
        f = np.asarray(f, dtype=np.float64)
        face = down * f[..., k_down] + up1 * f[..., k_up1] + up2 * f[..., k_up2]
        rough = (face < 0.5 * f[..., k_up1]) | (face > 2.0 * f[..., k_up1])
        down = np.where(rough, 0.0, down)
        up1 = np.where(rough, 1.0, up1)
        up2 = np.where(rough, 0.0, up2)
    return i, c, np.stack([k_down, k_up1, k_up2]), np.stack(np.broadcast_arrays(down, up1, up2))


def dilation_matrix(nv: int, cmax: float, f: np.ndarray | None = None,
                    order: int = 2) -> sparse.csr_matrix:
    """A = -(1/2) d(c f)/dc on ``nv`` cells of [-cmax, cmax] (module docstring) at ``order`` 2
    or 4; with a state ``f`` (order 2), faces where it is not smooth at the cell scale take the
    upwind value."""
    i, c, cells, weights = face_weights(nv, cmax, f, order)
    dc = 2.0 * cmax / nv
    rows, cols, vals = [], [], []
    for k, w in zip(cells, weights, strict=True):
        phi = w * c / dc
        # D f_{i-1} gets +F_i / dc, D f_i gets -F_i / dc; A = -D / 2
        rows += [i - 1, i]
        cols += [k, k]
        vals += [-0.5 * phi, 0.5 * phi]
    return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                     np.concatenate(cols))), shape=(nv, nv))


def dilation_bands(nv: int, cmax: float, f: np.ndarray, order: int = 2) -> np.ndarray:
    """A of every row of f (shape (nrows, nv)), each with its own rough faces, as bands
    ``B[row, 2 + k - m, m] = A_row[k, m]`` (the layout of ``scipy.linalg.solve_banded`` with
    l = u = 2): the same operator as :func:`dilation_matrix` on each row."""
    f = np.atleast_2d(np.asarray(f, dtype=np.float64))
    i, c, cells, weights = face_weights(nv, cmax, f, order)
    dc = 2.0 * cmax / nv
    bands = np.zeros((f.shape[0], 5, nv))
    for k, w in zip(cells, weights, strict=True):
        phi = w * c / dc                              # (nrows, nv - 1)
        # within one kind of cell the (band, column) pairs of the faces are distinct (the
        # band is 2 + i - k), so a buffered += is exact
        bands[:, 2 + (i - 1) - k, k] += -0.5 * phi
        bands[:, 2 + i - k, k] += 0.5 * phi
    return bands


def apply_bands(bands: np.ndarray, f: np.ndarray) -> np.ndarray:
    """A f for every row, with A in the band layout of :func:`dilation_bands`."""
    nv = f.shape[-1]
    out = np.zeros_like(f)
    for m in range(5):
        off = m - 2                                   # row k = column + off
        lo, hi = max(0, -off), min(nv, nv - off)
        out[:, lo + off:hi + off] += bands[:, m, lo:hi] * f[:, lo:hi]
    return out


#: the largest residual of a row solved without pivoting, relative to max |b| of the row, that
#: :func:`solve_bands` accepts before it solves that row again with partial pivoting
NO_PIVOT_RESIDUAL = 1e-11


def solve_bands(bands: np.ndarray, theta: float, b: np.ndarray) -> np.ndarray:
    """Y with (I - theta A) Y = b on every row (A in the layout of :func:`dilation_bands`):
    banded Gaussian elimination without pivoting, rows in parallel
    (:func:`solve_bands_rows`), each row's residual checked; rows above NO_PIVOT_RESIDUAL
    are solved again by LAPACK's banded LU with partial pivoting."""
    import scipy.linalg

    b = np.ascontiguousarray(b, dtype=np.float64)
    out = np.empty_like(b)
    residual = np.empty(b.shape[0])
    solve_bands_rows(np.ascontiguousarray(bands), float(theta), b, out, residual)
    bad = ~(residual <= NO_PIVOT_RESIDUAL)
    for row in np.flatnonzero(bad):
        ab = -theta * bands[row]
        ab[2] += 1.0
        out[row] = scipy.linalg.solve_banded((2, 2), ab, b[row], check_finite=False)
    return out


@njit(cache=True, fastmath=False, parallel=True)
def solve_bands_rows(bands, theta, b, out, residual):
    """out[row] = (I - theta A_row)^{-1} b[row] by banded elimination without pivoting
    (M[i, j] = I - theta bands[row, 2 + i - j, j]); residual[row] = max |M out - b| /
    max |b| (inf where a pivot vanishes)."""
    nrows, _, nv = bands.shape
    for row in prange(nrows):
        lo2 = np.zeros(nv)
        lo1 = np.zeros(nv)
        dg = np.empty(nv)
        up1 = np.zeros(nv)
        up2 = np.zeros(nv)
        for i in range(nv):
            dg[i] = 1.0 - theta * bands[row, 2, i]
            if i >= 1:
                lo1[i] = -theta * bands[row, 3, i - 1]
            if i >= 2:
                lo2[i] = -theta * bands[row, 4, i - 2]
            if i + 1 < nv:
                up1[i] = -theta * bands[row, 1, i + 1]
            if i + 2 < nv:
                up2[i] = -theta * bands[row, 0, i + 2]
        y = out[row]
        for i in range(nv):
            y[i] = b[row, i]
        broken = False
        for i in range(nv):
            piv = dg[i]
            if piv == 0.0 or not math.isfinite(piv):
                broken = True
                break
            if i + 1 < nv:
                m = lo1[i + 1] / piv
                dg[i + 1] -= m * up1[i]
                up1[i + 1] -= m * up2[i]
                y[i + 1] -= m * y[i]
            if i + 2 < nv:
                m = lo2[i + 2] / piv
                lo1[i + 2] -= m * up1[i]
                dg[i + 2] -= m * up2[i]
                y[i + 2] -= m * y[i]
        if broken:
            residual[row] = math.inf
            continue
        for i in range(nv - 1, -1, -1):
            acc = y[i]
            if i + 1 < nv:
                acc -= up1[i] * y[i + 1]
            if i + 2 < nv:
                acc -= up2[i] * y[i + 2]
            y[i] = acc / dg[i]
        worst = 0.0
        scale = 0.0
        for i in range(nv):
            acc = y[i] - b[row, i]
            for m in range(5):
                j = i - (m - 2)               # bands[row, m, j] = A[j + m - 2, j]
                if 0 <= j < nv:
                    acc -= theta * bands[row, m, j] * y[j]
            worst = max(worst, abs(acc))
            scale = max(scale, abs(b[row, i]))
        residual[row] = worst / scale if scale > 0 else (0.0 if worst == 0 else math.inf)


def banded_form(A: sparse.spmatrix, theta: float) -> np.ndarray:
    """``I - theta A`` in the (l = 2, u = 2) banded layout of ``scipy.linalg.solve_banded``."""
    n = A.shape[0]
    coo = sparse.coo_matrix(A)
    if coo.nnz and np.max(np.abs(coo.row - coo.col)) > 2:
        raise ValueError("the dilation operator has at most two bands each side")
    ab = np.zeros((5, n))
    np.add.at(ab, (2 + coo.row - coo.col, coo.col), -theta * coo.data)
    ab[2] += 1.0
    return ab


def with_momentum_identity(A: np.ndarray, c: np.ndarray, f: np.ndarray) -> np.ndarray:
    """A' = A + g (c / 2 - A^T c)^T with g = c f / sum(c^2 f), for a state f > 0 that is even
    in c: then c^T A' = c^T / 2 exactly (c^T g = 1), while 1^T A' = 1^T A = 0 and
    (c^2)^T A' = (c^2)^T A (g is odd), and A' h = A h for every even h ((c/2 - A^T c) . h
    = 0 when A keeps parity). Dense in, dense out."""
    A = np.asarray(A, dtype=np.float64)
    g = c * f / float(np.sum(c * c * f))
    return A + np.outer(g, 0.5 * c - c @ A)
