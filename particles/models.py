"""Particle models: parameters (validated) and simulation objects with a common run loop.

Units and conventions: mass 1, k_B 1; T_F is the bath temperature; E = sum v^2 / (2N) is the
energy per particle and W the collisional dissipation per particle and unit time, so the
stationary energy balance of the ring (paper eq. 3) reads W = (T_F - 2E) / tau.

Every simulation is advanced in chunks of one sampling interval. Each chunk seeds the kernels'
generator from the run's numpy Generator, so a run is reproducible by seed, and a checkpoint
(state, time, generator state, records) resumes it bit for bit.
"""

from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import dataclass, field, fields

import numpy as np

from .kernels.boxes import box_occupancy
from .kernels.dsmc import dsmc_homogeneous_chunk, dsmc_plane_chunk, dsmc_ring_chunk
from .kernels.dsmc_walls import dsmc_walls_chunk
from .kernels.ring import SPEED_OCTAVE_OFFSET, SPEED_OCTAVES, ring_chunk
from .kernels.walls import walls_chunk


class ParticleParameterError(ValueError):
    """Invalid input; the message names the parameter, its value and the valid range."""


class CollapseError(RuntimeError):
    """A runaway collision count (inelastic collapse) stopped the run."""


def _num(name: str, value, *, low: float, low_open: bool = True, high: float = math.inf,
         high_open: bool = True, allow_inf: bool = False) -> float:
    rng = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if allow_inf:
        rng += " or inf"
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParticleParameterError(f"{name} = {value!r} is not a number; valid {rng}") from None
    if allow_inf and x == math.inf:
        return x
    ok = (x > low if low_open else x >= low) and (x < high if high_open else x <= high)
    if not ok or not math.isfinite(x):
        raise ParticleParameterError(f"{name} = {x:g} is out of range; valid {rng}")
    return x


#: the most particles a run accepts (each needs tens of bytes in several arrays)
MAX_PARTICLES = 10 ** 7


#: the representable range of the dimensional parameters (as in kinetic.params: the particle
#: code must not import kinetic, so the numbers are repeated, not shared)
SCALE_MIN = 1e-30
SCALE_MAX = 1e30


def _scale(name: str, value, allow_inf: bool = False) -> float:
    """A dimensional parameter (length, tau, temperature, lambda) in [1e-30, 1e30]."""
    return _num(name, value, low=SCALE_MIN, low_open=False, high=SCALE_MAX, high_open=False,
                allow_inf=allow_inf)


def _int(name: str, value, low: int, high: int | None = None) -> int:
    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.integer))
    if ok:
        ok = math.isfinite(value) and int(value) == value and int(value) >= low and \
            (high is None or int(value) <= high)
    if not ok:
        valid = f"integer >= {low}" if high is None else f"integer in [{low}, {high}]"
        raise ParticleParameterError(f"{name} = {value!r} is invalid; valid: {valid}")
    return int(value)


#: the default bath step as a fraction of min(tau, mean free time at the expected T): set by
#: the splitting study of the report (group md_bath_step, case md_bath.toml): the smallest,
#: over the cases studied, of the largest step whose symmetric-point T and kurtosis stay within
#: 0.2 % of their dt_bath -> 0 values (error bound: 2 sigma), 0.081 (T at tau = 100, r = 0.6)
BATH_STEP_FRACTION = 0.08


def mean_field_temperature(density: float, r: float, tau: float, T_F: float) -> float:
    """The stationary T of the ring's energy balance (paper eq. 3) with molecular chaos and a
    Gaussian law: (T_F - T) / tau = W(T), W = n (1 - r^2) <|g|^3> / 8 = n (1 - r^2) T^{3/2} /
    sqrt(pi) per particle (hard points in 1D, Lambda = 1). Its root in (0, T_F]: T_F at r = 1,
    and T_F (the initial temperature) without a bath (tau = inf). An estimate (the ring's
    clusters raise T above it: 0.109 against 0.086 at tau = 100, r = 0.6, n = 1), used to set
    the default bath step."""
    if r >= 1.0 or math.isinf(tau):
        return T_F
    a = tau * density * (1.0 - r * r) / math.sqrt(math.pi)
    lo, hi = 0.0, T_F                      # f(T) = T_F - T - a T^{3/2}: f(0) > 0 > f(T_F)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if T_F - mid - a * mid ** 1.5 > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def mean_free_time(density: float, T: float) -> float:
    """1 / (n <|g|>) = sqrt(pi) / (2 n sqrt(T)): the time between collisions of one particle in
    a Gaussian gas of point particles at temperature T (1D, Lambda = 1)."""
    return math.sqrt(math.pi) / (2.0 * density * math.sqrt(T))


#: the bath step that also resolves d2 on the MD fit range (0.01 to 1 mean spacing) to 0.01,
#: as a fraction of the same time: d2 is first order in dt_bath (pairs closer than g dt_bath
#: meet no kick between their collisions), far more sensitive than T and the kurtosis; the
#: study's smallest largest-accurate step is 0.015 (tau = 1, r = 0.3)
D2_STEP_FRACTION = 0.01


#: collisions slower than this fraction of the thermal speed sqrt(T_mf) are grazing (see
#: :func:`grazing_speed`)
GRAZING_SPEED_FRACTION = 0.1


def collision_speed_unit(density: float, r: float, tau: float, T_F: float) -> float:
    """sqrt(T_mf) (:func:`mean_field_temperature`): the unit of the ring's collision-speed
    spectrum, known before the run (sqrt(T_F), the initial thermal speed, without a bath)."""
    return math.sqrt(mean_field_temperature(density, r, tau, T_F))


def grazing_speed(density: float, r: float, tau: float, T_F: float) -> float:
    """g_c = GRAZING_SPEED_FRACTION sqrt(T_mf): collisions approaching slower than g_c are
    grazing, and the ring reports the collision rate above it as its resolved rate.

    Why: the number of grazing collisions is not a property of the model. A pair near contact
    with a small relative speed, driven by the bath's white noise, bounces again and again
    (the randomly forced inelastic particle: Cornell, Swift and Bray, PRL 81, 1142 (1998);
    for r > r_c = exp(-pi / sqrt 3) bounces accumulate when a pair reaches contact at zero
    relative speed, Jacob, arXiv:1004.1953). In the ring at N = 2000, L = 2000, r = 0.6,
    tau = 100, dt_bath = 0.003, the rate of all collisions is 0.78 per particle and unit time
    at delta = 1e-3 and 1.29 at delta = 1e-5; it moves non-monotonically with dt_bath (1.09,
    0.91, 0.70, 0.78, 0.70 at dt_bath = 0.2, 0.05, 0.0125, 0.003, 0.0008). The rate above g_c
    is 0.566, 0.568, 0.564, 0.563, 0.543 there and the same at both deltas: it is what the
    step resolves. A molecularly chaotic gas at temperature T has the fraction g_c^2 / (4 T)
    of its collisions below g_c (0.25 % at T = T_mf), so the rate above g_c is kinetic
    theory's collision frequency to that accuracy. Without a bath, T falls and g_c (from the
    initial temperature) stops meaning anything: free cooling reports no resolved rate."""
    return GRAZING_SPEED_FRACTION * collision_speed_unit(density, r, tau, T_F)


def speed_octave_edges() -> np.ndarray:
    """Lower edges, in units of :func:`collision_speed_unit`, of the collision-speed
    spectrum's bins (:data:`particles.kernels.ring.SPEED_OCTAVES`; the first is 0)."""
    edges = 2.0 ** (np.arange(SPEED_OCTAVES, dtype=np.float64) - 1 - SPEED_OCTAVE_OFFSET)
    edges[0] = 0.0
    return edges


def reference_time(density: float, r: float, tau: float, T_F: float) -> float:
    """t_ref = min(tau, the mean free time at :func:`mean_field_temperature`): the time the
    bath step is measured in."""
    return min(tau, mean_free_time(density, mean_field_temperature(density, r, tau, T_F)))


def _whole_steps(h: float) -> float:
    """h rounded down to 1/k of the unit time (1 / ceil(1 / h)) below 1, to a whole number
    above: records at whole times then hold whole steps, so a run stopped at a whole time and
    extended continues bit for bit."""
    return 1.0 / math.ceil(1.0 / h - 1e-9) if h < 1.0 else float(math.floor(h))


def default_bath_step(n: int, length: float, r: float, tau: float, T_F: float) -> float:
    """BATH_STEP_FRACTION x :func:`reference_time`, rounded down to whole steps per unit time:
    T and the kurtosis within 0.2 % of their dt_bath -> 0 values (report group md_bath_step)."""
    return _whole_steps(BATH_STEP_FRACTION * reference_time(n / length, r, tau, T_F))


#: the kick interval of the particles that collided in a bath step, as a fraction of the same
#: time (see :func:`default_bath_substeps`)
BATH_SUBSTEP_FRACTION = 0.01
#: the largest number of sub-steps per bath step
MAX_SUBSTEPS = 4096


def default_bath_substeps(dt_bath: float, n: int, length: float, r: float, tau: float,
                          T_F: float) -> int:
    """Sub-steps per bath step: the fewest that make h = dt_bath / substeps at most
    BATH_SUBSTEP_FRACTION x :func:`reference_time` (the step that resolves d2 when every
    particle takes it; the multirate bath gives it only to the particles that collide, see
    :class:`RingMD`). 1 without a bath."""
    if math.isinf(tau):
        return 1
    h = BATH_SUBSTEP_FRACTION * reference_time(n / length, r, tau, T_F)
    return int(min(MAX_SUBSTEPS, max(1, math.ceil(dt_bath / h * (1.0 - 1e-12)))))


def d2_bath_step(n: int, length: float, r: float, tau: float, T_F: float) -> float:
    """D2_STEP_FRACTION x :func:`reference_time`, rounded down as :func:`default_bath_step`:
    the step for runs that measure d2 (the small-scale structure)."""
    return _whole_steps(D2_STEP_FRACTION * reference_time(n / length, r, tau, T_F))


@dataclass(frozen=True)
class RingParameters:
    """Ring MD (paper eqs. 1-2): N point particles on a ring of length L with the Langevin bath.

    delta: collisions with |g| < delta are elastic (regularisation of inelastic collapse).
    dt_bath: bath step; default :func:`default_bath_step`, 0.08 min(tau, t_free(T_mf)) with
    the mean free time at the mean-field T, rounded down to 1/k (0.2 at the paper's tau = 100,
    r = 0.6, n = 1, T_F = 1; it was 0.02 min(tau, 1 / (n sqrt(T_F))) before the splitting
    study). It resolves T and the kurtosis.
    bath_substeps: sub-steps per bath step for the particles that collide (multirate bath,
    :class:`RingMD`); default :func:`default_bath_substeps`, sub-steps of at most 0.01 t_ref,
    which resolve d2 (7 at the paper's parameters); 1 is the global step, for which runs that
    measure d2 take :func:`d2_bath_step`.
    max_collisions: per bath step (per record interval at tau = inf; default 1000 N + 1e5),
    beyond which the run stops with :class:`CollapseError`.
    tau = inf: free cooling from T_F in the centre-of-mass frame (:mod:`.free_cooling`).
    """

    n: int = 200
    length: float = 200.0
    r: float = 0.7
    tau: float = 100.0
    T_F: float = 1.0
    delta: float = 1e-3
    dt_bath: float | None = None
    max_collisions: int | None = None
    n_boxes: int = 100
    bath_substeps: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "n", _int("n", self.n, 2, MAX_PARTICLES))
        object.__setattr__(self, "length", _scale("length", self.length))
        object.__setattr__(self, "r", _num("r", self.r, low=0.0, high=1.0, high_open=False))
        object.__setattr__(self, "tau", _scale("tau", self.tau, allow_inf=True))
        object.__setattr__(self, "T_F", _scale("T_F", self.T_F))
        object.__setattr__(self, "delta", _num("delta", self.delta, low=0.0, low_open=False))
        object.__setattr__(self, "n_boxes", _int("n_boxes", self.n_boxes, 1, MAX_PARTICLES))
        if self.dt_bath is None:
            object.__setattr__(self, "dt_bath", default_bath_step(
                self.n, self.length, self.r, self.tau, self.T_F))
        object.__setattr__(self, "dt_bath", _num("dt_bath", self.dt_bath, low=0.0))
        if self.dt_bath >= self.tau:
            raise ParticleParameterError(
                f"dt_bath = {self.dt_bath:g} is out of range; valid (0, tau = {self.tau:g})")
        if self.bath_substeps is None:
            object.__setattr__(self, "bath_substeps", default_bath_substeps(
                self.dt_bath, self.n, self.length, self.r, self.tau, self.T_F))
        object.__setattr__(self, "bath_substeps",
                           _int("bath_substeps", self.bath_substeps, 1, MAX_SUBSTEPS))
        if self.max_collisions is None:
            object.__setattr__(self, "max_collisions", 1000 * self.n + 100000)
        object.__setattr__(self, "max_collisions",
                           _int("max_collisions", self.max_collisions, 1))

    @property
    def density(self) -> float:
        return self.n / self.length

    @property
    def bath_substep(self) -> float:
        """h = dt_bath / bath_substeps: the kick interval of the particles that collided."""
        return self.dt_bath / self.bath_substeps


WALL_KINDS = ("specular", "thermal")


@dataclass(frozen=True)
class WallsParameters:
    """Du-Li-Kadanoff walls model: an elastic wall at 0 (``left = "specular"``) or a second
    thermal wall at ``T_left`` (``left = "thermal"``: the Pasini-Cordero geometry), and the
    thermal wall at temperature T at L."""

    n: int = 200
    length: float = 200.0
    r: float = 0.7
    T: float = 1.0
    delta: float = 1e-3
    max_events: int | None = None
    n_boxes: int = 100
    left: str = "specular"
    T_left: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "n", _int("n", self.n, 2, MAX_PARTICLES))
        object.__setattr__(self, "length", _scale("length", self.length))
        object.__setattr__(self, "r", _num("r", self.r, low=0.0, high=1.0, high_open=False))
        object.__setattr__(self, "T", _scale("T", self.T))
        if self.left not in WALL_KINDS:
            raise ParticleParameterError(f"left = {self.left!r} is invalid; valid: "
                                         f"{', '.join(WALL_KINDS)}")
        if self.left == "thermal":
            if self.T_left is None:
                raise ParticleParameterError("left = thermal needs the wall's temperature "
                                             "(left temperature > 0)")
            object.__setattr__(self, "T_left", _scale("left temperature", self.T_left))
        elif self.T_left is not None:
            raise ParticleParameterError(f"a left temperature ({self.T_left!r}) is for a "
                                         "thermal left wall; left = specular")
        object.__setattr__(self, "delta", _num("delta", self.delta, low=0.0, low_open=False))
        object.__setattr__(self, "n_boxes", _int("n_boxes", self.n_boxes, 1, MAX_PARTICLES))
        if self.max_events is None:
            object.__setattr__(self, "max_events", 10 ** 8)
        object.__setattr__(self, "max_events", _int("max_events", self.max_events, 1))

    @property
    def T_F(self) -> float:  # noqa: N802  (the bath temperature, as in the ring)
        return self.T


DSMC_MODES = ("1d", "homogeneous", "2d")
DSMC_BOUNDARIES = ("periodic",) + WALL_KINDS


@dataclass(frozen=True)
class DSMCParameters:
    """The paper's Bird-like DSMC (see :mod:`particles.kernels.dsmc` for the rate mapping).

    mode: ``1d`` (ring with positions), ``homogeneous`` (mean field), ``2d`` (periodic square
    of side L). l: collision range (default 2 / n in 1D, sqrt(4 / (pi n)) in 2D: about four
    candidates). dt: time step (default min(tau/20, 0.05 / (Lambda n sqrt(T_F)))).
    rescale: free cooling (tau = inf, homogeneous or 1d) with the velocities dilated back to
    the variance T_F after every step (globally, on the ring), so that a long run samples the
    cooling state at a fixed cost per collision time and Lambda n sqrt(T_F) t counts the
    scaled time s (see :func:`particles.kernels.dsmc.dsmc_homogeneous_chunk`).
    left, right: ``periodic`` (the ring, both sides), or walls at x = 0 and L (``1d`` only):
    ``specular`` or ``thermal`` at ``left_temperature`` / ``right_temperature``
    (:mod:`particles.kernels.dsmc_walls`); with ``tau = inf`` the walls alone drive the gas.
    """

    n: int = 200
    length: float = 200.0
    r: float = 0.7
    tau: float = 100.0
    T_F: float = 1.0
    Lambda: float = 1.0
    kernel: str = "hard-rods"
    mode: str = "1d"
    dt: float | None = None
    l: float | None = None
    n_boxes: int = 100
    rescale: bool = False
    left: str = "periodic"
    right: str = "periodic"
    left_temperature: float | None = None
    right_temperature: float | None = None

    def __post_init__(self) -> None:
        self._check_walls()
        if self.mode not in DSMC_MODES:
            raise ParticleParameterError(
                f"mode = {self.mode!r} is invalid; valid: {', '.join(DSMC_MODES)}")
        if self.kernel not in ("hard-rods", "maxwell"):
            raise ParticleParameterError(
                f"kernel = {self.kernel!r} is invalid; valid: hard-rods, maxwell")
        object.__setattr__(self, "n", _int("n", self.n, 2, MAX_PARTICLES))
        object.__setattr__(self, "length", _scale("length", self.length))
        object.__setattr__(self, "r", _num("r", self.r, low=0.0, high=1.0, high_open=False))
        object.__setattr__(self, "tau", _scale("tau", self.tau, allow_inf=True))
        object.__setattr__(self, "T_F", _scale("T_F", self.T_F))
        object.__setattr__(self, "Lambda", _scale("lambda", self.Lambda))
        object.__setattr__(self, "n_boxes", _int("n_boxes", self.n_boxes, 1, MAX_PARTICLES))
        if self.dt is None:
            object.__setattr__(self, "dt", min(self.tau / 20, 0.05 / (
                self.Lambda * self.density * math.sqrt(self.T_F))))
        object.__setattr__(self, "dt", _num("dt", self.dt, low=0.0))
        if self.dt >= self.tau:
            raise ParticleParameterError(
                f"dt = {self.dt:g} is out of range; valid (0, tau = {self.tau:g})")
        if not isinstance(self.rescale, bool):
            raise ParticleParameterError(f"rescale = {self.rescale!r} is invalid; valid: bool")
        if self.rescale and (self.mode == "2d" or self.tau != math.inf):
            raise ParticleParameterError("rescale (velocity rescaling of free cooling) needs "
                                         "--mode homogeneous or 1d, and --tau inf")
        if self.l is None:
            default = 2.0 / self.density if self.mode != "2d" else math.sqrt(
                4.0 / (math.pi * self.density))
            object.__setattr__(self, "l", default)
        object.__setattr__(self, "l", _num("l", self.l, low=0.0, high=self.length / 2,
                                           high_open=False))

    def _check_walls(self) -> None:
        for side in ("left", "right"):
            kind = getattr(self, side)
            if kind not in DSMC_BOUNDARIES:
                raise ParticleParameterError(f"{side} = {kind!r} is invalid; valid: "
                                             f"{', '.join(DSMC_BOUNDARIES)}")
        if (self.left == "periodic") != (self.right == "periodic"):
            raise ParticleParameterError(
                f"left = {self.left} with right = {self.right} is invalid: a periodic side "
                "needs a periodic other side (the ring)")
        if self.walls and (self.mode != "1d" or self.rescale):
            raise ParticleParameterError("walls are for --mode 1d without --rescale")
        for side in ("left", "right"):
            kind, T = getattr(self, side), getattr(self, f"{side}_temperature")
            if kind == "thermal":
                if T is None:
                    raise ParticleParameterError(f"{side} = thermal needs the {side} wall's "
                                                 "temperature (> 0)")
                object.__setattr__(self, f"{side}_temperature",
                                   _scale(f"{side} temperature", T))
            elif T is not None:
                raise ParticleParameterError(f"a {side} temperature ({T!r}) is for a thermal "
                                             f"{side} wall; {side} = {kind}")

    @property
    def walls(self) -> bool:
        return self.left != "periodic"

    @property
    def dim(self) -> int:
        return 2 if self.mode == "2d" else 1

    @property
    def density(self) -> float:
        """Number density n = N / L (1D) or N / L^2 (2D)."""
        return self.n / self.length ** (2 if self.mode == "2d" else 1)


@dataclass
class Records:
    """Per-interval records of a run (lists while running, arrays when done)."""

    t: list = field(default_factory=list)           # end time of each sampling interval
    energy: list = field(default_factory=list)      # time average of E per particle
    dissipation: list = field(default_factory=list)  # W per particle over the interval
    injection: list = field(default_factory=list)   # walls: energy injected per particle
    injection_left: list = field(default_factory=list)  # walls: of it, by the wall at x = 0
    collisions: list = field(default_factory=list)  # collisions in the interval
    coll_box: list = field(default_factory=list)    # collisions per box in the interval
    grazing: list = field(default_factory=list)     # ring: grazing collisions in the interval
    speed_spectrum: list = field(default_factory=list)  # ring: collisions per speed octave
    occupancy: list = field(default_factory=list)   # particles per box at interval start
    snap_t: list = field(default_factory=list)
    snap_x: list = field(default_factory=list)
    snap_v: list = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """The per-interval series (and snap_t) as arrays; the snapshots stay lists in
        ``snap_x``, ``snap_v``: stacking them would copy every one (GBs for long runs)."""
        return {f.name: np.asarray(getattr(self, f.name), dtype=np.float64)
                for f in fields(self) if f.name not in ("snap_x", "snap_v")}

    def extend_speeds(self, grazing: float, spectrum: np.ndarray | None) -> None:
        """Append one interval's grazing count and speed spectrum (the ring only)."""
        if spectrum is not None:
            self.grazing.append(grazing)
            self.speed_spectrum.append(spectrum)


class Simulation:
    """Base: state, generator, the chunked run loop, records and checkpoints."""

    model = "base"

    def __init__(self, params, seed: int = 0):
        if isinstance(seed, bool) or int(seed) != seed or seed < 0:
            raise ParticleParameterError(f"seed = {seed!r} is invalid; valid: integer >= 0")
        self.params = params
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.t = 0.0
        self.records = Records()
        self.counters = {"collisions": 0.0, "wall_s": 0.0, "particle_steps": 0.0,
                         "max_collisions_per_step": 0.0, "elastic_collisions": 0.0,
                         "clipped_attempts": 0.0, "max_p": 0.0, "g_max_exceeded": 0.0}
        self.x, self.v = self.initial_state()

    # -- to be provided by the models
    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def _advance(self, duration: float, seed: int) -> dict:
        raise NotImplementedError

    @property
    def step(self) -> float:
        """The elementary time step (bath step or DSMC step; 0 for the walls model)."""
        return 0.0

    def occupancy(self) -> np.ndarray:
        """N_b: the particles in each of the n_boxes boxes of the ring (first coordinate)."""
        xs = np.ascontiguousarray(self.x[:, 0]) if self.x.ndim == 2 else self.x
        return box_occupancy(xs, self.params.length, self.params.n_boxes)

    def _snapshot(self) -> None:
        """Store x, v now (once per time: a resumed run does not repeat its last one)."""
        if self.records.snap_t and self.records.snap_t[-1] == self.t:
            return
        self.records.snap_t.append(self.t)
        self.records.snap_x.append(self.x.copy())
        self.records.snap_v.append(self.v.copy())

    def run(self, t_end: float, sample_interval: float, snapshot_interval: float | None = None,
            progress: bool | None = None, on_checkpoint=None,
            checkpoint_interval: float | None = None,
            checkpoint_min_wall_s: float = 0.0) -> Simulation:
        """Advance to ``t_end``, recording every ``sample_interval`` (a multiple of the step)
        and storing snapshots of x, v every ``snapshot_interval``; ``on_checkpoint(self)``
        every ``checkpoint_interval`` of simulated time, skipped where less than
        ``checkpoint_min_wall_s`` of wall time has passed since the run's start or the last
        checkpoint (a checkpoint does not change the events)."""
        t_end = _num("t_end", t_end, low=0.0)
        sample_interval = _num("sample_interval", sample_interval, low=0.0)
        if self.step > 0:
            k = max(1, round(sample_interval / self.step))
            sample_interval = k * self.step
        snap_every = None if snapshot_interval is None else max(
            1, round(_num("snapshot_interval", snapshot_interval, low=0.0) / sample_interval))
        ckpt_every = None if checkpoint_interval is None else max(
            1, round(checkpoint_interval / sample_interval))
        show = sys.stderr.isatty() if progress is None else progress
        bar = None
        if show:
            from tqdm import tqdm
            bar = tqdm(total=t_end, initial=self.t, unit="t", file=sys.stderr)
        wall0 = time.perf_counter()
        last_checkpoint = wall0
        index = len(self.records.t)
        n = self.params.n
        while self.t < t_end - 1e-9 * sample_interval:
            if snap_every is not None and index % snap_every == 0:
                self._snapshot()
            duration = min(sample_interval, t_end - self.t)
            if self.step > 0:
                duration = max(1, round(duration / self.step)) * self.step
            occ = self.occupancy()
            seed = int(self.rng.integers(0, 2 ** 62))
            out = self._advance(duration, seed)
            self.t += duration
            rec = self.records
            rec.t.append(self.t)
            rec.energy.append(out["energy_integral"] / (n * duration))
            rec.dissipation.append(out["dissipated"] / (n * duration))
            rec.injection.append(out.get("injected", 0.0) / (n * duration))
            rec.injection_left.append(out.get("injected_left", 0.0) / (n * duration))
            rec.collisions.append(out["collisions"])
            rec.coll_box.append(out["coll_box"])
            rec.extend_speeds(out.get("grazing", math.nan), out.get("speed_spectrum"))
            rec.occupancy.append(occ)
            self.counters["collisions"] += out["collisions"]
            index += 1
            if bar is not None:
                bar.n = self.t
                bar.refresh()
            if on_checkpoint is not None and ckpt_every is not None and \
                    index % ckpt_every == 0 and \
                    time.perf_counter() - last_checkpoint >= checkpoint_min_wall_s:
                self.counters["wall_s"] += time.perf_counter() - wall0
                wall0 = time.perf_counter()
                on_checkpoint(self)
                last_checkpoint = time.perf_counter()
        if snap_every is not None:
            self._snapshot()
        if bar is not None:
            bar.close()
        self.counters["wall_s"] += time.perf_counter() - wall0
        return self


#: where the ring MD's snapshots sample the bath splitting (see :class:`RingMD`)
SNAPSHOT_POINTS = ("symmetric", "end_of_flight")
#: the snapshot kicks' generator: seeded by (seed, this stream, snapshot index), apart from the
#: run's generator, so the snapshots never change the events
_SNAPSHOT_STREAM = 0x5A4D


class RingMD(Simulation):
    """Event-driven MD on the ring with the Langevin bath (kernel: :mod:`.kernels.ring`).

    Multirate bath (``bath_substeps`` > 1, the default): each bath step kicks every particle
    for the time since its last kick, then flies for dt_bath with exact collisions; a particle
    that collides is also kicked at each later sub-step time of the step (h = dt_bath /
    bath_substeps), so pairs that meet again within a step get the bath between their
    collisions. ``pending`` holds each particle's bath not yet given (in sub-steps); the
    checkpoint keeps it. The snapshots' half kick below is per particle, half its pending
    kick. With bath_substeps = 1 (the global step) the description below is exact:

    Each bath step is an exact OU kick v -> a v + sqrt(T_F (1 - a^2)) xi, a = e^{-dt/tau},
    then a flight of dt_bath with exact collisions. The chain of steps is the Strang splitting
    K(dt/2) F(dt) K(dt/2) with the half kicks of neighbouring steps merged, whose samples are
    taken between the two half kicks: its invariant law is O(dt^2) from the exact one, while the
    state at the end of a flight is O(dt) from it (report group md_bath_step).
    ``snapshot_point="symmetric"`` (the default) stores, as a snapshot's velocities, the state
    after a half kick v -> a_h v + sqrt(T_F (1 - a_h^2)) eta, a_h = e^{-dt/(2 tau)}, with eta from
    a generator of its own (seeded by the run's seed and the snapshot's index): the snapshot is
    a sample of the symmetric point's law and the run's events are the same as with
    ``"end_of_flight"``, which stores the state itself. Positions are the same at both points.
    """

    model = "ring"

    def __init__(self, params, seed: int = 0, snapshot_point: str = "symmetric"):
        if snapshot_point not in SNAPSHOT_POINTS:
            raise ParticleParameterError(
                f"snapshot_point = {snapshot_point!r} is invalid; valid: "
                f"{', '.join(SNAPSHOT_POINTS)}")
        self.snapshot_point = snapshot_point
        #: each snapshot's pending kicks (in sub-steps; kept in memory, not in the files)
        self.snapshot_pending: list[np.ndarray] = []
        super().__init__(params, seed)

    def _snapshot(self) -> None:
        if self.records.snap_t and self.records.snap_t[-1] == self.t:
            return
        p = self.params
        v = self.v.copy()
        self.snapshot_pending.append(self.pending.copy())
        if self.snapshot_point == "symmetric" and math.isfinite(p.tau):
            half = self.half_kick_decay()
            eta = np.random.default_rng(
                [self.seed, _SNAPSHOT_STREAM, len(self.records.snap_t)]).standard_normal(p.n)
            v = half * v + np.sqrt(p.T_F * (1.0 - half * half)) * eta
        self.records.snap_t.append(self.t)
        self.records.snap_x.append(self.x.copy())
        self.records.snap_v.append(v)

    def half_kick_decay(self) -> np.ndarray:
        """Per particle, the OU decay e^{-s/(2 tau)} of half its pending kick (s: the time
        since its last kick, ``pending`` sub-steps), the symmetric point's half kick."""
        p = self.params
        return np.exp(-0.5 * (self.pending * p.bath_substep) / p.tau)

    def collision_speeds(self) -> tuple[float, float]:
        """(:func:`grazing_speed`, :func:`collision_speed_unit`) of the run's parameters,
        computed once per run: each is a bisection of the mean-field T in Python (38 us per
        record for both; at one record per unit time, about a third of a default-bath run's
        wall time at N = 200, a few per cent at N = 2000)."""
        p = self.params
        cached = getattr(self, "_collision_speeds", None)
        if cached is None or cached[0] is not p:
            args = (p.density, p.r, p.tau, p.T_F)
            cached = (p, grazing_speed(*args), collision_speed_unit(*args))
            self._collision_speeds = cached
        return cached[1], cached[2]

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        # each particle's time since its last kick, in sub-steps: a full step to begin with
        self.pending = np.full(p.n, p.bath_substeps, dtype=np.int64)
        x = np.sort(self.rng.uniform(0.0, p.length, p.n))
        v = self.rng.normal(0.0, math.sqrt(p.T_F), p.n)
        if math.isinf(p.tau):
            # free cooling in the centre-of-mass frame: the collisions conserve momentum, so
            # the energy of a mean flow would never cool (particles.free_cooling)
            v -= v.mean()
        return x, v

    @property
    def step(self) -> float:
        return self.params.dt_bath

    def _advance(self, duration: float, seed: int) -> dict:
        p = self.params
        n_steps = max(1, round(duration / p.dt_bath))
        stats = np.zeros(7)
        coll_box = np.zeros(p.n_boxes, dtype=np.int64)
        spectrum = np.zeros(SPEED_OCTAVES, dtype=np.int64)
        g_c, speed_unit = self.collision_speeds()
        status = ring_chunk(self.x, self.v, p.length, p.r, p.delta, p.tau, p.T_F, p.dt_bath,
                            n_steps, self.t, seed, p.n_boxes, p.max_collisions, coll_box, stats,
                            g_c, speed_unit, spectrum, p.bath_substeps, self.pending)
        if status != 0:
            # without a bath the flight is one segment per record
            where = "bath step" if math.isfinite(p.tau) else "record interval"
            raise CollapseError(
                f"more than {p.max_collisions} collisions in one {where} at t = {self.t:g} "
                f"(inelastic collapse); raise delta (now {p.delta:g}) or max_collisions")
        self.counters["particle_steps"] += p.n * n_steps
        self.counters["substep_kicks"] = self.counters.get("substep_kicks", 0.0) + stats[6]
        self.counters["elastic_collisions"] += stats[3]
        self.counters["max_collisions_per_step"] = max(
            self.counters["max_collisions_per_step"], stats[4])
        return {"collisions": stats[0], "dissipated": stats[1], "energy_integral": stats[2],
                "coll_box": coll_box, "grazing": stats[5], "speed_spectrum": spectrum}


class WallsMD(Simulation):
    """Event-driven MD of the walls model (kernel: :mod:`.kernels.walls`)."""

    model = "walls"

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        return (np.sort(self.rng.uniform(0.0, p.length, p.n)),
                self.rng.normal(0.0, math.sqrt(p.T), p.n))

    def _advance(self, duration: float, seed: int) -> dict:
        p = self.params
        stats = np.zeros(7)
        status = walls_chunk(self.x, self.v, p.length, p.r, p.delta, p.T, self.t,
                             self.t + duration, seed, p.max_events, stats,
                             p.T_left if p.left == "thermal" else 0.0)
        if status != 0:
            raise CollapseError(f"more than {p.max_events} events in one sampling interval at "
                                f"t = {self.t:g} (inelastic collapse); raise delta")
        cb = np.zeros(p.n_boxes, dtype=np.int64)
        return {"collisions": stats[0], "dissipated": stats[1], "energy_integral": stats[2],
                "injected": stats[3], "injected_left": stats[5], "coll_box": cb}


class DSMC(Simulation):
    """The paper's DSMC in 1D, mean field, or 2D (kernel: :mod:`.kernels.dsmc`)."""

    model = "dsmc"

    def initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        x = self.rng.uniform(0.0, p.length, (p.n, p.dim))
        v = self.rng.normal(0.0, math.sqrt(p.T_F), (p.n, p.dim))
        return x, v

    @property
    def step(self) -> float:
        return self.params.dt

    def _advance(self, duration: float, seed: int) -> dict:
        p = self.params
        n_steps = max(1, round(duration / p.dt))
        x0, v0 = self.x.copy(), self.v.copy()
        stats, cb = self._chunk(n_steps, seed)
        if stats[3] > 0:
            # refuse a collision probability above 1 without moving anything: rerun from the
            # chunk's start (same seed, same draws) to the start of the failing step
            done = int(stats[5])
            self.x[...], self.v[...] = x0, v0
            if done > 0:
                self._chunk(done, seed)
            self.t += done * p.dt
            self.counters["particle_steps"] += p.n * done
            raise ParticleParameterError(
                f"dt = {p.dt:g} is too large: the collision probability reached "
                f"{stats[4]:.3g} > 1 in the step from t = {self.t:.6g}; the state is kept at "
                "that time; reduce dt")
        self.counters["particle_steps"] += p.n * n_steps
        self.counters["max_p"] = max(self.counters["max_p"], stats[4])
        self.counters["g_max_exceeded"] = self.counters.get("g_max_exceeded", 0.0) + stats[6]
        if p.mode == "2d" and stats[6] > 0.01 * max(stats[0], 1.0):
            warnings.warn(f"2D DSMC: {stats[6]:.0f} pairs were faster than the step's g_max "
                          f"bound ({stats[6] / max(stats[0], 1.0):.2%} of the collisions); "
                          "their acceptance saturated at 1: reduce dt", RuntimeWarning,
                          stacklevel=2)
        out = {"collisions": stats[0], "dissipated": stats[1], "energy_integral": stats[2],
               "coll_box": cb}
        if p.walls:
            out.update(injected=stats[6] + stats[7], injected_left=stats[6])
        return out

    def _chunk(self, n_steps: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        stats = np.zeros(10)
        stats[5] = -1.0
        cb = np.zeros(p.n_boxes, dtype=np.int64)
        hard = p.kernel == "hard-rods"
        if p.walls:
            codes = {"specular": 0, "thermal": 1}
            dsmc_walls_chunk(self.x.reshape(-1), self.v.reshape(-1), p.length, p.r, p.Lambda,
                             hard, p.l, p.tau, p.T_F, p.dt, n_steps, seed, codes[p.left],
                             codes[p.right], p.left_temperature or 0.0,
                             p.right_temperature or 0.0, p.n_boxes, cb, stats)
        elif p.mode == "homogeneous":
            dsmc_homogeneous_chunk(self.v.reshape(-1), p.length, p.r, p.Lambda, hard, p.tau,
                                   p.T_F, p.dt, n_steps, seed, stats, p.rescale)
        elif p.mode == "1d":
            # contiguous 1D views; the kernel permutes them into position order
            dsmc_ring_chunk(self.x.reshape(-1), self.v.reshape(-1), p.length, p.r, p.Lambda,
                            hard, p.l, p.tau, p.T_F, p.dt, n_steps, seed, p.n_boxes, cb, stats,
                            True, p.rescale)
        else:
            dsmc_plane_chunk(self.x, self.v, p.length, p.r, p.Lambda, hard, p.l, p.tau, p.T_F,
                             p.dt, n_steps, seed, p.n_boxes, cb, stats)
        return stats, cb


MODELS = {"ring": (RingMD, RingParameters), "walls": (WallsMD, WallsParameters),
          "dsmc": (DSMC, DSMCParameters)}
