"""Phase-space runs from a configuration: py-pde Controller, trackers, atomic HDF5 checkpoints,
resume, figures. (The I/O layer over :mod:`kinetic.spatial.phase_space`.)

File layout (``kind = "phase-space"``): attrs with the version, parameters, grid, boundary,
config text (and ``steady``: whether the steady state was reached, with its residual); ``x``,
``v``; ``series/`` t, energy, dissipation, energy_balance_residual, wall_heat_left,
wall_heat_right and the resolution measures (per record) and density, velocity, temperature,
heat_flux (record x nx); ``checkpoint/P`` the state at the last record, with its time. A record
is written at every multiple of the output interval; a resumed run starts from the checkpoint
and appends only later times, so no time point is lost or doubled.

``[run] steady_tol`` runs are :mod:`kinetic.spatial.steady_run`'s (the same layout).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pde
from pde.trackers.base import TrackerBase

from .._version import __version__
from ..files import atomic_path
from ..homogeneous.solver import tail_fraction
from ..operators import CollisionOperator
from ..params import ParameterError, Parameters
from .boundary import RING, Boundary
from .errors import companion_grids, estimate_grid_errors
from .phase_space import (
    FokkerPlanckBoltzmannPDE,
    MomentsTracker,
    StrangSplittingSolver,
    converged_homogeneous_state,
    default_dt,
    homogeneous_initial_state,
    phase_space_grid,
    velocity_grid_of,
)
from .resolution import WARN_CELLS, unresolved_range
from .snapshots import KIND, SERIES, load_phase_run, write_snapshots  # noqa: F401
from .splitting import LONG_STEP_COLLISIONS
from .transport_choice import choose_transport

#: the most steps a phase-space run accepts (1e8 steps of the smallest grid take days)
MAX_STEPS = 1e8


def save_phase_run(path, params: Parameters, grid: pde.CartesianGrid, series: dict,
                   P: np.ndarray, t: float, config_text: str, dt: float,
                   local_level: int | None = None, transport: str = "explicit",
                   splitting: dict | None = None, snapshots: dict | None = None,
                   initial_density: np.ndarray | None = None,
                   grid_errors: dict | None = None, boundary: Boundary = RING,
                   steady: dict | None = None, transport_choice: dict | None = None) -> None:
    """Write the whole file (atomically). ``snapshots``: {"every": K, "previous": the file
    whose stored snapshots are kept (or None), "P": P to append (or None)};
    ``initial_density``: n(x) at t = 0 (the grid-error companions start from it);
    ``grid_errors``: the per-record estimates of :mod:`kinetic.spatial.errors`; ``steady``:
    the steady-state criterion's outcome (``[run] steady_tol``)."""
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.attrs.update({"format": "granular-fpb/kinetic", "kind": KIND, "version": __version__,
                        "created": _dt.datetime.now(_dt.UTC).isoformat(),
                        "command": " ".join(sys.argv), "seed": "see config ([initial])",
                        "parameters": json.dumps(params.to_dict()), "config": config_text,
                        "grid": json.dumps({"nx": grid.shape[0], "nv": grid.shape[1],
                                            "length": grid.axes_bounds[0][1],
                                            "vmax": grid.axes_bounds[1][1],
                                            "order": getattr(grid, "velocity_order", 2)}),
                        "boundary": json.dumps(boundary.to_dict())})
        if steady is not None:
            f.attrs["steady"] = json.dumps(steady)
        f.create_dataset("x", data=grid.axes_coords[0])
        f.create_dataset("v", data=grid.axes_coords[1])
        s = f.create_group("series")
        for k in SERIES:
            s.create_dataset(k, data=np.asarray(series[k], dtype=np.float64))
        c = f.create_group("checkpoint")
        c.create_dataset("P", data=P)
        c.attrs["t"] = t
        c.attrs["dt"] = dt
        c.attrs["local_level"] = -1 if local_level is None else int(local_level)
        c.attrs["transport"] = transport
        if transport_choice is not None:
            c.attrs["transport_choice"] = json.dumps(transport_choice)
        c.attrs["splitting"] = json.dumps(splitting or {})
        if snapshots is not None:
            write_snapshots(f, snapshots["previous"], snapshots["every"], snapshots["P"], t)
        if initial_density is not None:
            f.create_dataset("initial/density", data=initial_density)
        if grid_errors is not None:
            g = f.create_group("grid_errors")
            for k, a in grid_errors.items():
                g.create_dataset(k, data=np.asarray(a, dtype=np.float64))


class _CheckpointTracker(TrackerBase):
    """Writes the file (records so far + state) at every record, skipping times already
    stored (the initial call of a resumed run)."""

    def __init__(self, moments: MomentsTracker, write, t_min: float, interrupts):
        super().__init__(interrupts=interrupts)
        self.moments = moments
        self.write = write
        self.t_min = t_min

    def handle(self, field: pde.ScalarField, t: float) -> None:
        if t > self.t_min + 1e-9:
            self.write(field.data, t)


def plot_phase_run(series: dict, x: np.ndarray, v: np.ndarray, P: np.ndarray, t: float,
                   heat_path: Path, state_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plotting import _save

    fig, ax = plt.subplots(figsize=(6, 4.2))
    n = np.asarray(series["density"])
    tt = np.asarray(series["t"])
    im = ax.pcolormesh(x, tt, n, shading="nearest", cmap="viridis")
    fig.colorbar(im, ax=ax, label="n(x, t)")
    ax.set_xlabel("x")
    ax.set_ylabel("t")
    ax.set_title("density")
    _save(fig, heat_path)
    fig, ax = plt.subplots(figsize=(6, 4.2))
    logp = np.log10(np.maximum(P, P.max() * 1e-12))
    im = ax.pcolormesh(x, v, logp.T, shading="nearest", cmap="magma")
    fig.colorbar(im, ax=ax, label="log10 P(x, v)")
    ax.set_xlabel("x")
    ax.set_ylabel("v")
    ax.set_title(f"P(x, v) at t = {t:g}")
    _save(fig, state_path)


def run_phase_space(cfg, out: Path, resume: bool, progress: bool) -> dict:
    """Run the configured phase-space case to its end time; returns the JSON summary
    (``[run] steady_tol`` runs are :func:`kinetic.spatial.steady_run.run_steady`'s, which
    uses this module's helpers)."""
    if cfg.steady_tol is not None:
        raise ValueError("a steady-state run: call kinetic.spatial.steady_run.run_steady")
    params = cfg.params
    boundary = cfg.boundary
    grid = phase_space_grid(cfg.length, cfg.nx, cfg.grid, boundary)
    t0 = 0.0
    prev = None
    if resume and out.exists():
        try:
            prev = load_phase_run(out)
        except (OSError, ValueError, KeyError) as exc:
            raise ParameterError(f"cannot resume from {out}: {exc}") from None
        g = prev["grid"]
        if prev["params"] != params or (g["nx"], g["nv"]) != grid.shape or \
                not math.isclose(g["length"], cfg.length) or prev["boundary"] != boundary:
            raise ParameterError(f"cannot resume from {out}: it was made with other "
                                 "parameters, grid or boundary")
        state = pde.ScalarField(grid, prev["P"])
        t0 = prev["t"]
        if t0 >= cfg.t_end - 1e-12:
            print(f"kinetic: {out} already reached t = {t0:g}", file=sys.stderr)
            return _summary(prev["series"], prev["P"], grid, t0, out, params, boundary)
    elif resume:
        print(f"kinetic: no checkpoint at {out}; starting from t = 0", file=sys.stderr)
    if prev is None:
        state = _initial(cfg, grid)
    dx, vmax = grid.discretization[0], grid.axes_bounds[1][1]
    if prev is not None and cfg.transport != "auto" and prev["transport"] != cfg.transport:
        raise ParameterError(f"cannot resume from {out}: it was run with transport = "
                             f"{prev['transport']!r}, the config asks for {cfg.transport!r}")
    if cfg.transport == "shift" and cfg.dt is not None:
        raise ParameterError("[run] dt is for transport = \"explicit\"; with \"shift\" the "
                             "steps follow rtol")
    if cfg.dt is not None and cfg.dt * vmax / dx > 1 + 1e-12:
        raise ParameterError(f"dt = {cfg.dt:g} violates the transport CFL condition: vmax dt/dx "
                             f"= {cfg.dt * vmax / dx:.3g} > 1 (need dt <= {dx / vmax:.3g})")
    frac = tail_fraction(state.data, cfg.grid)
    start_warnings = []
    if frac.max() > cfg.tail_tol:
        start_warnings.append(
            f"vmax = {vmax:g} is too small for the initial state: {frac[0]:.2g} of the mass, "
            f"{frac[1]:.2g} of the energy and {frac[2]:.2g} of the fourth moment lie in the "
            f"outer tenth of the velocity range (tolerance {cfg.tail_tol:g})")
        print(f"kinetic: warning: {start_warnings[-1]}", file=sys.stderr)
    if prev is not None and cfg.dt is None:
        dt = prev["dt"]                   # the step of the run being continued
    else:
        dt = cfg.dt if cfg.dt is not None else default_dt(params, grid, state.data, cfg.cfl)
        dt = float(dt)
    transport, choice = _fixed_transport(cfg, prev)
    if transport is None and (cfg.t_end - t0) / dt > MAX_STEPS:
        transport, choice = "shift", {"transport": "shift", "reason": (
            f"the run needs more than {MAX_STEPS:.0e} CFL steps of {dt:.3g}")}
    if transport is not None:
        _check_steps(cfg, params, state.data, t0, dt, transport)
    if prev is None or cfg.dt is not None:
        if cfg.interval / dt > MAX_STEPS:   # one record interval alone is too many steps
            raise ParameterError(f"[output] interval = {cfg.interval:g} needs more than "
                                 f"{MAX_STEPS:.0e} steps of dt = {dt:.3g} (the transport CFL "
                                 f"step); valid: interval <= {MAX_STEPS * dt:.3g}")
        dt = cfg.interval / math.ceil(cfg.interval / dt * (1 - 1e-12))
    if transport is None:                   # "auto": measured on the initial state
        choice = choose_transport(params, grid, state.data, rtol=cfg.rtol,
                                  interval=cfg.interval, dt_explicit=dt,
                                  boundary=boundary).as_dict()
        transport = choice["transport"]
        _check_steps(cfg, params, state.data, t0, dt, transport)
    moments = MomentsTracker(params, interrupts=cfg.interval, boundary=boundary)
    series = {k: (list(prev["series"][k]) if prev is not None else []) for k in SERIES}

    # snapshots: kept from the resumed file, or from this run's own earlier writes
    snap_state = {"written": prev is not None}
    initial_density = prev["initial_density"] if prev is not None else \
        state.data.sum(axis=1) * grid.discretization[1]
    errors = None
    grid_errors, grid_errors_off = _grid_errors_wanted(cfg, grid, initial_density)

    def write(P: np.ndarray, t: float) -> None:
        s = moments.series()
        keep = s["t"] > (t0 + 1e-9 if prev is not None else -1.0)
        merged = {k: list(series[k]) + list(np.asarray(s[k])[keep]) for k in SERIES}
        snaps = None
        if cfg.snapshots is not None:
            record = len(merged["t"]) - 1
            snaps = {"every": cfg.snapshots, "previous": out if snap_state["written"] else None,
                     "P": P if record % cfg.snapshots == 0 else None}
        save_phase_run(out, params, grid, merged, P, t, cfg.text, dt,
                       solver.info.get("local_level"), transport,
                       solver.info.get("splitting"), snaps, initial_density, errors,
                       boundary, transport_choice=choice)
        snap_state["written"] = True

    trackers = [moments, _CheckpointTracker(moments, write, t0 if prev else -1.0,
                                            cfg.interval)]
    if progress:
        trackers.append("progress")
    eq = FokkerPlanckBoltzmannPDE(params, boundary=boundary)
    level = prev["local_level"] if prev is not None and prev["local_level"] >= 0 else None
    solver = StrangSplittingSolver(eq, rtol=cfg.rtol, local_level=level,
                                   transport=transport,
                                   splitting_state=prev["splitting"] if prev else None)
    controller = pde.Controller(solver, t_range=(t0, cfg.t_end), tracker=trackers)
    started = time.perf_counter()
    final = controller.run(state, dt=dt)
    wall = {"wall_s": time.perf_counter() - started}
    t_final = cfg.t_end
    write(final.data, cfg.t_end)
    stored = load_phase_run(out)
    if grid_errors:
        profile = initial_density / initial_density.mean()
        started = time.perf_counter()
        errors = estimate_grid_errors(params, grid, profile, stored["series"], t_final,
                                      cfg.interval, cfg.rtol, transport, cfg.dt, cfg.cfl,
                                      boundary, _initial_temperature(cfg))
        wall["grid_errors_wall_s"] = time.perf_counter() - started
        write(final.data, t_final)
        stored = load_phase_run(out)
    plot_phase_run(stored["series"], stored["x"], stored["v"], final.data, t_final,
                   out.with_name(out.stem + "-density.png"),
                   out.with_name(out.stem + "-P.png"))
    summary = _summary(stored["series"], final.data, grid, t_final, out, params, boundary)
    warns = list(start_warnings) + list(solver.info.get("warnings", []))
    warns += _resolution_warnings(moments, grid)
    for w in warns[len(start_warnings):]:
        print(f"kinetic: warning: {w}", file=sys.stderr)
    summary.update(steps=int(solver.info.get("steps", 0)), dt=dt,
                   rejected_steps=int(solver.info.get("rejected_steps", 0)),
                   local_substeps=int(solver.info.get("local_substeps", 0)),
                   step_error_estimate=float(solver.info.get("step_error_estimate", 0.0)),
                   rtol=cfg.rtol, warnings=warns, transport=transport,
                   transport_requested=cfg.transport, transport_choice=choice)
    summary.update(_grid_error_summary(errors, grid_errors_off, cfg), **wall)
    if transport == "shift":
        sp = solver.info["splitting"]
        summary["dt"] = None                # no fixed step: see splitting_*
        summary.update(splitting_error_estimate=float(sp["split_error_sum"]),
                       splitting_estimates=int(sp["split_estimates"]),
                       splitting_rejected=int(sp["split_rejected"]),
                       splitting_floor_hits=int(sp["split_floor_hits"]))
    return summary


def _fixed_transport(cfg, prev: dict | None) -> tuple[str | None, dict | None]:
    """The run's transport and why where no probe is needed: asked for, resumed (auto takes
    the stored run's) or an explicit step given; (None, None) for ``"auto"`` to measure
    (:func:`kinetic.spatial.transport_choice.choose_transport`)."""
    if cfg.transport != "auto":
        return cfg.transport, {"transport": cfg.transport, "reason": "asked for"}
    if prev is not None:
        stored = prev.get("transport_choice") or {}
        why = stored.get("reason", "")
        if not why.startswith("resumed"):
            why = "resumed with the stored run's transport" + (f" ({why})" if why else "")
        return prev["transport"], dict(stored, transport=prev["transport"], reason=why)
    if cfg.dt is not None or cfg.cfl_given:
        key = "dt" if cfg.dt is not None else "cfl"
        return "explicit", {"transport": "explicit",
                            "reason": f"[run] {key} sets the explicit transport's step"}
    return None, None


def _check_steps(cfg, params: Parameters, P: np.ndarray, t0: float, dt: float,
                 transport: str) -> None:
    """Refuse a run of more than MAX_STEPS steps (explicit: of dt; shift: an estimate of
    the fewest split steps, :data:`~kinetic.spatial.splitting.LONG_STEP_COLLISIONS`)."""
    span = cfg.t_end - t0
    steps, what = span / dt, f"steps of dt = {dt:.3g} (the transport CFL step)"
    if transport == "shift":            # the split steps follow the collisions' accuracy
        nu = float((CollisionOperator(params, cfg.grid).frequency(P) * P).sum()
                   / P.sum()) if params.r < 1 else 0.0
        steps = max(span * nu / LONG_STEP_COLLISIONS, span / cfg.interval)
        what = (f"split steps (at most {LONG_STEP_COLLISIONS:g} mean collision times 1/nu = "
                f"{1 / nu:.3g} each)" if nu > 0 else "records")
    if steps > MAX_STEPS:
        raise ParameterError(f"t_end = {cfg.t_end:g} needs about {steps:.3g} {what}; valid: "
                             f"at most {MAX_STEPS:.0e} steps")


def _grid_errors_wanted(cfg, grid: pde.CartesianGrid,
                        initial_density: np.ndarray | None) -> tuple[bool, str]:
    """(estimate the grid errors?, why not). Asked for explicitly on a grid that has no
    companions: ParameterError; by default they are on wherever the grid has them."""
    if cfg.grid_errors is False:
        return False, "off ([output] grid_errors = false)"
    if initial_density is None:
        return False, "off: the resumed file does not hold the initial density"
    try:
        grid_v, _ = companion_grids(grid, cfg.boundary)
        if grid_v.velocity_order == 4 and not cfg.params.free_cooling and \
                _initial_temperature(cfg) is None:
            # the companion starts from its own steady state: on an order-4 grid of half the
            # cells it may not be a distribution (checked here, before the run)
            converged_homogeneous_state(cfg.params, velocity_grid_of(grid_v))
    except ParameterError as exc:
        if cfg.grid_errors:
            raise
        return False, f"off: {str(exc).split(';')[0]}"
    return True, ""


def _grid_error_summary(errors: dict | None, off: str, cfg) -> dict:
    """The JSON's grid-error keys: the largest estimate over the records, per field and
    direction, and their sum (x + v) as ``density_error``, ``energy_error`` and
    ``dissipation_error``."""
    if errors is None:
        return {"grid_errors": off}
    out: dict = {"grid_errors": "on"}
    for key in ("density", "energy", "dissipation"):
        ex, ev = np.asarray(errors[f"{key}_error_x"]), np.asarray(errors[f"{key}_error_v"])
        out[f"{key}_error"] = float(np.max(ex + ev))
        out[f"{key}_error_x"] = float(np.max(ex))
        out[f"{key}_error_v"] = float(np.max(ev))
    if "restart" in cfg.initial:
        out["grid_errors"] = ("on; the companions start from the restart's density profile "
                              "times their own steady state")
    return out


def _initial_temperature(cfg) -> float | None:
    """The uniform start's temperature: ``[initial] temperature``; between walls without a
    bath, the mean of the thermal walls' temperatures (a gas between specular walls has no
    temperature but its start's: T_F); None for the homogeneous steady state."""
    T0 = cfg.initial.get("temperature")
    if T0 is None and cfg.walls and cfg.params.free_cooling:
        temps = cfg.boundary.temperatures()
        T0 = float(np.mean(temps)) if temps else cfg.params.T_F
    return T0


def _resolution_warnings(moments: MomentsTracker, grid: pde.CartesianGrid) -> list[str]:
    """One warning per measure that falls below :data:`WARN_CELLS`: where in x at the last
    record, or, if the last record resolves it, the first record that did not."""
    out = []
    if not moments.resolution:
        return out
    x = grid.axes_coords[0]
    dv = grid.discretization[1]
    for key, what in (("thermal_cells", "thermal width sqrt(T(x))"),
                      ("peak_cells", "narrowest peak of P(x, v) (half width at half "
                                     "maximum / 1.18)")):
        last = len(moments.times) - 1
        order = [last] + list(range(last))      # the last record first, then the earliest
        found = next((k for k in order
                      if unresolved_range(moments.resolution[k][key], x) is not None), None)
        if found is not None:
            t, res = moments.times[found], moments.resolution[found]
            where = unresolved_range(res[key], x)
            low = float(np.nanmin(res[key]))
            out.append(f"at t = {t:g} the {what} is {low:.3g} < {WARN_CELLS:g} cells of v "
                       f"(dv = {dv:.3g}) for x in [{where[0]:.4g}, {where[1]:.4g}]: the v grid "
                       "does not resolve the state there (a cold, dense layer, or a narrow "
                       "beam); refine [grid] nv")
    return out


def _initial(cfg, grid: pde.CartesianGrid) -> pde.ScalarField:
    init = cfg.initial
    if "restart" in init:
        prev = load_phase_run(init["restart"])
        if prev["P"].shape != grid.shape:
            raise ParameterError(f"restart file {init['restart']!r} has grid {prev['P'].shape}, "
                                 f"the config asks for {grid.shape}")
        return pde.ScalarField(grid, prev["P"])
    pert = init.get("perturbation", {})
    return homogeneous_initial_state(cfg.params, grid, mode=pert.get("mode"),
                                     amplitude=pert.get("amplitude", 0.0),
                                     random=pert.get("random"), seed=pert.get("seed", 0),
                                     temperature=_initial_temperature(cfg))


def _summary(series: dict, P: np.ndarray, grid, t: float, out: Path, params,
             boundary: Boundary = RING) -> dict:
    n = np.asarray(series["density"])
    amp = np.abs(np.fft.rfft(n, axis=1)[:, 1]) * 2 / n.shape[1] if n.size else np.array([])
    v = grid.axes_coords[1]
    dv = grid.discretization[1]
    edge = (P[:, :2].sum() + P[:, -2:].sum()) / P.sum()
    return {"t": t, "nx": grid.shape[0], "nv": grid.shape[1], "output": str(out),
            "energy": float(series["energy"][-1]), "dissipation": float(series["dissipation"][-1]),
            "energy_balance_residual": float(series["energy_balance_residual"][-1]),
            "total_mass": float(P.sum() * grid.discretization[0] * dv),
            "momentum": float((P * v).sum() * grid.discretization[0] * dv),
            "mode1_amplitude": float(amp[-1]) if amp.size else None,
            "leakage": float(edge), "records": int(len(series["t"])),
            "boundary": boundary.to_dict(), **_walls_summary(series, boundary, params),
            **{f"min_{k}": float(np.nanmin(series[k])) if np.size(series[k]) else None
               for k in ("thermal_width_cells", "peak_width_cells")},
            "max_density": float(np.nanmax(series["max_density"]))
            if np.size(series["max_density"]) else None}


def _walls_summary(series: dict, boundary: Boundary, params: Parameters) -> dict:
    """Between walls: the last record's heat from each wall (per particle and unit time) and
    the balance (wall heat + bath power - W) / W, zero in a steady state up to the
    energy-balance residual; the profiles n(x), T(x), q(x) of the last record."""
    if boundary.periodic or not len(series["t"]):
        return {}
    last = {k: float(np.asarray(series[k])[-1]) for k in ("wall_heat_left", "wall_heat_right",
                                                          "dissipation", "energy")}
    bath = 0.0 if params.free_cooling else (params.T_F - 2 * last["energy"]) / params.tau
    supply = last["wall_heat_left"] + last["wall_heat_right"] + bath
    W = last["dissipation"]
    return {"wall_heat_left": last["wall_heat_left"], "wall_heat_right": last["wall_heat_right"],
            "heat_balance": (supply - W) / W if W > 0 else None,
            "density_profile": np.asarray(series["density"])[-1].tolist(),
            "temperature_profile": np.asarray(series["temperature"])[-1].tolist(),
            "heat_flux_profile": np.asarray(series["heat_flux"])[-1].tolist()}
