"""Baseline loops for the performance rows: the same machine, the same run, plain code.

    python -m validation.bench_baseline

The report judges the code's speed as a ratio to these loops measured in the same run, so a
slower machine (or a slow phase of a shared one) does not read as a slower code:

* ``stream``: c += a * b over three arrays of 4096 doubles (cache resident, vectorised): the
  throughput of a loop that streams arrays and does one multiply-add per element, like the
  collision kernel's gathers and scatters and the DSMC's particle passes;
* ``chain``: x = x a + b, each step waiting for the last (latency bound, one dependent
  multiply-add per step), like the event engine's tree climbs.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False)
def stream(a, b, c, repeats):
    for _ in range(repeats):
        for i in range(a.shape[0]):
            c[i] += a[i] * b[i]


@njit(cache=True, fastmath=False)
def chain(x, a, b, steps):
    for _ in range(steps):
        x = x * a + b
    return x


def bench_baseline(quick: bool = True) -> dict:
    """Median rates (element updates/s, dependent steps/s) over repeats of about 0.1 s."""
    n = 4096
    a, b = np.full(n, 0.999), np.full(n, 1e-3)
    c = np.zeros(n)
    stream(a, b, c, 1)
    chain(1.0, 0.999, 1e-3, 10)
    repeats = 3 if quick else 7
    reps = 2000
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        stream(a, b, c, reps)
        rates.append(n * reps / (time.perf_counter() - t0))
    steps = 10 ** 7
    chain_rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        chain(1.0, 0.999, 1e-3, steps)
        chain_rates.append(steps / (time.perf_counter() - t0))
    return {"stream_updates_per_s": statistics.median(rates),
            "chain_steps_per_s": statistics.median(chain_rates)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true")
    a = ap.parse_args(argv)
    print(json.dumps(bench_baseline(a.quick)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
