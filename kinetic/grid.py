"""Uniform, symmetric velocity grid, with the order of the velocity discretisation on it.

Cell k has centre ``v_k = -vmax + (k + 1/2) dv`` and width ``dv = 2 vmax / nv``, and
``n = sum_k P_k dv``. Fluxes live on the nv - 1 interior faces ``v_{k+1/2}``; the two outer
faces carry zero flux. ``order`` selects the discretisation of the operators in v:

* ``order = 2`` (the default): the energy-exact two-point pair rule, the exponentially fitted
  bath and the kappa-scheme dilation, all second order and positive (``P_k`` read as cell
  averages or centre values alike at this order);
* ``order = 4``: the cubic pair rule (:func:`kinetic.kernels.collision.placement_tables`), the
  fourth-order bath (:func:`kinetic.kernels.bath.bath_bands`) and dilation, all for centre
  values ``P_k = P(v_k)`` (the midpoint sums of the moments are then spectrally accurate);
  exactly conservative, not guaranteed positive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .params import ParameterError, Parameters

MIN_NV = 16
#: the orders of the velocity discretisation
ORDERS = (2, 4)
#: the largest grid: a dense steady solve at 2^20 cells would need 8 TiB
MAX_NV = 2 ** 20
#: velocity ranges: the thermal speeds of the representable temperatures (1e-30 to 1e30, see
#: :data:`kinetic.params.SCALE_MIN`), with room for the tails
VMAX_MIN = 1e-20
VMAX_MAX = 1e20


def checked_count(name: str, value: object, low: int, high: int) -> int:
    """An integer in [low, high] (no bool, no fraction), or a ParameterError naming it."""
    ok = not isinstance(value, (bool, np.bool_)) and isinstance(value, (int, np.integer, float))
    if ok:
        ok = math.isfinite(value) and int(value) == value and low <= value <= high
    if not ok:
        raise ParameterError(f"{name} = {value!r} is invalid; valid range: integer in "
                             f"[{low}, {high}]")
    return int(value)
#: Default resolution per kernel. The unresolved-pair dissipation scales as dv^4 for hard rods
#: but dv^3 for Maxwell molecules, so the Maxwell kernel needs the finer default to keep the
#: steady-state energy-balance residual below 1e-4. Order 4 takes half as many cells.
DEFAULT_NV = {"hard-rods": 256, "maxwell": 512}


@dataclass(frozen=True)
class VelocityGrid:
    """A uniform velocity grid of ``nv`` cells on ``[-vmax, vmax]``, with the ``order`` (2 or
    4) of the velocity discretisation of the operators built on it (module docstring)."""

    nv: int
    vmax: float
    order: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "nv", checked_count("nv", self.nv, MIN_NV, MAX_NV))
        try:
            vmax = float(self.vmax)
        except (TypeError, ValueError):
            vmax = math.nan
        if not (VMAX_MIN <= vmax <= VMAX_MAX):
            raise ParameterError(f"vmax = {self.vmax!r} is invalid; valid range "
                                 f"[{VMAX_MIN:g}, {VMAX_MAX:g}]")
        object.__setattr__(self, "vmax", vmax)
        if self.order not in ORDERS or isinstance(self.order, (bool, np.bool_)):
            raise ParameterError(f"order = {self.order!r} is invalid; valid: 2 or 4 (the order "
                                 "of the velocity discretisation)")
        object.__setattr__(self, "order", int(self.order))

    def with_cells(self, nv: int, vmax: float | None = None) -> VelocityGrid:
        """The grid of ``nv`` cells on ``vmax`` (default the same range), of the same order."""
        return VelocityGrid(nv, self.vmax if vmax is None else vmax, self.order)

    @classmethod
    def for_parameters(cls, params: Parameters, nv: int | None = None,
                       vmax: float | None = None, order: int = 2) -> VelocityGrid:
        """The default grid for ``params``: the range follows the expected granular
        temperature and tails (:meth:`Parameters.expected_vmax`), not only T_F."""
        if vmax is None:
            vmax = params.expected_vmax()
            if not VMAX_MIN <= vmax <= VMAX_MAX:
                raise ParameterError(
                    f"the parameters give a granular temperature T = "
                    f"{params.expected_temperature():.3g} and a velocity range {vmax:.3g} "
                    f"outside [{VMAX_MIN:g}, {VMAX_MAX:g}]: tau, T_F, density and lambda "
                    "are each valid, not together")
        if nv is None:
            nv = DEFAULT_NV[params.kernel] // (2 if order == 4 else 1)
        return cls(nv, vmax, order)

    @property
    def dv(self) -> float:
        return 2.0 * self.vmax / self.nv

    @cached_property
    def v(self) -> np.ndarray:
        """Cell centres."""
        return -self.vmax + (np.arange(self.nv) + 0.5) * self.dv

    @cached_property
    def faces(self) -> np.ndarray:
        """Interior faces v_{k+1/2}, k = 0..nv-2."""
        return -self.vmax + np.arange(1, self.nv) * self.dv

    def gaussian(self, density: float, temperature: float, velocity: float = 0.0) -> np.ndarray:
        """Cell-centre samples of the Gaussian, rescaled so that sum P dv = density exactly."""
        g = np.exp(-0.5 * (self.v - velocity) ** 2 / temperature)
        return density * g / (g.sum() * self.dv)

    def leakage(self, P: np.ndarray, cells: int = 2) -> float:
        """Fraction of the mass in the ``cells`` outermost cells at each end."""
        P = np.asarray(P)
        edge = P[..., :cells].sum(axis=-1) + P[..., -cells:].sum(axis=-1)
        return float(np.max(edge / P.sum(axis=-1)))

    def to_dict(self) -> dict:
        return {"nv": self.nv, "vmax": self.vmax, "dv": self.dv, "order": self.order}


#: Newton's dense Jacobian, its LU and the fallback's exponentials need about this many
#: doubles per nv^2 (measured peak of a Newton solve and a fallback run, with margin)
DOUBLES_PER_NV2 = 64


def memory_needed(nv: int) -> float:
    """Bytes a steady solve on ``nv`` cells needs at its peak (estimate)."""
    return 8.0 * DOUBLES_PER_NV2 * float(nv) ** 2


def available_memory() -> float:
    """Bytes of memory available now (MemAvailable), or the physical memory."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    import os

    return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def check_memory(nv: int) -> None:
    """Refuse, up front and in one line, a grid whose dense solve would not fit in memory."""
    need, have = memory_needed(nv), available_memory()
    if need > 0.8 * have:
        raise ParameterError(f"nv = {nv} needs about {need / 2**30:.3g} GiB for the dense steady "
                             f"solve; {have / 2**30:.3g} GiB are available")


def refinement(grid: VelocityGrid, rel: float, target: float, nv_max: int
               ) -> tuple[VelocityGrid | None, str]:
    """The grid of half the spacing (same range) for an error target that ``grid`` misses,
    with the note that says so; or None and why not (beyond ``nv_max`` or the memory)."""
    finer = grid.with_cells(2 * grid.nv) if 2 * grid.nv <= MAX_NV else None
    if finer is None or finer.nv > nv_max or \
            memory_needed(finer.nv) > 0.8 * available_memory():
        return None, (f"the error target {target:g} is not met: estimated relative error "
                      f"{rel:.3g} at nv = {grid.nv}, and nv = {2 * grid.nv} is beyond the "
                      f"cost bound (nv_max = {nv_max} or memory)")
    return finer, (f"refined to nv = {finer.nv} (estimated relative error {rel:.3g} > "
                   f"{target:g} at nv = {grid.nv})")
