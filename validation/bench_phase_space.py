"""Benchmarks of the phase-space solver (not a test: machines are noisy).

    python -m validation.bench_phase_space [--quick] [--json FILE] [--only PARTS] [--cache DIR]

* ``kernels``: cost of one Strang step against nx and nv (fitted exponents; expected
  O(nx nv^2)); pair-cell updates per second of the collision kernel, serial and threaded;
* ``stiff``: at tau = 0.01 (stiff bath), our solver against py-pde's adaptive explicit
  Runge-Kutta at the same accuracy: right-hand-side evaluations and wall time;
* ``memory``: peak memory of an nx = 1024, nv = 256 run and of the L = 20000 ring
  (nx = 32768), each in a subprocess;
* ``threads``: the paper-scale shift run with numba's threads at 1 and 2 (:func:`thread_gain`);
* ``paper``: the paper-scale ring, explicit against shift transport at three rtol, with the
  errors of each against a converged run (:func:`paper_scale`; the converged runs are cached
  in ``--cache``);
* ``auto``: explicit, shift and auto transport at paper scale and on the density wave at
  L = 20 (nx = 512), errors against converged runs, auto against the better transport at
  equal accuracy (:func:`transport_auto`; the converged runs are cached in ``--cache``);
* ``griderrors``: the cost of the grid error companions at paper scale
  (:func:`grid_error_cost`);
* ``rings``: L = 2000 and 20000 to t = 100, the cost per unit time and its linearity in nx
  (:func:`long_rings`);
* ``order4``: the paper-scale ring with explicit transport, today's velocity grid (order 2,
  nv = 128) against order-4 grids, errors against the converged run
  (:func:`velocity_order_paper`; the converged run is cached in ``--cache``).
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
from kinetic.spatial.phase_space import (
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


PAPER = {"r": 0.7, "tau": 100.0, "length": 200.0, "interval": 10.0}
PERTURBATIONS = (("mode 3, 5 %", {"mode": 3, "amplitude": 0.05}),
                 ("random 1 %", {"random": 0.01, "seed": 1}))


def paper_run(nx: int, nv: int, transport: str, pert: dict, t_end: float,
              rtol: float = 1e-4, case: dict = PAPER, order: int = 2,
              decades: float = 14.0) -> dict:
    """One paper-scale run (or of another ``case``: r, tau, length, interval): wall time,
    counts and the records (density, temperature per x cell; energy and dissipation per
    particle). ``transport="auto"`` chooses as ``kinetic run`` does, and its probe is in the
    wall time. ``order`` of the velocity grid, its range ``expected_vmax(decades)``."""
    from kinetic.spatial.transport_choice import choose_transport

    p = Parameters(r=case["r"], tau=case["tau"])
    grid = phase_space_grid(case["length"], nx, VelocityGrid(nv, p.expected_vmax(decades),
                                                             order))
    state = homogeneous_initial_state(p, grid, **pert)
    tracker = MomentsTracker(p, interrupts=case["interval"])
    iv = case["interval"]
    dt = iv / math.ceil(iv / default_dt(p, grid, state.data))
    t0 = time.perf_counter()
    choice = None
    if transport == "auto":
        choice = choose_transport(p, grid, state.data, rtol=rtol, interval=iv, dt_explicit=dt)
        transport = choice.transport
    solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p), transport=transport, rtol=rtol)
    pde.Controller(solver, t_range=t_end, tracker=[tracker]).run(state, dt=dt)
    s = tracker.series()
    return {"wall_s": time.perf_counter() - t0, "steps": int(solver.info["steps"]),
            "local_substeps": int(solver.info["local_substeps"]), "transport": transport,
            "choice": None if choice is None else choice.as_dict(),
            **{k: np.asarray(s[k]) for k in ("t", "density", "temperature", "energy",
                                               "dissipation")}}


def reference_run(pert_label: str, pert: dict, t_end: float, cache: str | None,
                  case: dict = PAPER, name: str = "paper") -> dict:
    """The converged run (nx = 1024, nv = 256, explicit transport at its CFL step, whose
    time error is below the shift run's at rtol = 1e-6), cached in ``cache`` (a directory)
    because it takes about half an hour per perturbation on 2 cores."""
    import pathlib

    path = None
    if cache:
        key = "mode" if "mode" in pert else "random"
        path = pathlib.Path(cache) / f"{name}_reference_{key}_t{t_end:g}.npz"
        if path.exists():
            with np.load(path) as d:
                return {k: d[k] for k in d.files}
    ref = paper_run(1024, 256, "explicit", pert, t_end, case=case)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **{k: v for k, v in ref.items() if isinstance(v, np.ndarray)})
    return ref


def field_errors(run: dict, ref: dict) -> dict:
    """Errors of a run against the reference at every record: the density field's rms over x
    (the reference averaged onto the run's cells) relative to the initial perturbation's rms,
    the temperature field's rms relative to the mean T, and E and W relative."""
    nx = run["density"].shape[1]

    def coarse(a: np.ndarray) -> np.ndarray:
        return a.reshape(a.shape[0], nx, -1).mean(axis=2)

    n_ref = coarse(ref["density"])
    T_ref = coarse(ref["temperature"] * ref["density"]) / n_ref
    amp = float(np.sqrt(np.mean((n_ref[0] - n_ref[0].mean()) ** 2)))
    dn = np.sqrt(np.mean((run["density"] - n_ref) ** 2, axis=1)) / amp
    dT = np.sqrt(np.mean((run["temperature"] - T_ref) ** 2, axis=1)) / T_ref.mean()
    return {"density": float(dn.max()), "density_per_record": dn.tolist(),
            "temperature": float(dT.max()),
            "energy": float(np.max(np.abs(run["energy"] / ref["energy"] - 1))),
            "dissipation": float(np.max(np.abs(run["dissipation"] / ref["dissipation"] - 1)))}


def paper_scale(t_end: float = 500.0, cache: str | None = None,
                shift_rtols: tuple[float, ...] = (1e-4, 1e-3, 1e-2),
                cases: tuple[str, ...] = ("mode", "random")) -> list[dict]:
    """The paper-scale ring (r = 0.7, tau = 100, L = 200, nx = 512, nv = 128, records every
    10) with either perturbation: explicit transport and shift transport at each rtol, timed
    back to back in this run, and each run's errors against the converged reference
    (:func:`field_errors`)."""
    rows = []
    for label, pert in PERTURBATIONS:
        if ("mode" if "mode" in pert else "random") not in cases:
            continue
        ref = reference_run(label, pert, t_end, cache)
        explicit = paper_run(512, 128, "explicit", pert, t_end)
        base = {"perturbation": label, "t_end": t_end, "explicit_wall_s": explicit["wall_s"],
                "explicit_local_substeps": explicit["local_substeps"],
                "explicit_errors": field_errors(explicit, ref)}
        for rtol in shift_rtols:
            sh = paper_run(512, 128, "shift", pert, t_end, rtol)
            rows.append({**base, "shift_rtol": rtol, "shift_wall_s": sh["wall_s"],
                         "shift_steps": sh["steps"], "shift_local_substeps": sh["local_substeps"],
                         "speedup": explicit["wall_s"] / sh["wall_s"],
                         "shift_errors": field_errors(sh, ref)})
    return rows


#: the order-4 velocity grids of the paper-scale benchmark: (nv, range in decades of the peak)
ORDER4_GRIDS = ((40, 6.0), (40, 8.0), (48, 8.0), (64, 8.0), (64, 14.0))


def velocity_order_paper(t_end: float = 500.0, cache: str | None = None,
                         grids: tuple = ORDER4_GRIDS, repeats: int = 3) -> dict:
    """The paper-scale ring (mode 3 at 5 %) with explicit transport: today's run (order 2,
    nv = 128, the default range of 14 decades) against order-4 velocity grids (nv, decades),
    ``repeats`` rounds interleaved in this run (medians), each with its errors against the
    converged reference (:func:`reference_run`, :func:`field_errors`)."""
    pert = dict(PERTURBATIONS[0][1])
    ref = reference_run(PERTURBATIONS[0][0], pert, t_end, cache)
    specs = [("order 2, nv = 128, 14 decades", 128, 2, 14.0)] + [
        (f"order 4, nv = {nv}, {dec:g} decades", nv, 4, dec) for nv, dec in grids]
    walls: dict = {s[0]: [] for s in specs}
    errors: dict = {}
    for _ in range(repeats):
        for label, nv, order, dec in specs:
            run = paper_run(512, nv, "explicit", pert, t_end, order=order, decades=dec)
            walls[label].append(run["wall_s"])
            errors[label] = field_errors(run, ref)
            errors[label]["local_substeps"] = run["local_substeps"]
    base = statistics.median(walls[specs[0][0]])
    return {"t_end": t_end, "repeats": repeats, "rows": [
        {"grid": label, "nv": nv, "order": order, "decades": dec, "walls": walls[label],
         "median_s": statistics.median(walls[label]),
         "speedup": base / statistics.median(walls[label]),
         "errors": {k: v for k, v in errors[label].items() if k != "density_per_record"}}
        for label, nv, order, dec in specs]}


#: the cases of the auto transport's benchmark (issue: defaults that pay): the paper's scale and
#: the density wave at L = 20, both on nx = 512, nv = 128, at the default rtol
AUTO_CASES = {
    "paper scale": {**PAPER, "pert": {"mode": 3, "amplitude": 0.05}, "t_end": 100.0},
    "density wave": {"r": 0.7, "tau": 10.0, "length": 20.0, "interval": 5.0,
                     "pert": {"mode": 1, "amplitude": 0.1}, "t_end": 15.0},
}
#: equal accuracy: a transport is admissible where every field's error against the converged
#: run is at most this factor times the smaller of the two transports' errors
EQUAL_ACCURACY = 1.25
FIELDS = ("density", "temperature", "energy", "dissipation")


def transport_auto(repeats: int = 3, cache: str | None = None, rtol: float = 1e-4,
                   cases: dict = AUTO_CASES) -> list[dict]:
    """Explicit, shift and auto transport on each case, interleaved ``repeats`` times (median
    wall times; auto's includes its probe), each run's field errors against the converged run
    (:func:`reference_run`, :func:`field_errors`), and auto's wall time against the faster of
    the transports that are admissible at equal accuracy (``EQUAL_ACCURACY``): the median of
    the ratios within each repeat, which the machine's drift over the repeats cancels from."""
    rows = []
    for name, case in cases.items():
        key = name.replace(" ", "_")
        ref = reference_run(name, case["pert"], case["t_end"], cache, case, key)
        walls: dict[str, list[float]] = {"explicit": [], "shift": [], "auto": []}
        runs = {}
        for _ in range(repeats):
            for transport in walls:
                run = paper_run(512, 128, transport, case["pert"], case["t_end"], rtol, case)
                walls[transport].append(run["wall_s"])
                runs[transport] = run
        errors = {t: field_errors(runs[t], ref) for t in ("explicit", "shift")}
        best = {f: min(errors[t][f] for t in errors) for f in FIELDS}
        admissible = [t for t in errors if all(
            errors[t][f] <= EQUAL_ACCURACY * best[f] + 1e-12 for f in FIELDS)]
        med = {t: statistics.median(w) for t, w in walls.items()}
        better = min(admissible, key=lambda t: med[t])
        chosen = runs["auto"]["transport"]
        same = all(np.array_equal(runs["auto"][k], runs[chosen][k]) for k in FIELDS)
        rows.append({"case": name, "rtol": rtol, "t_end": case["t_end"],
                     "wall_s": med, "wall_s_all": walls,
                     "local_substeps": {t: runs[t]["local_substeps"] for t in walls},
                     "errors": {t: {f: errors[t][f] for f in FIELDS} for t in errors},
                     "admissible": admissible, "better": better, "chosen": chosen,
                     "choice": runs["auto"]["choice"], "auto_equals_chosen": same,
                     "auto_over_better": statistics.median(
                         a / b for a, b in zip(walls["auto"], walls[better], strict=True))})
    return rows


def grid_error_cost(t_end: float = 100.0) -> list[dict]:
    """The companions of the grid error estimates (:mod:`kinetic.spatial.errors`) against the
    run itself, paper scale (mode 3), for both transports: wall time ratio in this run."""
    from kinetic.spatial.errors import estimate_grid_errors

    p = Parameters(r=PAPER["r"], tau=PAPER["tau"])
    grid = phase_space_grid(PAPER["length"], 512, VelocityGrid(128, p.expected_vmax()))
    rows = []
    for transport in ("explicit", "shift"):
        run = paper_run(512, 128, transport, {"mode": 3, "amplitude": 0.05}, t_end)
        profile = run["density"][0] / run["density"][0].mean()   # the run's own n0(x)
        t0 = time.perf_counter()
        est = estimate_grid_errors(p, grid, profile, run, t_end, PAPER["interval"], 1e-4,
                                   transport)
        wall = time.perf_counter() - t0
        rows.append({"transport": transport, "t_end": t_end, "run_wall_s": run["wall_s"],
                     "companions_wall_s": wall, "cost": wall / run["wall_s"],
                     **{k: float(np.max(v)) for k, v in est.items()}})
    return rows


def thread_gain(repeats: int) -> dict:
    """Wall time of the paper-scale shift run to t = 20, with numba's threads set to 1 and to
    2 (the collision kernel runs its x rows in parallel; the streaming, the stabiliser and the
    small matrix products are serial), medians over ``repeats`` interleaved runs."""
    import numba

    p = Parameters(r=0.7, tau=100.0)
    vg = VelocityGrid(128, p.expected_vmax())
    grid = phase_space_grid(200.0, 512, vg)
    times: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeats):
        for threads in (1, 2):
            numba.set_num_threads(threads)
            state = homogeneous_initial_state(p, grid, mode=3, amplitude=0.05)
            solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p), transport="shift")
            t0 = time.perf_counter()
            pde.Controller(solver, t_range=20.0, tracker=None).run(state, dt=0.1)
            times[threads].append(time.perf_counter() - t0)
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    one, two = statistics.median(times[1]), statistics.median(times[2])
    return {"one_thread_s": one, "two_threads_s": two, "gain": one / two}


def long_rings(t_end: float = 100.0) -> list[dict]:
    """Rings of L = 2000 (nx = 3277) and L = 20000 (nx = 32768) at dx = 0.61, r = 0.7,
    tau = 100, nv = 128, random 1 % perturbation, shift transport to ``t_end``: wall time per
    unit time, and the long ring's per cell against the short one's. The short ring runs
    before and after the long one (their geometric mean is its figure), since this host's
    speed drifts by up to 1.6x from one hour to the next."""
    p = Parameters(r=0.7, tau=100.0)
    vg = VelocityGrid(128, p.expected_vmax())

    def one(length: float, nx: int) -> dict:
        grid = phase_space_grid(length, nx, vg)
        state = homogeneous_initial_state(p, grid, random=0.01, seed=1)
        solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p), transport="shift")
        tracker = MomentsTracker(p, interrupts=10.0)
        t0 = time.perf_counter()
        pde.Controller(solver, t_range=t_end, tracker=[tracker]).run(state, dt=0.1)
        wall = time.perf_counter() - t0
        return {"length": length, "nx": nx, "t_end": t_end, "wall_s": wall,
                "wall_per_unit_time": wall / t_end, "split_steps": int(solver.info["steps"]),
                "local_substeps": int(solver.info["local_substeps"])}

    before, long_ring, after = one(2000.0, 3277), one(20000.0, 32768), one(2000.0, 3277)
    short = dict(before, wall_s=math.sqrt(before["wall_s"] * after["wall_s"]),
                 wall_s_before_after=[before["wall_s"], after["wall_s"]])
    short["wall_per_unit_time"] = short["wall_s"] / t_end
    long_ring["ratio_to_10x_short"] = long_ring["wall_per_unit_time"] / (
        short["wall_per_unit_time"] * long_ring["nx"] / short["nx"])
    return [short, long_ring]


MEMORY_SCRIPT = """
import resource, sys
from kinetic import Parameters, VelocityGrid
from kinetic.spatial.phase_space import homogeneous_initial_state, phase_space_grid, solve
nx, nv, length, transport = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
p = Parameters(r=0.7, tau=100.0)
grid = phase_space_grid(length, nx, VelocityGrid(nv, p.expected_vmax()))
st = homogeneous_initial_state(p, grid, random=0.01, seed=1)
solve(p, st, 2.0, transport=transport)
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
"""


def memory_mb(nx: int = 1024, nv: int = 256, length: float = 1024.0,
              transport: str = "explicit") -> float:
    """Peak resident memory (MB) of a run to t = 2 in a fresh interpreter."""
    out = subprocess.run([sys.executable, "-c", MEMORY_SCRIPT, str(nx), str(nv), str(length),
                          transport], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--only", default=None,
                    help="comma-separated parts: kernels, stiff, memory, paper, threads, "
                    "auto, griderrors, rings, order4")
    ap.add_argument("--cache", default=None,
                    help="directory for the paper-scale reference runs (half an hour each)")
    ap.add_argument("--paper-cases", default="mode,random",
                    help="the paper-scale perturbations: mode, random (default both)")
    a = ap.parse_args(argv)
    parts = set(a.only.split(",")) if a.only else \
        {"kernels", "stiff", "memory", "paper", "threads", "auto", "griderrors", "rings"}
    reps = 3 if a.quick else 5
    res: dict = {}
    if "kernels" in parts:
        nx_rows = [(nx, 64, step_cost(nx, 64, reps)) for nx in (64, 256, 1024)]
        nv_rows = [(64, nv, step_cost(64, nv, reps)) for nv in (64, 128, 256)]
        res["step_cost"] = [{"nx": nx, "nv": nv, "seconds": s}
                            for nx, nv, s in nx_rows + nv_rows]
        res["exponent_nx"] = float(np.polyfit(np.log([r[0] for r in nx_rows]),
                                              np.log([r[2] for r in nx_rows]), 1)[0])
        res["exponent_nv"] = float(np.polyfit(np.log([r[1] for r in nv_rows]),
                                              np.log([r[2] for r in nv_rows]), 1)[0])
        res["pair_updates_serial"] = pair_updates(False, reps)
        res["pair_updates_parallel"] = pair_updates(True, reps)
        print("| nx | nv | seconds per step |")
        print("|---:|---:|---:|")
        for r in res["step_cost"]:
            print(f"| {r['nx']} | {r['nv']} | {r['seconds']:.3g} |")
        print(f"\ncost ~ nx^{res['exponent_nx']:.2f}, nv^{res['exponent_nv']:.2f}")
        print(f"pair-cell updates/s: serial {res['pair_updates_serial']:.3g}, "
              f"2 threads {res['pair_updates_parallel']:.3g}")
    if "stiff" in parts:
        s = res["stiff"] = stiff_comparison(a.quick)
        print(f"tau = 0.01: py-pde RK (tol 1e-5) error {s['pde_rk_error']:.2e}, "
              f"{s['pde_rk_rhs_evals']} rhs evals, {s['pde_rk_wall_s']:.2f} s; ours dt = "
              f"{s['ours_dt']:g} error {s['ours_error']:.2e}, {s['ours_rhs_evals']} evals, "
              f"{s['ours_wall_s']:.3f} s: {s['eval_ratio']:.0f}x fewer evaluations, "
              f"{s['wall_ratio']:.0f}x faster")
    if "memory" in parts:
        res["memory_mb_1024x256"] = memory_mb()
        res["memory_mb_32768x128_shift"] = memory_mb(32768, 128, 20000.0, "shift")
        print(f"peak memory, nx = 1024, nv = 256: {res['memory_mb_1024x256']:.0f} MB; "
              f"nx = 32768, nv = 128 (L = 20000, shift): "
              f"{res['memory_mb_32768x128_shift']:.0f} MB")
    if "threads" in parts:
        g = res["threads"] = thread_gain(3 if a.quick else 5)
        print(f"paper-scale shift run to t = 20: 1 thread {g['one_thread_s']:.2f} s, 2 threads "
              f"{g['two_threads_s']:.2f} s: {g['gain']:.2f}x")
    if "paper" in parts:
        res["paper_scale"] = paper_scale(100.0 if a.quick else 500.0, a.cache,
                                         cases=tuple(a.paper_cases.split(",")))
        for r in res["paper_scale"]:
            ee, es = r["explicit_errors"], r["shift_errors"]
            print(f"paper scale to t = {r['t_end']:g}, {r['perturbation']}: explicit "
                  f"{r['explicit_wall_s']:.1f} s ({r['explicit_local_substeps']} local "
                  f"sub-steps, density error {ee['density']:.2e}, T {ee['temperature']:.1e}); "
                  f"shift rtol {r['shift_rtol']:g} {r['shift_wall_s']:.1f} s "
                  f"({r['shift_local_substeps']}, density error {es['density']:.2e}, T "
                  f"{es['temperature']:.1e}): {r['speedup']:.2f}x")
    if "auto" in parts:
        res["transport_auto"] = transport_auto(1 if a.quick else 3, a.cache)
        for r in res["transport_auto"]:
            w, e = r["wall_s"], r["errors"]
            print(f"{r['case']}: explicit {w['explicit']:.1f} s (density error "
                  f"{e['explicit']['density']:.2e}), shift {w['shift']:.1f} s "
                  f"({e['shift']['density']:.2e}), auto {w['auto']:.1f} s ({r['chosen']}: "
                  f"{r['choice']['reason']}); admissible {', '.join(r['admissible'])}; auto / "
                  f"{r['better']} = {r['auto_over_better']:.3f}")
    if "order4" in parts:
        res["velocity_order_paper"] = o4 = velocity_order_paper(
            100.0 if a.quick else 500.0, a.cache, repeats=1 if a.quick else 3)
        print(f"paper scale, mode 3, explicit transport, to t = {o4['t_end']:g} "
              f"(medians of {o4['repeats']}):")
        print("| velocity grid | wall s | speed-up | density rms / initial rms | T rms / T | "
              "E | W |\n|---|---:|---:|---:|---:|---:|---:|")
        for r in o4["rows"]:
            e = r["errors"]
            print(f"| {r['grid']} | {r['median_s']:.1f} | {r['speedup']:.2f} | "
                  f"{e['density']:.1e} | {e['temperature']:.1e} | {e['energy']:.1e} | "
                  f"{e['dissipation']:.1e} |")
    if "griderrors" in parts:
        res["grid_error_cost"] = grid_error_cost(50.0 if a.quick else 100.0)
        for r in res["grid_error_cost"]:
            print(f"grid errors, {r['transport']} to t = {r['t_end']:g}: run "
                  f"{r['run_wall_s']:.1f} s, companions {r['companions_wall_s']:.1f} s "
                  f"(+{100 * r['cost']:.0f} %)")
    if "rings" in parts:
        res["long_rings"] = long_rings(20.0 if a.quick else 100.0)
        for r in res["long_rings"]:
            print(f"L = {r['length']:g}, nx = {r['nx']}: {r['wall_per_unit_time']:.3g} s per "
                  f"unit time ({r['split_steps']} split steps)")
        print(f"L = 20000 against 10 x L = 2000 per cell: "
              f"{res['long_rings'][1]['ratio_to_10x_short']:.2f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1, default=float)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
