"""Benchmarks of the phase-space solver (not a test: machines are noisy).

    python -m validation.bench_phase_space [--quick] [--json FILE]

* cost of one Strang step against nx and nv (fitted exponents; expected O(nx nv^2));
* pair-cell updates per second of the collision kernel on nx = 256 rows, serial and threaded;
* at tau = 0.01 (stiff bath), our solver against py-pde's adaptive explicit Runge-Kutta at the
  same accuracy: right-hand-side evaluations and wall time;
* peak memory of an nx = 1024, nv = 256 run (in a subprocess);
* the paper-scale ring, explicit against shift transport (:func:`paper_scale`).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
import time

import numpy as np
import pde

from kinetic import CollisionOperator, Parameters, VelocityGrid
from kinetic.phase_space import (
    FokkerPlanckBoltzmannPDE,
    MomentsTracker,
    StrangSplittingSolver,
    default_dt,
    homogeneous_initial_state,
    phase_space_grid,
)


def step_cost(nx: int, nv: int, repeats: int) -> float:
    p = Parameters()
    vg = VelocityGrid(nv, p.expected_vmax())
    grid = phase_space_grid(200.0, nx, vg)
    state = homogeneous_initial_state(p, grid, mode=1, amplitude=0.05)
    dt = 0.05                       # the same step (one local sub-step) for every grid
    solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p))
    stepper = solver.make_stepper(state, dt=dt)
    stepper(state, 0.0, dt)
    steps = max(2, int(2e7 / (nx * nv * nv)))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        stepper(state, 0.0, steps * dt)
        times.append((time.perf_counter() - t0) / steps)
    return statistics.median(times)


def pair_updates(parallel: bool, repeats: int) -> float:
    p = Parameters()
    vg = VelocityGrid(256, p.expected_vmax())
    P = np.tile(vg.gaussian(1.0, p.expected_temperature()), (256, 1))
    op = CollisionOperator(p, vg, parallel=parallel)
    op(P)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        op(P)
        times.append(time.perf_counter() - t0)
    return 256 * 256 * 255 / statistics.median(times)


def stiff_comparison(quick: bool) -> dict:
    """tau = 0.01: both solvers to t = 0.5 on nx = 16, nv = 128; accuracy against a reference
    from py-pde's adaptive Runge-Kutta at tolerance 1e-10."""
    p = Parameters(r=0.7, tau=0.01)
    vg = VelocityGrid(64 if quick else 128, 6.0)
    grid = phase_space_grid(20.0, 16, vg)
    x = grid.axes_coords[0]
    state = pde.ScalarField(grid, (1 + 0.2 * np.sin(2 * np.pi * x / 20.0))[:, None]
                            * vg.gaussian(1.0, 0.5)[None, :])
    eq = FokkerPlanckBoltzmannPDE(p)
    t_end = 0.5

    def pde_rk(tol: float):
        solver = pde.RungeKuttaSolver(eq, adaptive=True, tolerance=tol, backend="numba")
        ctrl = pde.Controller(solver, t_range=t_end, tracker=None)
        t0 = time.perf_counter()
        out = ctrl.run(state.copy(), dt=1e-5)
        wall = time.perf_counter() - t0
        steps = solver.info.get("steps", 0)
        return out.data, wall, 6 * steps   # RK 5(4) (Cash-Karp): 6 evaluations a step

    ref, _, _ = pde_rk(1e-10)
    pde_rk(1e-4)                                              # compile
    rk_data, rk_wall, rk_evals = pde_rk(1e-5)
    rk_err = float(np.abs(rk_data - ref).max() / ref.max())
    ours = {}
    for dt in (0.05, 0.025, 0.0125, 0.00625, 0.003125):
        solver = StrangSplittingSolver(eq)
        ctrl = pde.Controller(solver, t_range=t_end, tracker=None)
        ctrl.run(state.copy(), dt=dt)                         # warm (phi matrices, compile)
        solver = StrangSplittingSolver(eq)
        ctrl = pde.Controller(solver, t_range=t_end, tracker=None)
        t0 = time.perf_counter()
        out = ctrl.run(state.copy(), dt=dt)
        wall = time.perf_counter() - t0
        err = float(np.abs(out.data - ref).max() / ref.max())
        evals = 2 * solver.info["local_substeps"]             # collision integrals per sub-step
        ours[dt] = {"error": err, "wall_s": wall, "rhs_evals": evals}
        if err <= rk_err:
            break
    best_dt = min((d for d in ours if ours[d]["error"] <= rk_err), default=min(ours))
    o = ours[best_dt]
    return {"pde_rk_tolerance": 1e-5, "pde_rk_error": rk_err, "pde_rk_wall_s": rk_wall,
            "pde_rk_rhs_evals": rk_evals, "ours_dt": best_dt, "ours_error": o["error"],
            "ours_wall_s": o["wall_s"], "ours_rhs_evals": o["rhs_evals"],
            "eval_ratio": rk_evals / max(o["rhs_evals"], 1),
            "wall_ratio": rk_wall / o["wall_s"], "scan": ours}


def paper_scale(t_end: float = 500.0) -> list[dict]:
    """The paper-scale ring (r = 0.7, tau = 100, L = 200, nx = 512, nv = 128, records every
    10) with either perturbation, explicit against shift transport, timed back to back in
    this run: wall time, steps, local sub-steps, and the largest density difference between
    the two over the records (relative to the initial perturbation)."""
    p = Parameters(r=0.7, tau=100.0)
    vg = VelocityGrid(128, p.expected_vmax())
    grid = phase_space_grid(200.0, 512, vg)
    rows = []
    for label, pert in (("mode 3, 5 %", {"mode": 3, "amplitude": 0.05}),
                        ("random 1 %", {"random": 0.01, "seed": 1})):
        out = {}
        for transport in ("explicit", "shift"):
            state = homogeneous_initial_state(p, grid, **pert)
            tracker = MomentsTracker(p, interrupts=10.0)
            solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p), transport=transport)
            dt = 10.0 / math.ceil(10.0 / default_dt(p, grid, state.data))
            t0 = time.perf_counter()
            pde.Controller(solver, t_range=t_end, tracker=[tracker]).run(state, dt=dt)
            out[transport] = {"wall_s": time.perf_counter() - t0,
                              "steps": int(solver.info["steps"]),
                              "local_substeps": int(solver.info["local_substeps"]),
                              "density": tracker.series()["density"]}
        n_e, n_s = out["explicit"]["density"], out["shift"]["density"]
        pert0 = float(np.abs(n_e[0] - n_e[0].mean()).max())
        rows.append({"perturbation": label, "t_end": t_end,
                     **{f"{tr}_{k}": out[tr][k] for tr in out for k in
                        ("wall_s", "steps", "local_substeps")},
                     "speedup": out["explicit"]["wall_s"] / out["shift"]["wall_s"],
                     "density_difference": float(np.abs(n_e - n_s).max()) / pert0})
    return rows


MEMORY_SCRIPT = """
import resource, numpy as np
from kinetic import Parameters, VelocityGrid
from kinetic.phase_space import homogeneous_initial_state, phase_space_grid, solve
p = Parameters()
vg = VelocityGrid(256, p.expected_vmax())
grid = phase_space_grid(1024.0, 1024, vg)
st = homogeneous_initial_state(p, grid, mode=1, amplitude=0.05)
solve(p, st, 2.0, dt=0.25)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def memory_mb() -> float:
    out = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT], capture_output=True, text=True,
                         check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    reps = 3 if a.quick else 5
    nx_rows = [(nx, 64, step_cost(nx, 64, reps)) for nx in (64, 256, 1024)]
    nv_rows = [(64, nv, step_cost(64, nv, reps)) for nv in (64, 128, 256)]
    ex_nx = float(np.polyfit(np.log([r[0] for r in nx_rows]), np.log([r[2] for r in nx_rows]),
                             1)[0])
    ex_nv = float(np.polyfit(np.log([r[1] for r in nv_rows]), np.log([r[2] for r in nv_rows]),
                             1)[0])
    res = {"step_cost": [{"nx": nx, "nv": nv, "seconds": s} for nx, nv, s in nx_rows + nv_rows],
           "exponent_nx": ex_nx, "exponent_nv": ex_nv,
           "pair_updates_serial": pair_updates(False, reps),
           "pair_updates_parallel": pair_updates(True, reps),
           "stiff": stiff_comparison(a.quick), "memory_mb_1024x256": memory_mb(),
           "paper_scale": paper_scale(100.0 if a.quick else 500.0)}
    print("| nx | nv | seconds per step |")
    print("|---:|---:|---:|")
    for r in res["step_cost"]:
        print(f"| {r['nx']} | {r['nv']} | {r['seconds']:.3g} |")
    print(f"\ncost ~ nx^{ex_nx:.2f}, nv^{ex_nv:.2f}")
    print(f"pair-cell updates/s: serial {res['pair_updates_serial']:.3g}, "
          f"2 threads {res['pair_updates_parallel']:.3g}")
    s = res["stiff"]
    print(f"tau = 0.01: py-pde RK (tol 1e-5) error {s['pde_rk_error']:.2e}, "
          f"{s['pde_rk_rhs_evals']} rhs evals, {s['pde_rk_wall_s']:.2f} s; ours dt = "
          f"{s['ours_dt']:g} error {s['ours_error']:.2e}, {s['ours_rhs_evals']} evals, "
          f"{s['ours_wall_s']:.3f} s: {s['eval_ratio']:.0f}x fewer evaluations, "
          f"{s['wall_ratio']:.0f}x faster")
    print(f"peak memory, nx = 1024, nv = 256: {res['memory_mb_1024x256']:.0f} MB")
    for r in res["paper_scale"]:
        print(f"paper scale to t = {r['t_end']:g}, {r['perturbation']}: explicit "
              f"{r['explicit_wall_s']:.1f} s ({r['explicit_local_substeps']} local sub-steps), "
              f"shift {r['shift_wall_s']:.1f} s ({r['shift_local_substeps']}): "
              f"{r['speedup']:.2f}x; density difference {r['density_difference']:.2e} of the "
              "initial perturbation")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
