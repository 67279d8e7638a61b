"""Self-describing HDF5 output (h5py), written atomically, and read back by :func:`load`.

Every file records the package version, the parameters, the grid, the command line and, for
runs, the full moment time series and the last state (the checkpoint). Files are written to a
temporary name in the same directory and renamed into place, so an interrupted write never
leaves a corrupt or half-written file under the final name.
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import sys
from pathlib import Path

import h5py
import numpy as np

from .._version import __version__
from ..files import OutputError, atomic_path, check_writable  # noqa: F401 (public here too)
from ..grid import VelocityGrid
from ..homogeneous.solver import TimeSeriesResult
from ..homogeneous.steady import SteadyStateResult
from ..params import Parameters

FORMAT = "granular-fpb/kinetic"


def _write_common(f: h5py.File, kind: str, params: Parameters, grid: VelocityGrid,
                  extra: dict | None = None) -> None:
    f.attrs["format"] = FORMAT
    f.attrs["kind"] = kind
    f.attrs["version"] = __version__
    f.attrs["created"] = _dt.datetime.now(_dt.UTC).isoformat()
    f.attrs["command"] = " ".join(sys.argv)
    f.attrs["seed"] = "none (deterministic solver)"
    f.attrs["parameters"] = json.dumps(params.to_dict())
    f.attrs["grid"] = json.dumps(grid.to_dict())
    gp = f.create_group("parameters")
    for k, v in params.to_dict().items():
        gp.attrs[k] = v
    gg = f.create_group("grid")
    for k, v in grid.to_dict().items():
        gg.attrs[k] = v
    f.create_dataset("v", data=grid.v).attrs["description"] = "velocity cell centres"
    if extra:
        f.attrs["extra"] = json.dumps(extra)


def save_steady(result: SteadyStateResult, path: str | os.PathLike) -> Path:
    """Write a steady state (P on the grid and every scalar diagnostic)."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        _write_common(f, "steady", result.params, result.grid)
        d = f.create_dataset("P", data=result.P)
        d.attrs["description"] = "P(v): number density in phase space, sum P dv = n"
        _write_results(f, result.summary())
        f.create_dataset("newton_history", data=np.asarray(result.history, dtype=float))
    return Path(path)


def _write_results(f: h5py.File, summary: dict) -> None:
    """Scalars as attributes of ``results``; lists and dicts (warnings, exact values) as
    JSON text."""
    g = f.create_group("results")
    for k, v in summary.items():
        g.attrs[k] = json.dumps(v) if isinstance(v, (list, dict)) else v


def save_cooling_state(result, path: str | os.PathLike) -> Path:
    """Write a homogeneous cooling state (:class:`kinetic.homogeneous.cooling.CoolingStateResult`):
    f(c) on its scaled grid and every scalar with its error estimate."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        _write_common(f, "cooling-state", result.params, result.grid)
        d = f.create_dataset("f", data=result.f)
        d.attrs["description"] = ("f(c): the scaled cooling state, c = (v - u)/v0, unit mass "
                                  "and second moment; the grid is in units of v0")
        _write_results(f, result.summary())
    return Path(path)


def _write_snapshots(f: h5py.File, snapshots: list, grids: list, description: str) -> None:
    """Ragged snapshots: one flat array and, per record, its offset and grid (nv, vmax)."""
    g = f.create_group("snapshots")
    g.attrs["description"] = description
    nv = np.array([gr.nv for gr in grids], dtype=np.int64)
    g.create_dataset("values", data=np.concatenate(snapshots) if snapshots else np.zeros(0))
    g.create_dataset("offsets", data=np.concatenate([[0], np.cumsum(nv)[:-1]]).astype(np.int64)
                     if len(nv) else np.zeros(0, dtype=np.int64))
    g.create_dataset("nv", data=nv)
    g.create_dataset("vmax", data=np.array([gr.vmax for gr in grids], dtype=np.float64))


def _read_snapshots(f: h5py.File) -> tuple[list, list]:
    g = f["snapshots"]
    values, offsets = g["values"][()], g["offsets"][()]
    nv, vmax = g["nv"][()], g["vmax"][()]
    snaps = [values[o:o + n].copy() for o, n in zip(offsets, nv, strict=True)]
    order = int(json.loads(f.attrs["grid"]).get("order", 2)) if "grid" in f.attrs else 2
    grids = [VelocityGrid(int(n), float(vm), order) for n, vm in zip(nv, vmax, strict=True)]
    return snaps, grids


def save_run(result, path: str | os.PathLike, config_text: str = "") -> Path:
    """Write a time-dependent run: series, snapshots with their grids, warnings and the
    checkpoint (everything a resumed run needs). Free-cooling runs
    (:class:`kinetic.homogeneous.cooling_run.CoolingRun`) store the scaled state f(c) and ln
    v0^2."""
    from ..homogeneous.cooling_run import CoolingRun

    cooling = isinstance(result, CoolingRun)
    grid = result.checkpoint.grid if cooling else result.grid
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        _write_common(f, "cooling-run" if cooling else "run", result.params, grid)
        f.attrs["config"] = config_text
        f.attrs["warnings"] = json.dumps(list(result.warnings))
        s = f.create_group("series")
        for k, vals in result.series.items():
            s.create_dataset(k, data=vals)
        c = f.create_group("checkpoint")
        if cooling:
            cp = result.checkpoint
            _write_snapshots(f, result.snapshots, result.snapshot_grids,
                             "scaled f(c) per record, c = (v - u)/v0 on the record's grid; "
                             "P(v) = n f(c) / v0, v0^2 = T / <c^2>")
            c.attrs.update({"t": cp.t, "s": cp.s, "log_scale": cp.log_scale,
                            "velocity": cp.velocity, "density": cp.density, "h": cp.h,
                            "steps": cp.steps, "rejected_steps": cp.rejected,
                            "range_extensions": cp.extensions, "error_sum": cp.error_sum,
                            "h_cap": cp.h_cap,
                            "nv": cp.grid.nv, "vmax": cp.grid.vmax, "order": cp.grid.order,
                            "wall_s": result.wall_s,
                            "tail_warned": result.tail_warned, "rtol": result.rtol,
                            "tail_tol": result.tail_tol, "nv_max": result.nv_max})
            c.create_dataset("f", data=cp.f)
        else:
            f.create_dataset("P", data=result.P).attrs["description"] = "final P(v)"
            _write_snapshots(f, result.snapshots, result.snapshot_grids,
                             "P(v) per record on the record's grid")
            c.attrs.update({"t": result.t, "dt": result.dt, "level": result.level,
                            "steps": result.steps, "rejected_steps": result.rejected_steps,
                            "range_extensions": result.range_extensions,
                            "step_error_estimate": result.step_error_estimate,
                            "rtol": result.rtol, "wall_s": result.wall_s,
                            "vmax": result.grid.vmax, "nv": result.grid.nv,
                            "order": result.grid.order})
            c.create_dataset("P", data=result.P)
    return Path(path)


def _params_grid(f: h5py.File) -> tuple[Parameters, VelocityGrid]:
    params = Parameters.from_dict(json.loads(f.attrs["parameters"]))
    g = json.loads(f.attrs["grid"])
    return params, VelocityGrid(int(g["nv"]), float(g["vmax"]), int(g.get("order", 2)))


def load(path: str | os.PathLike) -> SteadyStateResult | TimeSeriesResult:
    """Read a file written by this package back into its result object."""
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path}: not a {FORMAT} file")
        if f.attrs["kind"] == "isotropic-run":
            return load_isotropic_run(path)
        params, grid = _params_grid(f)
        kind = f.attrs["kind"]
        if kind == "steady":
            r = dict(f["results"].attrs)
            res = SteadyStateResult(
                params, grid, f["P"][()], bool(r["converged"]), float(r["residual"]),
                int(r["iterations"]), str(r["method"]), float(r["wall_s"]),
                message=str(r.get("message", "")), history=list(f["newton_history"][()]))
            for k in ("temperature", "kurtosis", "density", "momentum", "dissipation",
                      "missing_dissipation", "energy_balance_residual", "leakage",
                      "tail_fraction", "temperature_error", "kurtosis_error", "error_target"):
                setattr(res, k, float(r[k]))
            res.energy_balance_roundoff = float(r.get("energy_balance_roundoff", math.nan))
            res.warnings = json.loads(r.get("warnings", "[]"))
            return res
        if kind == "cooling-state":
            from ..homogeneous.cooling import CoolingStateResult

            r = dict(f["results"].attrs)
            res = CoolingStateResult(params, grid, f["f"][()], bool(r["converged"]),
                                     float(r["residual"]), int(r["iterations"]),
                                     float(r["wall_s"]), message=str(r.get("message", "")),
                                     warnings=json.loads(r.get("warnings", "[]")),
                                     exact=json.loads(r.get("exact", "{}")))
            for k in ("kurtosis", "kurtosis_grid", "kurtosis_error", "cooling_rate",
                      "cooling_rate_error", "tail_mass_3", "tail_mass_3_error", "tail_mass_4",
                      "tail_mass_4_error", "missing_dissipation", "tail_fraction"):
                setattr(res, k, float(r[k]))
            res.error_target = float(r.get("error_target", math.nan))
            return res
        if kind == "phase-space":
            from ..spatial.snapshots import PhaseSpaceRun

            return PhaseSpaceRun.from_file(path)
        if kind == "phase-cooling":
            from ..spatial.cooling_run import PhaseCoolingRun

            return PhaseCoolingRun.from_file(path)
        c = f["checkpoint"].attrs
        cgrid = VelocityGrid(int(c["nv"]), float(c["vmax"]), int(c.get("order", 2)))
        snaps, grids = _read_snapshots(f)
        series = {k: f["series"][k][()] for k in f["series"]}
        warns = json.loads(f.attrs.get("warnings", "[]"))
        if kind == "cooling-run":
            from ..homogeneous.cooling_run import CoolingCheckpoint, CoolingRun

            cp = CoolingCheckpoint(float(c["t"]), float(c["s"]), float(c["log_scale"]),
                                   float(c["velocity"]), float(c["density"]),
                                   f["checkpoint/f"][()], cgrid, float(c["h"]),
                                   int(c["steps"]), int(c["rejected_steps"]),
                                   int(c["range_extensions"]), float(c["error_sum"]),
                                   float(c["h_cap"]))
            run = CoolingRun(params, {k: list(v) for k, v in series.items()}, snaps, grids,
                             warns, float(c["tail_warned"]), float(c["wall_s"]),
                             float(c["rtol"]), float(c["tail_tol"]), int(c["nv_max"]), cp)
            run.extra = {"config": str(f.attrs.get("config", "")),
                         "version": str(f.attrs["version"])}
            return run
        res = TimeSeriesResult(
            params, cgrid, float(c["t"]), f["checkpoint/P"][()], series, snaps, grids,
            int(c["steps"]), int(c["rejected_steps"]), int(c["range_extensions"]),
            float(c["dt"]), int(c["level"]), float(c["wall_s"]),
            float(c["step_error_estimate"]), float(c["rtol"]), warns)
        res.extra["config"] = str(f.attrs.get("config", ""))
        res.extra["version"] = str(f.attrs["version"])
        return res


def save_modes(summary: dict, steady, path: str | os.PathLike) -> Path:
    """Write the linear modes (``kinetic modes``): k, eigenvalues (real and imaginary parts,
    sorted by decreasing real part), their labels, the density response, the steady state."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        _write_common(f, "modes", steady.params, steady.grid)
        f.create_dataset("k", data=np.asarray(summary["k"], dtype=float))
        ev = np.asarray(summary["eigenvalues"], dtype=float)       # (nk, count, 2)
        d = f.create_dataset("eigenvalues", data=ev[..., 0] + 1j * ev[..., 1])
        d.attrs["description"] = "eigenvalues of L_k per k, by decreasing real part"
        f.create_dataset("labels", data=np.asarray(summary["labels"], dtype="S"))
        if "density_response" in summary:
            resp = np.asarray(summary["density_response"], dtype=float)
            f.create_dataset("times", data=np.asarray(summary["times"], dtype=float))
            f.create_dataset("density_response", data=resp[..., 0] + 1j * resp[..., 1])
        f.create_dataset("P0", data=steady.P).attrs["description"] = (
            "the HCS shape f(c), c = v / sqrt(T), in scaled variables" if
            steady.params.free_cooling else "the steady state")
        _write_results(f, {k: v for k, v in summary.items()
                           if k not in ("eigenvalues", "labels", "density_response", "k",
                                        "times")})
    return Path(path)



def _isotropic_header(f, kind: str, obj) -> None:
    """The attributes of every isotropic file: format, kind, version, time, command, seed,
    parameters and the speed grid with its dimension and rule."""
    g = obj.grid
    f.attrs.update({"format": FORMAT, "kind": kind, "version": __version__,
                    "created": _dt.datetime.now(_dt.UTC).isoformat(),
                    "command": " ".join(sys.argv), "seed": "none (deterministic solver)",
                    "parameters": json.dumps(obj.params.to_dict()),
                    "grid": json.dumps({"nv": g.nodes, "vmax": g.vmax, "dim": g.dim,
                                        "rule": obj.rule})})


def save_isotropic_state(state, path: str | os.PathLike) -> Path:
    """Write an isotropic state in d = 2, 3 (:class:`kinetic.isotropic.steady.IsotropicState`):
    the node masses m_k, f(v_k) and every scalar with its grid error."""
    g = state.grid
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        _isotropic_header(f, "isotropic-cooling-state" if state.cooling else
                          "isotropic-steady", state)
        f.create_dataset("v", data=g.v).attrs["description"] = \
            "speed nodes v_k = k vmax / nv (free cooling: c = v / v0, v0^2 = T)"
        f.create_dataset("m", data=state.m).attrs["description"] = \
            "mass at each node: sum m = n (free cooling: 1)"
        f.create_dataset("f", data=state.density()).attrs["description"] = \
            "f(v_k) = m_k / c_k, the density in velocity space (c_k the node's shell volume)"
        _write_results(f, state.summary())
    return Path(path)


def save_isotropic_run(run, path: str | os.PathLike, config_text: str = "") -> Path:
    """Write a run of the isotropic equation (:class:`kinetic.isotropic.run.IsotropicRun`):
    the series, the node masses at every record, the grid errors and the checkpoint."""
    g = run.grid
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        _isotropic_header(f, "isotropic-run", run)
        f.attrs["config"] = config_text
        f.attrs["warnings"] = json.dumps(list(run.warnings))
        f.attrs["grid_errors"] = json.dumps(run.grid_errors)
        f.create_dataset("v", data=g.v).attrs["description"] = \
            "speed nodes v_k (free cooling: c = v / v0, v0^2 = T)"
        s = f.create_group("series")
        for k, vals in run.series.items():
            s.create_dataset(k, data=np.asarray(vals, dtype=float))
        f.create_dataset("snapshots", data=np.asarray(run.snapshots)).attrs["description"] = \
            ("node masses m_k at every record (sum m = n; free cooling: the scaled shape, "
             "sum m = 1, sum c^2 m = d)")
        c = f.create_group("checkpoint")
        c.create_dataset("m", data=run.m)
        c.attrs.update({"t": run.t, "s": run.s, "log_temperature": run.log_temperature,
                        "interval": run.interval, "rtol": run.rtol, "steps": run.steps,
                        "rejected_steps": run.rejected_steps, "level": run.level, "h": run.h,
                        "step_error_estimate": run.step_error_estimate,
                        "wall_s": run.wall_s})
    return Path(path)


def load_isotropic_run(path: str | os.PathLike):
    """Read :func:`save_isotropic_run`'s file back into an ``IsotropicRun``."""
    from ..isotropic.operators import SpeedGrid
    from ..isotropic.run import IsotropicRun

    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT or f.attrs.get("kind") != "isotropic-run":
            raise ValueError(f"{path}: not an isotropic run of {FORMAT}")
        params = Parameters.from_dict(json.loads(f.attrs["parameters"]))
        g = json.loads(f.attrs["grid"])
        c = f["checkpoint"].attrs
        run = IsotropicRun(params, str(g["rule"]), SpeedGrid(int(g["nv"]), float(g["vmax"]),
                                                             int(g["dim"])),
                           float(c["t"]), float(c["s"]), float(c["log_temperature"]),
                           f["checkpoint/m"][()],
                           {k: [float(x) for x in f["series"][k][()]] for k in f["series"]},
                           list(f["snapshots"][()]), float(c["interval"]), float(c["rtol"]),
                           int(c["steps"]), int(c["rejected_steps"]), int(c["level"]),
                           float(c["h"]), float(c["step_error_estimate"]), float(c["wall_s"]),
                           json.loads(f.attrs["warnings"]), json.loads(f.attrs["grid_errors"]))
    return run
