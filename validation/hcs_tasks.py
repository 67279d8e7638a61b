"""Runs of the report group ``hcs_instability`` (validation/cases/hcs.toml), and the cooling
state's extrapolation rows of ``kinetic_cooling`` (validation/cases/cooling.toml): each takes a spec
(a dict of numbers) and returns a dict of numbers and lists, as the tasks of
:mod:`validation.tasks`, where they are registered.

Units: lengths in mean free paths l = 1 / (Lambda n), times in the scaled time
s = int Lambda n v0 dt with v0^2 = T (collisions per particle in a molecularly chaotic gas).
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np


def _params(spec: dict):
    from kinetic.params import Parameters

    return Parameters(r=spec["r"], tau=math.inf, kernel=spec.get("kernel", "hard-rods"))


def hcs_k0(spec: dict) -> dict:
    """The density, momentum and temperature eigenvalues of L_0 on the default grid and on
    the grid of twice the spacing, with the exact values (kinetic.linear.hcs)."""
    from kinetic.grid import VelocityGrid
    from kinetic.linear.hcs import exact_k0_eigenvalues, hcs_operator, k0_eigenvalues

    p = _params(spec)
    op = hcs_operator(p)
    g = op.grid
    coarse = hcs_operator(p, VelocityGrid(g.nv // 2 + g.nv // 2 % 2, g.vmax))
    return {"zeta": op.zeta, "nv": g.nv, "dc": g.dv, "cmax": g.vmax,
            "values": k0_eigenvalues(op), "coarse_values": k0_eigenvalues(coarse),
            "coarse_zeta": coarse.zeta, "exact": exact_k0_eigenvalues(p.kernel, op.zeta)}


def hcs_critical(spec: dict) -> dict:
    """k_c(r) with its grid error and the Navier-Stokes-order estimate."""
    from kinetic.linear.hcs import critical_wavenumber

    return critical_wavenumber(_params(spec)).summary()


def hcs_dispersion(spec: dict) -> dict:
    """The real parts of the top branches of L_k at the wavenumbers ``k``."""
    from kinetic.linear.hcs import hcs_operator

    op = hcs_operator(_params(spec))
    rates = [np.sort(op.eigenvalues(float(k)).real)[::-1][:spec["branches"]].tolist()
             for k in spec["k"]]
    return {"k": list(spec["k"]), "growth_rates": rates, "zeta": op.zeta}


def _coarsened(field: np.ndarray, cells: int) -> np.ndarray:
    """Rows of ``field`` averaged onto ``cells`` cells (for the x-s maps)."""
    field = np.asarray(field, dtype=float)
    nx = field.shape[1]
    if nx <= cells:
        return field
    return field.reshape(field.shape[0], cells, nx // cells).mean(axis=2)


def hcs_growth(spec: dict) -> dict:
    """The phase-space ring (validation.hcs_growth.run): growth fits, T over Haff's law at
    haff_s, and n(x, s) on at most 256 cells."""
    from .hcs_growth import run

    res = run(spec["length"], spec["nx"], spec["s_end"], r=spec["r"], dc=spec["dc"],
              rtol=spec["rtol"], amplitude=spec["amplitude"], seed=spec.get("seed", 1),
              modes=tuple(spec["modes"]), settle=spec["settle"], progress=False)
    rec = res.pop("records")
    s = np.asarray(rec["s"])
    i = int(np.argmin(np.abs(s - spec["haff_s"])))
    res["haff_check"] = {"s": float(s[i]),
                         "T_over_haff": rec["temperature"][i] / rec["haff"][i]}
    res["map"] = {"s": rec["s"], "x": _coarsened(np.asarray([rec["x"]]), 256)[0].tolist(),
                  "density": _coarsened(np.asarray(rec["density"]), 256).tolist()}
    res.pop("machine", None)
    return res


def hcs_clusters(spec: dict) -> dict:
    """`kinetic run` of a free-cooling ring into the nonlinear stage (its records, warnings
    and stop), from a configuration written to a temporary directory."""
    import kinetic
    from kinetic.homogeneous.cooling import scaled_grid
    from kinetic.io.config import parse_config
    from kinetic.spatial.cooling_run import run_phase_cooling

    band = math.ceil(1.25 * spec["k_c"] * spec["length"] / (2 * math.pi))
    nv = scaled_grid(_params(spec), dc=spec["dc"]).nv
    a = spec["amplitude"]
    text = f"""[physics]
r = {spec['r']!r}
tau = "inf"
[grid]
nx = {spec['nx']}
length = {spec['length']!r}
nv = {nv}
[initial]
perturbation = {{random = {a!r}, flow = {a!r}, band = {band}, seed = 1}}
[run]
s_end = {spec['s_end']!r}
rtol = {spec['rtol']!r}
[output]
interval = 1.0
"""
    with tempfile.TemporaryDirectory() as tmp:
        cfg_path = Path(tmp) / "clusters.toml"
        cfg_path.write_text(text)
        cfg = parse_config(cfg_path)
        out = Path(tmp) / "clusters.h5"
        summary = run_phase_cooling(cfg, out, resume=False, progress=False)
        run = kinetic.load(out)
        series = {k: np.asarray(v) for k, v in run.series.items()}
    keep = ("s", "t", "temperature", "haff_temperature", "thermal_temperature",
            "max_density", "thermal_width_cells", "cluster_width_cells")
    out = {k: series[k].tolist() for k in keep}
    out["map"] = {"s": series["s"].tolist(),
                  "x": _coarsened(np.asarray([run.x]), 256)[0].tolist(),
                  "density": _coarsened(series["density"], 256).tolist()}
    out["warnings"] = summary["warnings"]
    out["stopped"] = summary.get("stopped")
    out["summary"] = {k: v for k, v in summary.items()
                      if isinstance(v, (int, float, str)) and k != "output"}
    return out


def hcs_dsmc(spec: dict) -> dict:
    """Sums over ``runs`` DSMC runs (seeds seed0, seed0 + 1, ...) of |n_k|^2 / N and its
    square at each time and ring mode (validation.hcs_fluctuations.dsmc_structure)."""
    from .hcs_fluctuations import dsmc_structure

    modes = np.asarray(spec["modes"])
    samples = dsmc_structure(spec["r"], modes, spec["runs"], seed0=spec["seed0"],
                             times=spec["times"], n=spec["n"], Lambda=spec["Lambda"],
                             ds=spec["ds"])
    return {"modes": modes.tolist(), "times": list(spec["times"]), "runs": spec["runs"],
            "sum": samples.sum(axis=0).tolist(), "sum_sq": (samples ** 2).sum(axis=0).tolist()}


def hcs_lna(spec: dict) -> dict:
    """S(k, s) of the LNA (kinetic.fluctuations.hcs) at k = 2 pi m / length for each ring
    mode m, with the collision window ``window`` (mean free paths), on the c grid of dc."""
    from kinetic.fluctuations.hcs import CoolingFluctuations
    from kinetic.homogeneous.cooling import scaled_grid
    from kinetic.linear.hcs import hcs_operator

    p = _params(spec)
    op = hcs_operator(p, scaled_grid(p, dc=spec["dc"]))
    lna = CoolingFluctuations(p, window=spec["window"], operator=op)
    S = [lna.structure_factor(2 * math.pi * m / spec["length"], spec["times"]).tolist()
         for m in spec["modes"]]
    return {"modes": list(spec["modes"]), "times": list(spec["times"]), "S": S,
            "zeta": op.zeta}


def hcs_md(spec: dict) -> dict:
    """Ring MD in free cooling (particles.free_cooling) from the HCS's ideal gas, advanced in
    steps of about ds in s: T at the requested times t, S(k) of the ring modes ``modes`` at
    every step, s(t), and (``map``) the box occupancies on 256 boxes. An inelastic collapse
    (the guard's collision count exceeded) ends the history; ``collapse`` says when."""
    from kinetic.homogeneous.cooling import cooling_state, scaled_grid
    from particles.models import CollapseError, RingMD, RingParameters

    from .hcs_fluctuations import hcs_velocities

    n, r = spec["n"], spec["r"]
    p_kin = _params(spec)
    hcs = cooling_state(p_kin, scaled_grid(p_kin, dc=0.05), error_estimate=False)
    params = RingParameters(n=n, length=float(n), r=r, tau=math.inf, T_F=1.0,
                            delta=spec["delta"], dt_bath=spec["step"])
    sim = RingMD(params, spec["seed"])
    rng = np.random.default_rng([spec["seed"], 11])
    sim.x = np.sort(rng.uniform(0.0, float(n), n))
    v = hcs_velocities(hcs.f, hcs.grid.v, hcs.grid.dv, n, rng)
    sim.v = v - v.mean()
    k = 2 * np.pi * np.asarray(spec["modes"]) / n
    targets = sorted(spec["t"])
    step = params.dt_bath

    def structure() -> list[float]:
        nk = np.exp(-1j * np.outer(k, sim.x)).sum(axis=1)
        return (np.abs(nk) ** 2 / n).tolist()

    def boxes() -> list[int]:
        return np.bincount((np.mod(sim.x, n) / n * 256).astype(np.int64).clip(0, 255),
                           minlength=256).tolist()

    T = float(np.mean(sim.v ** 2))
    s = 0.0
    hist = {"t": [0.0], "s": [0.0], "temperature": [T], "S": [structure()]}
    at_t = {}
    occupancy = [boxes()]
    collapse = None
    while sim.t < spec["t_end"] - 1e-9:
        dt = spec["ds"] / math.sqrt(T)            # unit density
        nxt = next((x for x in targets if x > sim.t + 1e-9), spec["t_end"])
        # whole steps, landing on the next requested time
        dt = max(step, round(min(dt, nxt - sim.t) / step) * step)
        try:
            sim.run(sim.t + dt, dt, progress=False)
        except CollapseError:
            # inelastic collapse despite the guard (|g| < delta elastic): the history ends
            # here (the MD's own fate at a fixed delta, not a failed run)
            collapse = {"t": sim.t, "s": s}
            break
        T_new = float(np.mean(sim.v ** 2))
        s += 0.5 * dt * (math.sqrt(T) + math.sqrt(T_new))
        T = T_new
        hist["t"].append(sim.t)
        hist["s"].append(s)
        hist["temperature"].append(T)
        hist["S"].append(structure())
        occupancy.append(boxes())
        for x in targets:
            if x not in at_t and abs(sim.t - x) < 0.5 * step:
                at_t[x] = T
    out = {"seed": spec["seed"], "modes": list(spec["modes"]), **hist,
           "temperature_at": [at_t.get(x) for x in targets], "t_targets": targets,
           "collapse": collapse, "collisions": int(sim.counters["collisions"]),
           "regularised_collisions": int(sim.counters["elastic_collisions"])}
    if spec.get("map"):
        out["map"] = {"s": hist["s"], "occupancy": occupancy}
    return out


def _extrapolated(st) -> dict:
    return {k: getattr(st, k) for k in ("kurtosis", "kurtosis_error", "cooling_rate",
                                        "cooling_rate_error", "kurtosis_grid", "converged")}


def hcs_extrapolation(spec: dict) -> dict:
    """The cooling state extrapolated in dc from ``nv`` cells (with its error), and the
    reference: the same three-grid fit of independent plain solves on ``reference_nv`` and its
    halvings (no grid shared with the extrapolation's), with its spread one rung coarser."""
    from kinetic import Parameters, VelocityGrid
    from kinetic.homogeneous.cooling import cooling_state, scaled_grid
    from kinetic.homogeneous.extrapolation import fit

    p = Parameters(r=spec["r"], tau=math.inf)
    vmax = scaled_grid(p).vmax
    ex = cooling_state(p, VelocityGrid(spec["nv"], vmax), extrapolate=True)
    nvs = [spec["reference_nv"] // 2 ** k for k in range(4)]
    plain = [cooling_state(p, VelocityGrid(nv, vmax), error_estimate=False) for nv in nvs]
    dv = np.array([s.grid.dv for s in plain])
    out = {"extrapolated": _extrapolated(ex), "reference_nv": nvs, "vmax": vmax,
           "warnings": ex.warnings + [w for s in plain for w in s.warnings]}
    for key in ("kurtosis", "cooling_rate"):
        x = np.array([getattr(s, key) for s in plain])
        fine, coarse = fit(dv[:3], x[:3]), fit(dv[1:], x[1:])
        out[f"reference_{key}"], out[f"reference_{key}_spread"] = fine, abs(fine - coarse)
        out[f"reference_{key}_plain"] = x.tolist()
    return out


def hcs_extrapolation_benchmark(spec: dict) -> dict:
    """Wall times, timed alone: ``repeats`` extrapolated cooling-state solves from ``nv`` cells
    per r (after a warm-up), and one solve of the present rule to the same relative target
    (``cooling_state(target=...)``: the default grid refined until its error estimate meets
    it), with what each reports; with ``order4_target``, also ``repeats`` solves on the
    order-4 grid to that target (``cooling_state(order=4, target=...)``)."""
    from kinetic import Parameters, VelocityGrid
    from kinetic.homogeneous.cooling import cooling_state, scaled_grid

    cooling_state(Parameters(r=0.5, tau=math.inf), VelocityGrid(spec["nv"], 20.0),
                  extrapolate=True)                                     # the compile
    if spec.get("order4_target"):
        cooling_state(Parameters(r=0.5, tau=math.inf), order=4)         # its kernels' too
    out = {}
    for r in spec["r"]:
        p = Parameters(r=r, tau=math.inf)
        grid = VelocityGrid(spec["nv"], scaled_grid(p).vmax)
        walls = []
        for _ in range(spec["repeats"]):
            t0 = time.perf_counter()
            ex = cooling_state(p, grid, extrapolate=True)
            walls.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        present = cooling_state(p, target=spec["target"], nv_max=spec["nv_max"])
        out[f"{r:g}"] = {"walls": walls, "median": float(np.median(walls)),
                         "extrapolated": _extrapolated(ex),
                         "present_wall_s": time.perf_counter() - t0,
                         "present": {**_extrapolated(present), "nv": present.grid.nv}}
        if spec.get("order4_target"):
            walls4 = []
            for _ in range(spec["repeats"]):
                t0 = time.perf_counter()
                st4 = cooling_state(p, target=spec["order4_target"], nv_max=spec["nv_max"],
                                    order=4)
                walls4.append(time.perf_counter() - t0)
            out[f"{r:g}"]["order4"] = {"walls": walls4, "median": float(np.median(walls4)),
                                       **_extrapolated(st4), "nv": st4.grid.nv,
                                       "negative_mass": st4.negative_mass}
    return out


KINDS = {"hcs_extrapolation": hcs_extrapolation,
         "hcs_extrapolation_benchmark": hcs_extrapolation_benchmark, "hcs_k0": hcs_k0,
         "hcs_critical": hcs_critical, "hcs_dispersion": hcs_dispersion,
         "hcs_growth": hcs_growth, "hcs_clusters": hcs_clusters, "hcs_dsmc": hcs_dsmc,
         "hcs_lna": hcs_lna, "hcs_md": hcs_md}
