"""Run configuration (TOML) for ``kinetic run``: parsed, checked against a fixed schema.

    [physics]  r, tau ("inf" or inf for free cooling), T_F, density, lambda, kernel,
               dim, rule                      (dim = 2 or 3: the isotropic equation,
                                               kinetic.isotropic.run, with rule =
                                               "hard-spheres" or "random-direction"; its
                                               keys are ISOTROPIC_KEYS: homogeneous only,
                                               [initial] shape = "gaussian" or "uniform",
                                               [output] grid_errors)
    [grid]     nv, vmax, order                (optional; defaults follow the physics; for free
                                               cooling, tau = inf, vmax is the range of the
                                               scaled velocity c = (v - u)/sqrt(T); order 2
                                               (default) or 4, kinetic.grid.VelocityGrid)
               nx, length                     (both: a phase-space run P(x, v) on a ring)
    [initial]  temperature                    (homogeneous runs: Gaussian initial state, default
                                               the expected granular temperature)
               perturbation = {mode = 1, amplitude = 0.01} or {random = 0.01, seed = 1}
                                              (free cooling also: flow = 0.01, a random flow
                                               in thermal speeds; band = M, the random fields
                                               made of the ring's modes 1..M only)
               restart = "run.h5"             (phase space: the state of a stored run)
    [run]      t_end (required; s_end for     (dt: largest step; rtol: local error per step;
               phase-space free cooling),
               tail_tol, nv_max, cfl,          tail_tol: share of the mass, energy or fourth
               transport, steady_tol,
               steady_method
                                               moment allowed in the outer tenth of the range
                                               before it is extended, up to nv_max cells;
                                               cfl: phase space only, the splitting step's
                                               collisional bound dt nu_max <= 4 cfl;
                                               transport: phase space only, "auto" (the
                                               default: the cheaper of the two for the run,
                                               kinetic.spatial.transport_choice), "explicit"
                                               (a fixed step within the CFL bound
                                               vmax dt/dx <= 1) or "shift" (any CFL, the
                                               steps set by rtol, kinetic.spatial.splitting);
                                               with [run] dt or cfl, auto is explicit)
    [boundary] left, right, left_temperature, (phase space only: walls at x = 0 and L,
               right_temperature               "specular" or "thermal" (at its temperature);
                                               no [boundary] table: a ring. Runs in real time
                                               t, with or without the bath; [run] steady_tol
                                               stops at the steady state)
    [output]   file, interval, snapshots,     (HDF5 path; time between records/checkpoints;
               grid_errors                     phase space: P(x, v) stored every `snapshots`
                                               records, chunked and compressed; grid_errors:
                                               true/false, the estimates of the x and v grid
                                               errors, kinetic.spatial.errors; default on where
                                               the grid allows)

Phase-space free cooling (tau = inf with nx and length, :mod:`kinetic.spatial.cooling_run`)
runs in the scaled time s = int Lambda n v0 dt: ``[run] s_end`` instead of t_end, the interval
in s, shift transport only; ``[initial] temperature`` is the ring's initial temperature.

Between walls (``[boundary]``, :mod:`kinetic.spatial.boundary`) a run starts from the uniform
Gaussian at ``[initial] temperature`` (default: the homogeneous steady state with a bath, the
mean of the walls' temperatures without one) or from ``restart``. The default velocity range
holds the Gaussian of the hottest of the walls, the bath and the initial state to 1e-14 of its
peak.

``[run] steady_tol`` makes a phase-space run in real time a steady-state run
(:mod:`kinetic.spatial.steady_run`): it stops once the relative change of P per unit time (L1
norm) is below the tolerance. ``steady_method = "stepping"`` (the default) steps there in two
phases of fixed split steps (2h, then h; h = [run] dt, or a quarter of the mean collision
time) and reports the step error; ``"newton"`` (walls only, no t_end) solves the
semi-discrete steady state directly.

Unknown sections or keys are rejected with the list of valid ones.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..grid import VelocityGrid
from ..params import ParameterError, Parameters
from ..spatial.boundary import RING, Boundary

SCHEMA: dict[str, dict[str, type | tuple]] = {
    "physics": {"r": (int, float), "tau": (int, float, str), "T_F": (int, float),
                "density": (int, float), "lambda": (int, float), "kernel": str, "dim": int,
                "rule": str},
    "grid": {"nv": int, "vmax": (int, float), "nx": int, "length": (int, float),
             "order": int},
    "initial": {"temperature": (int, float), "perturbation": dict, "restart": str,
                "shape": str},
    "run": {"t_end": (int, float), "s_end": (int, float), "dt": (int, float), "rtol": (int, float),
            "tail_tol": (int, float), "nv_max": int, "cfl": (int, float), "transport": str,
            "steady_tol": (int, float), "steady_method": str},
    "output": {"file": str, "interval": (int, float), "snapshots": int, "grid_errors": bool},
    "boundary": {"left": str, "right": str, "left_temperature": (int, float),
                 "right_temperature": (int, float)},
}


#: how a steady state is found (``[run] steady_method``)
STEADY_METHODS = ("stepping", "newton")
#: the longest phase-space free-cooling run in the scaled time s, and the most records a run
#: may ask for
S_END_MAX = 1000.0
MAX_RECORDS = 1e6


class ConfigError(ValueError):
    """An invalid configuration file; the message says where."""


@dataclass
class RunConfig:
    params: Parameters
    grid: VelocityGrid
    t_end: float
    dt: float | None
    cfl: float
    initial_temperature: float | None
    output: str
    interval: float
    text: str
    nx: int | None = None
    length: float | None = None
    initial: dict | None = None
    rtol: float = 1e-4
    tail_tol: float = 1e-6
    nv_max: int = 4096
    transport: str = "auto"
    snapshots: int | None = None
    grid_errors: bool | None = None
    boundary: Boundary = RING
    steady_tol: float | None = None
    steady_method: str = "stepping"
    cfl_given: bool = False         # [run] cfl set: transport = "auto" is then explicit

    @property
    def phase_space(self) -> bool:
        return self.nx is not None

    @property
    def walls(self) -> bool:
        return not self.boundary.periodic


def parse_config(path: str | Path) -> RunConfig:
    """Read and validate a run configuration."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"config file {str(p)!r} not found")
    try:
        text = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not UTF-8 text (byte {exc.start}): a TOML file is UTF-8") \
            from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: malformed TOML: {exc}") from None
    for section, body in data.items():
        if section not in SCHEMA:
            raise ConfigError(f"{p}: unknown section [{section}]; valid sections: "
                              f"{', '.join(SCHEMA)}")
        if not isinstance(body, dict):
            raise ConfigError(f"{p}: [{section}] must be a table")
        for key, value in body.items():
            if key not in SCHEMA[section]:
                raise ConfigError(f"{p}: unknown key {key!r} in [{section}]; valid keys: "
                                  f"{', '.join(SCHEMA[section])}")
            want = SCHEMA[section][key]
            if (want is bool) != isinstance(value, bool) or not isinstance(value, want):
                raise ConfigError(f"{p}: [{section}] {key} = {value!r} has the wrong type")
    phys = data.get("physics", {})
    if phys.get("dim", 1) != 1:
        return _isotropic_config(p, data, text)
    for section, key in (("physics", "rule"), ("initial", "shape")):
        if key in data.get(section, {}):
            raise ConfigError(f"{p}: [{section}] {key} is for [physics] dim = 2 or 3 (the "
                              "isotropic solver)")
    boundary = RING
    if "boundary" in data:
        if "nx" not in data.get("grid", {}):
            raise ConfigError(f"{p}: [boundary] is for phase-space runs ([grid] nx, length)")
        try:
            boundary = Boundary(**data["boundary"])
        except ParameterError as exc:
            raise ConfigError(f"{p}: [boundary] {exc}") from None
        if boundary.periodic:
            boundary = RING
    walls = not boundary.periodic
    phys = dict(data.get("physics", {}))
    tau = phys.get("tau", 100.0)
    if isinstance(tau, str):
        if tau.strip().lower() not in ("inf", "infinity"):
            raise ConfigError(f"{p}: [physics] tau = {tau!r}: a number or \"inf\"")
        tau = math.inf
    try:
        params = Parameters(r=phys.get("r", 0.7), tau=tau, T_F=phys.get("T_F", 1.0),
                            density=phys.get("density", 1.0), Lambda=phys.get("lambda", 1.0),
                            kernel=phys.get("kernel", "hard-rods"))
        grid_cfg = data.get("grid", {})
        init = data.get("initial", {})
        T0 = init.get("temperature")
        if T0 is not None and not (T0 > 0 and math.isfinite(T0)):
            raise ParameterError(f"[initial] temperature = {T0!r} is invalid; valid range "
                                 "(0, inf)")
        vmax = grid_cfg.get("vmax")
        order = grid_cfg.get("order", 2)
        if order not in (2, 4):
            raise ParameterError(f"[grid] order = {order!r} is invalid; valid: 2 or 4 (the "
                                 "order of the velocity discretisation)")
        if walls:
            if vmax is None:    # the hottest Gaussian the run meets, to 1e-14 of its peak
                hottest = max(boundary.temperatures() + ([T0] if T0 is not None else []) +
                              ([] if params.free_cooling else [params.T_F]))
                vmax = math.sqrt(2 * hottest * 14 * math.log(10))
                if not params.free_cooling:
                    vmax = max(vmax, params.expected_vmax())
            grid = VelocityGrid.for_parameters(params, grid_cfg.get("nv"), vmax, order)
        elif params.free_cooling:
            from ..homogeneous.cooling import scaled_grid

            grid = scaled_grid(params, grid_cfg.get("nv"), vmax, order=order)
        else:
            if vmax is None:
                vmax = params.expected_vmax()
                if T0 is not None:   # the grid must also hold the initial Gaussian
                    vmax = max(vmax, math.sqrt(2 * T0 * 14 * math.log(10)))
            grid = VelocityGrid.for_parameters(params, grid_cfg.get("nv"), vmax, order)
    except ParameterError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    run = data.get("run", {})
    # free cooling in phase space runs in the scaled time s (kinetic.spatial.cooling_run)
    end_key = "s_end" if params.free_cooling and "nx" in data.get("grid", {}) and not walls \
        else "t_end"
    other = "t_end" if end_key == "s_end" else "s_end"
    if walls and "s_end" in run:
        raise ConfigError(f"{p}: [run] s_end is for free cooling on a ring; between walls a "
                          "run is in real time: give [run] t_end")
    if other in run:
        raise ConfigError(f"{p}: [run] {other} is not for this run: " + (
            "phase-space free cooling runs in the scaled time s, give [run] s_end"
            if end_key == "s_end" else "s_end is for phase-space free cooling (tau = inf "
            "with [grid] nx); give [run] t_end"))
    steady_method = run.get("steady_method", "stepping")
    if steady_method not in STEADY_METHODS:
        raise ConfigError(f"{p}: [run] steady_method = {steady_method!r} is invalid; valid: "
                          f"{', '.join(STEADY_METHODS)}")
    if "steady_method" in run and "steady_tol" not in run:
        raise ConfigError(f"{p}: [run] steady_method needs steady_tol (a steady-state run)")
    direct = steady_method == "newton" and "steady_tol" in run
    if direct:
        if not walls:
            raise ConfigError(f"{p}: [run] steady_method = \"newton\" is for runs between "
                              "walls ([boundary]); a ring's steady state is homogeneous: "
                              "kinetic steady")
        if end_key in run:
            raise ConfigError(f"{p}: [run] t_end is for stepping; the newton steady solve has "
                              "no time")
        run = dict(run, t_end=1.0)          # no time: one record, the steady state
    if end_key not in run:
        raise ConfigError(f"{p}: [run] {end_key} is required")
    t_end = float(run[end_key])
    if not (t_end > 0 and math.isfinite(t_end)):
        raise ConfigError(f"{p}: [run] {end_key} = {t_end!r} is invalid; valid range (0, inf)")
    if end_key == "s_end" and t_end > S_END_MAX:
        raise ConfigError(f"{p}: [run] s_end = {t_end!r} is invalid; valid range (0, "
                          f"{S_END_MAX:g}] (v0 falls as exp(-zeta s / 2): past it the real "
                          "time overflows)")
    dt = run.get("dt")
    if dt is not None and not (dt > 0 and math.isfinite(dt)):
        raise ConfigError(f"{p}: [run] dt = {dt!r} is invalid; valid range (0, inf)")
    cfl = float(run.get("cfl", 0.5))
    if not (0 < cfl <= 1):
        raise ConfigError(f"{p}: [run] cfl = {cfl!r} is invalid; valid range (0, 1]")
    if "cfl" in run and "nx" not in data.get("grid", {}):
        raise ConfigError(f"{p}: [run] cfl bounds the phase-space splitting step only; "
                          "homogeneous runs set their steps by rtol")
    transport = run.get("transport", "shift" if end_key == "s_end" else "auto")
    if transport not in ("auto", "explicit", "shift"):
        raise ConfigError(f"{p}: [run] transport = {transport!r} is invalid; valid: "
                          "auto, explicit, shift")
    if end_key == "s_end" and transport == "auto":
        transport = "shift"                 # phase-space free cooling streams by shifts only
    if "transport" in run and "nx" not in data.get("grid", {}):
        raise ConfigError(f"{p}: [run] transport is for phase-space runs ([grid] nx, length)")
    steady_tol = run.get("steady_tol")
    if steady_tol is not None:
        if not (0 < steady_tol < 1) or not math.isfinite(steady_tol):
            raise ConfigError(f"{p}: [run] steady_tol = {steady_tol!r} is invalid; valid range "
                              "(0, 1) (the relative change of P per unit time between records)")
        if "nx" not in data.get("grid", {}) or end_key == "s_end":
            raise ConfigError(f"{p}: [run] steady_tol is for phase-space runs in real time "
                              "([grid] nx, length; with walls, or with a bath)")
        if "snapshots" in data.get("output", {}):
            raise ConfigError(f"{p}: [output] snapshots is for runs in time; a steady-state "
                              "run stores its final state (checkpoint/P)")
    rtol = float(run.get("rtol", 1e-4))
    if not (0 < rtol < 1):
        raise ConfigError(f"{p}: [run] rtol = {rtol!r} is invalid; valid range (0, 1)")
    tail_tol = float(run.get("tail_tol", 1e-6))
    if not (0 < tail_tol < 1):
        raise ConfigError(f"{p}: [run] tail_tol = {tail_tol!r} is invalid; valid range (0, 1)")
    nv_max = int(run.get("nv_max", max(4096, grid.nv)))
    if nv_max < grid.nv:
        raise ConfigError(f"{p}: [run] nv_max = {nv_max} is below the grid's nv = {grid.nv}")
    out = data.get("output", {})
    interval = _record_interval(p, out, t_end, end_key)
    snapshots = out.get("snapshots")
    if snapshots is not None:
        if not 1 <= snapshots <= 10 ** 9:
            raise ConfigError(f"{p}: [output] snapshots = {snapshots!r} is invalid; valid: "
                              "an integer in [1, 1e9] (P is stored every that many records)")
        if "nx" not in data.get("grid", {}):
            raise ConfigError(f"{p}: [output] snapshots is for phase-space runs ([grid] nx, "
                              "length); homogeneous runs store P at every record")
    grid_errors = out.get("grid_errors")
    if grid_errors is not None and "nx" not in data.get("grid", {}):
        raise ConfigError(f"{p}: [output] grid_errors is for phase-space runs ([grid] nx, "
                          "length); homogeneous runs estimate theirs with kinetic steady")
    gc = data.get("grid", {})
    init = dict(data.get("initial", {}))
    if ("nx" in gc) != ("length" in gc):
        raise ConfigError(f"{p}: [grid] nx and length go together (a phase-space run)")
    if "nx" in gc:
        pert = init.get("perturbation", {})
        valid = ("mode", "amplitude", "random", "seed") + (("flow", "band") if params.free_cooling
                                                           else ())
        for key in pert:
            if key not in valid:
                raise ConfigError(f"{p}: unknown key {key!r} in [initial] perturbation; "
                                  f"valid keys: {', '.join(valid)}")
        if "mode" in pert and "amplitude" not in pert:
            raise ConfigError(f"{p}: [initial] perturbation with a mode needs an amplitude")
        for key, value in pert.items():
            whole = key in ("mode", "seed", "band")
            want = "an integer" if whole else "a finite number"
            if isinstance(value, bool) or not isinstance(value, int if whole else (int, float)) \
                    or not math.isfinite(value):
                raise ConfigError(f"{p}: [initial] perturbation {key} = {value!r} is invalid; "
                                  f"valid: {want}")
            if key == "seed" and not 0 <= value < 2 ** 63:
                raise ConfigError(f"{p}: [initial] perturbation seed = {value!r} is invalid; "
                                  "valid: an integer in [0, 2^63)")
        if params.free_cooling and not walls:
            for section, key, why in (
                    ("run", "dt", "its steps follow rtol"), ("run", "cfl", "its steps follow rtol"),
                    ("output", "snapshots", "it stores f(x, c) at the last record only")):
                if key in data.get(section, {}):
                    raise ConfigError(f"{p}: [{section}] {key} is not for phase-space free "
                                      f"cooling: {why}")
            if transport != "shift":
                raise ConfigError(f"{p}: phase-space free cooling streams by shifts only "
                                  "([run] transport = \"shift\")")
            if params.kernel != "hard-rods":
                raise ConfigError(f"{p}: phase-space free cooling is for hard rods (kernel = "
                                  "\"hard-rods\")")
            if params.r == 1.0:
                raise ConfigError(f"{p}: r = 1 does not cool; phase-space free cooling needs "
                                  "r < 1")
        elif "temperature" in init and not walls:
            raise ConfigError(f"{p}: [initial] temperature is for homogeneous runs and runs "
                              "between walls; a phase-space run on a ring starts from the "
                              "homogeneous steady state")
        if walls and ("flow" in pert or "band" in pert):
            raise ConfigError(f"{p}: [initial] perturbation flow and band are for free cooling "
                              "on a ring")
    elif "perturbation" in init or "restart" in init:
        raise ConfigError(f"{p}: [initial] perturbation/restart need [grid] nx and length")
    return RunConfig(params, grid, t_end, None if dt is None else float(dt), cfl, T0,
                     str(out.get("file", p.with_suffix(".h5").name)), interval, text,
                     gc.get("nx"), None if "length" not in gc else float(gc["length"]), init,
                     rtol, tail_tol, nv_max, transport, snapshots, grid_errors, boundary,
                     None if steady_tol is None else float(steady_tol), steady_method,
                     "cfl" in run)


#: the keys of an isotropic run ([physics] dim = 2, 3): homogeneous, in real time
def _record_interval(p: Path, out: dict, end: float, end_key: str) -> float:
    """``[output] interval`` (default a hundredth of the run): in (0, end], and at most
    ``MAX_RECORDS`` records."""
    interval = float(out.get("interval", end / 100))
    if not 0 < interval <= end:
        raise ConfigError(f"{p}: [output] interval = {interval!r} is invalid; valid range "
                          f"(0, {end_key} = {end:g}]")
    if end / interval > MAX_RECORDS:
        raise ConfigError(f"{p}: [output] interval = {interval!r} asks for "
                          f"{end / interval:.3g} records; valid: at most {MAX_RECORDS:.0e}")
    return interval


ISOTROPIC_KEYS = {"physics": ("r", "tau", "T_F", "density", "lambda", "dim", "rule"),
                  "grid": ("nv", "vmax"), "initial": ("temperature", "shape"),
                  "run": ("t_end", "rtol"), "output": ("file", "interval", "grid_errors")}


@dataclass
class IsotropicRunConfig:
    """A run of the isotropic equation in d = 2, 3 (:mod:`kinetic.isotropic.run`)."""

    params: Parameters
    dim: int
    rule: str
    grid: object                    # kinetic.isotropic.operators.SpeedGrid
    t_end: float
    initial_temperature: float | None
    shape: str
    rtol: float
    output: str
    interval: float
    grid_errors: bool
    text: str
    phase_space = False
    walls = False


def _isotropic_config(p: Path, data: dict, text: str) -> IsotropicRunConfig:
    """``[physics] dim = 2`` or ``3``: the keys of :data:`ISOTROPIC_KEYS` only."""
    from ..isotropic.operators import check_dimension
    from ..isotropic.run import SHAPES
    from ..isotropic.steady import MAX_NODES, default_grid

    for section, body in data.items():
        valid = ISOTROPIC_KEYS.get(section, ())
        for key in body:
            if key not in valid:
                raise ConfigError(
                    f"{p}: [{section}] {key} is not for [physics] dim = 2, 3 (a homogeneous "
                    "isotropic run; phase space, walls, kernels and fixed steps are 1D)"
                    + (f"; valid keys in [{section}]: {', '.join(valid)}" if valid else ""))
    phys, gc, init = data.get("physics", {}), data.get("grid", {}), data.get("initial", {})
    run, out = data.get("run", {}), data.get("output", {})
    dim, rule = phys["dim"], phys.get("rule", "hard-spheres")
    tau = phys.get("tau", 100.0)
    if isinstance(tau, str):
        if tau.strip().lower() not in ("inf", "infinity"):
            raise ConfigError(f"{p}: [physics] tau = {tau!r}: a number or \"inf\"")
        tau = math.inf
    try:
        check_dimension(dim, rule)
        params = Parameters(r=phys.get("r", 0.7), tau=tau, T_F=phys.get("T_F", 1.0),
                            density=phys.get("density", 1.0), Lambda=phys.get("lambda", 1.0))
        nv = gc.get("nv")
        if nv is not None and not 8 <= nv <= MAX_NODES:
            raise ParameterError(f"[grid] nv = {nv} is invalid; valid range 8..{MAX_NODES} in "
                                 f"dim = {dim}")
        grid = default_grid(params, dim, rule, nv, gc.get("vmax"))
    except ParameterError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    T0 = init.get("temperature")
    if T0 is not None and not (T0 > 0 and math.isfinite(T0)):
        raise ConfigError(f"{p}: [initial] temperature = {T0!r} is invalid; valid range (0, inf)")
    shape = init.get("shape", "gaussian")
    if shape not in SHAPES:
        raise ConfigError(f"{p}: [initial] shape = {shape!r} is invalid; valid: "
                          f"{', '.join(SHAPES)}")
    if "t_end" not in run:
        raise ConfigError(f"{p}: [run] t_end is required")
    t_end = float(run["t_end"])
    if not (t_end > 0 and math.isfinite(t_end)):
        raise ConfigError(f"{p}: [run] t_end = {t_end!r} is invalid; valid range (0, inf)")
    rtol = float(run.get("rtol", 1e-4))
    if not (0 < rtol < 1):
        raise ConfigError(f"{p}: [run] rtol = {rtol!r} is invalid; valid range (0, 1)")
    interval = _record_interval(p, out, t_end, "t_end")
    return IsotropicRunConfig(params, dim, rule, grid, t_end, T0, shape, rtol,
                              str(out.get("file", p.with_suffix(".h5").name)), interval,
                              bool(out.get("grid_errors", True)), text)
