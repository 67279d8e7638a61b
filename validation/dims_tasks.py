"""Runs of the report group ``velocity_dimensions``: the isotropic kinetic states in d = 2, 3
(:mod:`kinetic.isotropic`), the homogeneous DSMC of :mod:`particles.isotropic`, and the
timings. One function per kind, a JSON-able spec in, a JSON-able result out."""

from __future__ import annotations

import math
import time

import numpy as np


def _tail_exponent(c: np.ndarray, f: np.ndarray, lo: float, hi: float) -> float | None:
    """b of f ~ exp(-A c^b) on [lo, hi]: the slope of ln(-ln(f / f(0))) against ln c."""
    sel = (c >= lo) & (c <= hi) & (f > 0) & (f < f[0])
    if sel.sum() < 4:
        return None
    y = np.log(-np.log(f[sel] / f[0]))
    return float(np.polyfit(np.log(c[sel]), y, 1)[0])


def iso_kinetic(spec: dict) -> dict:
    """The isotropic state (driven, or cooling at tau = inf) on the default grid with its grid
    errors, f(c) with c = v / sqrt(T), and the tail exponent on ``tail_range`` (in c)."""
    from kinetic import Parameters
    from kinetic.isotropic.steady import isotropic_state

    tau = math.inf if spec["tau"] == "inf" else spec["tau"]
    p = Parameters(r=spec["r"], tau=tau, T_F=spec.get("T_F", 1.0),
                   density=spec.get("density", 1.0))
    grid = None
    if "nv" in spec:                 # nv intervals per 8 thermal speeds, on the default range
        from kinetic.isotropic.steady import DEFAULT_NODES, default_grid

        default = default_grid(p, spec["dim"], spec["rule"])
        scale = spec["nv"] / DEFAULT_NODES[spec["dim"]]
        grid = default_grid(p, spec["dim"], spec["rule"], nv=int(round(default.nodes * scale)),
                            vmax=default.vmax)
    s = isotropic_state(p, spec["dim"], spec["rule"], grid)
    out = s.summary()
    T = s.temperature
    c = s.grid.v / math.sqrt(T)
    f = s.density() / s.m.sum() * T ** (spec["dim"] / 2)
    out["c"], out["f"] = c.tolist(), f.tolist()
    if "tail_range" in spec:
        out["tail_exponent"] = _tail_exponent(c, f, *spec["tail_range"])
    out["errors"] = s.errors
    return out


def iso_dsmc(spec: dict) -> dict:
    """Homogeneous DSMC in d = 2, 3 (particles.isotropic) with the spec's step and size."""
    from particles.isotropic import IsotropicDSMCParameters, run_isotropic_dsmc

    tau = math.inf if spec["tau"] == "inf" else spec["tau"]
    p = IsotropicDSMCParameters(dim=spec["dim"], rule=spec["rule"], n=spec["n"], r=spec["r"],
                                tau=tau, T_F=spec.get("T_F", 1.0), dt=spec["dt"],
                                rescale=tau == math.inf)
    return run_isotropic_dsmc(p, spec["t_end"], spec["t_equil"], spec.get("seed", 0),
                              histogram_bins=spec.get("histogram_bins", 0))


def iso_benchmark(spec: dict) -> dict:
    """Wall times of ``repeats`` solves of the isotropic state on the default grid (with its
    error estimate), after one warm-up solve (the compile and the tables' first build)."""
    from kinetic import Parameters
    from kinetic.isotropic.steady import isotropic_state

    tau = math.inf if spec["tau"] == "inf" else spec["tau"]
    p = Parameters(r=spec["r"], tau=tau)
    isotropic_state(p, spec["dim"], spec["rule"])
    walls = []
    for _ in range(spec["repeats"]):
        t0 = time.perf_counter()
        s = isotropic_state(p, spec["dim"], spec["rule"])
        walls.append(time.perf_counter() - t0)
    return {"walls": walls, "median": float(np.median(walls)), "a2": s.a2,
            "a2_error": s.errors.get("a2")}


def iso_run(spec: dict) -> dict:
    """``kinetic run`` with [physics] dim (kinetic.isotropic.run) on the default grid at the
    step tolerance ``rtol`` (default 1e-4, the solver's), and the direct solve on the same
    grid: the final T, a2 and zeta of both, and the slope of 1 / sqrt(T) over the last five
    records (free cooling)."""
    from kinetic import Parameters
    from kinetic.isotropic.run import IsotropicSolver
    from kinetic.isotropic.steady import isotropic_state

    tau = math.inf if spec["tau"] == "inf" else spec["tau"]
    p = Parameters(r=spec["r"], tau=tau)
    solver = IsotropicSolver(p, spec["dim"], spec["rule"], temperature=spec.get("temperature"),
                             rtol=spec.get("rtol", 1e-4))
    t0 = time.perf_counter()
    run = solver.run(spec["t_end"], temperature=spec.get("temperature"),
                     shape=spec.get("shape", "gaussian"), interval=spec.get("interval"))
    wall = time.perf_counter() - t0
    direct = isotropic_state(p, spec["dim"], spec["rule"], solver.grid, error_estimate=False)
    s = run.series
    out = {"temperature": s["temperature"][-1], "a2": s["a2"][-1],
           "cooling_rate": s["cooling_rate"][-1], "direct_temperature": direct.temperature,
           "direct_a2": direct.a2, "direct_cooling_rate": direct.cooling_rate,
           "steps": run.steps, "rejected_steps": run.rejected_steps, "wall_s": wall,
           "nv": solver.grid.nodes, "vmax": solver.grid.vmax, "warnings": run.warnings,
           "negative_mass": max(s["negative_mass"])}
    if p.free_cooling:
        t = np.array(s["t"][-5:])
        slope = np.diff(np.exp(-0.5 * np.array(s["log_temperature"][-5:]))) / np.diff(t)
        out["haff_slope"] = float(np.mean(slope))
    return out


KINDS = {"iso_kinetic": iso_kinetic, "iso_dsmc": iso_dsmc, "iso_benchmark": iso_benchmark,
         "iso_run": iso_run}
