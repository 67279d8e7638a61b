"""S(k, s) in free cooling: 1D DSMC on a ring against the linear noise approximation around the
homogeneous cooling state (kinetic.fluctuations.hcs).

    python -m validation.hcs_fluctuations [--r 0.7,0.9] [--runs 200] [--json FILE]

Both start from the homogeneous ideal gas of the HCS: positions uniform and independent,
velocities drawn independently from f_HCS (the kinetic cooling state, sampled by its cell
masses, uniform within a cell), so S(k, 0) = 1. DSMC runs with ``rescale`` (the velocities
dilated globally back to T after every step), so its time counts s = Lambda n sqrt(T) t, the
LNA's scaled time. Lambda = 0.01 puts 100 particles in a mean free path (the LNA's size
parameter), N = 20000 makes a ring of 200 mean free paths, and DSMC's window of partners (half-
width 2 / n) is 0.02 mean free paths, which the LNA takes as its window.

For each k band (three neighbouring modes of the ring, k = 2 pi m / L) the DSMC estimate is the
mean of |n_k|^2 / N over the runs and the band's modes, its error the standard error of that
mean (each sample is exponential: relative error 1 / sqrt(samples)); the LNA value is its mean
over the same modes. The rows at s = 0 check the sampling of the start (S = 1 exactly in the
mean); the same runs give every s, so the rows of one band are correlated in s. Rows are kept
while the LNA's S of every band stays below ``S_LINEAR``
(beyond it the fluctuations of the fastest growing band are no longer small against the mean,
and through mode coupling they feed every k: the nonlinear stage).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from kinetic.fluctuations.hcs import CoolingFluctuations
from kinetic.homogeneous.cooling import cooling_state, scaled_grid
from kinetic.linear.hcs import hcs_operator
from kinetic.params import Parameters
from particles.models import DSMC, DSMCParameters
from validation.machine import machine_info

LAMBDA = 0.01
N = 20000
#: DSMC's step in scaled time (ds = Lambda n sqrt(T) dt)
DS = 0.01
#: the LNA holds while S is well below the particles per mean free path (1 / Lambda = 100)
S_LINEAR = 5.0
#: the centre modes of the k bands per r (a band is m - 1, m, m + 1); on a ring of 200 mean
#: free paths mode m is k l = 0.0314 m
BANDS = {0.7: (3, 6, 14, 30), 0.9: (2, 4, 10, 30)}
TIMES = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0, 14.0)


def hcs_velocities(f: np.ndarray, c: np.ndarray, dc: float, n: int,
                   rng: np.random.Generator) -> np.ndarray:
    """n velocities from f_HCS (cell masses, uniform within a cell), in units where <c^2> of
    f is 1."""
    mass = f / f.sum()
    cells = rng.choice(c.size, size=n, p=mass)
    v = c[cells] + (rng.random(n) - 0.5) * dc
    m2 = float((f * (c * c + dc * dc / 12)).sum() / f.sum())
    return v / math.sqrt(m2)


def dsmc_structure(r: float, modes: np.ndarray, runs: int, seed0: int = 1,
                   times=TIMES, n: int = N, Lambda: float = LAMBDA,
                   ds: float = DS) -> np.ndarray:
    """|n_k|^2 / n at the scaled ``times`` for each run and ring mode: shape (runs,
    len(times), len(modes)). n particles on a ring of length n (unit density), DSMC step
    ds / Lambda, run j seeded by seed0 + j."""
    p = Parameters(r=r, tau=math.inf)
    hcs = cooling_state(p, scaled_grid(p, dc=0.05), error_estimate=False)
    c, dc = hcs.grid.v, hcs.grid.dv
    length = float(n)                         # unit density
    dt = ds / Lambda                          # T = 1
    params = DSMCParameters(n=n, length=length, r=r, tau=math.inf, T_F=1.0, Lambda=Lambda,
                            mode="1d", dt=dt, rescale=True)
    k = 2 * np.pi * np.asarray(modes) / length
    out = np.empty((runs, len(times), k.size))
    for run in range(runs):
        sim = DSMC(params, seed=seed0 + run)
        rng = np.random.default_rng([seed0 + run, 7])
        sim.x = rng.uniform(0.0, length, (n, 1))
        sim.v = hcs_velocities(hcs.f, c, dc, n, rng).reshape(n, 1)
        t_prev = 0.0
        for i, s in enumerate(times):
            t = s / Lambda
            if t > t_prev:
                sim.run(t, t - t_prev, progress=False)
                t_prev = t
            x = sim.x.reshape(-1)
            nk = np.exp(-1j * np.outer(k, x)).sum(axis=1)
            out[run, i] = np.abs(nk) ** 2 / n
    return out


def compare(r: float, runs: int) -> list[dict]:
    centres = BANDS[r]
    modes = np.array(sorted({m + d for m in centres for d in (-1, 0, 1)}))
    started = time.perf_counter()
    samples = dsmc_structure(r, modes, runs)
    dsmc_wall = time.perf_counter() - started
    p = Parameters(r=r, tau=math.inf)
    op = hcs_operator(p, scaled_grid(p, dc=0.1))
    lna = CoolingFluctuations(p, window=2.0 * LAMBDA, operator=op)
    L_mfp = N * LAMBDA
    predicted = {m: np.mean([lna.structure_factor(2 * np.pi * b / L_mfp, TIMES)
                             for b in (m - 1, m, m + 1)], axis=0) for m in centres}
    # the linear stage ends when the fastest growing band's S passes S_LINEAR: from then on
    # the grown long waves feed every k (mode coupling), stable ones included
    largest = np.max(np.array(list(predicted.values())), axis=0)
    rows = []
    for m in centres:
        band = [m - 1, m, m + 1]
        cols = [int(np.flatnonzero(modes == b)[0]) for b in band]
        S_lna = predicted[m]
        for i, s in enumerate(TIMES):
            if largest[i] > S_LINEAR:
                continue
            vals = samples[:, i, cols].reshape(-1)
            mean = float(vals.mean())
            err = float(vals.std(ddof=1) / math.sqrt(vals.size))
            rows.append({"r": r, "mode": m, "k": 2 * np.pi * m / L_mfp, "s": s,
                         "lna": float(S_lna[i]), "dsmc": mean, "dsmc_err": err,
                         "z": (mean - float(S_lna[i])) / err, "samples": int(vals.size)})
    for row in rows:
        row["dsmc_wall_s"] = dsmc_wall
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--r", default="0.7,0.9")
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    rows = []
    for r in (float(x) for x in a.r.split(",")):
        rows += compare(r, a.runs)
    print("| r | m | k l | s | LNA | DSMC | z |\n|---|---|---|---|---|---|---|")
    for x in rows:
        print(f"| {x['r']:g} | {x['mode']} | {x['k']:.3f} | {x['s']:g} | {x['lna']:.4f} | "
              f"{x['dsmc']:.4f} ± {x['dsmc_err']:.4f} | {x['z']:+.2f} |")
    worst = max(abs(x["z"]) for x in rows)
    print(f"\n{len(rows)} rows; largest |z| = {worst:.2f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": rows, "runs": a.runs, "N": N, "Lambda": LAMBDA, "ds": DS,
                       "machine": machine_info()}, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
