"""The critical wavenumber of the homogeneous cooling state against r (hard rods), with its grid
error, the hydrodynamic (Navier-Stokes order) estimate from the same operator, and the exact
k -> 0 eigenvalues:

    python -m validation.hcs_critical [--r 0.1,0.3,...] [--json FILE] [--png FILE]

prints a markdown table; the figure shows k_c(r) and the dispersion relation at r = 0.7.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np

from kinetic.linear.hcs import (
    critical_wavenumber,
    exact_k0_eigenvalues,
    hcs_operator,
    k0_eigenvalues,
)
from kinetic.params import Parameters
from validation.machine import machine_info

DEFAULT_R = (0.1, 0.2, 0.3, 0.5, 0.7, 0.8, 0.9, 0.95)


def critical_row(r: float) -> dict:
    """k_c and the k = 0 checks at one r on the default scaled grid."""
    p = Parameters(r=r, tau=math.inf)
    t0 = time.perf_counter()
    op = hcs_operator(p)
    kc = critical_wavenumber(p, op=op)
    exact = exact_k0_eigenvalues(p.kernel, op.zeta)
    values = k0_eigenvalues(op)
    return {"r": r, **kc.summary(),
            "k0_deviation_over_zeta": {m: (values[m] - exact[m]) / op.zeta for m in exact},
            "wall_s": time.perf_counter() - t0}


def dispersion(r: float, ks: np.ndarray, branches: int = 4) -> dict:
    op = hcs_operator(Parameters(r=r, tau=math.inf))
    rates = [op.eigenvalues(float(k))[:branches].real.tolist() for k in ks]
    return {"r": r, "k": ks.tolist(), "growth_rates": rates, "zeta": op.zeta}


def plot(rows: list[dict], disp: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    r = [x["r"] for x in rows]
    a.errorbar(r, [x["critical_wavenumber"] for x in rows],
               yerr=[x["critical_wavenumber_error"] for x in rows], fmt="o-", ms=4,
               label="kinetic: largest growth rate = 0")
    a.plot(r, [x["hydrodynamic_critical_wavenumber"] for x in rows], "s--", ms=4,
           label="Navier-Stokes order (same operator)")
    a.set_xlabel("r")
    a.set_ylabel("k_c l")
    a.legend(frameon=False, fontsize=8)
    a.set_title("HCS of hard rods: modes with k < k_c grow", fontsize=9)
    k = np.asarray(disp["k"])
    rates = np.asarray(disp["growth_rates"])
    for j in range(rates.shape[1]):
        b.plot(k, rates[:, j], lw=1.2)
    b.axhline(0, color="k", lw=0.5)
    b.set_xlabel("k l")
    b.set_ylabel("Re lambda (per collision time)")
    b.set_title(f"dispersion at r = {disp['r']:g} (zeta* = {disp['zeta']:.4g})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--r", default=",".join(map(str, DEFAULT_R)))
    ap.add_argument("--json", default=None)
    ap.add_argument("--png", default="hcs_critical.png")
    a = ap.parse_args(argv)
    rows = []
    print("| r | zeta* | k_c l | error | k_c l (Navier-Stokes order) | density, momentum, "
          "temperature at k = 0: deviation / zeta* | s |")
    print("|---:|---:|---:|---:|---:|---|---:|")
    for r in (float(x) for x in a.r.split(",")):
        x = critical_row(r)
        rows.append(x)
        d = x["k0_deviation_over_zeta"]
        print(f"| {r:g} | {x['zeta']:.5g} | {x['critical_wavenumber']:.5g} | "
              f"{x['critical_wavenumber_error']:.2g} | "
              f"{x['hydrodynamic_critical_wavenumber']:.4g} | {d['density']:.1e}, "
              f"{d['momentum']:.1e}, {d['temperature']:.2e} | {x['wall_s']:.0f} |", flush=True)
    disp = dispersion(0.7, np.linspace(0.0, 1.0, 41))
    plot(rows, disp, a.png)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"machine": machine_info(), "rows": rows, "dispersion": disp}, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
