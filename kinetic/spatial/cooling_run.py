"""Phase-space free-cooling runs from a configuration: records, atomic checkpoints, resume and
figures (the I/O layer over :mod:`kinetic.spatial.cooling`).

File layout (``kind = "phase-cooling"``): attrs with the version, parameters, grid (nx, nv,
length, cmax), config text, the cooling state's rate zeta* and the initial temperature; ``x``
and ``c``; ``initial/`` the start's density and momentum fields and temperature (the grid-error
companions start from them); ``grid_errors/`` the per-record estimates of
:func:`kinetic.spatial.errors.estimate_cooling_grid_errors` (the driven ring's convention: (nx,
nv/2) and (nx/2, nv/2), on by default, ``[output] grid_errors = false`` turns them off);
``series/`` s, t, log_scale, energy, temperature, haff_temperature, ... per record
(:data:`SCALAR_SERIES`) and density, velocity, local_temperature (record x nx);
``checkpoint/f`` the scaled state f(x, c) at the last record (P = n f / v0, v = v0 c) with s,
t, ln v0^2, the splitting controller's state and the counters in its attrs. The whole file is
rewritten atomically at every record; a resumed run starts from the checkpoint and repeats the
uninterrupted one bit for bit.

``[run] s_end`` and ``[output] interval`` are in the scaled time s = int Lambda n v0 dt (about
1.1 collisions per particle per unit of s in the HCS): the instability grows as exp(lambda s),
while the real time t grows exponentially in s.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from .._version import __version__
from ..files import atomic_path
from ..params import ParameterError, Parameters
from .cooling import (
    STOP_THERMAL_CELLS,
    WARN_CLUSTER_CELLS,
    WARN_THERMAL_CELLS,
    CoolingRingState,
    PhaseCoolingSolver,
    haff_temperature,
)
from .errors import (
    companion_grids,
    cooling_initial_fields,
    estimate_cooling_grid_errors,
)
from .phase_space import phase_space_grid

KIND = "phase-cooling"
SCALAR_SERIES = ("s", "t", "log_scale", "energy", "temperature", "thermal_temperature",
                 "dissipation", "cooling_rate", "mass", "momentum", "tail_fraction",
                 "thermal_width_cells", "cluster_width_cells", "max_density",
                 "haff_temperature")
FIELD_SERIES = ("density", "velocity", "local_temperature")


@dataclass
class PhaseCoolingRun:
    """A stored phase-space free-cooling run (``kinetic.load`` returns it)."""

    path: Path
    params: Parameters
    grid: dict
    x: np.ndarray
    c: np.ndarray
    series: dict
    state: CoolingRingState
    attrs: dict
    initial: dict | None = None
    grid_errors: dict | None = None

    @property
    def s(self) -> float:
        return self.state.s

    @property
    def t(self) -> float:
        return self.state.t

    @classmethod
    def from_file(cls, path) -> PhaseCoolingRun:
        with h5py.File(path, "r") as f:
            if f.attrs.get("kind") != KIND:
                raise ValueError(f"{path} does not hold a phase-space free-cooling run")
            cp = f["checkpoint"]
            state = CoolingRingState(
                f=cp["f"][()], s=float(cp.attrs["s"]), t=float(cp.attrs["t"]),
                log_scale=float(cp.attrs["log_scale"]),
                splitting=json.loads(cp.attrs["splitting"]),
                counts=json.loads(cp.attrs["counts"]))
            return cls(Path(path), Parameters.from_dict(json.loads(f.attrs["parameters"])),
                       json.loads(f.attrs["grid"]), f["x"][()], f["c"][()],
                       {k: f["series"][k][()] for k in f["series"]}, state,
                       {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()},
                       {k: f["initial"][k][()] for k in f["initial"]} if "initial" in f
                       else None,
                       {k: f["grid_errors"][k][()] for k in f["grid_errors"]}
                       if "grid_errors" in f else None)


def save_phase_cooling(path, solver: PhaseCoolingSolver, series: dict, state: CoolingRingState,
                       config_text: str, extra: dict, initial: dict | None = None,
                       grid_errors: dict | None = None) -> None:
    """Write the whole file atomically (layout in the module docstring); ``initial``: the
    start's density and momentum fields (the grid-error companions start from them);
    ``grid_errors``: the per-record estimates (:mod:`kinetic.spatial.errors`)."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update({"format": "granular-fpb/kinetic", "kind": KIND, "version": __version__,
                        "created": _dt.datetime.now(_dt.UTC).isoformat(),
                        "command": " ".join(sys.argv), "seed": "see config ([initial])",
                        "parameters": json.dumps(solver.params.to_dict()),
                        "config": config_text,
                        "grid": json.dumps({"nx": solver.nx, "nv": solver.grid.nv,
                                            "length": solver.length,
                                            "cmax": solver.grid.vmax, "vmax": solver.grid.vmax,
                                            "order": solver.grid.order}),
                        "time_variable": "s = int Lambda n v0 dt; t is real time",
                        **{k: v for k, v in extra.items()}})
        f.create_dataset("x", data=solver.x)
        f.create_dataset("c", data=solver.grid.v)
        s = f.create_group("series")
        for k in SCALAR_SERIES + FIELD_SERIES:
            s.create_dataset(k, data=np.asarray(series[k], dtype=np.float64))
        cp = f.create_group("checkpoint")
        d = cp.create_dataset("f", data=state.f)
        d.attrs["description"] = ("f(x, c) at s: P(x, v) = n f / v0 with v = v0 c, v0^2 = "
                                  "exp(log_scale); mean over x of sum f dc = 1")
        cp.attrs.update({"s": state.s, "t": state.t, "log_scale": state.log_scale,
                         "splitting": json.dumps(state.splitting),
                         "counts": json.dumps(state.counts)})
        if initial is not None:
            g = f.create_group("initial")
            for k, a in initial.items():
                g.create_dataset(k, data=a)
        if grid_errors is not None:
            g = f.create_group("grid_errors")
            for k, a in grid_errors.items():
                g.create_dataset(k, data=np.asarray(a, dtype=np.float64))


def _initial(cfg, solver: PhaseCoolingSolver) -> CoolingRingState:
    init = cfg.initial
    if "restart" in init:
        prev = PhaseCoolingRun.from_file(init["restart"])
        if prev.state.f.shape != (solver.nx, solver.grid.nv):
            raise ParameterError(f"restart file {init['restart']!r} has grid "
                                 f"{prev.state.f.shape}, the config asks for "
                                 f"{(solver.nx, solver.grid.nv)}")
        return CoolingRingState(f=prev.state.f, log_scale=prev.state.log_scale)
    pert = init.get("perturbation", {})
    return solver.initial_state(temperature=init.get("temperature"), mode=pert.get("mode"),
                                amplitude=pert.get("amplitude", 0.0), random=pert.get("random"),
                                seed=pert.get("seed", 0), flow=pert.get("flow"),
                                band=pert.get("band"))


def run_phase_cooling(cfg, out: Path, resume: bool, progress: bool) -> dict:
    """Run the configured free-cooling ring to s_end; returns the JSON summary."""
    params = cfg.params
    solver = PhaseCoolingSolver(params, cfg.length, cfg.nx, cfg.grid, rtol=cfg.rtol)
    prev = None
    if resume and out.exists():
        try:
            prev = PhaseCoolingRun.from_file(out)
        except (OSError, ValueError, KeyError) as exc:
            raise ParameterError(f"cannot resume from {out}: {exc}") from None
        g = prev.grid
        if prev.params != params or (g["nx"], g["nv"]) != (cfg.nx, cfg.grid.nv) or \
                not math.isclose(g["length"], cfg.length):
            raise ParameterError(f"cannot resume from {out}: it was made with other "
                                 "parameters or grid")
    elif resume:
        print(f"kinetic: no checkpoint at {out}; starting from s = 0", file=sys.stderr)
    if prev is not None:
        state = prev.state
        series = {k: list(prev.series[k]) for k in SCALAR_SERIES + FIELD_SERIES}
        extra = {k: prev.attrs[k] for k in ("hcs_cooling_rate", "initial_temperature",
                                            "warnings", "wall_s")}
        if state.s >= cfg.t_end - 1e-12:
            print(f"kinetic: {out} already reached s = {state.s:g}", file=sys.stderr)
            return _summary(solver, series, state, out, extra)
    else:
        state = _initial(cfg, solver)
        series = {k: [] for k in SCALAR_SERIES + FIELD_SERIES}
        hcs = solver.cooling_state()
        extra = {"hcs_cooling_rate": float(hcs.cooling_rate),
                 "initial_temperature": float(solver.record(state)["temperature"]),
                 "warnings": "[]", "wall_s": 0.0}
    warnings = json.loads(extra["warnings"])
    warned = {w.split(":")[0] for w in warnings}

    def add_record() -> dict:
        rec = solver.record(state)
        rec["haff_temperature"] = float(haff_temperature(
            extra["initial_temperature"], extra["hcs_cooling_rate"], params, state.t))
        for k in SCALAR_SERIES + FIELD_SERIES:
            series[k].append(rec[k])
        return rec

    def warn(key: str, message: str) -> None:
        if key not in warned:
            warned.add(key)
            warnings.append(f"{key}: {message}")
            print(f"kinetic: warning: {key}: {message}", file=sys.stderr)

    if prev is None:
        initial = cooling_initial_fields(state.f, solver.grid)
        initial["temperature"] = np.array(extra["initial_temperature"])
    else:
        initial = prev.initial
    errors = None
    want, why_not = _grid_errors_wanted(cfg, solver, initial)

    def save() -> None:
        save_phase_cooling(out, solver, series, state, cfg.text, extra, initial, errors)

    if prev is None:
        add_record()
        save()
    started = time.perf_counter()
    wall0 = float(extra["wall_s"])
    stopped = ""
    while state.s < cfg.t_end - 1e-9 * cfg.interval:
        # records at the multiples of the interval, and s_end (every record lands exactly)
        target = min((round(state.s / cfg.interval) + 1) * cfg.interval, cfg.t_end)
        solver.advance(state, target - state.s)
        state.s = target
        rec = add_record()
        if rec["thermal_width_cells"] < WARN_THERMAL_CELLS:
            warn("thermal width", f"at s = {state.s:g} the coldest cell's thermal width is "
                 f"{rec['thermal_width_cells']:.3g} cells of c (dc = {cfg.grid.dv:g}): refine "
                 "[grid] nv to follow the clusters further")
        if rec["cluster_width_cells"] < WARN_CLUSTER_CELLS:
            warn("cluster width", f"at s = {state.s:g} the densest cluster is "
                 f"{rec['cluster_width_cells']:.3g} cells of x wide at half height: refine "
                 "[grid] nx")
        if rec["tail_fraction"] > cfg.tail_tol:
            warn("range", f"at s = {state.s:g} {rec['tail_fraction']:.2g} of a cell's mass "
                 f"or energy lies in the outer tenth of the c range (tolerance "
                 f"{cfg.tail_tol:g}): widen [grid] vmax")
        extra["warnings"] = json.dumps(warnings)
        extra["wall_s"] = wall0 + time.perf_counter() - started
        save()
        if progress:
            print(f"\rs = {state.s:.4g} / {cfg.t_end:g}, t = {state.t:.4g}", end="",
                  file=sys.stderr)
        if rec["thermal_width_cells"] < STOP_THERMAL_CELLS:
            stopped = (f"stopped at s = {state.s:g}: the coldest cell's thermal width is "
                       f"{rec['thermal_width_cells']:.3g} < {STOP_THERMAL_CELLS:g} cells of c, "
                       "the grid no longer resolves the cluster (refine [grid] nv)")
            print(f"kinetic: {stopped}", file=sys.stderr)
            break
    if progress:
        print(file=sys.stderr)
    timing = {}
    if want and not stopped:
        started = time.perf_counter()
        run = {"t": np.asarray(series["s"]), "density": np.asarray(series["density"]),
               "energy": np.asarray(series["energy"]),
               "dissipation": np.asarray(series["dissipation"])}
        fields = {k: initial[k] for k in ("density", "momentum")}
        # by default within a budget; asked for ([output] grid_errors = true): in full
        budget = math.inf if cfg.grid_errors else \
            max(COMPANION_BUDGET * (float(extra["wall_s"]) - wall0), 10.0)
        try:
            errors = estimate_cooling_grid_errors(params, cfg.length, cfg.nx, cfg.grid,
                                                  cfg.rtol, fields,
                                                  float(initial["temperature"]), run,
                                                  cfg.t_end, cfg.interval, budget)
        except (ParameterError, FloatingPointError) as exc:
            why_not = f"off: a companion failed ({str(exc).splitlines()[0]})"
            warn("grid error companions", f"no grid errors: {why_not[5:]}; the run is "
                 "likely unresolved on the coarser grids")
        timing["grid_errors_wall_s"] = time.perf_counter() - started
        reached = len(errors["density_error_v"]) if errors is not None else len(run["t"])
        if reached < len(run["t"]):
            why_not = (f"on to s = {run['t'][reached - 1]:g} only: the companions ran past "
                       f"their budget ({COMPANION_BUDGET:g} x the run's time)")
            warn("grid error budget", f"the grid errors stop at s = {run['t'][reached - 1]:g}: the "
                 "companions on the coarser grids ran past their budget (on a small grid they "
                 "cost as much as the run; [output] grid_errors = true runs them to s_end)")
        for key, message in (_grid_error_warnings(errors, {k: np.asarray(v)[:reached]
                                                           for k, v in run.items()})
                             if errors is not None else []):
            warn(key, message)
        extra["warnings"] = json.dumps(warnings)
        save()
    elif want:
        why_not = "off: the run stopped before s_end"
    summary = _summary(solver, series, state, out, extra)
    summary["stopped"] = stopped or None
    summary.update(_error_summary(errors, why_not), **timing)
    plot_phase_cooling(series, solver.x, out.with_name(out.stem + "-density.png"),
                       out.with_name(out.stem + "-temperature.png"))
    return summary


def _grid_errors_wanted(cfg, solver: PhaseCoolingSolver, initial: dict | None
                        ) -> tuple[bool, str]:
    """(estimate the grid errors?, why not): on by default where the companions exist
    (:func:`kinetic.spatial.errors.companion_grids`), off with ``[output] grid_errors =
    false``; asked for on a grid without companions: ParameterError."""
    if cfg.grid_errors is False:
        return False, "off ([output] grid_errors = false)"
    if initial is None:
        return False, "off: the resumed file does not hold the initial fields"
    try:
        companion_grids(phase_space_grid(solver.length, solver.nx, solver.grid))
    except ParameterError as exc:
        if cfg.grid_errors:
            raise
        return False, f"off: {str(exc).split(';')[0]}"
    return True, ""


#: a grid error above this fraction of its quantity is warned about
WARN_GRID_ERROR = 0.1
#: by default the grid-error companions together take at most this many times the run's own
#: time. On large grids, where the collisions dominate, they take about 0.4 of it (cells of
#: 2 dc cost a quarter, of 2 dx and 2 dc an eighth); on small ones the per-step work does not
#: shrink with the grid and each costs about as much as the run (r = 0.5, L = 200 on (64,
#: 128): 34 s for the run, 33 and 36 s for the companions)
COMPANION_BUDGET = 1.0


def _grid_error_warnings(errors: dict, run: dict) -> list[tuple[str, str]]:
    """The estimates above WARN_GRID_ERROR of their quantity at the last record, as (key,
    message): the density field's against its departure from uniform (rms over x), E and W
    against their values."""
    out = []
    n = np.asarray(run["density"])[-1]
    spread = float(np.sqrt(np.mean((n - n.mean()) ** 2)))
    dens = float(errors["density_error_x"][-1] + errors["density_error_v"][-1])
    if spread > 0 and dens > WARN_GRID_ERROR * spread:
        out.append(("density grid error",
                    f"at s = {run['t'][-1]:g} the density field's grid error {dens:.3g} is "
                    f"{dens / spread:.3g} of its departure from uniform ({spread:.3g}): the "
                    "density waves are not resolved on this grid (refine [grid] nv and nx)"))
    for key in ("energy", "dissipation"):
        value = float(np.asarray(run[key])[-1])
        err = float(errors[f"{key}_error_x"][-1] + errors[f"{key}_error_v"][-1])
        if value > 0 and err > WARN_GRID_ERROR * value:
            out.append((f"{key} grid error",
                        f"at s = {run['t'][-1]:g} the {key}'s grid error is "
                        f"{err / value:.3g} of it (refine [grid] nv and nx)"))
    return out


def _error_summary(errors: dict | None, why_not: str) -> dict:
    """The JSON's grid-error keys, as the driven ring's (kinetic.spatial.run)."""
    if errors is None:
        return {"grid_errors": why_not or "off"}
    out: dict = {"grid_errors": why_not or "on"}
    for key in ("density", "energy", "dissipation"):
        ex, ev = np.asarray(errors[f"{key}_error_x"]), np.asarray(errors[f"{key}_error_v"])
        out[f"{key}_error"] = float(np.max(ex + ev))
        out[f"{key}_error_x"] = float(np.max(ex))
        out[f"{key}_error_v"] = float(np.max(ev))
    return out


def _summary(solver: PhaseCoolingSolver, series: dict, state: CoolingRingState, out: Path,
             extra: dict) -> dict:
    last = {k: float(np.asarray(series[k])[-1]) for k in SCALAR_SERIES}
    sp = state.splitting
    n = np.asarray(series["density"])
    amp = np.abs(np.fft.rfft(n, axis=1)[:, 1]) * 2 / n.shape[1]
    return {"kind": "phase-space free cooling", "output": str(out), "s": state.s,
            "t": state.t, "nx": solver.nx, "nv": solver.grid.nv, "length": solver.length,
            "cmax": solver.grid.vmax, "records": len(series["s"]), **last,
            "temperature_over_haff": last["temperature"] / last["haff_temperature"],
            "hcs_cooling_rate": float(extra["hcs_cooling_rate"]),
            "initial_temperature": float(extra["initial_temperature"]),
            "mass_change": last["mass"] / float(series["mass"][0]) - 1.0,
            "mode1_amplitude": float(amp[-1]),
            "min_thermal_width_cells": float(np.min(series["thermal_width_cells"])),
            "min_cluster_width_cells": float(np.min(series["cluster_width_cells"])),
            "split_steps": int(sp.get("split_steps", 0)),
            "splitting_error_estimate": float(sp.get("split_error_sum", 0.0)),
            "local_substeps": int(state.counts["local_substeps"]),
            "local_rejected": int(state.counts["local_rejected"]),
            "step_error_estimate": float(state.counts["local_error_sum"]),
            "momentum_removed": float(state.counts["momentum_removed"]),
            "rtol": solver.rtol, "wall_s": float(extra["wall_s"]),
            "warnings": json.loads(extra["warnings"]), **solver.params.to_dict()}


def plot_phase_cooling(series: dict, x: np.ndarray, density_path: Path,
                       temperature_path: Path) -> None:
    """n(x, s) as a map, and T(t) against Haff's law on log axes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plotting import _save

    fig, ax = plt.subplots(figsize=(6, 4.2))
    n = np.asarray(series["density"])
    im = ax.pcolormesh(x, np.asarray(series["s"]), n, shading="nearest", cmap="viridis")
    fig.colorbar(im, ax=ax, label="n(x, s)")
    ax.set_xlabel("x")
    ax.set_ylabel("s (scaled time)")
    ax.set_title("free cooling: density")
    _save(fig, density_path)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    t = np.asarray(series["t"])
    keep = t > 0
    ax.loglog(t[keep], np.asarray(series["temperature"])[keep], label="T(t), the ring")
    ax.loglog(t[keep], np.asarray(series["haff_temperature"])[keep], "--", label="Haff's law")
    ax.loglog(t[keep], np.asarray(series["thermal_temperature"])[keep], ":",
              label="thermal part")
    ax.set_xlabel("t")
    ax.set_ylabel("T")
    ax.legend()
    _save(fig, temperature_path)
