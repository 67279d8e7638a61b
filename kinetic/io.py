"""Self-describing HDF5 output (h5py), written atomically, and read back by :func:`load`.

Every file records the package version, the parameters, the grid, the command line and, for
runs, the full moment time series and the last state (the checkpoint). Files are written to a
temporary name in the same directory and renamed into place, so an interrupted write never
leaves a corrupt or half-written file under the final name.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import h5py
import numpy as np

from ._version import __version__
from .grid import VelocityGrid
from .homogeneous import SERIES_KEYS, TimeSeriesResult
from .params import Parameters
from .steady import SteadyStateResult

FORMAT = "granular-fpb/kinetic"


class OutputError(OSError):
    """The output path cannot be written."""


def check_writable(path: str | os.PathLike) -> Path:
    """Fail early (before any computation) if ``path`` cannot be created or replaced."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if p.is_dir():
        raise OutputError(f"output path {str(p)!r} is a directory")
    if not parent.is_dir():
        raise OutputError(f"output directory {str(parent)!r} does not exist")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".probe", dir=parent)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"cannot write to {str(parent)!r}: {exc.strerror}") from None
    return p


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it into place on success only."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent or ".")
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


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
        g = f.create_group("results")
        for k, v in result.summary().items():
            g.attrs[k] = v
        f.create_dataset("newton_history", data=np.asarray(result.history, dtype=float))
    return Path(path)


def save_run(result: TimeSeriesResult, path: str | os.PathLike,
             config_text: str = "") -> Path:
    """Write a time-dependent run: series, snapshots and the checkpoint (last state)."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        _write_common(f, "run", result.params, result.grid)
        f.attrs["config"] = config_text
        f.create_dataset("P", data=result.P).attrs["description"] = "final P(v)"
        s = f.create_group("series")
        for k in SERIES_KEYS:
            s.create_dataset(k, data=result.series[k])
        f.create_dataset("snapshots", data=result.snapshots)
        f.create_dataset("snapshot_vmax", data=result.snapshot_vmax)
        c = f.create_group("checkpoint")
        c.attrs.update({"t": result.t, "dt": result.dt, "steps": result.steps,
                        "rejected_steps": result.rejected_steps,
                        "rescalings": result.rescalings, "wall_s": result.wall_s,
                        "vmax": result.grid.vmax, "nv": result.grid.nv,
                        "grid_temperature": float(result.extra.get("grid_temperature",
                                                                   np.nan))})
        c.create_dataset("P", data=result.P)
    return Path(path)


def _params_grid(f: h5py.File) -> tuple[Parameters, VelocityGrid]:
    params = Parameters.from_dict(json.loads(f.attrs["parameters"]))
    g = json.loads(f.attrs["grid"])
    return params, VelocityGrid(int(g["nv"]), float(g["vmax"]))


def load(path: str | os.PathLike) -> SteadyStateResult | TimeSeriesResult:
    """Read a file written by this package back into its result object."""
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path}: not a {FORMAT} file")
        params, grid = _params_grid(f)
        kind = f.attrs["kind"]
        if kind == "steady":
            r = dict(f["results"].attrs)
            res = SteadyStateResult(
                params, grid, f["P"][()], bool(r["converged"]), float(r["residual"]),
                int(r["iterations"]), str(r["method"]), float(r["wall_s"]),
                message=str(r.get("message", "")), history=list(f["newton_history"][()]))
            for k in ("temperature", "kurtosis", "density", "momentum", "dissipation",
                      "missing_dissipation", "energy_balance_residual", "leakage"):
                setattr(res, k, float(r[k]))
            return res
        c = f["checkpoint"].attrs
        cgrid = VelocityGrid(int(c["nv"]), float(c["vmax"]))
        res = TimeSeriesResult(
            params, cgrid, float(c["t"]), f["checkpoint/P"][()],
            {k: f["series"][k][()] for k in SERIES_KEYS}, f["snapshots"][()],
            f["snapshot_vmax"][()], int(c["steps"]), int(c["rejected_steps"]),
            int(c["rescalings"]), float(c["dt"]), float(c["wall_s"]))
        res.extra["config"] = str(f.attrs.get("config", ""))
        res.extra["grid_temperature"] = float(c["grid_temperature"])
        res.extra["version"] = str(f.attrs["version"])
        return res
