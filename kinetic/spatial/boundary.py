"""Boundary conditions in x of the phase-space solver: a ring, or walls at x = 0 and x = L.

* ``periodic`` (both sides; the default): the ring;
* ``specular``: an elastic wall, P(wall, v) = P(wall, -v) (a particle's velocity is reversed);
* ``thermal`` at T_w: a diffuse (Maxwell) wall. The particles that leave it have the
  flux-normalised half-Maxwellian at T_w, |v| exp(-v^2 / 2 T_w) / T_w per unit flux, and they
  carry exactly the particle flux that arrives, so no mass crosses the wall; a re-emitted
  particle carries on average the energy T_w, so the wall puts in the heat j T_w minus the
  energy flux that arrives.

The transport kernels are :mod:`kinetic.kernels.walls`; this module holds the description,
its checks (one line each, :class:`~kinetic.params.ParameterError`) and the per-grid tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..params import SCALE_MAX, SCALE_MIN, ParameterError

WALL_KINDS = ("specular", "thermal")
KINDS = ("periodic",) + WALL_KINDS


def _temperature(side: str, value) -> float:
    try:
        T = float(value)
    except (TypeError, ValueError):
        T = math.nan
    if isinstance(value, bool) or not (SCALE_MIN <= T <= SCALE_MAX):
        raise ParameterError(f"{side}_temperature = {value!r} is invalid; valid range "
                             f"[{SCALE_MIN:g}, {SCALE_MAX:g}] (a thermal wall's temperature, "
                             "positive and finite)")
    return T


@dataclass(frozen=True)
class Boundary:
    """The boundary conditions in x.

    Attributes
    ----------
    left, right : ``"periodic"`` (both or neither), ``"specular"`` or ``"thermal"``: the wall
        at x = 0 and at x = L.
    left_temperature, right_temperature : T_w of a thermal wall (positive, finite; in units of
        velocity squared, mass 1); None for the other kinds.
    """

    left: str = "periodic"
    right: str = "periodic"
    left_temperature: float | None = None
    right_temperature: float | None = None

    def __post_init__(self) -> None:
        for side in ("left", "right"):
            kind = getattr(self, side)
            if not isinstance(kind, str) or kind not in KINDS:
                raise ParameterError(f"{side} = {kind!r} is invalid; valid: "
                                     f"{', '.join(KINDS)}")
        if (self.left == "periodic") != (self.right == "periodic"):
            raise ParameterError(f"left = {self.left!r} with right = {self.right!r} is "
                                 "invalid: a periodic side needs a periodic other side (a "
                                 "ring); walls are specular or thermal on both sides")
        for side in ("left", "right"):
            kind, T = getattr(self, side), getattr(self, f"{side}_temperature")
            if kind == "thermal":
                if T is None:
                    raise ParameterError(f"{side} = \"thermal\" needs {side}_temperature "
                                         f"(valid range [{SCALE_MIN:g}, {SCALE_MAX:g}])")
                object.__setattr__(self, f"{side}_temperature", _temperature(side, T))
            elif T is not None:
                raise ParameterError(f"{side}_temperature = {T!r} is for a thermal wall; "
                                     f"{side} = {kind!r}")

    @property
    def periodic(self) -> bool:
        return self.left == "periodic"

    @property
    def thermal(self) -> tuple[bool, bool]:
        return self.left == "thermal", self.right == "thermal"

    def temperatures(self) -> list[float]:
        """The thermal walls' temperatures (empty for a ring or two specular walls)."""
        return [T for T in (self.left_temperature, self.right_temperature) if T is not None]

    def codes(self) -> tuple[int, int]:
        """The kernel's codes of the two walls (:mod:`kinetic.kernels.walls`)."""
        from ..kernels.walls import SPECULAR, THERMAL

        if self.periodic:
            raise ParameterError("a ring has no walls")
        return tuple(THERMAL if k == "thermal" else SPECULAR for k in (self.left, self.right))

    def emission(self, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The emission weights of the two walls on the cell centres ``v`` (zeros for a
        specular wall): :func:`kinetic.kernels.walls.emission_weights`."""
        from ..kernels.walls import emission_weights

        out = []
        for kind, T, sign in ((self.left, self.left_temperature, 1),
                              (self.right, self.right_temperature, -1)):
            if kind == "thermal":
                try:
                    out.append(emission_weights(v, T, sign))
                except FloatingPointError as exc:
                    raise ParameterError(str(exc)) from None
            else:
                out.append(np.zeros_like(v))
        return out[0], out[1]

    def to_dict(self) -> dict:
        return {"left": self.left, "right": self.right,
                "left_temperature": self.left_temperature,
                "right_temperature": self.right_temperature}

    @classmethod
    def from_dict(cls, d: dict | None) -> Boundary:
        return cls() if not d else cls(**d)

    def describe(self) -> str:
        if self.periodic:
            return "ring (periodic)"
        parts = []
        for side, kind, T in (("x = 0", self.left, self.left_temperature),
                              ("x = L", self.right, self.right_temperature)):
            parts.append(f"{kind} wall at {side}" + (f" (T_w = {T:g})" if T is not None
                                                    else ""))
        return ", ".join(parts)


RING = Boundary()
