"""Free cooling (tau = inf) in self-similar variables: the equation, its step and the homogeneous
cooling state (HCS). The time-dependent runs are in :mod:`kinetic.homogeneous.cooling_run`.

Without a bath the gas cools for ever, T -> 0. Writing

    P(v, t) = n / v0(t) f(c, s),    c = (v - u) / v0,    ds = Lambda n v0 dt   (hard rods)
                                                           ds = Lambda n dt      (Maxwell),

with u the (conserved) mean velocity, the equation for the shape f (int f dc = 1) becomes

    df/ds = Q1(f, f) + zeta A f,     A f = -(1/2) d(c f)/dc,     d ln v0^2 / ds = -zeta,

where Q1 is the collision integral at unit density and Lambda = 1 (the same discrete operator as
everywhere, :class:`kinetic.operators.CollisionOperator`, on the c grid) and A the dilation
(:mod:`kinetic.kernels.dilation`). f stays of order one at every t, so nothing under- or
overflows: the temperature is carried as ln v0^2.

Two cooling rates, kept apart on purpose:

* ``zeta_d`` (the shape's): the value that holds the second moment of f fixed exactly, given the
  discrete operator, ``zeta_d = -(c^2 . Q1(f)) / (w . f)``; it is what the dilation term uses.
* ``zeta_e`` (the temperature's): 2 W1(f) / <c^2>, with W1 the pair-rule dissipation of f
  (:meth:`CollisionOperator.dissipation`, a quadrature of the exact integral). The temperature
  follows it. The two differ by the unresolved pairs' missing dissipation
  (:meth:`CollisionOperator.missing_dissipation`): that energy is removed as a uniform
  contraction (it lowers T, it does not change the shape). For Maxwell molecules zeta_e is
  exactly (1 - r^2)/2 for every shape, so T(t) is exact; the test with content is the shape.

Time stepping (:meth:`CoolingEquation.step`): the IMEX scheme ARS(2,2,2) of Ascher, Ruuth and
Spiteri (1997) -- collisions explicit, the dilation implicit (its rate grows like c_max / dc, it
would limit an explicit step), L-stable, second order, stiffly accurate. In every stage the
cooling rate is solved for (a scalar fixed point, one banded solve per iteration) so that the
second moment is exact; a steady state of the discrete equations (the discrete HCS) is a fixed
point of the step. The embedded first-order solution f_n + h Q1(f_n) + h zeta_3 A Y_3 gives
the local error estimate that sets the step (``rtol``).

The HCS (:func:`cooling_state`) is the steady state of the same discrete equations, by Newton.
For hard rods it has exponential tails and a finite kurtosis. The 1D inelastic Maxwell model has
the exact scaling solution f(c) = 2 / (pi (1 + c^2)^2) (Baldassarri, Marini Bettolo Marconi and
Puglisi, Europhys. Lett. 58, 14 (2002)), whose fourth moment diverges: there is no scaling
state with a finite kurtosis. The solver then returns the grid's state, reports the kurtosis as
infinite and compares the tail masses with the exact ones (see :func:`cooling_state`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..distribution import admissible, negative_mass
from ..grid import MIN_NV, VelocityGrid
from ..kernels.dilation import banded_form, dilation_matrix
from ..moments import tail_masses  # noqa: F401 (public here too)
from ..operators import CollisionOperator
from ..params import ParameterError, Parameters
from .newton import newton

#: ARS(2,2,2) coefficients
GAMMA = 1.0 - 1.0 / math.sqrt(2.0)
DELTA = 1.0 - 1.0 / (2.0 * GAMMA)
#: default spacing of the scaled grid, in thermal speeds
DEFAULT_DC = 0.05
#: band (fraction of the range) watched for tail mass, and its default tolerance on the
#: fraction of the mass, second and fourth moments it may hold
TAIL_BAND = 0.9
DEFAULT_TAIL_TOL = 1e-6
DEFAULT_NV_MAX = 4096
DEFAULT_RTOL = 1e-4
#: default range of the Maxwell cooling state: its energy beyond cmax is 4/(pi cmax), 3 %
MAXWELL_CMAX = 40.0


class CoolingError(RuntimeError):
    """Free cooling cannot continue (a step cannot keep f non-negative, or the range cannot
    hold the tail and the user asked for that to be an error)."""


def default_cmax(params: Parameters) -> float:
    """A scaled range that holds a unit Gaussian and, for hard rods, the HCS tail.

    The hard-rod HCS decays as exp(-2 c / zeta) (collisional loss |c| f against the dilation
    (zeta/2) c f'); with zeta ~ (1 - r^2) 2/sqrt(pi) (Gaussian estimate) the range holds 40 e-folds
    of it. Maxwell tails are power laws; they are followed by extending the range as they grow.
    """
    c_gauss = math.sqrt(2.0 * 16.0 * math.log(10.0))     # exp(-c^2/2) = 1e-16
    if params.kernel == "hard-rods" and params.r < 1.0:
        zeta = (1.0 - params.r ** 2) * 2.0 / math.sqrt(math.pi)
        return max(c_gauss, 20.0 * zeta + 3.0)
    return c_gauss


def peak_width(r: float) -> float:
    """The full width at half height of each of the hard-rod HCS's two peaks near c = +-1:
    4.0 (1 - r)^0.43, fitted to the converged discrete HCS at r = 0.9, 0.95 and 0.99 (1.497,
    1.098 and 0.55; the fit gives 1.49, 1.10, 0.55). In one dimension an elastic collision only
    exchanges the two velocities, so the shape relaxes at a rate of order 1 - r while the
    dilation spreads it: as r -> 1 the HCS tends to (delta(c - 1) + delta(c + 1)) / 2 (McNamara
    and Young, Phys. Fluids A 5, 34 (1993); its kurtosis tends to 1)."""
    return 4.0 * (1.0 - r) ** 0.43


#: cells of c per peak width on the default grid. Measured at r = 0.99: with 22 cells
#: (dc = 0.025) Newton stalls at a residual of 1.7e-7 (the dilation's rough-face switch makes
#: the equations non-smooth at the peaks' flanks) and, without the switch, converges to a state
#: with negative values (-1.3e-8); with 44 cells (dc = 0.0125) it converges. The error estimate
#: solves again at twice the spacing, which must converge too: 88 cells.
CELLS_PER_PEAK = 88.0


#: the fewest cells per peak width the default grid may have when the cell cap binds (its
#: companion at twice the spacing has half as many): r = 0.999 has 49 and converges by
#: continuation in r; above the r where the capped grid falls below this, the default grid is
#: refused up front (:func:`default_dc`)
MIN_CELLS_PER_PEAK = 40.0

#: above this r (hard rods) the default spacing follows the peaks: at r = 0.95 the grid of
#: 2 dc = 0.1 that the error estimate needs no longer converges (measured), at r = 0.9 it does
NARROW_PEAKS_R = 0.9


def default_dc(params: Parameters) -> float:
    """DEFAULT_DC, or for hard rods above r = NARROW_PEAKS_R the spacing that puts
    CELLS_PER_PEAK cells in a peak width (:func:`peak_width`): dc = 0.0151 at r = 0.95,
    0.00627 (nv = 2738) at r = 0.99; at most DEFAULT_NV_MAX cells (r = 0.999 would need
    nv = 7370 and gets 4096, 49 cells per peak: the state converges by continuation in r and
    so does its companion at twice the spacing, in 222 s)."""
    if params.kernel == "hard-rods" and NARROW_PEAKS_R < params.r < 1.0:
        dc = min(DEFAULT_DC, peak_width(params.r) / CELLS_PER_PEAK)
        capped = 2.0 * default_cmax(params) / DEFAULT_NV_MAX
        if capped > dc and peak_width(params.r) / capped < MIN_CELLS_PER_PEAK:
            r_max = highest_resolved_r(params)
            raise ParameterError(
                f"r = {params.r:g} is invalid on the default grid: the cooling state's peaks "
                f"(width 4 (1 - r)^0.43 = {peak_width(params.r):.3g}) get "
                f"{peak_width(params.r) / capped:.3g} cells at the cap of {DEFAULT_NV_MAX} "
                f"cells, fewer than {MIN_CELLS_PER_PEAK:g}; valid: r <= {r_max:.6g} (or give "
                "nv and vmax)")
        return max(dc, capped)
    return DEFAULT_DC


#: order 4's default spacing over order 2's: twice it, and 1.5 times it for hard rods above
#: ORDER4_NARROW_R, where the peaks narrow (measured, 2026-12-25: at r = 0.9 twice the
#: spacing gives 172 cells and its companion at 86 cells does not converge; 1.5 times gives
#: 230 cells, kurtosis 1.98963 against 1.98954 on 344; r = 0.95 at twice the spacing, 686
#: cells, does not converge from a Gaussian, at 1.5 times, 914 cells, it does)
ORDER4_SPACING = 2.0
ORDER4_SPACING_NARROW = 1.5
ORDER4_NARROW_R = 0.875


def order4_spacing(params: Parameters) -> float:
    """The factor of :data:`ORDER4_SPACING` (or ``_NARROW`` near r = 1, hard rods)."""
    narrow = params.kernel == "hard-rods" and params.r > ORDER4_NARROW_R
    return ORDER4_SPACING_NARROW if narrow else ORDER4_SPACING


def highest_resolved_r(params: Parameters) -> float:
    """The largest r (hard rods) whose peaks the capped default grid resolves with
    MIN_CELLS_PER_PEAK cells: 4 (1 - r)^0.43 = MIN_CELLS_PER_PEAK 2 cmax / DEFAULT_NV_MAX
    (cmax taken at that r; it is constant near r = 1)."""
    r = 0.999
    for _ in range(50):                      # fixed point in cmax(r), converges at once
        p = Parameters(**{**params.to_dict(), "r": r, "tau": math.inf})
        width = MIN_CELLS_PER_PEAK * 2.0 * default_cmax(p) / DEFAULT_NV_MAX
        r_new = 1.0 - (width / 4.0) ** (1.0 / 0.43)
        if abs(r_new - r) < 1e-12:
            break
        r = r_new
    return r


def scaled_grid(params: Parameters, nv: int | None = None, cmax: float | None = None,
                dc: float | None = None, order: int = 2) -> VelocityGrid:
    """The default grid in c = (v - u)/v0: spacing ``dc`` (default :func:`default_dc`), range
    :func:`default_cmax`; nv even; of the velocity discretisation's ``order`` (order 4: the
    default spacing times :func:`order4_spacing`)."""
    if dc is None:
        dc = default_dc(params) * (order4_spacing(params) if order == 4 else 1.0)
    cmax = default_cmax(params) if cmax is None else cmax
    if nv is None:
        VelocityGrid(MIN_NV, cmax)            # checks cmax (a finite range) before it is used
        nv = 2 * math.ceil(cmax / dc)
    return VelocityGrid(int(nv), float(cmax), order)


def tail_fractions(f: np.ndarray, grid: VelocityGrid, band: float = TAIL_BAND) -> np.ndarray:
    """Fractions of the mass, second and fourth moments held by the cells with
    |c| > band * cmax (the outer band, where a truncated range shows first)."""
    c = grid.v
    outer = np.abs(c) > band * grid.vmax
    out = np.empty(3)
    for i, m in enumerate((0, 2, 4)):
        w = np.abs(c) ** m * f
        total = w.sum()
        out[i] = w[outer].sum() / total if total > 0 else 0.0
    return out


class CoolingEquation:
    """The scaled free-cooling equation df/ds = Q1(f) + zeta_d(f) A f on a grid in c (see the
    module docstring), its diagnostics, its Jacobian and one ARS(2,2,2) step."""

    def __init__(self, params: Parameters, grid: VelocityGrid):
        if not params.free_cooling:
            raise ParameterError("the scaled cooling equation is for tau = inf")
        self.params = params
        self.grid = grid
        self.unit = Parameters(r=params.r, tau=math.inf, T_F=1.0, density=1.0, Lambda=1.0,
                               kernel=params.kernel)
        self.collision = CollisionOperator(self.unit, grid)
        self.c2 = grid.v ** 2 * grid.dv
        self.w4 = 1.0 + grid.v ** 4            # error weights: mass to fourth moment
        self.set_dilation(None)

    def set_dilation(self, f: np.ndarray | None) -> None:
        """Build A for the state f (faces where f is not smooth take the upwind value; see
        :mod:`kinetic.kernels.dilation`) and its energy functional w = A^T c^2 dc."""
        self.A = dilation_matrix(self.grid.nv, self.grid.vmax, f, self.grid.order)
        self.w = self.A.T @ self.c2            # c2 . (A f) = w . f

    # ------------------------------------------------------------------ diagnostics
    def zeta_shape(self, f: np.ndarray, Qf: np.ndarray | None = None) -> float:
        """zeta_d: the rate that holds sum c^2 f dc fixed, -(c^2 . Q1 f) / (w . f)."""
        Qf = self.collision(f) if Qf is None else Qf
        return float(-(self.c2 @ Qf) / (self.w @ f))

    def zeta_energy(self, f: np.ndarray) -> float:
        """zeta_e = 2 W1 / <c^2>: the pair-rule cooling rate, d ln T / ds."""
        n = f.sum() * self.grid.dv
        m2 = (self.c2 @ f) / n
        return float(2.0 * self.collision.dissipation(f) / n / m2)

    def missing_fraction(self, f: np.ndarray) -> float:
        """Share of the pair-rule dissipation the unresolved pairs cannot carry out."""
        W = self.collision.dissipation(f)
        return float(self.collision.missing_dissipation(f) / W) if W > 0 else 0.0

    def rate(self, f: np.ndarray) -> np.ndarray:
        self.set_dilation(f)
        Qf = self.collision(f)
        return Qf + self.zeta_shape(f, Qf) * (self.A @ f)

    def residual(self, f: np.ndarray, F: np.ndarray | None = None) -> float:
        """max |F| over max of the largest single term (collisional loss nu f)."""
        F = self.rate(f) if F is None else F
        scale = np.max(self.collision.frequency(f) * np.abs(f))
        return float(np.max(np.abs(F)) / scale)

    def jacobian(self, f: np.ndarray) -> np.ndarray:
        """Dense dF/df of F = Q1(f) + zeta_d(f) A f (zeta_d's own derivative included)."""
        self.set_dilation(f)
        JQ = self.collision.jacobian(f)
        Qf = JQ @ f / 2.0
        Af = self.A @ f
        e = self.w @ f
        zeta = -(self.c2 @ Qf) / e
        grad = -((self.c2 @ JQ) * e - (self.c2 @ Qf) * self.w) / e ** 2
        return JQ + zeta * self.A.toarray() + np.outer(Af, grad)

    def recentre(self, f: np.ndarray) -> np.ndarray:
        """Remove the first moment (round-off, amplified by the dilation at rate zeta/2) by an
        infinitesimal shift, f + m1 df/dc; changes mass by O(m1 f_edge), energy by O(m1^2)."""
        dc = self.grid.dv
        n = f.sum() * dc
        m1 = float((self.grid.v * f).sum() * dc / n)
        if m1 == 0.0:
            return f
        df = np.empty_like(f)
        df[1:-1] = f[2:] - f[:-2]
        df[0] = f[1]
        df[-1] = -f[-2]
        return f + m1 * df / (2.0 * dc)

    # ------------------------------------------------------------------ one step
    def _implicit(self, theta: float, b: np.ndarray, energy: float,
                  zeta0: float) -> tuple[np.ndarray, float]:
        """Solve Y = b + theta zeta A Y with zeta such that c2 . Y = energy."""
        target = energy - self.c2 @ b
        zeta = zeta0
        Y = b
        for _ in range(30):
            ab = banded_form(self.A, theta * zeta)
            Y = scipy.linalg.solve_banded((2, 2), ab, b, check_finite=False)
            wY = self.w @ Y
            new = target / (theta * wY) if wY != 0 else 0.0
            if abs(new - zeta) <= 1e-15 * max(abs(new), 1e-300):
                zeta = new
                break
            zeta = new
        ab = banded_form(self.A, theta * zeta)
        Y = scipy.linalg.solve_banded((2, 2), ab, b, check_finite=False)
        return Y, zeta

    def step(self, f: np.ndarray, h: float) -> StepResult:
        """One ARS(2,2,2) step of size h in s (see the module docstring); the dilation's
        face choice is frozen at the start of the step."""
        self.set_dilation(f)
        energy = self.c2 @ f
        Q1 = self.collision(f)
        zeta_1 = self.zeta_shape(f, Q1)
        z1e = self.zeta_energy(f)
        b2 = f + h * GAMMA * Q1
        Y2, zeta_2 = self._implicit(h * GAMMA, b2, energy, zeta_1)
        Q2 = self.collision(Y2)
        z2e = self.zeta_energy(Y2) if np.all(Y2 >= 0) else z1e
        AY2 = self.A @ Y2
        b3 = f + h * (DELTA * Q1 + (1.0 - DELTA) * Q2) + h * (1.0 - GAMMA) * zeta_2 * AY2
        Y3, zeta_3 = self._implicit(h * GAMMA, b3, energy, zeta_2)
        AY3 = self.A @ Y3
        error = h * (1.0 - DELTA) * (Q2 - Q1) + h * (1.0 - GAMMA) * (zeta_2 * AY2 - zeta_3 * AY3)
        d_log_scale = -h * (DELTA * z1e + (1.0 - DELTA) * z2e)
        log_scale_error = abs(h * (1.0 - DELTA) * (z2e - z1e))
        return StepResult(Y3, d_log_scale, error, log_scale_error, zeta_3)


@dataclass
class StepResult:
    f: np.ndarray
    d_log_scale: float          # change of ln v0^2 over the step
    error: np.ndarray           # embedded error estimate of f
    log_scale_error: float      # and of ln v0^2
    zeta_shape: float


# ---------------------------------------------------------------------------- the HCS
#: what the ``*_error`` fields of a cooling state are (stated in its JSON)
ERROR_CONVENTION = (
    "*_error are upper bounds: |X(dc) - X(2 dc)| (three times the order-2 Richardson "
    "estimate) plus the range truncation; read them as bounds. The error measured against "
    "a grid of a quarter of the spacing is smaller (kurtosis at r = 0.9: about half)")
#: the same for an extrapolated state (``extrapolate=True``)
EXTRAPOLATED_CONVENTION = (
    "the products are extrapolated in dc (X = X* + a dc^2 + b dc^3 through the solves on nv, "
    "nv/2, nv/4 cells of one range); *_error is the change of that extrapolation one rung "
    "coarser (nv/2, nv/4, nv/8) plus the range truncation: an upper bound, measured 5-250x "
    "above the true error; kurtosis_grid is the finest grid's own value")


@dataclass
class CoolingStateResult:
    """The homogeneous cooling state on a scaled grid, with error estimates.

    ``cooling_rate`` is zeta* in dT/dt = -zeta* Lambda n T^{3/2} (hard rods; Haff's law
    T = T0 / (1 + zeta* Lambda n sqrt(T0) t / 2)^2) or dT/dt = -zeta* Lambda n T (Maxwell).
    Errors are absolute estimates of the grid error (the difference to the grid of twice the
    spacing: 3 times the Richardson estimate at order 2, see :mod:`kinetic.homogeneous.steady`)
    plus the truncation estimate of the range (tail band).
    """

    params: Parameters
    grid: VelocityGrid
    f: np.ndarray
    converged: bool
    residual: float
    iterations: int
    wall_s: float
    kurtosis: float = float("nan")
    kurtosis_grid: float = float("nan")
    kurtosis_error: float = float("nan")
    cooling_rate: float = float("nan")
    cooling_rate_error: float = float("nan")
    tail_mass_3: float = float("nan")
    tail_mass_3_error: float = float("nan")
    tail_mass_4: float = float("nan")
    tail_mass_4_error: float = float("nan")
    missing_dissipation: float = float("nan")
    negative_mass: float = 0.0
    tail_fraction: float = float("nan")
    message: str = ""
    warnings: list = field(default_factory=list)
    exact: dict = field(default_factory=dict)
    error_target: float = float("nan")
    extrapolated: bool = False

    @property
    def c(self) -> np.ndarray:
        return self.grid.v

    def relative_error(self) -> float:
        """The largest relative error estimate that a target applies to: the cooling rate's
        and, for hard rods, the kurtosis's (Maxwell: infinite kurtosis, the rate only)."""
        rel = self.cooling_rate_error / self.cooling_rate
        if self.params.kernel != "maxwell":
            rel = max(rel, self.kurtosis_error / self.kurtosis)
        return float(rel) if math.isfinite(rel) else math.inf

    def summary(self) -> dict:
        return {
            "kind": "homogeneous cooling state", "kurtosis": self.kurtosis,
            "kurtosis_grid": self.kurtosis_grid, "kurtosis_error": self.kurtosis_error,
            "cooling_rate": self.cooling_rate, "cooling_rate_error": self.cooling_rate_error,
            "tail_mass_3": self.tail_mass_3, "tail_mass_3_error": self.tail_mass_3_error,
            "tail_mass_4": self.tail_mass_4, "tail_mass_4_error": self.tail_mass_4_error,
            "missing_dissipation": self.missing_dissipation,
            "negative_mass": self.negative_mass,
            "tail_fraction": self.tail_fraction, "converged": self.converged,
            "residual": self.residual, "iterations": self.iterations, "nv": self.grid.nv,
            "cmax": self.grid.vmax, "dc": self.grid.dv, "wall_s": self.wall_s,
            "message": self.message, "warnings": list(self.warnings),
            "error_target": self.error_target, "extrapolated": self.extrapolated,
            "error_convention": EXTRAPOLATED_CONVENTION if self.extrapolated else
            ERROR_CONVENTION,
            **({"exact": self.exact} if self.exact else {}),
            **self.params.to_dict(),
        }


def maxwell_scaling_solution(c: np.ndarray) -> np.ndarray:
    """The 1D inelastic Maxwell model's HCS, f(c) = 2 / (pi (1 + c^2)^2): unit mass and
    variance, tails c^-4 (infinite fourth moment), independent of r."""
    return 2.0 / (np.pi * (1.0 + c * c) ** 2)


def maxwell_scaling_tail_mass(k: float) -> float:
    """Mass of :func:`maxwell_scaling_solution` beyond |c| = k:
    1 - (2/pi) (k/(1+k^2) + arctan k)."""
    return 1.0 - (2.0 / math.pi) * (k / (1.0 + k * k) + math.atan(k))


def newton_cooling_state(eq: CoolingEquation, f0: np.ndarray, tol: float = 1e-10,
                         max_iter: int = 60) -> tuple[np.ndarray, bool, float, int, str]:
    """Newton for F(f) = 0 (:func:`kinetic.homogeneous.newton.newton`) with mass 1 and <c^2> = 1
    fixed: the rows of the peak cell and of the cell at |c| = 1, implied by the others through the
    two identities sum F dc = 0 and c^2 . F = 0, are replaced by the constraints. Returns (f,
    converged, residual, iterations, message)."""
    grid = eq.grid
    k_energy = int(np.argmin(np.abs(np.abs(grid.v) - 1.0)))

    def constrain(J: np.ndarray, rhs: np.ndarray, f: np.ndarray) -> None:
        k_mass = int(np.argmax(f))
        J[k_mass, :] = grid.dv
        rhs[k_mass] = 1.0 - f.sum() * grid.dv
        J[k_energy, :] = eq.c2
        rhs[k_energy] = 1.0 - eq.c2 @ f

    f, ok, res, its, _, message = newton(f0, eq.rate, eq.jacobian, eq.residual, constrain,
                                         tol, max_iter, grid.order)
    return f, ok, res, its, message


def relax_cooling_state(eq: CoolingEquation, f0: np.ndarray, s_max: float = 200.0,
                        tol: float = 1e-8, rtol: float = 1e-4,
                        max_steps: int = 20000) -> tuple[np.ndarray, float, str]:
    """Time-step the scaled equation towards its steady state (the Newton fallback); stops
    at residual ``tol``, at s_max, after max_steps or when the step underflows, and says
    which."""
    f = np.array(f0, dtype=np.float64)
    h = 0.05
    s = 0.0
    steps = 0
    res = eq.residual(f)
    while res > tol:
        if s >= s_max:
            return f, res, f"stopped at s = {s:.3g} (s_max) with residual {res:.3g}"
        if steps >= max_steps:
            return f, res, f"stopped after {steps} steps with residual {res:.3g}"
        if h < 1e-10:
            return f, res, f"step size underflow at s = {s:.3g} (residual {res:.3g})"
        st = eq.step(f, h)
        err = _error_norm(eq, st)
        if not admissible(st.f, eq.grid.order) or err > rtol:
            h *= 0.5
            continue
        f = eq.recentre(st.f)
        s += h
        steps += 1
        h = min(h * min(2.0, 0.9 * math.sqrt(rtol / max(err, 1e-300))), 5.0)
        if steps % 10 == 0:
            res = eq.residual(f)
    return f, res, f"relaxed to s = {s:.3g} in {steps} steps"


def _error_norm(eq: CoolingEquation, st: StepResult) -> float:
    """Weighted relative L1 norm of the embedded error: sum |e| (1 + c^4) / sum f (1 + c^4),
    i.e. a bound on the relative error of the mass and of the second and fourth moments; the
    scale's error adds."""
    num = float(np.abs(st.error) @ eq.w4)
    den = float(np.abs(st.f) @ eq.w4)
    return num / den + st.log_scale_error


def _state_numbers(eq: CoolingEquation, f: np.ndarray) -> dict[str, float]:
    grid = eq.grid
    c, dc = grid.v, grid.dv
    n = f.sum() * dc
    m2 = (c * c * f).sum() * dc / n
    m4 = (c ** 4 * f).sum() * dc / n
    t3, t4 = tail_masses(f, grid)
    return {"kurtosis": m4 / m2 ** 2, "cooling_rate": eq.zeta_energy(f),
            "tail_mass_3": t3, "tail_mass_4": t4}


def cooling_state(params: Parameters, grid: VelocityGrid | None = None, *,
                  tol: float = 1e-10, error_estimate: bool = True,
                  initial: np.ndarray | None = None, target: float | None = None,
                  nv_max: int = 4096, progress=None,
                  extrapolate: bool = False, order: int = 2) -> CoolingStateResult:
    """The homogeneous cooling state: Newton on the scaled equation (see the module docstring),
    from a unit Gaussian; falls back to relaxing in s if Newton fails, and says so.

    With ``error_estimate`` the same solve on the grid of twice the spacing (same range) gives
    the error estimate of every reported number (their difference); the outer-band fraction of
    the fourth moment bounds the truncation error of the kurtosis.

    ``target`` (the CLI's ``--tol``): halve the spacing (nv doubled, same range) until the
    relative errors of the cooling rate and, for hard rods, of the kurtosis are below it,
    within ``nv_max`` and the machine's memory; otherwise ``converged`` is False and
    ``message`` says what was reached. (Maxwell: the cooling rate only, the kurtosis being
    infinite.)

    ``progress(message)``, if given, is told of every solve as it starts (the CLI prints them
    on a terminal: near r = 1 a solve is minutes).

    ``extrapolate`` (hard rods): the products are extrapolated in dc from the solves on nv,
    nv/2, nv/4 and nv/8 cells of the same range, and their errors are the change of the
    extrapolation one rung coarser plus the range truncation
    (:mod:`kinetic.homogeneous.extrapolation`); ``f`` is the finest grid's state, and
    ``kurtosis_grid`` its kurtosis. With ``target`` the ladder is refined as the grid is.

    ``order``: of the default grid (2 or 4, :class:`kinetic.grid.VelocityGrid`; a given grid
    has its own). Order 4 is not extrapolated (the fit models order 2's error).

    Maxwell kernel: the exact HCS has tails c^-4 and no finite kurtosis (module docstring); the
    grid state is returned, ``kurtosis`` is inf, ``kurtosis_grid`` the truncated value (it grows
    with the range), and ``exact`` holds the exact tail masses for comparison.
    """
    if target is not None and not (0 < target < 1):
        raise ParameterError(f"target = {target!r} is invalid; valid range (0, 1)")
    if extrapolate and params.kernel == "maxwell":
        raise ParameterError("extrapolation is for hard rods (the Maxwell cooling state has "
                             "tails c^-4: its kurtosis is infinite and its range sets it)")
    from ..grid import refinement

    if grid is None and order != 2:
        grid = scaled_grid(params, cmax=MAXWELL_CMAX if params.kernel == "maxwell" else None,
                           order=order)
    wall0 = time.perf_counter()
    refined: list[str] = []
    while True:
        out = _cooling_state_on(params, grid, tol, error_estimate or target is not None,
                                initial, progress, extrapolate)
        if target is None or not out.converged:
            break
        out.error_target = target
        rel = out.relative_error()
        if rel <= target:
            break
        finer, why = refinement(out.grid, rel, target, nv_max)
        if finer is None:
            out.converged, out.message = False, why
            break
        refined.append(why)
        grid, initial = finer, None
    if refined:
        out.message = "; ".join(refined + ([out.message] if out.message else []))
    out.wall_s = time.perf_counter() - wall0
    return out


def _companion(params: Parameters, coarse: VelocityGrid, f: np.ndarray | None, tol: float
               ) -> tuple[dict, np.ndarray, bool]:
    """The cooling state's products on a coarser grid of the same range: from the finer state's
    cell pairs when the cells pair exactly (near r = 1 that converges where a Gaussian start
    does not), else or if that fails from a Gaussian. Returns (products, f, converged)."""
    eqc = CoolingEquation(params, coarse)
    paired = f is not None and f.size == 2 * coarse.nv
    start = 0.5 * (f[0::2] + f[1::2]) if paired else coarse.gaussian(1.0, 1.0)
    fc, okc, _, _, _ = newton_cooling_state(eqc, start, tol)
    if not okc and paired:
        fc, okc, _, _, _ = newton_cooling_state(eqc, coarse.gaussian(1.0, 1.0), tol)
    return _state_numbers(eqc, fc), fc, okc


def _cooling_state_on(params: Parameters, grid: VelocityGrid | None, tol: float,
                      error_estimate: bool, initial: np.ndarray | None,
                      progress=None, extrapolate: bool = False) -> CoolingStateResult:
    """One cooling-state solve on one grid (:func:`cooling_state` without the target)."""

    def say(message: str) -> None:
        if progress is not None:
            progress(message)

    if not params.free_cooling:
        raise ParameterError("the cooling state needs tau = inf")
    if params.r == 1.0:
        raise ParameterError("r = 1: elastic collisions do not cool; the state is any "
                             "Gaussian (no cooling state to solve for)")
    wall0 = time.perf_counter()
    if grid is None:
        grid = scaled_grid(params, cmax=MAXWELL_CMAX if params.kernel == "maxwell" else None)
    from ..grid import check_memory

    check_memory(grid.nv)
    if extrapolate:
        from .extrapolation import ladder

        if grid.order == 4:
            raise ParameterError("extrapolation models the order-2 error (dc^2 and dc^3 "
                                 "terms); an order-4 grid is not extrapolated")
        ladder(grid)                                # refuses a grid too coarse, up front
    eq = CoolingEquation(params, grid)
    f0 = grid.gaussian(1.0, 1.0) if initial is None else np.asarray(initial, dtype=float)
    say(f"cooling state at r = {params.r:g}: Newton on {grid.nv} cells")
    f, ok, res, its, message = newton_cooling_state(eq, f0, tol)
    warnings: list[str] = []
    if not ok and initial is None and params.kernel == "hard-rods" and params.r > 0.9:
        # near r = 1 the HCS is two narrow peaks, far from the Gaussian start: continue in r
        # from the state at 1 - 2 (1 - r) on the same grid (recursively, down to r = 0.9)
        lower = Parameters(**{**params.to_dict(), "r": max(0.9, 1.0 - 2.0 * (1.0 - params.r)),
                              "tau": math.inf})
        say(f"Newton at r = {params.r:g} failed; continuing from r = {lower.r:g}")
        start = _cooling_state_on(lower, grid, tol, False, None, progress)
        if start.converged:
            f1, ok1, res1, its1, message1 = newton_cooling_state(eq, start.f, tol)
            its += start.iterations + its1
            if ok1:
                f, ok, res = f1, ok1, res1
                message = ""
                warnings.append(f"Newton from a Gaussian failed; converged by continuation in "
                                f"r from r = {lower.r:g}")
    if not ok:
        say(f"relaxing in time at r = {params.r:g} ({grid.nv} cells)")
        f1, res1, why = relax_cooling_state(eq, f0)
        f, ok, res, its2, message2 = newton_cooling_state(eq, f1, tol)
        its += its2
        warnings.append(f"Newton from a Gaussian failed ({message}); relaxed in time ({why}) "
                        f"and restarted Newton: {'converged' if ok else message2}")
        message = warnings[-1]
    if ok and grid.order == 2 and not (np.all(np.isfinite(f)) and f.min() >= -1e-12 * f.max()):
        ok = False
        message = (f"the solution is not a distribution on this grid (min f = {f.min():.3g}, "
                   f"max f = {f.max():.3g}; cmax = {grid.vmax:g}, nv = {grid.nv}): widen the "
                   "range or refine it")
    out = CoolingStateResult(params, grid, f, ok, res, its, 0.0, message=message,
                             warnings=warnings)
    nums = _state_numbers(eq, f)
    out.kurtosis_grid = nums["kurtosis"]
    out.cooling_rate = nums["cooling_rate"]
    out.tail_mass_3, out.tail_mass_4 = nums["tail_mass_3"], nums["tail_mass_4"]
    out.missing_dissipation = eq.missing_fraction(f)
    out.negative_mass = negative_mass(f)
    fr = tail_fractions(f, grid)
    out.tail_fraction = float(fr.max())
    truncation = float(fr[2])   # relative effect on the fourth moment, at most
    extrapolated = None
    if extrapolate and ok:
        from .extrapolation import extrapolate as fit_products
        from .extrapolation import ladder

        grids, products, fine, all_ok = ladder(grid), [nums], f, True
        for g in grids[1:]:
            say(f"the extrapolation: the solve on {g.nv} cells")
            numc, fine, okc = _companion(params, g, fine, tol)
            products.append(numc)
            all_ok &= okc
        values, errors = fit_products(grids, products)
        if all_ok:
            extrapolated = values
            for key, err in errors.items():
                if key == "kurtosis":
                    err += truncation * values[key]
                setattr(out, f"{key}_error", err)
        else:
            warnings.append("a coarse solve of the extrapolation did not converge: the "
                            "products are the grid's, with no error estimate")
    elif error_estimate and grid.nv >= 64:
        say(f"the error estimate: the companion on {grid.nv // 2} cells")
        numc, _, okc = _companion(params, grid.with_cells(grid.nv // 2),
                                  f if ok else None, tol)
        for key in ("kurtosis", "cooling_rate", "tail_mass_3", "tail_mass_4"):
            err = abs(nums[key] - numc[key])
            if key == "kurtosis":
                err += truncation * nums[key]
            setattr(out, f"{key}_error", err if okc else float("nan"))
        if not okc:
            warnings.append("the coarse-grid solve for the error estimate did not converge")
    if extrapolated is not None:
        out.extrapolated = True
        out.cooling_rate = extrapolated["cooling_rate"]
        out.tail_mass_3, out.tail_mass_4 = extrapolated["tail_mass_3"], \
            extrapolated["tail_mass_4"]
    if params.kernel == "maxwell":
        out.kurtosis = math.inf
        out.exact = {"cooling_rate": (1.0 - params.r ** 2) / 2.0,
                     "tail_mass_3": maxwell_scaling_tail_mass(3.0),
                     "tail_mass_4": maxwell_scaling_tail_mass(4.0), "kurtosis": "inf"}
        warnings.append("Maxwell kernel: the exact cooling state 2/(pi (1+c^2)^2) has tails "
                        "c^-4 and an infinite kurtosis; kurtosis_grid is the truncated grid "
                        f"value at cmax = {grid.vmax:g} and grows with the range")
    else:
        out.kurtosis = out.kurtosis_grid if extrapolated is None else extrapolated["kurtosis"]
        if out.tail_fraction > DEFAULT_TAIL_TOL:
            warnings.append(f"{out.tail_fraction:.2g} of the fourth moment lies in the outer "
                            f"band of the range (cmax = {grid.vmax:g}); increase cmax")
    out.wall_s = time.perf_counter() - wall0
    return out
