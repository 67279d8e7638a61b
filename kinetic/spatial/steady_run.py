"""Steady-state runs from a configuration (``[run] steady_tol``): the steady state by stepping
(:func:`kinetic.spatial.steady.solve_steady`, the default) or solved directly
(``steady_method = "newton"``, :func:`kinetic.spatial.newton.solve_steady_newton`), with the
grid errors of the steady state itself and the step error of the stepping. The I/O layer beside
:mod:`kinetic.spatial.run`, whose file layout it writes (``kind = "phase-space"``, with the
``steady`` attribute holding the outcome).

Grid errors: the same steady problem solved on the companions (nx, nv/2) and (nx/2, nv/2)
(:mod:`kinetic.spatial.errors`' convention); the estimates are the differences of their steady
E, W and n(x) (rms over x, on the coarser x grid) from the run's, stored as one record in
``grid_errors/``. A resumed run starts the solve again from the stored state.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import numpy as np
import pde
from pde.trackers.base import TrackerBase

from ..params import ParameterError
from .errors import companion_grids, companion_state, restrict_pairs
from .newton import solve_steady_newton
from .phase_space import MomentsTracker, phase_space_grid
from .snapshots import SERIES, load_phase_run
from .steady import observables, solve_steady, steady_step


class _Writer(TrackerBase):
    """Writes the file at every record of a stepping solve (a checkpoint)."""

    def __init__(self, write, interval: float):
        super().__init__(interrupts=interval)
        self.write = write

    def handle(self, field: pde.ScalarField, t: float) -> None:
        self.write(field.data, t)


def _solve(cfg, state: pde.ScalarField, trackers=(), progress=None
           ) -> tuple[pde.ScalarField, dict]:
    """The configured steady solve of ``state``."""
    if cfg.steady_method == "newton":
        return solve_steady_newton(cfg.params, state, cfg.boundary, tol=cfg.steady_tol,
                                   progress=progress)
    return solve_steady(cfg.params, state, t_max=cfg.t_end, tol=cfg.steady_tol,
                        interval=cfg.interval, boundary=cfg.boundary, rtol=cfg.rtol,
                        step=cfg.dt, trackers=trackers)


def _companion_errors(cfg, grid: pde.CartesianGrid, profile: np.ndarray,
                      run_obs: dict, temperature: float | None) -> dict[str, np.ndarray]:
    """The grid-error estimates of the steady state (module docstring), as one record."""
    grid_v, grid_xv = companion_grids(grid, cfg.boundary)
    results = []
    for g, prof in ((grid_v, profile), (grid_xv, restrict_pairs(profile))):
        st = companion_state(cfg.params, prof, g, temperature)
        out, _ = _solve(cfg, st)
        results.append(observables(out.data, g, cfg.params))
    fine_v, coarse = results

    def rms(d: np.ndarray) -> float:
        return float(np.sqrt(np.mean(d * d)))

    n, n_v, n_xv = (np.asarray(o["density"]) for o in (run_obs, fine_v, coarse))
    out = {"density_error_v": [rms(n - n_v)], "density_error_x": [rms(restrict_pairs(n_v) - n_xv)]}
    for key in ("energy", "dissipation"):
        out[f"{key}_error_v"] = [abs(run_obs[key] - fine_v[key])]
        out[f"{key}_error_x"] = [abs(fine_v[key] - coarse[key])]
    return {k: np.asarray(v) for k, v in out.items()}


def run_steady(cfg, out: Path, resume: bool, progress: bool) -> dict:
    """Solve the configured steady state; returns the JSON summary."""
    from .run import (
        MAX_STEPS,
        _grid_error_summary,
        _grid_errors_wanted,
        _initial,
        _initial_temperature,
        _resolution_warnings,
        _summary,
        plot_phase_run,
        save_phase_run,
    )

    params, boundary = cfg.params, cfg.boundary
    grid = phase_space_grid(cfg.length, cfg.nx, cfg.grid, boundary)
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
        done = prev["steady"] or {}
        if done.get("reached") and done.get("method") == cfg.steady_method and \
                done.get("residual") is not None and done["residual"] < cfg.steady_tol:
            print(f"kinetic: {out} already holds the steady state", file=sys.stderr)
            summary = _summary(prev["series"], prev["P"], grid, prev["t"], out, params,
                               boundary)
            summary["steady"] = done
            return summary
    elif resume:
        print(f"kinetic: no checkpoint at {out}; starting from t = 0", file=sys.stderr)
    state = pde.ScalarField(grid, prev["P"]) if prev is not None else _initial(cfg, grid)
    if cfg.steady_method == "stepping":
        h = cfg.dt if cfg.dt is not None else steady_step(params, grid, state.data)
        if h is not None and cfg.t_end / h > MAX_STEPS:
            raise ParameterError(f"t_end = {cfg.t_end:g} needs about {cfg.t_end / h:.3g} split "
                                 f"steps of {h:.3g} (a quarter of the mean collision time); "
                                 f"valid: at most {MAX_STEPS:.0e} steps")
    initial_density = prev["initial_density"] if prev is not None else \
        state.data.sum(axis=1) * grid.discretization[1]
    grid_errors, grid_errors_off = _grid_errors_wanted(cfg, grid, initial_density)
    records = {"moments": MomentsTracker(params, interrupts=cfg.interval, boundary=boundary)}
    steady: dict = {"method": cfg.steady_method, "tolerance": cfg.steady_tol,
                    "reached": False, "residual": None,
                    "criterion": "||dP/dt||_1 / ||P||_1 < tolerance (stepping: the change "
                                 "between two records per unit time)"}
    errors = None

    def write(P: np.ndarray, t: float) -> None:
        s = records["moments"].series()
        save_phase_run(out, params, grid, {k: list(s[k]) for k in SERIES}, P, t, cfg.text,
                       cfg.dt or 0.0, None, "shift", None, None, initial_density, errors,
                       boundary, steady)

    started = time.perf_counter()
    if cfg.steady_method == "newton":
        def report(it: int, res: float) -> None:
            if progress:
                print(f"\rNewton iteration {it}: residual {res:.3g}", end="", file=sys.stderr)

        final, info = _solve(cfg, state, progress=report)
        if progress:
            print(file=sys.stderr)
        t_final = 0.0                      # no time: the one record is the steady state
        records["moments"].handle(final, 0.0)
    else:
        final, info = _solve(cfg, state, trackers=[records["moments"],
                                                   _Writer(write, cfg.interval)])
        t_final = float(info["t_final"])
    moments = records["moments"]
    steady.update({k: v for k, v in info.items() if k != "history"})
    wall = {"wall_s": time.perf_counter() - started}
    write(final.data, t_final)
    run_obs = observables(final.data, grid, params)
    if grid_errors:
        started = time.perf_counter()
        errors = _companion_errors(cfg, grid, initial_density / initial_density.mean(),
                                   run_obs, _initial_temperature(cfg))
        wall["grid_errors_wall_s"] = time.perf_counter() - started
        write(final.data, t_final)
    stored = load_phase_run(out)
    plot_phase_run(stored["series"], stored["x"], stored["v"], final.data, t_final,
                   out.with_name(out.stem + "-density.png"), out.with_name(out.stem + "-P.png"))
    summary = _summary(stored["series"], final.data, grid, t_final, out, params, boundary)
    summary["steady"] = json.loads(json.dumps(steady, default=float))
    warns = _resolution_warnings(moments, grid)
    if not info["reached"]:
        last = "not measured" if info["residual"] is None else f"{info['residual']:.3g}"
        warns.append(f"the steady state was not reached: the residual is {last}, the target "
                     f"steady_tol = {cfg.steady_tol:g}" +
                     (f" ({info['message']})" if info.get("message") else ""))
        summary["message"] = warns[-1]
    step = info.get("step_error")
    if cfg.steady_method == "stepping" and step is None:
        warns.append("the step error of the steady state is not estimated (the first phase "
                     "did not reach the criterion)")
    for w in warns:
        print(f"kinetic: warning: {w}", file=sys.stderr)
    summary.update(converged=bool(info["reached"]), rtol=cfg.rtol, warnings=warns,
                   transport="shift",
                   **_grid_error_summary(errors, grid_errors_off, cfg), **wall)
    if step is not None:
        summary.update({f"{k}_step_error": float(step[k])
                        for k in ("energy", "dissipation", "density", "temperature")})
    return summary
