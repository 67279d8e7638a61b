"""Physical parameters of the driven inelastic gas, validated in one place.

Conventions (used throughout :mod:`kinetic`):

* ``P(v)`` is the number density in phase space, normalised so that ``int P dv = n``.
* The collision integral is that of the paper (eq. 6),

      Q = 4 Lambda/(1+r)^2 int dv' P(v') P((2v-(1-r)v')/(1+r)) |v'-v|
            -   Lambda       int dv' P(v') P(v) |v'-v|,

  i.e. a pair (u, v') collides at rate ``Lambda |u - v'|`` per unit length (``hard-rods``),
  or at the constant rate ``Lambda`` (``maxwell``), and ``u -> ((1+r) u + (1-r) v')/2``.
  For point particles in 1D ``Lambda = 1``.
* The bath is the Fokker-Planck operator ``(1/tau) d(vP)/dv + (T_F/tau) d2P/dv2``;
  ``tau = inf`` switches it off (free cooling).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from scipy.optimize import brentq

KERNELS = ("hard-rods", "maxwell")


class ParameterError(ValueError):
    """An invalid physical or numerical parameter; the message names it and its valid range."""


#: the representable range of the dimensional parameters (tau, T_F, density, Lambda): within it
#: every moment the solvers form (up to T_F^2 n, W ~ Lambda n^2 T_F^{3/2}, 1/tau) stays far
#: from overflow and underflow in double precision
SCALE_MIN = 1e-30
SCALE_MAX = 1e30


def _check_number(name: str, value: object, low: float, high: float, *,
                  low_open: bool, high_open: bool, allow_inf: bool = False) -> float:
    lo_br = "(" if low_open else "["
    hi_br = ")" if high_open else "]"
    rng = f"{lo_br}{low:g}, {'inf' if math.isinf(high) else f'{high:g}'}{hi_br}"
    if allow_inf:
        rng += " or inf"
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} is not a number; valid range {rng}") from None
    if math.isnan(x):
        raise ParameterError(f"{name} = nan is invalid; valid range {rng}")
    if allow_inf and math.isinf(x) and x > 0:
        return x
    ok_low = x > low if low_open else x >= low
    ok_high = x < high if high_open else x <= high
    if not (ok_low and ok_high) or math.isinf(x):
        raise ParameterError(f"{name} = {x:g} is out of range; valid range {rng}")
    return x


@dataclass(frozen=True)
class Parameters:
    """Parameters of the homogeneous Fokker-Planck-Boltzmann equation.

    Attributes
    ----------
    r : restitution coefficient, in (0, 1].
    tau : bath relaxation time, in [1e-30, 1e30]; ``math.inf`` means no bath (free cooling).
    T_F : bath temperature, in [1e-30, 1e30] (units of velocity squared; mass = 1).
    density : number density n = int P dv, in [1e-30, 1e30].
    Lambda : collision-rate prefactor, in [1e-30, 1e30] (1 for point particles in 1D).
    kernel : ``"hard-rods"`` (rate Lambda |g|) or ``"maxwell"`` (rate Lambda).

    Notes
    -----
    The dimensional parameters are bounded by ``SCALE_MIN`` and ``SCALE_MAX``, the range in
    which every moment the solvers form is representable in double precision.
    """

    r: float = 0.7
    tau: float = 100.0
    T_F: float = 1.0
    density: float = 1.0
    Lambda: float = 1.0
    kernel: str = "hard-rods"

    def __post_init__(self) -> None:
        object.__setattr__(self, "r", _check_number("r", self.r, 0.0, 1.0,
                                                    low_open=True, high_open=False))
        object.__setattr__(self, "tau", _check_number("tau", self.tau, SCALE_MIN, SCALE_MAX,
                                                      low_open=False, high_open=False,
                                                      allow_inf=True))
        object.__setattr__(self, "T_F", _check_number("T_F", self.T_F, SCALE_MIN, SCALE_MAX,
                                                      low_open=False, high_open=False))
        object.__setattr__(self, "density", _check_number("density", self.density,
                                                          SCALE_MIN, SCALE_MAX,
                                                          low_open=False, high_open=False))
        object.__setattr__(self, "Lambda", _check_number("lambda", self.Lambda, SCALE_MIN,
                                                         SCALE_MAX, low_open=False,
                                                         high_open=False))
        if self.kernel not in KERNELS:
            raise ParameterError(
                f"kernel = {self.kernel!r} is invalid; valid values {', '.join(KERNELS)}")

    @property
    def free_cooling(self) -> bool:
        """True when there is no bath (tau = inf)."""
        return math.isinf(self.tau)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["tau"] = "inf" if self.free_cooling else self.tau
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Parameters:
        d = dict(d)
        if isinstance(d.get("tau"), str):
            d["tau"] = float(d["tau"])
        return cls(**d)

    def gaussian_dissipation(self, temperature: float) -> float:
        """Dissipation per particle W of a Gaussian at ``temperature`` (pair rule, exact).

        W = (Lambda/2) (1-r^2)/4 n <rate(g) g^2> with g ~ N(0, 2T):
        hard rods: <|g|^3> = 2 sqrt(2/pi) (2T)^{3/2};  Maxwell: <g^2> = 2T.
        """
        pref = 0.5 * self.Lambda * (1.0 - self.r ** 2) / 4.0 * self.density
        if self.kernel == "hard-rods":
            return pref * 2.0 * math.sqrt(2.0 / math.pi) * (2.0 * temperature) ** 1.5
        return pref * 2.0 * temperature

    def expected_temperature(self) -> float:
        """Granular temperature of the Gaussian closure of the energy balance.

        Solves (T_F - T)/tau = W_Gauss(T). Exact for the Maxwell kernel (its energy equation
        closes); an estimate, used to size the velocity grid, for hard rods. For free cooling
        it returns T_F (the initial temperature scale).
        """
        if self.free_cooling or self.r == 1.0:
            return self.T_F
        if self.kernel == "maxwell":
            return self.T_F / (1.0 + self.tau * self.Lambda * self.density * (1 - self.r**2) / 4)
        def f(T: float) -> float:
            return (self.T_F - T) / self.tau - self.gaussian_dissipation(T)
        return float(brentq(f, 1e-300, self.T_F, xtol=1e-300, rtol=1e-14, maxiter=500))

    def expected_vmax(self, tail_decades: float = 14.0) -> float:
        """A velocity range holding all but ~10^-tail_decades of the peak.

        Takes the largest of three estimates: the Gaussian at the expected granular
        temperature; the stationary tail of the driven hard-rod gas, P ~ exp(-A |v|^{3/2}) with
        A = (2/3) sqrt(Lambda n tau / T_F) (balance of the collisional loss Lambda n |v| P with
        the bath diffusion); and, for Maxwell, P ~ exp(-a |v|) with a = sqrt(Lambda n tau/T_F).
        It is capped by the bath Gaussian at T_F.
        """
        decades = tail_decades * math.log(10.0)
        T = self.expected_temperature()
        v_gauss = math.sqrt(2.0 * T * decades)
        if self.free_cooling or self.r == 1.0:
            return v_gauss
        rate = self.Lambda * self.density * self.tau / self.T_F
        if self.kernel == "hard-rods":
            A = (2.0 / 3.0) * math.sqrt(rate)
            v_tail = (decades / A) ** (2.0 / 3.0)
        else:
            v_tail = decades / math.sqrt(rate)
        v_bath = math.sqrt(2.0 * self.T_F * decades)
        return float(min(max(v_gauss, v_tail), v_bath))
