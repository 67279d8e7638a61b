"""Phase-space free-cooling runs from a configuration: records, atomic checkpoints, resume and
figures (the I/O layer over :mod:`kinetic.spatial.cooling`).

File layout (``kind = "phase-cooling"``): attrs with the version, parameters, grid (nx, nv,
length, cmax), config text, the cooling state's rate zeta* and the initial temperature; ``x``
and ``c``; ``series/`` s, t, log_scale, energy, temperature, haff_temperature, ... per record
(:data:`SCALAR_SERIES`) and density, velocity, local_temperature (record x nx);
``checkpoint/f`` the scaled state f(x, c) at the last record (P = n f / v0, v = v0 c) with s, t,
ln v0^2, the splitting controller's state and the counters in its attrs. The whole file is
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
                       {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()})


def save_phase_cooling(path, solver: PhaseCoolingSolver, series: dict, state: CoolingRingState,
                       config_text: str, extra: dict) -> None:
    """Write the whole file atomically (layout in the module docstring)."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update({"format": "granular-fpb/kinetic", "kind": KIND, "version": __version__,
                        "created": _dt.datetime.now(_dt.UTC).isoformat(),
                        "command": " ".join(sys.argv), "seed": "see config ([initial])",
                        "parameters": json.dumps(solver.params.to_dict()),
                        "config": config_text,
                        "grid": json.dumps({"nx": solver.nx, "nv": solver.grid.nv,
                                            "length": solver.length,
                                            "cmax": solver.grid.vmax, "vmax": solver.grid.vmax}),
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
        add_record()
        save_phase_cooling(out, solver, series, state, cfg.text, extra)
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
        save_phase_cooling(out, solver, series, state, cfg.text, extra)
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
    summary = _summary(solver, series, state, out, extra)
    summary["stopped"] = stopped or None
    plot_phase_cooling(series, solver.x, out.with_name(out.stem + "-density.png"),
                       out.with_name(out.stem + "-temperature.png"))
    return summary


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
