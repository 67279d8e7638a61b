"""granular-fpb kinetic solver: the Fokker-Planck-Boltzmann equation of the driven inelastic
gas of Puglisi, Loreto, Marini Bettolo Marconi, Petri and Vulpiani, PRL 81, 3848 (1998).

    dP/dt = (1/tau) d(vP)/dv + (T_F/tau) d2P/dv2 + Q(P, P)      (homogeneous)

P is normalised to the number density (int P dv = n); Lambda = 1 for point particles.

Public API: :class:`Parameters`, :class:`VelocityGrid`, :func:`steady_state`,
:class:`HomogeneousSolver`, :class:`CollisionOperator`, :class:`BathOperator`,
:func:`moments`, :func:`load`.
"""

from ._version import __version__
from .grid import VelocityGrid
from .homogeneous.solver import (
    HomogeneousFPB,
    HomogeneousSolver,
    TimeSeriesResult,
    remap_to_grid,
)
from .homogeneous.steady import SteadyStateResult, steady_state
from .io.hdf5 import load, save_run, save_steady
from .moments import Moments, moments
from .operators import BathOperator, CollisionOperator
from .params import ParameterError, Parameters

__all__ = [
    "__version__", "Parameters", "ParameterError", "VelocityGrid", "CollisionOperator",
    "BathOperator", "HomogeneousFPB", "HomogeneousSolver", "TimeSeriesResult",
    "SteadyStateResult", "steady_state", "remap_to_grid", "moments", "Moments", "load",
    "save_run", "save_steady",
]
