"""HDF5 output of the particle codes: self-describing, atomic, resumable.

The file holds the model, every parameter, the seed and the package version; the per-interval
records and the snapshots; and a checkpoint (x, v, t, the generator state, counters) from which
:func:`restore` rebuilds the simulation to continue it bit for bit.

(This module deliberately does not share code with :mod:`kinetic.io.hdf5`: the two packages stay
independent.)
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import sys
import tempfile
from dataclasses import asdict
from pathlib import Path

import h5py
import numpy as np

from . import __version__
from .kernels.ring import SPEED_OCTAVES
from .models import MODELS, Records, Simulation, collision_speed_unit, speed_octave_edges

FORMAT = "granular-fpb/particles"


class OutputError(OSError):
    pass


def check_writable(path: str | os.PathLike) -> Path:
    """Fail before any work if ``path`` cannot be created."""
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
def _atomic(path: Path):
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        yield tmp
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _params_json(params) -> str:
    d = asdict(params)
    return json.dumps({k: ("inf" if isinstance(v, float) and v == float("inf") else v)
                       for k, v in d.items()})


def save(sim: Simulation, path: str | os.PathLike, summary: dict | None = None) -> Path:
    path = Path(path)
    rec = sim.records
    with _atomic(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update({"format": FORMAT, "model": sim.model, "version": __version__,
                        "seed": sim.seed, "parameters": _params_json(sim.params),
                        "command": " ".join(sys.argv),
                        "created": _dt.datetime.now(_dt.UTC).isoformat()})
        gp = f.create_group("parameters")
        for k, v in json.loads(_params_json(sim.params)).items():
            gp.attrs[k] = "none" if v is None else v
        g = f.create_group("records")
        for k in ("t", "energy", "dissipation", "injection", "injection_left", "collisions"):
            g.create_dataset(k, data=np.asarray(getattr(rec, k), dtype=np.float64))
        for k in ("coll_box", "occupancy"):
            g.create_dataset(k, data=np.asarray(getattr(rec, k), dtype=np.int64).reshape(
                len(getattr(rec, k)), sim.params.n_boxes))
        if rec.speed_spectrum:
            # the ring: grazing collisions and the collision-speed spectrum per interval
            g.create_dataset("grazing", data=np.asarray(rec.grazing, dtype=np.float64))
            g.create_dataset("speed_spectrum", data=np.asarray(rec.speed_spectrum,
                                                               dtype=np.float64))
            g["speed_spectrum"].attrs["lower_edges_in_speed_unit"] = speed_octave_edges()
            g["speed_spectrum"].attrs["speed_unit"] = collision_speed_unit(
                sim.params.density, sim.params.r, sim.params.tau, sim.params.T_F)
        s = f.create_group("snapshots")
        s.create_dataset("t", data=np.asarray(rec.snap_t, dtype=np.float64))
        shape = (len(rec.snap_x),) + sim.x.shape
        s.create_dataset("x", data=np.asarray(rec.snap_x, dtype=np.float64).reshape(shape))
        s.create_dataset("v", data=np.asarray(rec.snap_v, dtype=np.float64).reshape(
            (len(rec.snap_v),) + sim.v.shape))
        if hasattr(sim, "snapshot_point"):
            # the ring's snapshot velocities: at the splitting's symmetric point or the state
            s.attrs["snapshot_point"] = sim.snapshot_point
        c = f.create_group("checkpoint")
        c.create_dataset("x", data=sim.x)
        c.create_dataset("v", data=sim.v)
        if hasattr(sim, "pending"):
            # the ring's time since each particle's last kick, in bath sub-steps
            c.create_dataset("bath_pending", data=sim.pending)
        c.attrs["t"] = sim.t
        c.attrs["rng_state"] = json.dumps(sim.rng.bit_generator.state)
        c.attrs["counters"] = json.dumps(sim.counters)
        if summary is not None:
            f.attrs["summary"] = json.dumps(summary)
    return path


def restore(path: str | os.PathLike) -> Simulation:
    """Rebuild the simulation stored in ``path`` at its checkpoint."""
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != FORMAT:
            raise ValueError(f"{path}: not a {FORMAT} file")
        model = str(f.attrs["model"])
        cls, pcls = MODELS[model]
        raw = json.loads(f.attrs["parameters"])
        if model == "ring":
            # written before the multirate bath: every particle took the global step
            raw.setdefault("bath_substeps", 1)
        params = pcls(**{k: (float(v) if v == "inf" else v) for k, v in raw.items()})
        point = f["snapshots"].attrs.get("snapshot_point")
        sim = cls(params, int(f.attrs["seed"])) if point is None else \
            cls(params, int(f.attrs["seed"]), snapshot_point=str(point))
        sim.x = f["checkpoint/x"][()]
        sim.v = f["checkpoint/v"][()]
        if "bath_pending" in f["checkpoint"]:
            sim.pending = f["checkpoint/bath_pending"][()].astype(np.int64)
        sim.t = float(f["checkpoint"].attrs["t"])
        sim.rng.bit_generator.state = json.loads(f["checkpoint"].attrs["rng_state"])
        sim.counters = json.loads(f["checkpoint"].attrs["counters"])
        g = f["records"]
        rec = Records()
        for k in ("t", "energy", "dissipation", "injection", "collisions"):
            setattr(rec, k, list(g[k][()]))
        # written before the second thermal wall: the wall at x = 0 injected nothing
        rec.injection_left = list(g["injection_left"][()]) if "injection_left" in g else \
            [0.0] * len(rec.t)
        rec.coll_box = list(g["coll_box"][()])
        rec.occupancy = list(g["occupancy"][()])
        if "speed_spectrum" in g:
            rec.grazing = list(g["grazing"][()])
            rec.speed_spectrum = list(g["speed_spectrum"][()])
        elif model == "ring":
            # a file written before the spectrum was recorded: its intervals are unknown
            rec.grazing = [np.nan] * len(rec.t)
            rec.speed_spectrum = [np.full(SPEED_OCTAVES, np.nan) for _ in rec.t]
        s = f["snapshots"]
        rec.snap_t = list(s["t"][()])
        rec.snap_x = list(s["x"][()])
        rec.snap_v = list(s["v"][()])
        sim.records = rec
    return sim


load = restore
