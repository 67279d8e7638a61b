"""Velocity moments of P on the grid (midpoint rule), per row.

n = sum P dv;  u = sum v P dv / n;  T = sum (v-u)^2 P dv / n  (granular temperature, mass 1);
kurtosis = <(v-u)^4> / <(v-u)^2>^2 (3 for a Gaussian); E = <v^2>/2 per particle;
q = sum (v-u)^3 P dv / 2 (the heat flux: the energy flux in the local rest frame, per unit time
and cross-section).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .grid import VelocityGrid


@dataclass(frozen=True)
class Moments:
    density: float
    velocity: float
    temperature: float
    kurtosis: float

    @property
    def energy(self) -> float:
        """E = <v^2>/2 per particle."""
        return 0.5 * (self.temperature + self.velocity ** 2)


def moments(P: np.ndarray, v: np.ndarray) -> Moments:
    """Moments of a single row."""
    P = np.asarray(P, dtype=np.float64)
    dv = float(v[1] - v[0])
    n = float(P.sum() * dv)
    u = float((v * P).sum() * dv / n)
    c = v - u
    T = float((c * c * P).sum() * dv / n)
    m4 = float((c ** 4 * P).sum() * dv / n)
    return Moments(n, u, T, m4 / T ** 2 if T > 0 else float("nan"))


def row_moments(P: np.ndarray, v: np.ndarray) -> dict[str, np.ndarray]:
    """Moments of every row of a batch P[row, k] (density, velocity, temperature)."""
    P = np.asarray(P, dtype=np.float64)
    dv = float(v[1] - v[0])
    n = P.sum(axis=-1) * dv
    with np.errstate(invalid="ignore", divide="ignore"):
        u = (P * v).sum(axis=-1) * dv / n
        T = (P * (v - u[..., None]) ** 2).sum(axis=-1) * dv / n
    return {"density": n, "velocity": u, "temperature": T}


def row_heat_flux(P: np.ndarray, v: np.ndarray, velocity: np.ndarray) -> np.ndarray:
    """The heat flux q = sum (v - u)^3 P dv / 2 of every row, u its mean velocity."""
    P = np.asarray(P, dtype=np.float64)
    dv = float(v[1] - v[0])
    u = np.nan_to_num(np.asarray(velocity, dtype=np.float64))
    return 0.5 * (P * (v - u[..., None]) ** 3).sum(axis=-1) * dv


def tail_masses(f: np.ndarray, grid: VelocityGrid, sigmas=(3.0, 4.0)) -> list[float]:
    """Mass fraction beyond ``k`` standard deviations (cell masses, the boundary cell split
    linearly)."""
    c, dc = grid.v, grid.dv
    n = f.sum() * dc
    u = (c * f).sum() * dc / n
    var = ((c - u) ** 2 * f).sum() * dc / n
    if not (n > 0 and var > 0 and math.isfinite(var)):
        return [math.nan for _ in sigmas]       # no distribution (a failed solve)
    s = math.sqrt(var)
    out = []
    for k in sigmas:
        # fraction of each cell beyond |c - u| = k s
        lo = np.clip((np.abs(c - u) + 0.5 * dc - k * s) / dc, 0.0, 1.0)
        out.append(float((f * lo).sum() * dc / n))
    return out
