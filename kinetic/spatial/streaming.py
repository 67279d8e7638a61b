"""Free streaming of one phase-space grid with its boundary conditions in x: the step (any
CFL), the semi-discrete rate, and the walls' instantaneous fluxes (the operator layer over
:mod:`kinetic.kernels.transport` and :mod:`kinetic.kernels.walls`)."""

from __future__ import annotations

import numpy as np

from ..kernels.transport import stream_rows, streaming_rate_rows
from ..kernels.walls import stream_walls, streaming_rate_walls
from .boundary import RING, Boundary


class Streaming:
    """dP/dt + v dP/dx = 0 on cells of width ``dx`` with the velocity cell centres ``v``
    (uniform, symmetric, width ``dv``) and the ``boundary``.

    Calling it, ``streaming(P, shift, out)``, advances P by ``shift[k]`` = v_k dt / dx cells
    in column k (any size; :func:`~kinetic.kernels.transport.stream_rows` on a ring,
    :func:`~kinetic.kernels.walls.stream_walls` between walls). Between walls it adds what
    reached and left each wall to :attr:`wall_totals` (mass and energy, extensive: per unit
    cross-section, in the units of P dx dv and P v^2/2 dx dv)."""

    def __init__(self, v: np.ndarray, dx: float, dv: float, boundary: Boundary = RING):
        self.v = np.ascontiguousarray(v, dtype=np.float64)
        self.dx = float(dx)
        self.dv = float(dv)
        self.boundary = boundary
        self._stats = np.zeros((2, 4))
        if not boundary.periodic:
            self.codes = boundary.codes()
            self.emit = boundary.emission(self.v)

    @property
    def periodic(self) -> bool:
        return self.boundary.periodic

    def __call__(self, P: np.ndarray, shift: np.ndarray, out: np.ndarray) -> None:
        if self.periodic:
            stream_rows(P, shift, out)
        else:
            stream_walls(P, self.v, shift, out, self.codes[0], self.codes[1], self.emit[0],
                         self.emit[1], self._stats)

    @property
    def wall_totals(self) -> dict[str, float]:
        """Everything that reached and left each wall so far: ``arrived_mass_left``,
        ``arrived_energy_left``, ``emitted_mass_left``, ``emitted_energy_left`` and the same
        for ``right`` (the energy as sum v^2/2, extensive)."""
        s = self._stats * self.dx * self.dv
        out = {}
        for w, side in enumerate(("left", "right")):
            for q, name in enumerate(("arrived_mass", "arrived_energy", "emitted_mass",
                                      "emitted_energy")):
                out[f"{name}_{side}"] = float(s[w, q])
        return out

    def rate(self, P: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """-v dP/dx, semi-discrete (limited upwind faces; the walls as boundary fluxes)."""
        P = np.ascontiguousarray(P, dtype=np.float64)
        out = np.empty_like(P) if out is None else out
        if self.periodic:
            streaming_rate_rows(P, self.v, self.dx, out)
        else:
            streaming_rate_walls(P, self.v, self.dx, self.codes[0], self.codes[1],
                                 self.emit[0], self.emit[1], out, np.zeros((2, 4)))
        return out

    def wall_fluxes(self, P: np.ndarray) -> dict[str, float]:
        """The walls' instantaneous fluxes in the state P (of the semi-discrete rate, per unit
        time and cross-section): ``heat_left`` and ``heat_right``, the heat each wall puts in
        (emitted minus arriving energy flux; zero at a specular wall), and for a thermal wall
        the particle flux that arrives (``arriving_left``) and the energy fluxes that arrive
        and leave (``arriving_energy_left``, ``emitted_energy_left``)."""
        out: dict[str, float] = {}
        if self.periodic:
            return out
        fluxes = np.zeros((2, 4))
        tmp = np.empty_like(P)
        streaming_rate_walls(np.ascontiguousarray(P, dtype=np.float64), self.v, self.dx,
                             self.codes[0], self.codes[1], self.emit[0], self.emit[1], tmp,
                             fluxes)
        fluxes *= self.dv
        for w, side in enumerate(("left", "right")):
            thermal = self.boundary.thermal[w]
            out[f"heat_{side}"] = float(fluxes[w, 3] - fluxes[w, 1]) if thermal else 0.0
            if thermal:
                out[f"arriving_{side}"] = float(fluxes[w, 0])
                out[f"arriving_energy_{side}"] = float(fluxes[w, 1])
                out[f"emitted_energy_{side}"] = float(fluxes[w, 3])
        return out
