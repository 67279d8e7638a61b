"""P(x, v, t) of a phase-space run on disk: the snapshot store, its reader and its figures.

With ``[output] snapshots = K`` a phase-space run stores P every K records (the first record,
t = 0, included) in ``snapshots/P`` (record x nx x nv; chunked one snapshot a chunk, gzip level
4 with the byte shuffle) and ``snapshots/t``. The file is still written atomically at every
record: the stored snapshots are copied from the previous file chunk by chunk (HDF5 copies
compressed chunks as they are), and the new one is appended.

``kinetic.load(file)`` returns a :class:`PhaseSpaceRun`; ``run.phase_snapshot(i)`` gives
(x, v, P, t) of the i-th stored snapshot (negative i counts from the end).
:func:`plot_phase_snapshots` draws log10 P(x, v) at chosen snapshots and
:func:`animate_phase_run` writes a GIF of n(x, t) and P(x, v, t) (Pillow, as matplotlib needs
it).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from ..params import ParameterError, Parameters
from .boundary import RING, Boundary

KIND = "phase-space"
SERIES = ("t", "energy", "dissipation", "energy_balance_residual", "density", "velocity",
          "temperature", "heat_flux", "wall_heat_left", "wall_heat_right",
          "thermal_width_cells", "peak_width_cells", "max_density")
#: series that files written before the walls do not hold (read as NaN)
LATER_SERIES = ("heat_flux", "wall_heat_left", "wall_heat_right", "thermal_width_cells",
                "peak_width_cells", "max_density")

#: gzip level of the snapshots (4: most of the gain of 9 at a fraction of its time)
GZIP_LEVEL = 4


def write_snapshots(f: h5py.File, previous: Path | None, every: int, P: np.ndarray | None,
                    t: float) -> None:
    """The ``snapshots`` group of a file being written: those of ``previous`` (the file this
    one replaces, or None for a new run), plus P at t if it is given and later than the last."""
    nx, nv = f["checkpoint/P"].shape
    if previous is not None and previous.exists():
        with h5py.File(previous, "r") as src:
            if "snapshots" in src:
                src.copy(src["snapshots"], f, "snapshots")
    if "snapshots" not in f:
        g = f.create_group("snapshots")
        g.create_dataset("P", shape=(0, nx, nv), maxshape=(None, nx, nv), dtype=np.float64,
                         chunks=(1, nx, nv), compression="gzip",
                         compression_opts=GZIP_LEVEL, shuffle=True)
        g.create_dataset("t", shape=(0,), maxshape=(None,), dtype=np.float64)
        g["P"].attrs["description"] = ("P(x, v) at the times snapshots/t: number density in "
                                       "phase space (sum over v of P dv = n(x))")
    g = f["snapshots"]
    g.attrs["every"] = int(every)
    times = g["t"]
    if P is not None and (times.shape[0] == 0 or t > times[-1] + 1e-12 * max(1.0, abs(t))):
        k = times.shape[0]
        times.resize((k + 1,))
        g["P"].resize((k + 1, nx, nv))
        times[k] = t
        g["P"][k] = P


@dataclass
class PhaseSpaceRun:
    """A stored phase-space run: the records (``series``: t, energy, dissipation, the energy
    balance residual, the heat each wall put in (``wall_heat_left``, ``wall_heat_right``) and
    the resolution measures (``thermal_width_cells``, ``peak_width_cells``, ``max_density``,
    :mod:`kinetic.spatial.resolution`) per record; density, velocity, temperature and
    heat_flux per record and x cell), the checkpoint P at ``t``, the stored snapshots of P (if
    the run kept any), the per-record grid error estimates (``grid_errors``: density_error_x,
    ..., see :mod:`kinetic.spatial.errors`; None if the run made none) and the ``boundary``
    (:class:`kinetic.spatial.boundary.Boundary`)."""

    path: Path
    params: Parameters
    grid: dict
    x: np.ndarray
    v: np.ndarray
    series: dict
    P: np.ndarray
    t: float
    snapshot_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    snapshot_every: int | None = None
    version: str = ""
    config: str = ""
    grid_errors: dict | None = None
    boundary: Boundary = RING
    steady: dict | None = None

    @classmethod
    def from_file(cls, path: str | os.PathLike) -> PhaseSpaceRun:
        d = load_phase_run(path)
        with h5py.File(path, "r") as f:
            times = f["snapshots/t"][()] if "snapshots" in f else np.zeros(0)
            every = int(f["snapshots"].attrs["every"]) if "snapshots" in f else None
            version, config = str(f.attrs["version"]), str(f.attrs.get("config", ""))
        return cls(Path(path), d["params"], d["grid"], d["x"], d["v"], d["series"], d["P"],
                   d["t"], times, every, version, config, d["grid_errors"], d["boundary"],
                   d["steady"])

    @property
    def snapshots(self) -> int:
        """How many snapshots of P the file holds."""
        return int(self.snapshot_times.size)

    def phase_snapshot(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """(x, v, P, t) of the i-th stored snapshot; P[x, v] with sum_v P dv = n(x)."""
        count = self.snapshots
        if count == 0:
            raise ParameterError(f"{self.path} stores no snapshots of P (a run keeps them with "
                                 "[output] snapshots = K)")
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or \
                not -count <= i < count:
            raise ParameterError(f"snapshot {i!r} is invalid; valid: an integer in "
                                 f"[{-count}, {count - 1}]")
        with h5py.File(self.path, "r") as f:
            P = f["snapshots/P"][int(i)]
        return self.x, self.v, P, float(self.snapshot_times[int(i)])


def _log_image(P: np.ndarray) -> np.ndarray:
    return np.log10(np.maximum(P, P.max() * 1e-12))


def plot_phase_snapshots(run: PhaseSpaceRun, indices, path: str | os.PathLike) -> Path:
    """log10 P(x, v) at the given snapshots, one panel each, on one colour scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plotting import _save

    indices = list(indices)
    frames = [run.phase_snapshot(i) for i in indices]
    top = max(float(_log_image(P).max()) for _, _, P, _ in frames)
    fig, axes = plt.subplots(1, len(frames), figsize=(3.6 * len(frames) + 1.0, 3.6),
                             squeeze=False, sharey=True)
    im = None
    for ax, (x, v, P, t) in zip(axes[0], frames, strict=True):
        im = ax.pcolormesh(x, v, _log_image(P).T, shading="nearest", cmap="magma",
                           vmin=top - 12, vmax=top)
        ax.set_title(f"t = {t:g}")
        ax.set_xlabel("x")
    axes[0][0].set_ylabel("v")
    fig.colorbar(im, ax=axes[0].tolist(), label="log10 P(x, v)")
    fig.suptitle(f"r = {run.params.r:g}, tau = {run.params.tau:g}", y=1.04)
    return _save(fig, path)


def animate_phase_run(run: PhaseSpaceRun, path: str | os.PathLike, fps: float = 5.0) -> Path:
    """A GIF, one frame per stored snapshot: n(x, t) above P(x, v, t) (log scale). Written
    to a temporary name beside ``path`` and renamed, like every output of the package."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    if run.snapshots == 0:
        run.phase_snapshot(0)                  # raises the one-line reason
    if not (fps > 0 and math.isfinite(fps)):
        raise ParameterError(f"fps = {fps!r} is invalid; valid range (0, inf)")
    x, v, P0, _ = run.phase_snapshot(0)
    dv = float(v[1] - v[0])
    densities = []
    top = -math.inf
    for i in range(run.snapshots):
        P = run.phase_snapshot(i)[2]
        densities.append(P.sum(axis=1) * dv)
        top = max(top, float(_log_image(P).max()))
    fig, (ax_n, ax_p) = plt.subplots(2, 1, figsize=(6, 6), sharex=True,
                                     gridspec_kw={"height_ratios": [1, 2]})
    (line,) = ax_n.plot(x, densities[0])
    lo, hi = min(d.min() for d in densities), max(d.max() for d in densities)
    ax_n.set_ylim(lo - 0.05 * (hi - lo + 1e-300), hi + 0.05 * (hi - lo + 1e-300))
    ax_n.set_ylabel("n(x, t)")
    im = ax_p.pcolormesh(x, v, _log_image(P0).T, shading="nearest", cmap="magma",
                         vmin=top - 12, vmax=top)
    ax_p.set_xlabel("x")
    ax_p.set_ylabel("v")
    fig.colorbar(im, ax=ax_p, label="log10 P(x, v)")
    title = ax_n.set_title("")

    def frame(i: int):
        P = run.phase_snapshot(i)[2]
        line.set_ydata(densities[i])
        im.set_array(_log_image(P).T.ravel())
        title.set_text(f"t = {run.snapshot_times[i]:g}")
        return line, im, title

    anim = FuncAnimation(fig, frame, frames=run.snapshots, blit=False)
    target = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".gif",
                               dir=target.parent if str(target.parent) else ".")
    os.close(fd)
    try:
        anim.save(tmp, writer=PillowWriter(fps=fps))
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def snapshot_summary(run: PhaseSpaceRun) -> dict:
    """What the file holds, for the CLI's JSON."""
    return {"snapshots": run.snapshots, "every": run.snapshot_every,
            "times": [float(t) for t in run.snapshot_times],
            "nx": int(run.grid["nx"]), "nv": int(run.grid["nv"]),
            "parameters": json.loads(json.dumps(run.params.to_dict()))}


def load_phase_run(path) -> dict:
    with h5py.File(path, "r") as f:
        if f.attrs.get("kind") != KIND:
            raise ValueError(f"{path} does not hold a phase-space run")
        g = json.loads(f.attrs["grid"])
        shapes = {k: f["series"]["density" if k == "heat_flux" else "t"].shape
                  for k in LATER_SERIES}
        series = {k: f["series"][k][()] if k in f["series"] else np.full(shapes[k], np.nan)
                  for k in SERIES}
        return {"params": Parameters.from_dict(json.loads(f.attrs["parameters"])),
                "grid": g, "series": series,
                "boundary": Boundary.from_dict(json.loads(f.attrs.get("boundary", "{}"))),
                "steady": json.loads(f.attrs["steady"]) if "steady" in f.attrs else None,
                "P": f["checkpoint/P"][()], "t": float(f["checkpoint"].attrs["t"]),
                "dt": float(f["checkpoint"].attrs["dt"]), "x": f["x"][()], "v": f["v"][()],
                "local_level": int(f["checkpoint"].attrs.get("local_level", -1)),
                "transport": str(f["checkpoint"].attrs.get("transport", "explicit")),
                "transport_choice": json.loads(f["checkpoint"].attrs.get("transport_choice",
                                                                         "null")),
                "splitting": json.loads(f["checkpoint"].attrs.get("splitting", "{}")),
                "initial_density": f["initial/density"][()] if "initial" in f else None,
                "grid_errors": {k: f["grid_errors"][k][()] for k in f["grid_errors"]}
                if "grid_errors" in f else None}
