"""Extrapolation in the velocity spacing of the homogeneous products (``extrapolate=True``).

The products X (kurtosis, cooling rate, temperature, tail masses) of the pair rule's states
converge in dv with a leading dv^2 term and a strong dv^3 one: measured observed orders drift
from about 3 towards 2 as dv halves (``python -m validation.velocity_order``; the study page
in the docs). The same solve on a ladder of four grids of one range, nv, nv/2, nv/4 and nv/8
cells, gives

    X* = the fit X(dv) = X* + a dv^2 + b dv^3 through the three finest rungs,
    error = |X*(nv, nv/2, nv/4) - X*(nv/2, nv/4, nv/8)|,

the error being the change of the extrapolation when the ladder is one rung coarser: an upper
bound as long as the coarser extrapolation is the worse one (measured 4-700x above the true
error of X* for the cooling state from nv = 512 to 1600, r = 0.1 ... 0.9, and 7-14x for the
driven state from nv = 512). The coarsest rung has at least 64 cells: with 32 (the driven
state from nv = 256) the estimate fell 5x below the true error of the kurtosis at r = 0.2,
tau = 100. The state itself (its P or f, positive and conservative) is the finest grid's;
only the scalar products are extrapolated. A rung whose solve does not converge (the cooling
state's wide range on 64 cells: dc = 0.8 at r = 0.1) leaves the grid's products, with a
warning and no error estimate: take nv >= 1600 there.
"""

from __future__ import annotations

import math

import numpy as np

from ..grid import VelocityGrid
from ..params import ParameterError

#: the grids of one ladder: nv, nv/2, nv/4, nv/8 (the same range)
RUNGS = 4
#: the coarsest rung has at least this many cells (nv >= 8 times it)
MIN_RUNG_NV = 64


def ladder(grid: VelocityGrid) -> list[VelocityGrid]:
    """``grid`` and the grids of 2, 4 and 8 times its spacing on the same range (nv halved and
    rounded to even)."""
    if grid.nv < MIN_RUNG_NV * 2 ** (RUNGS - 1):
        raise ParameterError(f"extrapolation needs nv >= {MIN_RUNG_NV * 2 ** (RUNGS - 1)} "
                             f"(its coarsest grid has nv / {2 ** (RUNGS - 1)} cells); nv = "
                             f"{grid.nv}")
    out = [grid]
    for k in range(1, RUNGS):
        nv = int(round(grid.nv / 2 ** k))
        out.append(grid.with_cells(nv + nv % 2))
    return out


def fit(dv: np.ndarray, x: np.ndarray) -> float:
    """X* of X = X* + a dv^2 + b dv^3 through three (dv, X) points."""
    a = np.c_[np.ones(3), dv ** 2, dv ** 3]
    return float(np.linalg.solve(a, x)[0])


def extrapolate(grids: list[VelocityGrid], products: list[dict]) -> tuple[dict, dict]:
    """The extrapolated products and their errors from the products on a :func:`ladder`
    (finest first). A product that is not finite on a rung is not extrapolated (nan)."""
    dv = np.array([g.dv for g in grids])
    values, errors = {}, {}
    for key in products[0]:
        x = np.array([p[key] for p in products], dtype=float)
        if not np.all(np.isfinite(x)):
            values[key] = errors[key] = math.nan
            continue
        fine, coarse = fit(dv[:3], x[:3]), fit(dv[1:4], x[1:4])
        values[key], errors[key] = fine, abs(fine - coarse)
    return values, errors
