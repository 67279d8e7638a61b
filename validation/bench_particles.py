"""Benchmarks of the particle codes (not a test: machines are noisy).

    python -m validation.bench_particles [--quick] [--json FILE]

Ring MD: collisions per second for N = 200, 2000, 20000
- at the paper's parameters (tau = 100, r = 0.7, n = 1, bath step 0.02), where the O(N) bath
  step every dt_bath (about 2 collisions per step) sets the cost;
- for the event engine alone: no bath, elastic (r = 1), n = 10 from T = 1, a stationary state
  with the same collision rate per particle at every N, so the per-collision cost of the
  tournament tree (O(log N)) is compared like with like.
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

from particles.models import DSMC, DSMCParameters, RingMD, RingParameters
from validation.machine import machine_info


def _median_rate(make, duration: float, repeats: int, counter: str) -> tuple[float, float]:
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
    return statistics.median(rates), statistics.median(walls)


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
            rate, wall = _median_rate(lambda s, p=p: RingMD(p, seed=s), dur, 3, "collisions")
            rows.append({"N": n, "case": label, "collisions_per_s": rate,
                         "ns_per_collision": 1e9 / rate, "wall_s": wall})
    return rows


def bench_dsmc(quick: bool) -> list[dict]:
    rows = []
    for mode in ("1d", "homogeneous"):
        for n in (2000, 20000):
            p = DSMCParameters(n=n, length=float(n), mode=mode)
            dur = (1200.0 if n == 2000 else 120.0) / (4 if quick else 1)
            rate, wall = _median_rate(lambda s, p=p: DSMC(p, seed=s), dur, 3, "particle_steps")
            rows.append({"mode": mode, "N": n, "particle_steps_per_s": rate, "wall_s": wall})
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    res = {"machine": machine_info(), "ring": bench_ring(a.quick), "dsmc": bench_dsmc(a.quick)}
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
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
