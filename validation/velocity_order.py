"""The observed order in the velocity spacing of the homogeneous products, and what Richardson
extrapolation from the error estimate's companion grid gains (the first measurement of the
velocity-order issue).

    python -m validation.velocity_order [--quick] [--out FILE.json]

For each case the same solve on a ladder of grids of one range, nv = N0 2^k (so dv halves at
each rung), gives a product X at each dv. Printed per product:

- the differences d_k = X(dv_k) - X(dv_k / 2) and the observed orders log2(d_k / d_k+1);
- the reference: X* of the fit X = X* + a dv^2 + b dv^3 through the three finest rungs, with
  its spread (the same fit one rung coarser) as its uncertainty;
- on the default grid: the true error |X - X*|, the present estimate |X - X(2 dv)| (the
  companion solve the error estimate already does: 3 times the Richardson estimate at order 2)
  and the true error of the Richardson value X + (X - X(2 dv)) / 3;
- the three-grid extrapolation X*(dv, 2 dv, 4 dv) from each window of three coarser rungs:
  its true error against the reference, its estimate (its difference from the window one rung
  coarser, which costs one more solve at half the cells) and the wall time of the four solves.

The range is the default grid's, so its truncation error is in every rung and in X* alike:
this measures the discretisation in dv only. The cases: the hard-rod cooling state at
r = 0.1, 0.5, 0.7, 0.9 (kurtosis, cooling rate, tail masses beyond 3 and 4 sigma) and the
driven steady state at the paper's r = 0.7, tau = 100 and at r = 0.2, tau = 100 (T, kurtosis,
tail masses). Nothing here is a verdict; the docs quote the output (docs/studies/velocity_order).
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time

import numpy as np

COOLING_R = (0.1, 0.5, 0.7, 0.9)
DRIVEN = ((0.7, 100.0), (0.2, 100.0))
N0 = 100


def _cooling(r: float, nv: int, vmax: float, order: int = 2) -> dict:
    from kinetic import Parameters, VelocityGrid
    from kinetic.homogeneous.cooling import cooling_state

    s = cooling_state(Parameters(r=r, tau=math.inf), VelocityGrid(nv, vmax, order),
                      error_estimate=False)
    if not s.converged:                      # a grid too coarse for the state: no value
        return dict.fromkeys(("kurtosis", "cooling_rate", "tail_mass_3", "tail_mass_4"),
                             math.nan)
    return {"kurtosis": s.kurtosis, "cooling_rate": s.cooling_rate,
            "tail_mass_3": s.tail_mass_3, "tail_mass_4": s.tail_mass_4}


def _driven(r: float, tau: float, nv: int, vmax: float, order: int = 2) -> dict:
    from kinetic import Parameters, VelocityGrid
    from kinetic.homogeneous.steady import steady_state
    from kinetic.moments import tail_masses

    s = steady_state(Parameters(r=r, tau=tau), VelocityGrid(nv, vmax, order),
                     error_estimate=False)
    t3, t4 = tail_masses(s.P, s.grid)
    return {"temperature": s.temperature, "kurtosis": s.kurtosis, "tail_mass_3": t3,
            "tail_mass_4": t4}


def _even(n: int) -> int:
    return n + n % 2


def fit_reference(dv: np.ndarray, x: np.ndarray) -> float:
    """X* of X = X* + a dv^2 + b dv^3 through three points (the package's fit,
    :func:`kinetic.homogeneous.extrapolation.fit`)."""
    from kinetic.homogeneous.extrapolation import fit

    return fit(dv, x)


def order4_ladder(solve4, rungs: int, products: dict) -> dict:
    """The order-4 grid on the same ladder (``solve4(nv)`` -> dict): per product the values, the
    observed orders, the true error of each rung against the order-2 reference X* (an
    independent discretisation), the estimate |X(dv) - X(2 dv)| and the wall time per rung."""
    ladder = [N0 * 2 ** k for k in range(rungs)]
    values, walls = [], []
    from kinetic.params import ParameterError

    keys = list(products)
    for nv in ladder:
        t0 = time.perf_counter()
        try:
            values.append(solve4(nv))
        except ParameterError:               # refused (negative mass): no value on this rung
            values.append(dict.fromkeys(keys, math.nan))
        walls.append(time.perf_counter() - t0)
    out = {"ladder_nv": ladder, "ladder_wall_s": walls, "products": {}}
    for key in keys:
        x = np.array([v[key] for v in values])
        d = np.diff(x)
        orders = [math.log2(abs(d[i] / d[i + 1])) if d[i + 1] != 0 else math.nan
                  for i in range(len(d) - 1)]
        ref = products[key]["reference"]
        out["products"][key] = {"ladder": x.tolist(), "observed_orders": orders,
                                "true_errors": np.abs(x - ref).tolist(),
                                "estimates": [math.nan] + np.abs(d).tolist()}
    return out


def study(name: str, solve, default_nv: int, rungs: int, solve4=None) -> dict:
    """The ladder, the default grid and its companion for one case (``solve(nv)`` -> dict);
    with ``solve4``, the order-4 grid on the same ladder (:func:`order4_ladder`)."""
    ladder = [N0 * 2 ** k for k in range(rungs)]
    values, walls = [], []
    for nv in ladder:
        t0 = time.perf_counter()
        values.append(solve(nv))
        walls.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    at_default = solve(default_nv)
    default_wall = time.perf_counter() - t0
    companion = solve(_even(default_nv // 2))
    dv = 1.0 / np.array(ladder, dtype=float)                # in units of the range
    out = {"case": name, "ladder_nv": ladder, "ladder_wall_s": walls, "default_nv": default_nv,
           "default_wall_s": default_wall, "products": {}}
    for key in values[0]:
        x = np.array([v[key] for v in values])
        d = np.diff(x)
        orders = [math.log2(abs(d[i] / d[i + 1])) if d[i + 1] != 0 else math.nan
                  for i in range(len(d) - 1)]
        fits = [fit_reference(dv[j:j + 3], x[j:j + 3]) for j in range(len(x) - 2)]
        ref, spread = fits[-1], abs(fits[-1] - fits[-2])
        # the three-grid extrapolation from each window of three coarser rungs: its true
        # error, and its estimate (the same extrapolation one rung coarser)
        windows = [{"nv": ladder[j:j + 3], "error": abs(fits[j] - ref),
                    "estimate": abs(fits[j] - fits[j - 1]) if j else math.nan,
                    "wall_s": sum(walls[max(j - 1, 0):j + 3])}
                   for j in range(len(fits) - 2)]
        xd, xc = at_default[key], companion[key]
        richardson = xd + (xd - xc) / 3.0
        out["products"][key] = {
            "ladder": x.tolist(), "differences": d.tolist(), "observed_orders": orders,
            "reference": ref, "reference_spread": spread, "default": xd,
            "true_error": abs(xd - ref), "estimate": abs(xd - xc),
            "richardson_error": abs(richardson - ref), "three_grid": windows}
    if solve4 is not None:
        out["order4"] = order4_ladder(solve4, rungs, out["products"])
    return out


def run(quick: bool = False) -> dict:
    from kinetic import Parameters, VelocityGrid
    from kinetic.homogeneous.cooling import scaled_grid

    rungs = 5 if quick else 6
    cases = []
    for r in COOLING_R[1:3] if quick else COOLING_R:
        g = scaled_grid(Parameters(r=r, tau=math.inf))
        cases.append(study(f"cooling state r = {r:g}",
                           lambda nv, r=r, vmax=g.vmax: _cooling(r, nv, vmax), g.nv, rungs,
                           lambda nv, r=r, vmax=g.vmax: _cooling(r, nv, vmax, 4)))
    for r, tau in DRIVEN[:1] if quick else DRIVEN:
        g = VelocityGrid.for_parameters(Parameters(r=r, tau=tau))
        cases.append(study(f"driven r = {r:g}, tau = {tau:g}",
                           lambda nv, r=r, tau=tau, vmax=g.vmax: _driven(r, tau, nv, vmax),
                           g.nv, rungs,
                           lambda nv, r=r, tau=tau, vmax=g.vmax: _driven(r, tau, nv, vmax, 4)))
    from kinetic import __version__
    return {"quick": quick, "version": __version__, "machine": platform.processor() or
            platform.machine(), "python": sys.version.split()[0], "cases": cases}


def markdown(result: dict) -> str:
    lines = ["| case | product | observed orders (dv halving) | default nv | true error | "
             "estimate | Richardson error | three-grid error (estimate), nv | reference "
             "spread |", "|---|---|---|---|---|---|---|---|---|"]
    for c in result["cases"]:
        for key, p in c["products"].items():
            orders = ", ".join(f"{o:.2f}" for o in p["observed_orders"])
            lines.append(f"| {c['case']} | {key} | {orders} | {c['default_nv']} | "
                         f"{p['true_error']:.2e} | {p['estimate']:.2e} | "
                         f"{p['richardson_error']:.2e} | "
                         + "; ".join(f"{w['error']:.1e} ({w['estimate']:.1e}), "
                                     f"{w['nv'][0]}-{w['nv'][-1]}" for w in p["three_grid"][1:])
                         + f" | {p['reference_spread']:.1e} |")
    lines += ["", "Order 4 on the same ladder (nv = " + ", ".join(
        str(n) for n in result["cases"][0]["order4"]["ladder_nv"]) + "), true errors against "
        "the order-2 reference:", "",
        "| case | product | observed orders | true error per rung | wall s per rung |",
        "|---|---|---|---|---|"]
    for c in result["cases"]:
        o = c["order4"]
        for key, p in o["products"].items():
            lines.append(f"| {c['case']} | {key} | "
                         + ", ".join(f"{x:.2f}" for x in p["observed_orders"]) + " | "
                         + ", ".join(f"{e:.1e}" for e in p["true_errors"]) + " | "
                         + ", ".join(f"{w:.2f}" for w in o["ladder_wall_s"]) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m validation.velocity_order",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="two cooling cases, four rungs")
    ap.add_argument("--out", default=None, help="write the result as JSON here")
    a = ap.parse_args(argv)
    result = run(a.quick)
    if a.out:
        with open(a.out, "w") as f:
            json.dump(result, f, indent=1)
    print(markdown(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
