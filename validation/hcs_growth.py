"""The clustering instability of the cooling state on a long ring, followed in phase space:
the growth of the unstable modes against the HCS's eigenvalues, then the clusters.

    python -m validation.hcs_growth [--length 2000] [--nx 2048] [--s-end 150] [--json FILE]
                                    [--png FILE] [--records FILE]

A ring of ``length`` mean free paths (r = 0.7, hard rods) starts from the HCS with a random
density and flow perturbation of rms 1e-9 / sqrt 3 in the ring's modes up to 1.25 k_c
(kinetic.spatial.cooling). In the linear stage the
amplitude of each Fourier mode m of n(x) grows as exp(lambda(k) s) once the other branches have
decayed; the fit over the window where the largest mode is still below 1e-3 of the mean density
gives the measured rate, compared with the top eigenvalue of L_k on the same c grid
(kinetic.linear.hcs). The run then goes on to ``s_end`` or until the c grid stops resolving the
coldest cluster, and the table gives T(t) over Haff's law, the densest cell and the widths in
cells.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from kinetic.homogeneous.cooling import scaled_grid
from kinetic.linear.hcs import critical_wavenumber, hcs_operator, largest_growth_rate
from kinetic.params import Parameters
from kinetic.spatial.cooling import (
    STOP_THERMAL_CELLS,
    WARN_CLUSTER_CELLS,
    WARN_THERMAL_CELLS,
    PhaseCoolingSolver,
    haff_temperature,
)
from validation.machine import machine_info

#: the modes whose growth is fitted (k = 2 pi m / L; at L = 2000, m = 10..60 is k = 0.031..0.19,
#: all below k_c = 0.278 at r = 0.7)
MODES = (10, 20, 30, 40, 50, 60)
#: the random perturbation is made of the ring's modes up to this multiple of k_c (r = 0.7:
#: k_c l = 0.278 on the dc = 0.05 grid, CRITICAL_K; computed at other r), long waves only
#: (kinetic.spatial.cooling.PhaseCoolingSolver.initial_state)
BAND_OVER_KC = 1.25
CRITICAL_K = 0.278
#: the fit window ends where the largest density mode reaches this fraction of the mean
LINEAR_LIMIT = 1e-3
#: and starts this long after s = 0 (the other branches decay at least at zeta/2 ~ 0.29)
SETTLE = 25.0


def run(length: float, nx: int, s_end: float, r: float = 0.7, dc: float = 0.1,
        rtol: float = 1e-3, amplitude: float = 1e-9, seed: int = 1,
        modes: tuple[int, ...] = MODES, settle: float = SETTLE,
        progress: bool = True) -> dict:
    """The ring's run and the growth fits of ``modes`` (module docstring)."""
    p = Parameters(r=r, tau=math.inf)
    grid = scaled_grid(p, dc=dc)
    sol = PhaseCoolingSolver(p, length, nx, grid, rtol=rtol)
    k_c = CRITICAL_K if r == 0.7 else critical_wavenumber(p, grid, error_estimate=False).k_c
    band = math.ceil(BAND_OVER_KC * k_c * length / (2 * math.pi))
    st = sol.initial_state(random=amplitude, flow=amplitude, seed=seed, band=min(band, nx // 2))
    hcs = sol.cooling_state()
    records = [sol.record(st)]
    t0 = time.perf_counter()
    stop = ""
    while st.s < s_end - 1e-9:
        sol.advance(st, 1.0)
        st.s = round(st.s)
        rec = sol.record(st)
        records.append(rec)
        if progress:
            print(f"s = {st.s:g}: max n {rec['max_density']:.4g}, thermal width "
                  f"{rec['thermal_width_cells']:.3g} cells, {time.perf_counter() - t0:.0f} s",
                  file=sys.stderr, flush=True)
        if rec["thermal_width_cells"] < STOP_THERMAL_CELLS:
            stop = f"the coldest cell's thermal width fell below {STOP_THERMAL_CELLS} cells"
            break
    wall = time.perf_counter() - t0
    s = np.array([x["s"] for x in records])
    n = np.array([x["density"] for x in records])
    spectrum = np.abs(np.fft.rfft(n - n.mean(axis=1, keepdims=True), axis=1)) * 2 / nx
    largest = spectrum.max(axis=1)
    linear_end = float(s[np.argmax(largest > LINEAR_LIMIT)]) if np.any(
        largest > LINEAR_LIMIT) else float(s[-1])
    window = (s >= settle) & (s <= linear_end)
    op = hcs_operator(p, grid)
    rows = []
    for m in modes:
        k = 2 * math.pi * m / length
        lam = largest_growth_rate(op, k)
        rate = float(np.polyfit(s[window], np.log(spectrum[window, m]), 1)[0]) \
            if window.sum() >= 3 else math.nan
        rows.append({"mode": m, "k": k, "eigenvalue": lam, "measured": rate,
                     "relative_error": rate / lam - 1.0})
    T = np.array([x["temperature"] for x in records])
    t = np.array([x["t"] for x in records])
    haff = haff_temperature(T[0], hcs.cooling_rate, p, t)
    stages = []
    for rec, th in zip(records, haff, strict=True):
        if rec["s"] % 10 == 0 or rec is records[-1]:
            stages.append({"s": rec["s"], "t": rec["t"], "T_over_haff": rec["temperature"] / th,
                           "thermal_over_T": rec["thermal_temperature"] / rec["temperature"],
                           "max_density": rec["max_density"],
                           "thermal_width_cells": rec["thermal_width_cells"],
                           "cluster_width_cells": rec["cluster_width_cells"]})
    warn_thermal = next((x["s"] for x in records
                         if x["thermal_width_cells"] < WARN_THERMAL_CELLS), None)
    warn_cluster = next((x["s"] for x in records
                         if x["cluster_width_cells"] < WARN_CLUSTER_CELLS and x["s"] > 0), None)
    return {"r": r, "length": length, "nx": nx, "nv": grid.nv, "dc": grid.dv,
            "cmax": grid.vmax, "rtol": rtol, "amplitude": amplitude, "seed": seed,
            "zeta": op.zeta, "hcs_cooling_rate": hcs.cooling_rate,
            "fit_window": [settle, linear_end], "growth": rows, "stages": stages,
            "thermal_width_warning_at_s": warn_thermal,
            "cluster_width_warning_at_s": warn_cluster, "stopped": stop or None,
            "s_reached": float(s[-1]), "split_steps": st.splitting.get("split_steps"),
            "local_substeps": st.counts["local_substeps"],
            "momentum_removed": st.counts["momentum_removed"], "wall_s": wall,
            "machine": machine_info(),
            "records": {"s": s.tolist(), "x": sol.x.tolist(), "density": n.tolist(),
                        "t": t.tolist(), "temperature": T.tolist(), "haff": haff.tolist()}}


def plot(res: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rec = res["records"]
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(14, 4))
    n = np.array(rec["density"])
    im = a.pcolormesh(rec["x"], rec["s"], n, shading="nearest", cmap="viridis",
                      vmax=np.quantile(n, 0.999))
    fig.colorbar(im, ax=a, label="n(x, s) / n")
    a.set_xlabel("x (mean free paths)")
    a.set_ylabel("s")
    a.set_title(f"free cooling, r = {res['r']:g}: density")
    g = res["growth"]
    b.plot([x["k"] for x in g], [x["eigenvalue"] for x in g], "k-", label="top eigenvalue")
    b.plot([x["k"] for x in g], [x["measured"] for x in g], "o", label="phase-space run")
    b.set_xlabel("k l")
    b.set_ylabel("growth rate (per unit s)")
    b.legend()
    t = np.array(rec["t"])
    keep = t > 0
    c.loglog(t[keep], np.array(rec["temperature"])[keep], label="T(t)")
    c.loglog(t[keep], np.array(rec["haff"])[keep], "--", label="Haff's law")
    c.set_xlabel("t")
    c.set_ylabel("T")
    c.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--length", type=float, default=2000.0)
    ap.add_argument("--nx", type=int, default=2048)
    ap.add_argument("--s-end", type=float, default=150.0)
    ap.add_argument("--dc", type=float, default=0.1)
    ap.add_argument("--rtol", type=float, default=1e-3)
    ap.add_argument("--amplitude", type=float, default=1e-9)
    ap.add_argument("--json", default=None)
    ap.add_argument("--png", default=None)
    a = ap.parse_args(argv)
    res = run(a.length, a.nx, a.s_end, dc=a.dc, rtol=a.rtol, amplitude=a.amplitude)
    print("| mode | k l | eigenvalue | measured | relative error |\n|---|---|---|---|---|")
    for x in res["growth"]:
        print(f"| {x['mode']} | {x['k']:.4f} | {x['eigenvalue']:.5f} | {x['measured']:.5f} | "
              f"{x['relative_error']:+.2e} |")
    print(f"\nfit window s = {res['fit_window']}; reached s = {res['s_reached']:g} "
          f"({res['stopped'] or 'to s_end'}) in {res['wall_s']:.0f} s")
    print("\n| s | t | T / Haff | thermal / T | max n | thermal width (cells) | cluster width "
          "(cells) |\n|---|---|---|---|---|---|---|")
    for x in res["stages"]:
        print(f"| {x['s']:g} | {x['t']:.4g} | {x['T_over_haff']:.4f} | "
              f"{x['thermal_over_T']:.4f} | {x['max_density']:.3g} | "
              f"{x['thermal_width_cells']:.3g} | {x['cluster_width_cells']:g} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f)
    if a.png:
        plot(res, a.png)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
