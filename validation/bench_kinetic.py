"""Benchmarks of the homogeneous kinetic solver (not a test: machines are noisy).

    python -m validation.bench_kinetic [--quick] [--json FILE]

Reports medians over repeats: collision-operator evaluations per second and ordered pair
updates per second for nv = 64..512 with the fitted scaling exponent, serial against threaded
rows, the steady-state (Newton) wall time at nv = 256, and the cost of reaching the same state
by time stepping; between walls (:func:`bench_walls`), the walls model's steady state at
L = 5 mean free paths on the default grid by the direct solve, and the cost per unit time of
stepping between walls against the ring on the same grid.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from kinetic import CollisionOperator, HomogeneousSolver, Parameters, VelocityGrid, steady_state
from validation.machine import machine_info


def repeat_times(fn, repeats: int, inner: int) -> list[float]:
    """Seconds per call of ``fn`` in each of ``repeats`` timings of ``inner`` calls (after one
    call that compiles)."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - t0) / inner)
    return times


def median_time(fn, repeats: int, inner: int) -> float:
    return statistics.median(repeat_times(fn, repeats, inner))


def bench_collision(quick: bool) -> list[dict]:
    p = Parameters()
    rows = []
    for nv in (64, 128, 256, 512):
        grid = VelocityGrid(nv, 3.0)
        op = CollisionOperator(p, grid)
        P = grid.gaussian(1.0, 0.1)
        out = np.empty_like(P)
        inner = max(5, int(2e6 / nv**2)) // (4 if quick else 1)
        times = repeat_times(lambda op=op, P=P, out=out: op(P, out), 5 if quick else 9, inner)
        t = statistics.median(times)
        rows.append({"nv": nv, "seconds": t, "evals_per_s": 1 / t,
                     "pair_updates_per_s": nv * (nv - 1) / t,
                     "pair_updates_per_s_all": [nv * (nv - 1) / x for x in times]})
    x = np.log([r["nv"] for r in rows])
    y = np.log([r["seconds"] for r in rows])
    slope = float(np.polyfit(x[1:], y[1:], 1)[0])
    for r in rows:
        r["scaling_exponent_128_512"] = slope
    return rows


def bench_rows(quick: bool) -> list[dict]:
    p = Parameters()
    grid = VelocityGrid(256, 3.0)
    P = np.tile(grid.gaussian(1.0, 0.1), (128, 1))
    out = []
    for parallel in (False, True):
        op = CollisionOperator(p, grid, parallel=parallel)
        t = median_time(lambda op=op: op(P), 3 if quick else 7, 2 if quick else 5)
        out.append({"rows": 128, "nv": 256, "parallel": parallel, "seconds": t,
                    "pair_updates_per_s": 128 * 256 * 255 / t})
    return out


def bench_steady(quick: bool) -> dict:
    p = Parameters()
    grid = VelocityGrid(256, p.expected_vmax())
    # both start from a Gaussian at twice the expected granular temperature
    start = grid.gaussian(p.density, 2 * p.expected_temperature())
    steady_state(p, grid, initial=start)
    walls = []
    for _ in range(3 if quick else 7):
        t0 = time.perf_counter()
        res = steady_state(p, grid, initial=start)
        walls.append(time.perf_counter() - t0)
    solver = HomogeneousSolver(p, grid)
    solver.run_to_steady_state(start, tol=1e-6, t_max=1.0)   # compile / warm the caches
    solver = HomogeneousSolver(p, grid)
    t0 = time.perf_counter()
    P, t_sim, res_t, _ = solver.run_to_steady_state(start, tol=1e-10)
    wall_t = time.perf_counter() - t0
    return {"nv": 256, "newton_wall_s": statistics.median(walls), "newton_wall_s_all": walls,
            "newton_iterations": res.iterations, "newton_residual": res.residual,
            "timestep_wall_s": wall_t, "timestep_simulated_t": t_sim,
            "timestep_residual": res_t,
            "max_rel_difference": float(np.max(np.abs(P - res.P)) / res.P.max()),
            "speedup": wall_t / statistics.median(walls)}


def bench_modes(quick: bool) -> dict:
    """Eigenvalues of L_k at nv = 256 for 64 values of k (the paper's parameters), one steady
    state shared; the median of repeats."""
    from kinetic.linear.modes import LinearizedFPB, linear_base

    p = Parameters()
    grid = VelocityGrid(256, p.expected_vmax())
    steady = steady_state(p, grid, error_estimate=False)
    ks = np.geomspace(1e-3, 10.0, 64)

    def spectrum():
        base = linear_base(p, grid, steady.P)
        for k in ks:
            LinearizedFPB(p, float(k), steady=steady, base=base).eigenvalues()

    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        spectrum()
        walls.append(time.perf_counter() - t0)
    return {"nv": 256, "n_k": len(ks), "wall_s": statistics.median(walls), "wall_s_all": walls}


def bench_walls(quick: bool) -> dict:
    """The walls model (specular wall, thermal wall at T_w = 1, no bath, r = 0.9) at
    L = N = 5 mean free paths on the default grid of ``kinetic run`` (nv = 256, vmax = the
    wall's Gaussian to 1e-14 of its peak; nx = 32, dx = 0.16 mean free paths): the direct
    steady solve to a residual of 1e-8 (median of 3); and 8 split steps of the stepping's
    step (a quarter of the mean collision time) between the walls and on a ring of the same
    grid and state, timed alternately (median of 3 each): the walls' cost per unit time."""
    import math

    import pde

    from kinetic.spatial.boundary import Boundary
    from kinetic.spatial.newton import solve_steady_newton
    from kinetic.spatial.phase_space import (
        FokkerPlanckBoltzmannPDE,
        StrangSplittingSolver,
        homogeneous_initial_state,
        phase_space_grid,
    )
    from kinetic.spatial.steady import steady_step

    p = Parameters(r=0.9, tau=math.inf)
    walls = Boundary("specular", "thermal", None, 1.0)
    vg = VelocityGrid(256, math.sqrt(2 * 14 * math.log(10)))
    grid = phase_space_grid(5.0, 32, vg, walls)
    start = homogeneous_initial_state(p, grid, temperature=1.0)
    solve_steady_newton(p, start, walls, tol=1e-2)              # compile
    times, info = [], {}
    for _ in range(3):
        t0 = time.perf_counter()
        out, info = solve_steady_newton(p, start, walls, tol=1e-8)
        times.append(time.perf_counter() - t0)
    h = steady_step(p, grid, out.data)
    per_step = {}
    for name, boundary in (("walls", walls), ("ring", Boundary())):
        g = phase_space_grid(5.0, 32, vg, boundary)
        state = pde.ScalarField(g, out.data)
        solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p, boundary=boundary),
                                       transport="shift", shift_step=h)
        pde.Controller(solver, t_range=h, tracker=None).run(state.copy(), dt=h)  # compile
        per_step[name] = []
    for _ in range(3):
        for name, boundary in (("walls", walls), ("ring", Boundary())):
            g = phase_space_grid(5.0, 32, vg, boundary)
            solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p, boundary=boundary),
                                           transport="shift", shift_step=h)
            t0 = time.perf_counter()
            pde.Controller(solver, t_range=8 * h, tracker=None).run(
                pde.ScalarField(g, out.data), dt=8 * h)
            per_step[name].append((time.perf_counter() - t0) / (8 * h))
    wall_per_t = {k: statistics.median(v) for k, v in per_step.items()}
    return {"nx": 32, "nv": 256, "vmax": vg.vmax, "length": 5.0,
            "newton_wall_s": statistics.median(times), "newton_wall_s_all": times,
            "newton_iterations": info["iterations"], "newton_residual": info["residual"],
            "split_step": h, "walls_wall_s_per_unit_time": wall_per_t["walls"],
            "ring_wall_s_per_unit_time": wall_per_t["ring"],
            "walls_over_ring": wall_per_t["walls"] / wall_per_t["ring"]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    machine = machine_info()
    print(f"CPU: {machine['cpu']}")
    result = {"machine": machine, "collision": bench_collision(args.quick),
              "rows": bench_rows(args.quick), "steady": bench_steady(args.quick),
              "walls": bench_walls(args.quick)}
    print("| nv | Q evals/s | ordered pair updates/s |")
    print("|---:|---:|---:|")
    for r in result["collision"]:
        print(f"| {r['nv']} | {r['evals_per_s']:.3g} | {r['pair_updates_per_s']:.3g} |")
    print(f"\nscaling exponent of the cost in nv (128..512): "
          f"{result['collision'][0]['scaling_exponent_128_512']:.2f}")
    for r in result["rows"]:
        print(f"128 rows x nv=256, parallel={r['parallel']}: {r['seconds'] * 1e3:.2f} ms, "
              f"{r['pair_updates_per_s']:.3g} pair updates/s")
    s = result["steady"]
    print(f"\nsteady state nv=256: Newton {s['newton_wall_s'] * 1e3:.1f} ms "
          f"({s['newton_iterations']} iterations, residual {s['newton_residual']:.1e}); "
          f"time stepping {s['timestep_wall_s']:.2f} s to t = {s['timestep_simulated_t']:.0f} "
          f"(residual {s['timestep_residual']:.1e}, max rel. difference "
          f"{s['max_rel_difference']:.1e}); ratio {s['speedup']:.0f}x")
    w = result["walls"]
    print(f"\nwalls model L = 5 on ({w['nx']}, {w['nv']}): direct steady solve "
          f"{w['newton_wall_s']:.2f} s ({w['newton_iterations']} iterations); stepping "
          f"{w['walls_wall_s_per_unit_time']:.3g} s per unit time between walls, "
          f"{w['ring_wall_s_per_unit_time']:.3g} on the ring ({w['walls_over_ring']:.2f}x)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
