"""The checks of the report: each group turns its case (TOML) into run specs, and the runs'
results into rows (name, quantity, reference, measured, uncertainty, tolerance, verdict) and
figures. Verdicts are computed from the numbers (:mod:`validation.rules`); tolerances come from
the case files. One module per group in :mod:`validation.groups`; this module lists them in the
report's order (and keeps their old import paths)."""

from __future__ import annotations

from .groups.base import Group, _clean, _save, row, seeded  # noqa: F401
from .groups.cooling import Cooling
from .groups.fluctuations import Fluctuations
from .groups.hcs_instability import HCSInstability
from .groups.kinetic_dsmc import KineticDSMC
from .groups.linear import LinearModes
from .groups.md_bath import MDBathStep
from .groups.paper import (
    DSMC2D,
    Boxes,
    EnergyBalance,
    PaperD2,
    ThermodynamicLimit,
    VelocityDistribution,
)
from .groups.performance import Performance
from .groups.spatial import DensityWave, MDvsKinetic
from .groups.velocity import VelocityDimensions
from .groups.walls import Walls

GROUPS = [PaperD2, VelocityDistribution, Boxes, EnergyBalance, ThermodynamicLimit, DSMC2D,
          KineticDSMC, DensityWave, MDvsKinetic, Cooling, LinearModes, Fluctuations,
          MDBathStep, HCSInstability, Walls, VelocityDimensions, Performance]
