"""Homogeneous DSMC in d = 2 and 3 velocity dimensions (:mod:`particles.kernels.dsmc_isotropic`):
the driven steady state under the paper's bath and the scaled cooling state, with T, the
Sonine coefficient a2, the tail masses, the dissipation and the cooling rate, each with its
statistical error (blocking of the per-step series, :func:`particles.observables.blocking_error`).

Conventions: T = <|v - u|^2> / d; a2 = d <c^4> / ((d + 2) <c^2>^2) - 1; the cooling rate
zeta* = (2 / d) W / (Lambda n sqrt(T) T) with W the kinetic energy dissipated per particle and
unit time (dT/dt = -zeta* Lambda n sqrt(T) T in free cooling); the density n enters only through
the collision rate (mean field).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import numpy as np

from . import __version__
from .kernels.dsmc_isotropic import RULE_CODES, dsmc_isotropic_chunk, maxwellian_velocities
from .models import MAX_PARTICLES, ParticleParameterError, _int, _num, _scale
from .observables import blocking_error

DIMENSIONS = (2, 3)


@dataclass(frozen=True)
class IsotropicDSMCParameters:
    """Homogeneous DSMC in ``dim`` = 2, 3 with ``rule`` (``hard-spheres`` or
    ``random-direction``). dt: the step (default min(tau / 20, 0.02 / (Lambda n sqrt(T_F)))).
    rescale: free cooling (tau = inf) with the velocities dilated back to T_F every step."""

    dim: int = 3
    rule: str = "hard-spheres"
    n: int = 20000
    r: float = 0.9
    tau: float = 1.0
    T_F: float = 1.0
    density: float = 1.0
    Lambda: float = 1.0
    dt: float | None = None
    rescale: bool = False

    def __post_init__(self) -> None:
        if self.dim not in DIMENSIONS:
            raise ParticleParameterError(f"dim = {self.dim!r} is invalid; valid: 2, 3 (the 1D "
                                         "DSMC is --mode 1d or homogeneous without --dim)")
        if self.rule not in RULE_CODES:
            raise ParticleParameterError(f"rule = {self.rule!r} is invalid; valid: "
                                         f"{', '.join(RULE_CODES)}")
        object.__setattr__(self, "n", _int("n", self.n, 2, MAX_PARTICLES))
        object.__setattr__(self, "r", _num("r", self.r, low=0.0, high=1.0, high_open=False))
        object.__setattr__(self, "tau", _scale("tau", self.tau, allow_inf=True))
        object.__setattr__(self, "T_F", _scale("T_F", self.T_F))
        object.__setattr__(self, "density", _scale("density", self.density))
        object.__setattr__(self, "Lambda", _scale("lambda", self.Lambda))
        if self.dt is None:
            object.__setattr__(self, "dt", min(self.tau / 20, 0.02 / (
                self.Lambda * self.density * math.sqrt(self.T_F))))
        object.__setattr__(self, "dt", _num("dt", self.dt, low=0.0))
        if self.dt >= self.tau:
            raise ParticleParameterError(
                f"dt = {self.dt:g} is out of range; valid (0, tau = {self.tau:g})")
        if self.rescale and self.tau != math.inf:
            raise ParticleParameterError("rescale (free cooling with velocity rescaling) "
                                         "needs --tau inf")
        if self.tau == math.inf and not self.rescale:
            raise ParticleParameterError("--tau inf in --dim 2, 3 needs --rescale (the scaled "
                                         "cooling state)")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["tau"] = "inf" if self.tau == math.inf else self.tau
        return d


@dataclass
class IsotropicDSMCState:
    """Everything a run needs to go on bit for bit: the velocities, the per-step records so
    far, the kernel's counters, the dissipation per chunk, the generator's state and the
    histogram counts; ``done`` steps of ``steps``, in chunks of ``per_chunk``."""

    seed: int
    t_end: float
    t_equil: float
    histogram_bins: int
    steps: int
    per_chunk: int
    v: np.ndarray
    records: np.ndarray
    stats: np.ndarray
    dissipated: np.ndarray          # (chunks done, 3): energy dissipated, first step, steps
    counts: np.ndarray
    snapshots: int = 0
    done: int = 0
    rng_state: dict | None = None
    wall_s: float = 0.0             # the wall time of the run's earlier parts

    @property
    def complete(self) -> bool:
        return self.done >= self.steps


def initial_state(p: IsotropicDSMCParameters, t_end: float, t_equil: float, seed: int = 0,
                  chunks: int = 100, histogram_bins: int = 0) -> IsotropicDSMCState:
    """The Maxwellian at T_F drawn from ``seed``, no step done."""
    if not (0 <= t_equil < t_end):
        raise ParticleParameterError(f"t-equil = {t_equil:g} is invalid; valid [0, t-end = "
                                     f"{t_end:g})")
    steps = int(round(t_end / p.dt))
    if steps < 10:
        raise ParticleParameterError(f"t-end = {t_end:g} is {steps} steps of dt = {p.dt:g}; "
                                     "valid: at least 10 steps")
    return IsotropicDSMCState(
        seed=seed, t_end=t_end, t_equil=t_equil, histogram_bins=histogram_bins, steps=steps,
        per_chunk=max(1, steps // chunks),
        v=maxwellian_velocities(p.n, p.dim, p.T_F, np.uint64(seed)),
        records=np.zeros((steps, 4)), stats=np.zeros(8), dissipated=np.zeros((0, 3)),
        counts=np.zeros(max(histogram_bins, 1)),
        rng_state=np.random.default_rng(seed).bit_generator.state)


def run_isotropic_dsmc(p: IsotropicDSMCParameters, t_end: float, t_equil: float,
                       seed: int = 0, chunks: int = 100, histogram_bins: int = 0,
                       resume: IsotropicDSMCState | None = None,
                       on_checkpoint=None, checkpoint_interval: float | None = None,
                       checkpoint_min_wall_s: float = 0.0) -> dict:
    """Run from the Maxwellian at T_F to ``t_end`` and average after ``t_equil``; the summary
    (every product with its error) as a dict. ``histogram_bins`` > 0 adds ``speed_histogram``:
    the speeds c = |v - u| / sqrt(T) of the snapshots after each chunk past ``t_equil``, as
    the density f(c) (normalised so that int f(c) S_d c^(d-1) dc = 1) on [0, 8] with its
    counting error.

    Checkpoints: ``on_checkpoint(state)`` is called after the chunk that passes each multiple
    of ``checkpoint_interval`` (simulated time), at most once per ``checkpoint_min_wall_s`` of
    wall time. ``resume``: a stored :class:`IsotropicDSMCState` of the same parameters,
    seed, t_end, t_equil and histogram bins (from :func:`initial_state` or
    :func:`load_isotropic`); it is advanced in place, and the run goes on from it bit for bit
    as the run that was not interrupted."""
    if resume is None:
        state = initial_state(p, t_end, t_equil, seed, chunks, histogram_bins)
    else:
        state = resume
        asked = (seed, float(t_end), float(t_equil), histogram_bins)
        stored = (state.seed, state.t_end, state.t_equil, state.histogram_bins)
        if asked != stored:
            raise ParticleParameterError(
                f"cannot resume: the checkpoint is of seed, t-end, t-equil, bins = {stored}, "
                f"asked {asked}")
    start = time.perf_counter()
    rng = np.random.default_rng()
    rng.bit_generator.state = state.rng_state
    edges = np.linspace(0.0, 8.0, histogram_bins + 1) if histogram_bins else None
    every = checkpoint_interval if checkpoint_interval else math.inf
    next_ckpt = (math.floor(state.done * p.dt / every) + 1) * every
    last_wall = start
    while state.done < state.steps:
        done, stats = state.done, state.stats
        k = min(state.per_chunk, state.steps - done)
        before = stats[1]
        dsmc_isotropic_chunk(state.v, p.density, p.r, p.Lambda, RULE_CODES[p.rule], p.tau,
                             p.T_F, p.dt, k, np.uint64(rng.integers(1, 2 ** 63)), stats,
                             state.records[done:done + k], p.rescale)
        if stats[3] > 0:
            raise ParticleParameterError(
                f"a collision probability above 1 ({stats[4]:.3g}) at dt = {p.dt:g}: reduce "
                "--dt")
        state.dissipated = np.vstack([state.dissipated, [stats[1] - before, done, k]])
        state.done = done = done + k
        if edges is not None and done * p.dt >= t_equil:
            c = state.v - (state.v.mean(axis=0) if p.rescale else 0.0)
            speed = np.sqrt((c * c).sum(axis=1))
            state.counts += np.histogram(speed / math.sqrt((speed ** 2).mean() / p.dim),
                                         edges)[0]
            state.snapshots += 1
        state.rng_state = rng.bit_generator.state
        now = time.perf_counter()
        if on_checkpoint is not None and done < state.steps and done * p.dt >= next_ckpt \
                and now - last_wall >= checkpoint_min_wall_s:
            next_ckpt = (math.floor(done * p.dt / every) + 1) * every
            state.wall_s += now - start
            start = last_wall = now
            on_checkpoint(state)
    state.wall_s += time.perf_counter() - start
    return summarise_isotropic(p, state)


def summarise_isotropic(p: IsotropicDSMCParameters, state: IsotropicDSMCState) -> dict:
    """The products of a completed run, each with its blocking error."""
    first = int(round(state.t_equil / p.dt))
    rec = state.records[first:]
    n, d = p.n, p.dim
    stats = state.stats
    mean2 = rec[:, 0] / n
    T_series = mean2 / d
    a2_series = d * (rec[:, 1] / n) / ((d + 2) * mean2 ** 2) - 1.0
    out = {"dim": d, "rule": p.rule, **p.to_dict(), "seed": state.seed, "t_end": state.t_end,
           "t_equil": state.t_equil, "steps": state.steps, "collisions": float(stats[0]),
           "max_collision_probability": float(stats[4]),
           "pairs_above_g_max": float(stats[6]), "version": __version__}
    for key, series in (("temperature", T_series), ("a2", a2_series),
                        ("tail_mass_3", rec[:, 2] / n), ("tail_mass_4", rec[:, 3] / n)):
        m, e = blocking_error(series)
        out[key], out[f"{key}_error"] = m, e
    W = np.array([w / (n * k * p.dt) for w, s0, k in state.dissipated if s0 >= first])
    if W.size >= 2:
        out["dissipation"], out["dissipation_error"] = blocking_error(W)
    else:
        out["dissipation"], out["dissipation_error"] = float("nan"), float("nan")
    if p.rescale:
        T = p.T_F
        scale = (2.0 / d) / (p.Lambda * p.density * math.sqrt(T) * T)
        out["cooling_rate"] = out["dissipation"] * scale
        out["cooling_rate_error"] = out["dissipation_error"] * scale
    else:
        bath = d * (p.T_F - out["temperature"]) / p.tau
        out["energy_balance_residual"] = (bath - out["dissipation"]) / out["dissipation"]
    if state.histogram_bins and state.snapshots:
        from math import gamma

        edges = np.linspace(0.0, 8.0, state.histogram_bins + 1)
        centres = 0.5 * (edges[1:] + edges[:-1])
        # the exact volume of each shell (the centre's c^(d-1) dc overstates the first bin's)
        shell = 2 * math.pi ** (d / 2) / gamma(d / 2) * (edges[1:] ** d - edges[:-1] ** d) / d
        total = state.snapshots * n
        out["speed_histogram"] = {"c": centres.tolist(),
                                  "f": (state.counts / (total * shell)).tolist(),
                                  "error": (np.sqrt(state.counts) / (total * shell)).tolist(),
                                  "snapshots": state.snapshots}
    out["wall_s"] = state.wall_s
    out["particle_steps_per_s"] = n * state.steps / state.wall_s
    return out


_STATE_ARRAYS = ("v", "records", "stats", "dissipated", "counts")
_STATE_ATTRS = ("seed", "t_end", "t_equil", "histogram_bins", "steps", "per_chunk",
                "snapshots", "done", "wall_s")
_PARAMETER_KEYS = ("dim", "rule", "n", "r", "tau", "T_F", "density", "Lambda", "dt", "rescale")


def save_isotropic(summary: dict | None, path, params: IsotropicDSMCParameters | None = None,
                   state: IsotropicDSMCState | None = None) -> None:
    """The run in HDF5, whole (written to a temporary file, then renamed): its parameters,
    seed and version; the summary of a completed run (every product); the ``state`` to resume
    from (``particles dsmc --dim ... --resume``). A checkpoint has the state and no summary."""
    import json

    import h5py

    from .io import FORMAT, _atomic

    if summary is None and (params is None or state is None):
        raise ValueError("save_isotropic: a summary, or the parameters and a state")
    if summary is not None:
        parameters = {k: summary[k] for k in (*_PARAMETER_KEYS, "t_end", "t_equil")}
        seed, version = summary["seed"], summary["version"]
    else:
        parameters = {**params.to_dict(), "t_end": state.t_end, "t_equil": state.t_equil}
        seed, version = state.seed, __version__
    with _atomic(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update({"format": FORMAT, "model": "dsmc-isotropic", "version": version,
                        "seed": seed, "parameters": json.dumps(parameters)})
        if summary is not None:
            g = f.create_group("summary")
            for k, v in summary.items():
                g.attrs[k] = json.dumps(v) if isinstance(v, (list, dict)) else v
        if state is not None:
            c = f.create_group("checkpoint")
            for k in _STATE_ARRAYS:
                c.create_dataset(k, data=getattr(state, k))
            for k in _STATE_ATTRS:
                c.attrs[k] = getattr(state, k)
            c.attrs["rng_state"] = json.dumps(state.rng_state)


def load_isotropic(path) -> tuple[IsotropicDSMCParameters, IsotropicDSMCState, dict | None]:
    """The parameters, the state to resume from and the summary (None for a checkpoint of a
    run not yet complete) stored by :func:`save_isotropic`."""
    import json

    import h5py

    from .io import FORMAT

    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT or f.attrs.get("model") != "dsmc-isotropic":
            raise ValueError(f"{path}: not a {FORMAT} file of the isotropic DSMC")
        if "checkpoint" not in f:
            raise ValueError(f"{path}: holds no checkpoint")
        raw = json.loads(f.attrs["parameters"])
        raw["tau"] = math.inf if raw["tau"] == "inf" else raw["tau"]
        params = IsotropicDSMCParameters(**{k: raw[k] for k in _PARAMETER_KEYS})
        c = f["checkpoint"]
        fields = {k: np.array(c[k]) for k in _STATE_ARRAYS}
        fields.update({k: c.attrs[k].item() for k in _STATE_ATTRS})
        state = IsotropicDSMCState(**fields, rng_state=json.loads(c.attrs["rng_state"]))
        summary = None
        if "summary" in f:
            summary = {}
            for k, v in f["summary"].attrs.items():
                v = v.item() if isinstance(v, np.generic) else v
                summary[k] = json.loads(v) if isinstance(v, str) and v[:1] in "[{" else v
    return params, state, summary
