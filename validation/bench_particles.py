"""Benchmarks of the particle codes (not a test: machines are noisy).

    python -m validation.bench_particles [--quick] [--json FILE] [--bath | --default-step |
        --baseline]

Ring MD: collisions per second for N = 200, 2000, 20000
- at the paper's parameters (tau = 100, r = 0.7, n = 1, the default bath step), where the
  O(N) bath step every dt_bath sets much of the cost;
- for the event engine alone: no bath, elastic (r = 1), n = 10 from T = 1, a stationary state
  with the same collision rate per particle at every N, so the per-collision cost of the
  tournament tree (O(log N)) is compared like with like.
Ring MD against a stored baseline (``--baseline``): the ring MD of commit e0502b1 (from git)
against the current code, the same events, as ``python -m particles ring`` runs.
Ring MD default bath step (``--default-step``): the default against the old 0.02 at tau = 100,
r = 0.6, N = 200, 2000, 20000, in the same run, with the T and kurtosis of both.
Ring MD bath step (``--bath``): where the time of one bath step goes, per particle, at the
paper's parameters and N = 200, 2000, 20000, for dt_bath = 0.02 (the old default) and 0.1: the
whole step (from a run), the normals (``fill_standard_normal``), the tree rebuild
(``tree_build``, with keys finite only for the pairs that collide within the step, as in
the run), the collisions (the event engine's cost per collision times the collisions per
step); the rest is the kick and pair-time pass and the positions' update at the step's end.
DSMC: particle steps per second, 1D ring and mean field, at the default dt of the paper's
parameters. Medians over 3 repeats of about 0.3-1 s each (ring: half, DSMC: a quarter with
--quick).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np
from numba import njit

from particles.analysis import collision_rates, d2_radii
from particles.kernels.rng import fill_standard_normal, seed_state
from particles.kernels.tournament import tree_build, tree_leaves
from particles.models import DSMC, DSMCParameters, RingMD, RingParameters
from particles.observables import (
    blocking_error,
    correlation_dimension,
    correlation_integral,
    kurtosis,
    pooled_kurtosis,
    temperature,
)
from validation.machine import machine_info


def _median_rate(make, duration: float, repeats: int, counter: str
                 ) -> tuple[float, float, list[float]]:
    """The median rate of ``counter`` per wall second over ``repeats`` runs (seeds 0, 1, ...),
    the median wall time, and every repeat's rate (their spread is the row's)."""
    rates, walls = [], []
    for k in range(repeats):
        sim = make(k)
        # records every duration / 40: without a bath a record interval is one ballistic
        # segment, whose collisions the collapse guard bounds
        sim.run(0.1 * duration, duration / 40, progress=False)      # warm up / compile
        c0 = sim.counters[counter]
        t0 = time.perf_counter()
        sim.run(1.1 * duration, duration / 40, progress=False)
        wall = time.perf_counter() - t0
        rates.append((sim.counters[counter] - c0) / wall)
        walls.append(wall)
    return statistics.median(rates), statistics.median(walls), rates


def bench_ring(quick: bool) -> list[dict]:
    rows = []
    for n in (200, 2000, 20000):
        for label, kw, dur in (
                ("paper (tau=100, r=0.7, with bath)", dict(r=0.7, tau=100.0, length=float(n)),
                 4000.0 * 200 / n),
                ("event engine (no bath, r=1, n=10)", dict(r=1.0, tau=math.inf,
                                                          length=n / 10.0, dt_bath=0.05),
                 5000.0 * 200 / n)):
            p = RingParameters(n=n, **kw)
            dur = dur / (2 if quick else 1)
            rate, wall, rates = _median_rate(lambda s, p=p: RingMD(p, seed=s), dur, 3,
                                             "collisions")
            rows.append({"N": n, "case": label, "collisions_per_s": rate,
                         "collisions_per_s_all": rates, "ns_per_collision": 1e9 / rate,
                         "wall_s": wall})
    return rows


@njit(cache=True)
def _normals(n, repeats):
    state = seed_state(1)
    out = np.empty(n)
    acc = 0.0
    for _ in range(repeats):
        fill_standard_normal(state, out)
        acc += out[0]
    return acc


@njit(cache=True)
def _rebuilds(keys, repeats):
    n = keys.shape[0]
    m = tree_leaves(n)
    node_key = np.empty(2 * m)
    node_item = np.empty(2 * m, dtype=np.int64)
    acc = 0.0
    for _ in range(repeats):
        tree_build(keys, n, node_key, node_item)
        acc += node_key[1]
    return acc


def _ns_per_item(fn, n: int, repeats: int) -> float:
    fn(n, 2)                                              # compile / warm up
    walls = []
    for _ in range(3):
        t0 = time.perf_counter()
        fn(n, repeats)
        walls.append(time.perf_counter() - t0)
    return 1e9 * statistics.median(walls) / (n * repeats)


def bench_bath_step(quick: bool) -> list[dict]:
    rows = []
    rng = np.random.default_rng(0)
    for n in (200, 2000, 20000):
        reps = max(20, int(2e7 / n) // (4 if quick else 1))
        normal_ns = _ns_per_item(_normals, n, reps)
        engine = RingParameters(n=n, r=1.0, tau=math.inf, length=n / 10.0, dt_bath=0.05)
        engine_rate, _, _ = _median_rate(lambda s, p=engine: RingMD(p, seed=s),
                                      5000.0 * 200 / n / (2 if quick else 1), 3, "collisions")
        for dt in (0.02, 0.1):
            p = RingParameters(n=n, r=0.7, tau=100.0, length=float(n), dt_bath=dt)
            dur = 4000.0 * 200 / n / (2 if quick else 1)
            rate, wall, _ = _median_rate(lambda s, p=p: RingMD(p, seed=s), dur, 3,
                                         "collisions")
            steps = dur / dt
            # the rebuild with keys like the run's: finite only for the pairs that collide
            # within the step (a few per step), inf elsewhere
            finite = min(1.0, 2.0 * rate * wall / steps / n)
            tree_ns = _ns_per_item(lambda m, k, f=finite: _rebuilds(
                np.where(rng.random(m) < f, rng.random(m), np.inf), k), n, reps)
            step_ns = 1e9 * wall / (steps * n)
            coll_ns = 1e9 * (rate * wall / steps) / engine_rate / n
            rows.append({"N": n, "dt_bath": dt, "collisions_per_s": rate,
                         "collisions_per_step": rate * wall / steps,
                         "ns_per_particle_step": step_ns, "normals_ns": normal_ns,
                         "tree_rebuild_ns": tree_ns, "collisions_ns": coll_ns,
                         "kick_pass_and_rest_ns": step_ns - normal_ns - tree_ns - coll_ns})
    return rows


def bench_bath_default(quick: bool) -> list[dict]:
    """Ring MD at the paper's tau = 100, r = 0.6, n = 1: the default bath (the default step
    with its default sub-steps, the multirate bath) against the old global step 0.02 and the
    global step at the default dt_bath, in the same run. One state equilibrated for 6 tau
    starts one chain per bath; they run alternately in 3 timed segments each (quick: N = 2000
    only, 5 segments of half the length) (simulated time per wall second and collisions/s:
    the medians over the segments), and T and the kurtosis
    come from each chain's snapshots (the symmetric point, every 2), the collision rates from
    its records, with blocking errors, d2 from its snapshots."""
    rows = []
    # quick: only the checked N = 2000, in 5 alternated segments of half the full length (the
    # ratio's spread over 3 segments of a quarter was 13 %)
    for n in (2000,) if quick else (200, 2000, 20000):
        p = RingParameters(n=n, length=float(n), r=0.6, tau=100.0)
        start = RingMD(p, seed=7)
        start.run(600.0, 1.0, progress=False)
        segment = {200: 4000.0, 2000: 1000.0, 20000: 200.0}[n] / (2 if quick else 1)
        chains = {}
        for dt, substeps in ((0.02, 1), (p.dt_bath, 1), (p.dt_bath, p.bath_substeps)):
            sim = RingMD(RingParameters(n=n, length=float(n), r=0.6, tau=100.0, dt_bath=dt,
                                        bath_substeps=substeps), seed=8)
            sim.x[:], sim.v[:], sim.t = start.x, start.v, start.t
            sim.run(sim.t + 2.0, 1.0, progress=False)           # compile / warm up
            chains[dt, substeps] = (sim, [])
        for _ in range(5 if quick else 3):
            for sim, rates in chains.values():
                c0, t0 = sim.counters["collisions"], time.perf_counter()
                sim.run(sim.t + segment, 1.0, snapshot_interval=2.0, progress=False)
                wall = time.perf_counter() - t0
                rates.append(((sim.counters["collisions"] - c0) / wall, segment / wall))
        for (dt, substeps), (sim, rates) in chains.items():
            rec = sim.records.arrays()
            counted = collision_rates(sim, rec["t"] > 602.0, rec)
            kept = [k for k, t in enumerate(sim.records.snap_t) if t > 602.0]
            vs = [sim.records.snap_v[k] for k in kept]
            T, dT = blocking_error(np.array([temperature(v, 0.0) for v in vs]))
            dK = blocking_error(np.array([kurtosis(v, 0.0) for v in vs]))[1]
            radii, fit = d2_radii(float(n), n)
            C = correlation_integral([sim.records.snap_x[k] for k in kept], float(n), radii)
            d2, d2_err = correlation_dimension(radii, C, fit)
            rows.append({"N": n, "dt_bath": dt, "bath_substeps": substeps,
                         "default": substeps == p.bath_substeps,
                         "collisions_per_s": statistics.median(c for c, _ in rates),
                         "simulated_time_per_s": statistics.median(s_ for _, s_ in rates),
                         "simulated_time_per_s_all": [s_ for _, s_ in rates],
                         "T": T, "T_err": dT, "K": pooled_kurtosis(vs, 0.0), "K_err": dK,
                         "d2": d2, "d2_err": d2_err, "t": len(rates) * segment, **counted})
    return rows


#: the commit whose ring MD speed the current code must keep (issue: defaults that pay), and the
#: case it was measured on: the global bath step, whose events are the same at both commits
RING_BASELINE_COMMIT = "e0502b1"
RING_BASELINE_ARGS = ("ring", "--n", "2000", "--length", "2000", "--r", "0.6", "--tau", "100",
                      "--dt-bath", "0.1", "--t-end", "2000", "--seed", "3")


def _baseline_package(commit: str, into: str) -> str | None:
    """Extract ``particles/`` of ``commit`` from the project's git history into ``into``;
    returns why not (no git, no history, not a checkout), or None."""
    import io
    import subprocess
    import tarfile
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    try:
        tar = subprocess.run(["git", "-C", str(root), "archive", commit, "particles"],
                             capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError) as exc:
        return f"no git history with {commit} at {root} ({type(exc).__name__})"
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(into, filter="data")
    return None


def bench_ring_baseline(repeats: int = 8, commit: str = RING_BASELINE_COMMIT) -> dict:
    """The ring MD of ``commit`` (extracted from git) against the current code on
    :data:`RING_BASELINE_ARGS` (the current code with ``--bath-substeps 1``, the global step
    of the old code), as a user runs it: ``python -m particles ring ... --json`` in its own
    process, alternated ``repeats`` times after a pair that compiles. ``wall_s`` (the run loop,
    the records and checkpoints included) of each; the ratio current / baseline is the median
    of the ratios within each pair. The events must be the same: collisions, energy and
    kurtosis of both are returned."""
    import os
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as tmp:
        old = os.path.join(tmp, "baseline")
        why = _baseline_package(commit, old)
        if why is not None:
            return {"available": False, "reason": why, "commit": commit}
        # each run imports its own package: the baseline's tree, or the one beside this module
        trees = {"baseline": (old, []),
                 "current": (str(Path(__file__).resolve().parents[1]), ["--bath-substeps", "1"])}
        walls: dict[str, list[float]] = {k: [] for k in trees}
        events = {}
        for i in range(repeats + 1):
            for name, (path, extra) in trees.items():
                env = dict(os.environ, PYTHONPATH=path)
                out = subprocess.run(
                    [sys.executable, "-m", "particles", *RING_BASELINE_ARGS, *extra, "--json",
                     "--no-progress", "--out", os.path.join(tmp, f"{name}.h5")],
                    env=env, capture_output=True, text=True, cwd=tmp)
                if out.returncode != 0:
                    return {"available": False, "commit": commit,
                            "reason": f"{name} run failed: {out.stderr.strip()[-300:]}"}
                d = json.loads(out.stdout)
                events[name] = {k: d[k] for k in ("collisions", "energy", "kurtosis")}
                if i > 0:                       # the first pair compiles
                    walls[name].append(d["wall_s"])
    ratios = [c / b for c, b in zip(walls["current"], walls["baseline"], strict=True)]
    return {"available": True, "commit": commit, "args": list(RING_BASELINE_ARGS),
            "wall_s": {k: statistics.median(v) for k, v in walls.items()}, "wall_s_all": walls,
            "ratio": statistics.median(ratios), "events": events,
            "same_events": events["baseline"] == events["current"]}


def bench_dsmc(quick: bool) -> list[dict]:
    rows = []
    for mode in ("1d", "homogeneous"):
        for n in (2000, 20000):
            p = DSMCParameters(n=n, length=float(n), mode=mode)
            dur = (1200.0 if n == 2000 else 120.0) / (4 if quick else 1)
            rate, wall, rates = _median_rate(lambda s, p=p: DSMC(p, seed=s), dur, 3,
                                             "particle_steps")
            rows.append({"mode": mode, "N": n, "particle_steps_per_s": rate,
                         "particle_steps_per_s_all": rates, "wall_s": wall})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--bath", action="store_true", help="only the ring's bath-step profile")
    ap.add_argument("--default-step", action="store_true",
                    help="only the ring's default bath step against 0.02")
    ap.add_argument("--baseline", action="store_true",
                    help=f"only the ring MD against {RING_BASELINE_COMMIT}")
    a = ap.parse_args(argv)
    if a.baseline:
        res = {"machine": machine_info(), "ring_baseline": bench_ring_baseline()}
        b = res["ring_baseline"]
        print(f"CPU: {res['machine']['cpu']}")
        if not b["available"]:
            print(f"no baseline: {b['reason']}")
        else:
            print(f"ring MD, {' '.join(b['args'][1:])}: {b['commit']} "
                  f"{b['wall_s']['baseline']:.3f} s, current {b['wall_s']['current']:.3f} s "
                  f"(medians of "
                  f"{len(b['wall_s_all']['current'])}), ratio {b['ratio']:.3f}; events "
                  + ("the same" if b["same_events"] else f"DIFFER: {b['events']}"))
    elif a.default_step:
        res = {"machine": machine_info(), "bath_default": bench_bath_default(a.quick)}
        print(f"CPU: {res['machine']['cpu']}")
        print("| N | dt_bath | sub-steps | simulated time/s | collisions/s | resolved collision "
              "rate | all collisions | T | kurtosis | d2 |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in res["bath_default"]:
            print(f"| {r['N']} | {r['dt_bath']:g} | {r['bath_substeps']} | "
                  f"{r['simulated_time_per_s']:.4g} | "
                  f"{r['collisions_per_s']:.3g} | {r['collision_rate_resolved']:.4f} ± "
                  f"{r['collision_rate_resolved_err']:.4f} | "
                  f"{r['collision_rate_per_particle']:.4f} ± "
                  f"{r['collision_rate_per_particle_err']:.4f} | "
                  f"{r['T']:.4f} ± {r['T_err']:.4f} | {r['K']:.3f} ± {r['K_err']:.3f} | "
                  f"{r['d2']:.3f} ± {r['d2_err']:.3f} |")
    elif a.bath:
        res = {"machine": machine_info(), "bath_step": bench_bath_step(a.quick)}
        print(f"CPU: {res['machine']['cpu']}")
        print("| N | dt_bath | collisions/s | collisions/step | ns per particle-step | normals "
              "| tree rebuild | collisions | kick pass and rest |")
        print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in res["bath_step"]:
            print(f"| {r['N']} | {r['dt_bath']:g} | {r['collisions_per_s']:.3g} | "
                  f"{r['collisions_per_step']:.3g} | {r['ns_per_particle_step']:.1f} | "
                  f"{r['normals_ns']:.1f} | {r['tree_rebuild_ns']:.1f} | "
                  f"{r['collisions_ns']:.1f} | {r['kick_pass_and_rest_ns']:.1f} |")
    else:
        res = {"machine": machine_info(), "ring": bench_ring(a.quick),
               "dsmc": bench_dsmc(a.quick)}
        _print_rates(res)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


def _print_rates(res: dict) -> None:
    print(f"CPU: {res['machine']['cpu']}")
    print("| N | ring case | collisions/s | ns/collision |")
    print("|---:|---|---:|---:|")
    for r in res["ring"]:
        print(f"| {r['N']} | {r['case']} | {r['collisions_per_s']:.3g} | "
              f"{r['ns_per_collision']:.0f} |")
    print("\n| DSMC mode | N | particle steps/s |")
    print("|---|---:|---:|")
    for r in res["dsmc"]:
        print(f"| {r['mode']} | {r['N']} | {r['particle_steps_per_s']:.3g} |")


if __name__ == "__main__":
    raise SystemExit(main())
