"""What a phase-space grid resolves in a state P(x, v): the measures of every record and the
warnings they raise.

* the narrowest local thermal width sqrt(T(x)) / dv, in cells of v, over the x cells that hold
  at least ``LIGHT_ROW`` of the mean density (a void's temperature is no particle's);
* the narrowest *peak*: the half width at half maximum of P(x, .) around its largest cell, as
  the standard deviation of the Gaussian of the same half width (HWHM / 1.1774), in cells of v.
  A state can hold a narrow cold core inside a broad distribution (the walls model's gas at its
  elastic wall: a cold, dense core crossed by hot particles from the thermal wall); its
  temperature is then the broad part's, and only the peak shows that the core is narrower than
  a few cells. On the grid, pairs of neighbouring cells cannot collide (their centre of mass
  lies on a face, :mod:`kinetic.kernels.collision`), so a core narrows to about two cells and
  no further: below ``WARN_CELLS`` the grid, not the physics, sets its width;
* the densest x cell, n_max / mean n.

:func:`unresolved_range` names the x range where a measure falls below the threshold.
"""

from __future__ import annotations

import numpy as np

#: below this many cells of v a thermal width or a peak is not resolved (a run warns)
WARN_CELLS = 3.0
#: rows lighter than this fraction of the mean density are not counted
LIGHT_ROW = 1e-3
#: the half width at half maximum of a Gaussian in units of its standard deviation
HWHM_SIGMA = float(np.sqrt(2.0 * np.log(2.0)))


def peak_widths(P: np.ndarray) -> np.ndarray:
    """Per row of P[x, v]: the half width at half maximum around the largest cell (linear
    interpolation between cells; to the edge of the range if P stays above half), over
    HWHM_SIGMA, in cells."""
    P = np.asarray(P, dtype=np.float64)
    nx, nv = P.shape
    out = np.empty(nx)
    for i in range(nx):
        row = P[i]
        k = int(np.argmax(row))
        top = row[k]
        if not top > 0:
            out[i] = np.nan
            continue
        half = 0.5 * top
        sides = []
        for step in (1, -1):
            j = k
            while 0 <= j + step < nv and row[j + step] > half:
                j += step
            if not 0 <= j + step < nv:
                sides.append(abs(j - k) + 0.5)
                continue
            a, b = row[j], row[j + step]
            sides.append(abs(j - k) + (a - half) / (a - b))
        out[i] = 0.5 * (sides[0] + sides[1]) / HWHM_SIGMA
    return out


def resolution(P: np.ndarray, v: np.ndarray) -> dict:
    """The record's measures (module docstring): ``thermal_width_cells``,
    ``peak_width_cells``, ``max_density``, and per x cell ``thermal_cells`` and
    ``peak_cells`` (NaN for light rows)."""
    P = np.asarray(P, dtype=np.float64)
    dv = float(v[1] - v[0])
    n = P.sum(axis=1) * dv
    heavy = n >= LIGHT_ROW * n.mean()
    with np.errstate(invalid="ignore", divide="ignore"):
        u = (P @ v) * dv / n
        T = (P @ (v * v)) * dv / n - u * u
    thermal = np.where(heavy, np.sqrt(np.maximum(T, 0.0)) / dv, np.nan)
    peaks = np.where(heavy, peak_widths(P), np.nan)
    return {"thermal_width_cells": float(np.nanmin(thermal)),
            "peak_width_cells": float(np.nanmin(peaks)),
            "max_density": float(n.max() / n.mean()),
            "thermal_cells": thermal, "peak_cells": peaks}


def unresolved_range(cells: np.ndarray, x: np.ndarray, threshold: float = WARN_CELLS
                     ) -> tuple[float, float] | None:
    """The x range (first, last cell centre) where ``cells`` < threshold, or None."""
    bad = np.flatnonzero(np.asarray(cells) < threshold)
    if bad.size == 0:
        return None
    return float(x[bad[0]]), float(x[bad[-1]])
