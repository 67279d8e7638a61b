"""Operations on a discrete distribution on a velocity grid: round-off clipping, the
conservative remap onto another grid, and the share of the outer band of the range.
P holds cell values normalised to the number density (sum_k P_k dv = n)."""

from __future__ import annotations

import math

import numpy as np

from .grid import VelocityGrid
from .params import ParameterError

#: a share of the mass this small beyond the new range is round-off; it is moved onto the
#: edge centres (the moments are checked afterwards)
ROUNDOFF_MASS = 1e-14


class RemapError(ParameterError):
    """A remap that cannot keep mass, momentum and energy exact (mass beyond the new range, or
    a state narrower than a cell of the new grid)."""


def remap_masses(x: np.ndarray, masses: np.ndarray, new_grid: VelocityGrid) -> np.ndarray:
    """Cell values on ``new_grid`` of point masses ``masses`` at velocities ``x``, with mass,
    momentum and energy exact (to round-off) or a :class:`RemapError`.

    Each mass is put on the two new cells around its position contracted towards the mean,
    ``u + lam (x - u)``, with linear weights. Linear weights keep the mass and the mean of every
    point, hence the momentum, and add the sub-cell variance s (1 - s) dv^2; lam in (0, 1] is
    found by bisection so that the second moment is exact. Nothing is ever clipped: mass
    beyond the new grid's outermost cell centres is refused, as is a state whose variance is
    below the sub-cell variance of its mean (narrower than a cell).
    """
    x = np.asarray(x, dtype=np.float64)
    m = np.asarray(masses, dtype=np.float64)
    if np.any(m < 0) or not np.all(np.isfinite(m)):
        raise RemapError("a remap needs finite, non-negative masses")
    keep = m > 0
    x, m = x[keep], m[keep]
    n = m.sum()
    v, dv, nv = new_grid.v, new_grid.dv, new_grid.nv
    out = np.zeros(nv)
    if n == 0:
        return out
    lo, hi = v[0], v[-1]
    u = float((m * x).sum() / n)
    target = float((m * (x - u) ** 2).sum())
    beyond = (x < lo - 1e-9 * dv) | (x > hi + 1e-9 * dv)
    if np.any(beyond):
        share = m[beyond].sum() / n
        if share > ROUNDOFF_MASS:
            raise RemapError(f"{share:.3g} of the mass lies beyond the new range "
                             f"[{lo:.6g}, {hi:.6g}] (cell centres); a remap would lose it")
        x = np.clip(x, lo, hi)          # round-off-level mass onto the edge centres

    def place(lam: float) -> tuple[np.ndarray, np.ndarray]:
        pos = np.clip((u + lam * (x - u) - lo) / dv, 0.0, nv - 1.0)
        k = np.minimum(np.floor(pos).astype(np.int64), nv - 2)
        return k, pos - k

    def excess(lam: float) -> float:
        k, s = place(lam)
        vk = v[k] - u
        return float((m * ((1 - s) * vk ** 2 + s * (vk + dv) ** 2)).sum()) - target

    a, b = 0.0, 1.0
    if excess(b) > 0:
        if excess(a) >= 0:
            raise RemapError(f"the state (variance {target / n:.3g}) is narrower than a cell "
                             f"of the new grid (dv = {dv:.3g}); refine the grid")
        for _ in range(200):
            mid = 0.5 * (a + b)
            if excess(mid) > 0:
                b = mid
            else:
                a = mid
            if b - a < 1e-16:
                break
    lam = b if excess(b) <= 0 else a
    k, s = place(lam)
    np.add.at(out, k, (1 - s) * m)
    np.add.at(out, k + 1, s * m)
    # the three moments of the result against those of the input
    scale = math.sqrt(target / n) + abs(u)
    d_mom = abs((out * v).sum() - n * u) / (n * scale)
    d_en = abs((out * (v - u) ** 2).sum() - target) / max(target, 1e-300)
    if d_mom > 1e-12 or d_en > 1e-12:
        raise RemapError(f"the remap cannot hold momentum and energy exactly (relative errors "
                         f"{d_mom:.2g}, {d_en:.2g})")
    return out / dv


def tail_fraction(P: np.ndarray, grid: VelocityGrid, band: float = 0.9) -> np.ndarray:
    """Fractions of the mass, second and fourth central moments in the outer band
    |v| > band * vmax (max over rows)."""
    P2 = np.atleast_2d(P)
    v = grid.v
    n = P2.sum(axis=1, keepdims=True)
    u = (P2 * v).sum(axis=1, keepdims=True) / n
    outer = np.abs(v) > band * grid.vmax
    out = np.zeros(3)
    for i, m in enumerate((0, 2, 4)):
        w = np.abs(v - u) ** m * P2
        out[i] = float(np.max(w[:, outer].sum(axis=1) / w.sum(axis=1)))
    return out


#: negative values above -ROUNDOFF max(P) are round-off (of the exponentials, or of the implicit
#: solve of free cooling) in cells that hold next to nothing
ROUNDOFF = 1e-14


def clip_roundoff(P: np.ndarray) -> bool:
    """True if P is finite and non-negative up to round-off (per row); then clips that
    round-off in place. Negative values below -ROUNDOFF max(P) make it False (the step is
    rejected)."""
    if not np.all(np.isfinite(P)):
        return False
    low = float(P.min())
    if low >= 0.0:
        return True
    P2 = np.atleast_2d(P)
    if np.any(P2.min(axis=1) < -ROUNDOFF * P2.max(axis=1)):
        return False
    np.maximum(P, 0.0, out=P)
    return True


#: order 4 (:class:`kinetic.grid.VelocityGrid`): the negative mass, as a share of each row's
#: mass, that a state may carry. The cubic pair rule's negative outer weights and the
#: fourth-order bath and dilation leave small negative values in the far tails, where the
#: state is below about 1e-10 of its peak; nothing is clipped (clipping would break the exact
#: conservation), the solvers report the negative mass instead.
NEGATIVE_MASS_TOL = 1e-8


def negative_mass(P: np.ndarray) -> float:
    """The largest share, over rows, of a row's mass carried by its negative values:
    max_rows sum max(-P, 0) / sum |P| (0 for a non-negative state)."""
    P2 = np.atleast_2d(np.asarray(P, dtype=np.float64))
    total = np.abs(P2).sum(axis=1)
    neg = np.maximum(-P2, 0.0).sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(total > 0, neg / total, 0.0)
    return float(share.max()) if share.size else 0.0


def admissible(P: np.ndarray, order: int = 2) -> bool:
    """Whether a solver may accept the state P: order 2, :func:`clip_roundoff` (non-negative
    up to round-off, which it clips in place); order 4, finite with a negative mass of at most
    :data:`NEGATIVE_MASS_TOL` per row (nothing is clipped)."""
    if order == 2:
        return clip_roundoff(P)
    return bool(np.all(np.isfinite(P))) and negative_mass(P) <= NEGATIVE_MASS_TOL


def admissible_start(P: np.ndarray, order: int = 2) -> bool:
    """Whether P may start (or resume) a run: order 2, finite and non-negative (a start has
    no step's round-off to clip); order 4, :func:`admissible` (an order-4 state, a solver's or
    a checkpoint's, carries its small negative tail values). Nothing is modified."""
    if order == 2:
        return bool(np.all(np.isfinite(P))) and not np.any(P < 0)
    return admissible(P, order)
