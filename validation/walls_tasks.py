"""Runs of the report group ``walls`` (validation/cases/walls.toml): the kinetic solver between
walls (steady states with their grid companions, the exact elastic cases, conservation), and
the particle codes with the same walls (1D DSMC, the walls MD). Each takes a spec (a dict of
numbers) and returns a dict of numbers and lists; they are registered in
:mod:`validation.tasks`.

Units: the walls' temperatures set the velocity scale; a gas of N particles on L at density n
with Lambda n = 1 is L = N mean free paths thick (the optical depth Lambda n L).
"""

from __future__ import annotations

import math
import time

import numpy as np


def _boundary(spec: dict):
    from kinetic.spatial.boundary import Boundary

    return Boundary(**spec["boundary"])


def _bins(P: np.ndarray, v: np.ndarray, dv: float, bins: int) -> dict[str, list]:
    """n, u, T (pooled: the moments of every particle in the bin) and the heat flux q of
    ``bins`` equal bins of the x cells (nx a multiple of bins)."""
    nx = P.shape[0]
    k = nx // bins
    m = [(P @ v ** p).reshape(bins, k).sum(axis=1) * dv for p in range(4)]
    n = m[0] / k
    u = m[1] / m[0]
    T = m[2] / m[0] - u * u
    q = 0.5 * (m[3] - 3 * u * m[2] + 2 * u * u * m[1]) / k
    return {"n": n.tolist(), "u": u.tolist(), "T": T.tolist(), "q": q.tolist()}


def _steady_walls(spec: dict, nx: int, nv: int) -> dict:
    """One steady state between walls on (nx, nv) to ``steady_tol``: solved directly
    (``method`` "newton", the default) or stepped (``"stepping"``)."""
    import pde

    from kinetic import Parameters, VelocityGrid
    from kinetic.spatial.newton import solve_steady_newton
    from kinetic.spatial.phase_space import (
        MomentsTracker,
        homogeneous_initial_state,
        phase_space_grid,
    )
    from kinetic.spatial.steady import solve_steady

    b = _boundary(spec)
    tau = spec.get("tau", math.inf)
    p = Parameters(r=spec["r"], tau=tau, T_F=spec.get("T_F", 1.0), density=1.0,
                   Lambda=spec.get("Lambda_n", 1.0))
    vg = VelocityGrid(nv, spec["vmax"])
    grid = phase_space_grid(spec["length"], nx, vg, b)
    T0 = spec.get("T0", float(np.mean(b.temperatures())) if b.temperatures() else p.T_F)
    state = homogeneous_initial_state(p, grid, temperature=T0)
    m0 = float(state.data.sum())
    started = time.perf_counter()
    if spec.get("method", "newton") == "newton":
        out, info = solve_steady_newton(p, state, b, tol=spec["steady_tol"],
                                        max_iter=spec.get("max_iter", 400))
        info.pop("history")
    else:
        out, info = solve_steady(p, state, t_max=spec["t_max"], tol=spec["steady_tol"],
                                 interval=spec["interval"], boundary=b,
                                 rtol=spec.get("rtol", 1e-3))
        for key in ("density_profile", "temperature_profile"):
            (info["step_error"] or {}).pop(key, None)
    wall = time.perf_counter() - started
    final = MomentsTracker(p, boundary=b)
    final.handle(pde.ScalarField(grid, out.data), 0.0)
    s = final.series()
    res = final.resolution[-1]
    x = grid.axes_coords[0]
    dv = vg.dv
    peak_bad = np.flatnonzero(res["peak_cells"] < 3.0)
    return {"nx": nx, "nv": nv, "vmax": spec["vmax"], "steady": info, "wall_s": wall,
            "mass_change": float(out.data.sum() / m0 - 1.0),
            "energy": float(s["energy"][0]), "dissipation": float(s["dissipation"][0]),
            "wall_heat_left": float(s["wall_heat_left"][0]),
            "wall_heat_right": float(s["wall_heat_right"][0]),
            "energy_balance_residual": float(s["energy_balance_residual"][0]),
            "thermal_width_cells": res["thermal_width_cells"],
            "peak_width_cells": res["peak_width_cells"], "max_density": res["max_density"],
            "unresolved_x": [float(x[peak_bad[0]]), float(x[peak_bad[-1]])]
            if peak_bad.size else None,
            "bins": _bins(out.data, vg.v, dv, spec["bins"]),
            "x": x.tolist(), "density": s["density"][0].tolist(),
            "temperature": s["temperature"][0].tolist(),
            "P_wall": [out.data[0].tolist(), out.data[-1].tolist()], "v": vg.v.tolist()}


def kinetic_walls(spec: dict) -> dict:
    """The steady state between walls on (nx, nv) and (``companions``, the default) on its
    grid-error companions (nx, nv/2) and (nx/2, nv/2) (kinetic.spatial.errors' convention:
    the x error from the pair at nv/2, the v error from nv against nv/2)."""
    nx, nv = spec["nx"], spec["nv"]
    out = {"run": _steady_walls(spec, nx, nv)}
    if spec.get("companions", True):
        out.update(fine_v=_steady_walls(spec, nx, nv // 2),
                   coarse=_steady_walls(spec, nx // 2, nv // 2))
    return out


def kinetic_walls_exact(spec: dict) -> dict:
    """The exact checks: the elastic gas (r = 1) between thermal walls at T_L, T_R (the
    collisionless state: n uniform, T = sqrt(T_L T_R), the heat flux uniform and known) on nv
    and nv/2; with one specular and one thermal wall (the wall's Maxwellian, cell by cell);
    with the bath between specular walls (the bath's uniform state); the mass with every pair
    of walls and both transports at r < 1; the step the shift transport takes with walls."""
    import pde

    from kinetic import Parameters, VelocityGrid
    from kinetic.spatial.boundary import Boundary
    from kinetic.spatial.phase_space import (
        FokkerPlanckBoltzmannPDE,
        MomentsTracker,
        StrangSplittingSolver,
        homogeneous_initial_state,
        phase_space_grid,
        solve,
    )

    T_L, T_R = spec["T_L"], spec["T_R"]
    out: dict = {"two_thermal": []}
    elastic = Parameters(r=1.0, tau=math.inf)
    b = Boundary("thermal", "thermal", T_L, T_R)
    for nv in (spec["nv"] // 2, spec["nv"]):
        vg = VelocityGrid(nv, spec["vmax"])
        grid = phase_space_grid(spec["length"], spec["nx"], vg, b)
        tr = MomentsTracker(elastic, interrupts=spec["t_end"], boundary=b)
        solve(elastic, homogeneous_initial_state(elastic, grid, temperature=math.sqrt(T_L * T_R)),
              spec["t_end"], trackers=[tr], transport="shift", boundary=b, rtol=1e-3)
        s = tr.series()
        out["two_thermal"].append({"nv": nv, "n": s["density"][-1].tolist(),
                                   "T": s["temperature"][-1].tolist(),
                                   "q": s["heat_flux"][-1].tolist()})
    rng = np.random.default_rng(1)

    def lumpy(grid):
        x, v = grid.axes_coords
        prof = 1.0 + 0.5 * rng.uniform(-1, 1, x.size)
        P = prof[:, None] * np.exp(-0.5 * (v[None, :] - 0.5) ** 2)
        return pde.ScalarField(grid, P / (P.sum() * grid.discretization[1]) * x.size)

    one = Boundary("specular", "thermal", None, T_R)
    vg = VelocityGrid(spec["nv"] // 2, spec["vmax"])
    grid = phase_space_grid(spec["length"], spec["nx"], vg, one)
    P = solve(elastic, lumpy(grid), spec["t_end"], transport="shift", boundary=one,
              rtol=1e-3).data
    n = P.sum(axis=1) * vg.dv
    gauss = np.exp(-0.5 * vg.v ** 2 / T_R)
    expected = n.mean() * gauss / (gauss.sum() * vg.dv)
    out["one_thermal"] = {"max_dev": float(np.max(np.abs(P - expected[None, :])) /
                                           expected.max()), "T_w": T_R}
    bath = Parameters(r=1.0, tau=spec["tau_bath"])
    spec2 = Boundary("specular", "specular")
    vg = VelocityGrid(spec["nv"] // 2, math.sqrt(2 * 14 * math.log(10)))
    grid = phase_space_grid(spec["bath_length"], spec["nx"], vg, spec2)
    P = solve(bath, lumpy(grid), 120 * spec["tau_bath"], transport="shift", boundary=spec2,
              rtol=1e-3).data
    ref = homogeneous_initial_state(bath, grid).data[0]
    ref = ref * (P.sum() / P.shape[0]) / ref.sum()
    out["bath_specular"] = {"max_dev": float(np.max(np.abs(P - ref[None, :])) / ref.max())}
    # mass: every pair of walls, both transports, collisions and bath
    pairs = [Boundary("specular", "specular"), Boundary("specular", "thermal", None, T_L),
             Boundary("thermal", "specular", T_R, None), Boundary("thermal", "thermal", T_L, T_R)]
    worst = 0.0
    lossy = Parameters(r=0.7, tau=2.0)
    vg = VelocityGrid(32, spec["vmax"])
    for wall in pairs:
        grid = phase_space_grid(spec["length"], 16, vg, wall)
        for transport in ("explicit", "shift"):
            st = lumpy(grid)
            m0 = st.data.sum()
            P = solve(lossy, st, 2.0, transport=transport, boundary=wall, rtol=1e-3).data
            worst = max(worst, abs(P.sum() / m0 - 1.0))
            if P.min() < 0:
                worst = math.inf
    out["mass_worst"] = worst
    # the step: r = 1 between thermal walls, one split step per record of 40 CFL steps
    vg = VelocityGrid(32, spec["vmax"])
    grid = phase_space_grid(spec["length"], 16, vg, b)
    h = 40 * grid.discretization[0] / vg.vmax
    solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(elastic, boundary=b),
                                   transport="shift")
    pde.Controller(solver, t_range=10 * h, tracker=[MomentsTracker(
        elastic, interrupts=h, boundary=b)]).run(
        homogeneous_initial_state(elastic, grid, temperature=T_L), dt=h)
    out["cfl_taken"] = 10 * h / max(solver.info["steps"], 1) * vg.vmax / grid.discretization[0]
    return out


def dsmc_walls(spec: dict) -> dict:
    """1D DSMC between walls (Boltzmann-Grad: Lambda = Lambda_n L / N): E, W, the walls' heat
    and the profiles in bins, with blocking errors."""
    from particles.analysis import summarize
    from particles.models import DSMC, DSMCParameters
    from particles.observables import segment_profiles

    b = spec["boundary"]
    L, N = spec["length"], spec["n"]
    p = DSMCParameters(n=N, length=L, r=spec["r"], tau=spec.get("tau", math.inf),
                       T_F=spec.get("T0", 1.0), Lambda=spec.get("Lambda_n", 1.0) * L / N,
                       mode="1d", left=b["left"], right=b["right"],
                       left_temperature=b.get("left_temperature"),
                       right_temperature=b.get("right_temperature"), dt=spec["dt"], l=spec["l"])
    sim = DSMC(p, seed=spec["seed"])
    sim.run(spec["t_end"], spec.get("sample", 1.0), snapshot_interval=spec.get("snapshot", 1.0),
            progress=False)
    return _particle_result(sim, spec, summarize, segment_profiles)


def walls_md(spec: dict) -> dict:
    """The walls MD (elastic or thermal wall at 0, thermal at L): E, W, the walls' heat and the
    profiles, with blocking errors."""
    from particles.analysis import summarize
    from particles.models import WallsMD, WallsParameters
    from particles.observables import segment_profiles

    b = spec["boundary"]
    p = WallsParameters(n=spec["n"], length=spec["length"], r=spec["r"],
                        T=b["right_temperature"], delta=spec.get("delta", 1e-3),
                        left=b["left"], T_left=b.get("left_temperature"))
    sim = WallsMD(p, seed=spec["seed"])
    sim.run(spec["t_end"], spec.get("sample", 1.0), snapshot_interval=spec.get("snapshot", 1.0),
            progress=False)
    return _particle_result(sim, spec, summarize, segment_profiles)


def _particle_result(sim, spec: dict, summarize, segment_profiles) -> dict:
    s = summarize(sim, spec["t_equil"])
    keep = [k for k, t in enumerate(sim.records.snap_t) if t >= spec["t_equil"]]
    L, N = spec["length"], spec["n"]
    pr = segment_profiles([sim.records.snap_x[k] for k in keep],
                          [sim.records.snap_v[k] for k in keep], L, spec["bins"])
    scale = L / N                     # number density in units of the mean
    out = {k: s.get(k) for k in ("energy", "energy_err", "dissipation", "dissipation_err",
                                 "injection", "injection_err", "injection_left",
                                 "injection_left_err", "injection_right",
                                 "injection_right_err", "wall_s", "collisions")}
    out.update({"n": (pr["n"] * scale).tolist(), "n_err": (pr["n_err"] * scale).tolist(),
                "T": pr["T"].tolist(), "T_err": pr["T_err"].tolist(),
                "q": (pr["q"] * scale).tolist(), "q_err": (pr["q_err"] * scale).tolist(),
                "snapshots": len(keep)})
    xs = np.concatenate([np.ravel(sim.records.snap_x[k]) for k in keep])
    vs = np.concatenate([np.ravel(sim.records.snap_v[k]) for k in keep])
    for side, sel in (("left", xs < L / spec["bins"]), ("right", xs > L - L / spec["bins"])):
        h, edges = np.histogram(vs[sel], bins=spec.get("v_bins", 80),
                                range=(-spec["v_range"], spec["v_range"]), density=True)
        out[f"pv_{side}"] = {"centres": (0.5 * (edges[1:] + edges[:-1])).tolist(),
                             "density": h.tolist()}
    return out


KINDS = {"kinetic_walls": kinetic_walls, "kinetic_walls_exact": kinetic_walls_exact,
         "dsmc_walls": dsmc_walls, "walls_md": walls_md}
