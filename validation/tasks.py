"""Runs of the validation sweep: one function per kind, a JSON-able spec in, a JSON-able result
out. They run on Dask workers; :func:`run_task` dispatches on ``spec["kind"]``."""

from __future__ import annotations

import math
import time

import numpy as np

from particles import observables as obs
from particles.analysis import d2_radii, known_mean, summarize
from particles.initial import density_wave_positions
from particles.models import (
    DSMC,
    DSMCParameters,
    RingMD,
    RingParameters,
    WallsMD,
    WallsParameters,
    d2_bath_step,
)

from .dims_tasks import KINDS as DIMS_KINDS
from .hcs_tasks import KINDS as HCS_KINDS
from .walls_tasks import KINDS as WALLS_KINDS

#: Bump when what a task returns changes: stored runs of older versions are then run again.
TASK_VERSION = 10


def _hist(vs, scale: bool, bins: int = 61, vrange=None, mean=None) -> dict:
    c, d, e = obs.velocity_histogram(vs, bins=bins, scale=scale, vrange=vrange, mean=mean)
    return {"centres": c.tolist(), "density": d.tolist(), "error": e.tolist()}


def ring(spec: dict) -> dict:
    """Ring MD at the default bath step, or at the step that resolves d2 (``bath_step`` "d2",
    for the runs that measure the small-scale structure)."""
    n, length = spec.get("n", 200), spec.get("length", 200.0)
    dt_bath = d2_bath_step(n, length, spec["r"], spec["tau"], 1.0) \
        if spec.get("bath_step") == "d2" else None
    p = RingParameters(n=n, length=length, r=spec["r"], tau=spec["tau"],
                       delta=spec.get("delta", 1e-3), dt_bath=dt_bath)
    sim = RingMD(p, seed=spec.get("seed", 0))
    sim.run(spec["t_end"], 1.0, snapshot_interval=spec.get("snapshot", 5.0), progress=False)
    s = summarize(sim, spec["t_equil"])
    keep = [k for k, t in enumerate(sim.records.snap_t) if t >= spec["t_equil"]]
    xs = [sim.records.snap_x[k] for k in keep]
    vs = [sim.records.snap_v[k] for k in keep]
    out = {"summary": s}
    if spec.get("extras"):
        radii, fit = d2_radii(p.length, p.n)
        out["C"] = {"R": radii.tolist(), "spacing": p.length / p.n,
                    "C": obs.correlation_integral(xs, p.length, radii).tolist()}
        out["hist_scaled"] = _hist(vs, True, vrange=(-6, 6), mean=0.0)
        st = obs.box_statistics(xs, vs, p.length, p.n_boxes)
        out["boxes"] = {k: np.asarray(v).tolist() for k, v in st.items()}
        out["box_fit"] = obs.fit_box_exponents(st)
        rec = sim.records.arrays()
        sel = rec["t"] > spec["t_equil"]
        nc = obs.collisions_vs_density(rec["occupancy"][sel], rec["coll_box"][sel],
                                       np.ones(int(sel.sum())), p.length / p.n_boxes)
        out["ncoll"] = {"rho": nc["rho"].tolist(), "rate": nc["rate"].tolist(),
                        "exponent": nc["exponent"], "exponent_err": nc["exponent_err"]}
        out["snapshot"] = np.mod(xs[-1], p.length).tolist()
    return out


def md_bath(spec: dict) -> dict:
    """Ring MD at one bath step dt_bath (with ``bath_substeps`` sub-steps, default 1: the
    global step): T and the kurtosis sampled where the run takes its
    snapshots (the end of a flight, before the next kick), at the symmetric point of the
    splitting (half a kick later, in expectation over the kick: no event changes) and after the
    kick; T from the flight-averaged E; the energy-balance residual; the collision rates (all,
    and resolved: above the grazing speed), the grazing fraction, d2, the close-pair excess,
    S(k), the box exponent alpha; simulated time and collisions per second."""
    p = RingParameters(n=spec["n"], length=spec["length"], r=spec["r"], tau=spec["tau"],
                       dt_bath=spec["dt_bath"], bath_substeps=spec.get("bath_substeps", 1))
    # the state itself at the snapshots; the symmetric point from it, in expectation
    sim = RingMD(p, seed=spec["seed"], snapshot_point="end_of_flight")
    sim.run(spec["t_end"], spec["snapshot"], snapshot_interval=spec["snapshot"],
            progress=False)
    s = summarize(sim, spec["t_equil"])
    keep = [k for k, t in enumerate(sim.records.snap_t) if t >= spec["t_equil"]]
    vs = [sim.records.snap_v[k] for k in keep]
    out = {"T_pre": s["temperature"], "T_pre_err": s["temperature_err"],
           "K_pre": s["kurtosis"], "K_pre_err": s["kurtosis_err"],
           "T_flight": 2.0 * s["energy"], "T_flight_err": 2.0 * s["energy_err"],
           "residual": s["energy_balance_residual"],
           "residual_err": s["energy_balance_residual_err"],
           "collisions_per_s": s["collisions_per_s"], "d2": s.get("d2"),
           "d2_err": s.get("d2_err"), "simulated_time_per_s": s["simulated_time_per_s"],
           "rate": s["collision_rate_per_particle"],
           "rate_err": s["collision_rate_per_particle_err"],
           "rate_resolved": s["collision_rate_resolved"],
           "rate_resolved_err": s["collision_rate_resolved_err"],
           "grazing": s["grazing_collision_fraction"], "bath_substeps": p.bath_substeps,
           "substep_kicks": s["substep_kicks_per_particle"]}
    # the short-distance pair correlation: pairs closer than 0.01 and 0.1 mean spacings over
    # the ideal gas's number
    xs = [sim.records.snap_x[k] for k in keep]
    for name, frac in (("pairs_001", 0.01), ("pairs_01", 0.1)):
        out[name], out[name + "_err"] = obs.blocking_error(
            obs.close_pair_excess(xs, p.length, frac * p.length / p.n))
    # the box statistics' exponent alpha (N_box(m) ~ exp(-alpha m) / m), on every 5th
    # snapshot (neighbouring ones are correlated)
    fit = obs.fit_box_exponents(obs.box_statistics(xs[::5], vs[::5], p.length, p.n_boxes))
    out.update(alpha=fit["alpha"], alpha_err=fit["alpha_err"])
    # S(k) at k = 2 pi / (100 mean spacings): the long-wave density fluctuations
    S, dS = obs.structure_factor([sim.records.snap_x[k] for k in keep], p.length,
                                 [max(1, round(p.n / 100))])
    out.update(S=float(S[0]), S_err=float(dS[0]))
    # each particle's pending kick (a whole step for every particle with the global step)
    pending = [sim.snapshot_pending[k] * p.bath_substep for k in keep]
    for point, decay in (("sym", [np.exp(-0.5 * s_ / p.tau) for s_ in pending]),
                         ("post", [np.exp(-s_ / p.tau) for s_ in pending])):
        T, dT, K, dK = obs.after_ou_kick(vs, decay, p.T_F)
        out.update({f"T_{point}": T, f"T_{point}_err": dT, f"K_{point}": K,
                    f"K_{point}_err": dK})
    return out


def ring_wave(spec: dict) -> dict:
    """Ring MD started from a density wave 1 + A sin(k x), k = 2 pi m / L (positions from the
    inverse CDF of the sorted uniforms, so they are in ring order; velocities Gaussian at T0):
    the wave's amplitude 2 <sin(k x)> every interval."""
    p = RingParameters(n=spec["n"], length=spec["length"], r=spec["r"], tau=spec["tau"])
    sim = RingMD(p, seed=spec["seed"])
    rng = np.random.default_rng(spec["seed"] + 10 ** 6)
    k = 2 * np.pi * spec["wave_mode"] / p.length
    A = spec["wave"]
    sim.x[:] = density_wave_positions(np.sort(rng.uniform(0, 1, p.n)), p.length, A,
                                      spec["wave_mode"])
    sim.v[:] = rng.normal(0, math.sqrt(spec["T0"]), p.n)
    sim.v -= sim.v.mean()
    times, amps = [0.0], [float(2 * np.sin(k * sim.x).mean())]
    t = 0.0
    while t < spec["t_end"] - 1e-9:
        t = min(spec["t_end"], t + spec["interval"])
        sim.run(t, spec["interval"], progress=False)
        times.append(t)
        amps.append(float(2 * np.sin(k * sim.x).mean()))
    return {"t": times, "amplitude": amps}


def walls(spec: dict) -> dict:
    p = WallsParameters(n=spec["n"], length=spec["length"], r=spec["r"], T=1.0,
                        delta=spec.get("delta", 1e-3))
    sim = WallsMD(p, seed=spec.get("seed", 0)).run(spec["t_end"], 1.0, progress=False)
    return {"summary": summarize(sim, spec["t_equil"])}


def dsmc(spec: dict) -> dict:
    p = DSMCParameters(n=spec["n"], length=spec["length"], r=spec["r"], tau=spec["tau"],
                       Lambda=spec.get("Lambda", 1.0), kernel=spec.get("kernel", "hard-rods"),
                       mode=spec["mode"], dt=spec.get("dt"), l=spec.get("l"),
                       rescale=spec.get("rescale", False))
    sim = DSMC(p, seed=spec.get("seed", 0))
    if "wave" in spec:                       # density wave initial condition (1D)
        A = spec["wave"]
        m = spec.get("wave_mode", 1)
        rng = np.random.default_rng(spec.get("seed", 0) + 10 ** 6)
        x = density_wave_positions(rng.uniform(0, 1, p.n), p.length, A, m)
        sim.x[:, 0] = np.mod(x, p.length)
        sim.v[:, 0] = rng.normal(0, math.sqrt(spec["T0"]), p.n)
        sim.v -= sim.v.mean(axis=0)
    times, amps, eamps = [], [], []
    interval = spec.get("interval", 1.0)

    wave_k = 2 * np.pi * spec.get("wave_mode", 1) / p.length

    def energy_mode() -> float:
        # the wave's amplitude in the kinetic-energy density e(x) = sum_i v_i^2 delta(x - x_i)
        e = sim.v[:, 0] ** 2
        return float(2 * (e * np.sin(wave_k * sim.x[:, 0])).sum() / e.sum())

    snap = spec.get("snapshot", 1.0)
    t = 0.0
    if "wave" in spec:
        while t < spec["t_end"] - 1e-9:
            xs = sim.x[:, 0]
            amps.append(float(2 * np.sin(wave_k * xs).mean()))
            eamps.append(energy_mode())
            times.append(t)
            t = min(spec["t_end"], t + interval)
            sim.run(t, interval, progress=False)
        xs = sim.x[:, 0]
        amps.append(float(2 * np.sin(wave_k * xs).mean()))
        eamps.append(energy_mode())
        times.append(t)
        return {"t": times, "amplitude": amps, "energy_amplitude": eamps}
    sim.run(spec["t_end"], 1.0, snapshot_interval=snap, progress=False)
    keep = [k for k, tt in enumerate(sim.records.snap_t) if tt >= spec["t_equil"]]
    vs = [sim.records.snap_v[k] for k in keep]
    # T about the known mean (0 with a bath: no 1/N bias), the kurtosis pooled over snapshots
    # (no O(1/N) ratio bias); errors from the per-snapshot series
    summary = summarize(sim, spec["t_equil"])
    mean = known_mean(sim)
    d2_extra = {}
    if "l_fit" in spec:                      # d2 on a fit range given in units of l
        xs = [sim.records.snap_x[k] for k in keep]
        lo, hi = (a * p.l for a in spec["l_fit"])
        radii = np.geomspace(lo, hi, 21)
        C = obs.correlation_integral(xs, p.length, radii)
        d2, d2_err = obs.correlation_dimension(radii, C, (lo, hi))
        d2_extra = {"d2": d2, "d2_err": d2_err, "d2_fit_range": [lo, hi]}
    out = {"T": summary["temperature"], "T_err": summary["temperature_err"],
           "K": summary["kurtosis"], "K_err": summary["kurtosis_err"], "summary": summary,
           **d2_extra}
    if spec.get("histogram"):
        out["hist"] = _hist([np.asarray(v)[:, 0] for v in vs], False, bins=81, mean=mean)
    if spec.get("tails"):
        for a in TAIL_SIGMAS:
            series = []
            for v in vs:
                c = np.asarray(v)[:, 0] - (np.mean(v) if mean is None else mean)
                series.append(np.mean(np.abs(c) > a * math.sqrt(np.mean(c * c))))
            out[f"tail{a}"], out[f"tail{a}_err"] = obs.blocking_error(np.array(series))
    return out


TAIL_SIGMAS = (3, 4)


def _tail_mass(v: np.ndarray, P: np.ndarray, a: float) -> float:
    """Mass of P (cell values on a uniform grid) beyond a sqrt(T) from the mean, with the
    cumulative interpolated linearly inside the cell that holds the threshold."""
    dv = v[1] - v[0]
    w = P * dv / (P.sum() * dv)
    mean = float((w * v).sum())
    sigma = math.sqrt(float((w * (v - mean) ** 2).sum()))
    edges = np.concatenate([v - dv / 2, [v[-1] + dv / 2]])
    cum = np.concatenate([[0.0], np.cumsum(w)])
    lo = np.interp(mean - a * sigma, edges, cum)
    hi = np.interp(mean + a * sigma, edges, cum)
    return float(lo + 1.0 - hi)


def kinetic_steady(spec: dict) -> dict:
    import kinetic

    p = kinetic.Parameters(r=spec["r"], tau=spec["tau"], kernel=spec["kernel"],
                           density=spec.get("density", 1.0))
    g = kinetic.VelocityGrid.for_parameters(p)
    st = kinetic.steady_state(p, g)
    g2 = kinetic.VelocityGrid(2 * g.nv, g.vmax)
    fine = kinetic.steady_state(p, g2)
    out = {"T": st.temperature, "K": st.kurtosis, "T_disc": abs(st.temperature - fine.temperature),
           "K_disc": abs(st.kurtosis - fine.kurtosis), "converged": st.converged,
           "v": g.v.tolist(), "P": st.P.tolist(), "residual": st.residual}
    if spec.get("tails"):
        for a in TAIL_SIGMAS:
            coarse = _tail_mass(g.v, st.P, a)
            out[f"tail{a}"] = coarse
            out[f"tail{a}_disc"] = abs(coarse - _tail_mass(g2.v, fine.P, a))
    return out


def kinetic_wave(spec: dict) -> dict:
    import kinetic
    from kinetic.spatial.phase_space import (
        MomentsTracker,
        homogeneous_initial_state,
        phase_space_grid,
        solve,
    )

    p = kinetic.Parameters(r=spec["r"], tau=spec["tau"], density=spec["density"],
                           Lambda=spec["Lambda"])
    vg = kinetic.VelocityGrid(spec["nv"], p.expected_vmax())
    grid = phase_space_grid(spec["length"], spec["nx"], vg)
    state = homogeneous_initial_state(p, grid, mode=spec.get("wave_mode", 1),
                                      amplitude=spec["wave"])
    tr = MomentsTracker(p, interrupts=spec.get("interval", 1.0))
    solve(p, state, spec["t_end"], trackers=[tr])
    s = tr.series()
    n = s["density"]
    # projection on the initial mode, as for DSMC (no noise bias, keeps the sign)
    x = grid.axes_coords[0]
    sin = np.sin(2 * np.pi * spec.get("wave_mode", 1) * x / spec["length"])
    amp = 2 * (n * sin).sum(axis=1) / n.sum(axis=1)
    e = n * (s["temperature"] + s["velocity"] ** 2)      # kinetic-energy density (x 2)
    eamp = 2 * (e * sin).sum(axis=1) / e.sum(axis=1)
    return {"t": s["t"].tolist(), "amplitude": amp.tolist(), "energy_amplitude": eamp.tolist(),
            "T0": p.expected_temperature(), "K_steady": kinetic.steady_state(p, vg).kurtosis,
            "T_steady": float(np.mean(s["temperature"][0]))}


def kinetic_hcs(spec: dict) -> dict:
    """The cooling state by Newton on the default grid (with its error estimates), and the
    kurtosis on grids of twice and half the spacing (convergence)."""
    import kinetic
    from kinetic.homogeneous.cooling import cooling_state, scaled_grid

    p = kinetic.Parameters(r=spec["r"], tau=math.inf, kernel=spec.get("kernel", "hard-rods"))
    st = cooling_state(p)
    out = {k: getattr(st, k) for k in (
        "kurtosis", "kurtosis_error", "cooling_rate", "cooling_rate_error", "tail_mass_3",
        "tail_mass_3_error", "tail_mass_4", "tail_mass_4_error", "missing_dissipation",
        "converged")}
    out.update(nv=st.grid.nv, cmax=st.grid.vmax, warnings=st.warnings)
    g = scaled_grid(p)
    out["convergence"] = []
    for factor in (0.5, 1.0, 2.0):
        nv = 2 * round(g.nv * factor / 2)
        s2 = st if factor == 1.0 else cooling_state(p, kinetic.VelocityGrid(nv, g.vmax),
                                                    error_estimate=False)
        out["convergence"].append({"dc": 2 * g.vmax / nv, "kurtosis": s2.kurtosis,
                                   "missing_dissipation": s2.missing_dissipation})
    return out


def kinetic_cooling_run(spec: dict) -> dict:
    """Free cooling on the defaults (scaled variables, error-controlled steps, the range
    following the tails), from a Gaussian at T_F = 1: the moment series, the warnings and the
    scaled P(c) at the requested times."""
    import kinetic
    from kinetic.homogeneous.cooling_run import FreeCoolingSolver

    p = kinetic.Parameters(r=spec["r"], tau=math.inf, kernel=spec.get("kernel", "hard-rods"))
    run = FreeCoolingSolver(p).run(spec["t_end"], interval=spec["interval"], progress=False)
    s = run.series
    out = {k: s[k].tolist() for k in ("t", "density", "temperature", "log_temperature",
                                      "kurtosis", "cooling_rate", "tail_mass_3",
                                      "tail_mass_4", "tail_fraction", "nv")}
    out["warnings"] = list(run.warnings)
    out["summary"] = {k: v for k, v in run.summary().items() if k != "warnings"}
    out["profiles"] = []
    for t in spec.get("profile_times", []):
        i = int(np.argmin(np.abs(s["t"] - t)))
        c, f = run.scaled_snapshot(i)
        out["profiles"].append({"t": float(s["t"][i]), "c": c.tolist(), "f": f.tolist()})
    return out


def maxwell_fourier(spec: dict) -> dict:
    """The exact finite-time Maxwell solution (validation.references), on a fixed c grid."""
    from .references import maxwell_free_cooling

    c = np.linspace(-spec["cmax"], spec["cmax"], int(round(2 * spec["cmax"] / spec["dc"])) + 1)
    F = maxwell_free_cooling(spec["r"], spec["times"], c)
    return {"c": c.tolist(), "times": list(spec["times"]), "f": F.tolist()}


def benchmarks(spec: dict) -> dict:
    from validation import bench_baseline, bench_kinetic, bench_particles
    from validation.machine import machine_info

    quick = spec.get("quick", True)
    before = bench_baseline.bench_baseline(quick)
    out = {"machine": machine_info(), "kinetic_collision": bench_kinetic.bench_collision(quick),
           "kinetic_steady": bench_kinetic.bench_steady(quick),
           "kinetic_modes": bench_kinetic.bench_modes(quick),
           "kinetic_walls": bench_kinetic.bench_walls(quick),
           "ring": bench_particles.bench_ring(quick),
           "dsmc": bench_particles.bench_dsmc(quick),
           "ring_bath_default": bench_particles.bench_bath_default(quick)}
    if not quick:                   # about 20 minutes, the converged runs included
        from validation import bench_phase_space

        out["transport_auto"] = bench_phase_space.transport_auto(3)
        out["ring_baseline"] = bench_particles.bench_ring_baseline()
    after = bench_baseline.bench_baseline(quick)
    # the baseline before and after the code's benchmarks (geometric mean): a change of the
    # machine's speed during the run shows in both
    out["baseline"] = {k: math.sqrt(before[k] * after[k]) for k in before}
    out["baseline_before"], out["baseline_after"] = before, after
    return out


def linear_kramers(spec: dict) -> dict:
    """The leading eigenvalues of L_k at r = 1 on grids of nv cells (same range)."""
    import kinetic
    from kinetic.linear.modes import LinearizedFPB

    p = kinetic.Parameters(r=1.0, tau=spec["tau"], T_F=spec["T_F"])
    vmax = kinetic.VelocityGrid.for_parameters(p).vmax
    out = {}
    for nv in spec["nv"]:
        w = LinearizedFPB(p, spec["k"], kinetic.VelocityGrid(nv, vmax)).eigenvalues()
        out[str(nv)] = [[z.real, z.imag] for z in w[:spec["count"]]]
    return {"eigenvalues": out}


def linear_response(spec: dict) -> dict:
    """n_k(t)/n_k(0) of L_k for a density perturbation, D from perturbation and closure."""
    import kinetic
    from kinetic.linear.modes import LinearizedFPB, closure_diffusion

    p = kinetic.Parameters(r=spec["r"], tau=spec["tau"], density=spec.get("density", 1.0),
                           Lambda=spec.get("Lambda", 1.0),
                           kernel=spec.get("kernel", "hard-rods"))
    grid = kinetic.VelocityGrid.for_parameters(p, spec.get("nv"))
    steady = kinetic.steady_state(p, grid, error_estimate=False)
    out = {"T": steady.temperature, "nv": grid.nv}
    if "k" in spec:
        op = LinearizedFPB(p, spec["k"], steady=steady)
        z = op.density_response(spec["times"])
        out.update(times=list(spec["times"]), response_re=z.real.tolist(),
                   response_im=z.imag.tolist())
    op0 = LinearizedFPB(p, 0.0, steady=steady)
    out["D"] = op0.diffusion_coefficient()
    out["D_closure"] = closure_diffusion(p, grid)
    return out


def linear_map(spec: dict) -> dict:
    """The largest growth rate of L_k over k for every (r, tau), the conserved density mode at
    k = 0 excluded, and the slowest decay at k = 0 besides it."""
    import kinetic
    from kinetic.linear.modes import LinearizedFPB, linear_base

    rates = []
    for r in spec["r"]:
        row = []
        for tau in spec["tau"]:
            p = kinetic.Parameters(r=r, tau=tau)
            steady = kinetic.steady_state(p, error_estimate=False)
            base = linear_base(p, steady.grid, steady.P)
            worst, at = -math.inf, None
            for k in [0.0] + list(spec["k"]):
                w = LinearizedFPB(p, k, steady=steady, base=base).eigenvalues()
                top = float(w[1].real if k == 0.0 else w[0].real)
                if top > worst:
                    worst, at = top, k
            row.append({"max_growth": worst, "at_k": at, "T": steady.temperature})
        rates.append(row)
    return {"r": list(spec["r"]), "tau": list(spec["tau"]), "k": list(spec["k"]),
            "map": rates}


def fluct_run(spec: dict) -> dict:
    """A stationary 1D DSMC (``model = "dsmc"``) or ring MD (``"ring"``) run: S(k) at the modes
    given, F(k, t) at the lags given (in snapshot intervals), T (about the known mean 0) and
    the kurtosis, with errors."""
    if spec["model"] == "dsmc":
        p = DSMCParameters(n=spec["n"], length=spec["length"], r=spec["r"], tau=spec["tau"],
                           Lambda=spec["Lambda"], mode="1d", l=spec.get("l"),
                           dt=spec.get("dt"))
        sim = DSMC(p, seed=spec["seed"])
    else:
        p = RingParameters(n=spec["n"], length=spec["length"], r=spec["r"], tau=spec["tau"])
        sim = RingMD(p, seed=spec["seed"])
    sim.run(spec["t_end"], 1.0, snapshot_interval=spec["snapshot"], progress=False)
    keep = [k for k, t in enumerate(sim.records.snap_t) if t >= spec["t_equil"]]
    xs = [np.asarray(sim.records.snap_x[k]).ravel() for k in keep]
    n = xs[0].size
    nk = obs.density_modes(xs, p.length, spec["modes"])
    del xs
    S, dS, F, dF = obs.mode_statistics(nk, n, spec["lags"])
    s = summarize(sim, spec["t_equil"])
    return {"S": S.tolist(), "S_err": dS.tolist(), "F": F.tolist(), "F_err": dF.tolist(),
            "T": s["temperature"], "T_err": s["temperature_err"], "K": s["kurtosis"],
            "K_err": s["kurtosis_err"], "l": getattr(p, "l", 0.0), "dt": getattr(p, "dt", None),
            "snapshots": nk.shape[0]}


def _fluctuating(spec: dict, coarse: bool = False):
    import kinetic
    from kinetic.fluctuations.lna import FluctuatingFPB

    p = kinetic.Parameters(r=spec["r"], tau=spec["tau"], density=spec.get("density", 1.0),
                           Lambda=spec.get("Lambda", 1.0))
    grid = kinetic.VelocityGrid.for_parameters(p)
    if coarse:                                  # the grid-error estimate: nv / 2, same range
        grid = kinetic.VelocityGrid(grid.nv // 2, grid.vmax)
    return p, FluctuatingFPB(p, grid, window=spec.get("l", 0.0))


def fluct_theory(spec: dict) -> dict:
    """S(k), F(k, t)/S(k) at the times given and the decay times of the linear noise
    approximation with the collision window l, each with its grid error |X(nv) - X(nv/2)|; the
    kinetic T; S(0) of fluctuating hydrodynamics."""
    from kinetic.fluctuations.lna import structure_factor_k0

    p, f = _fluctuating(spec)
    _, fc = _fluctuating(spec, coarse=True)
    ks = [2 * math.pi * m / spec["length"] for m in spec["modes"]]
    out = {"S": [], "S_grid": [], "F": [], "decay_time": [], "decay_time_grid": []}
    relaxing = set(spec.get("F_modes", spec["modes"]))    # F and the decay time only there
    for m, k in zip(spec["modes"], ks, strict=True):
        S = f.structure_factor(k)
        out["S"].append(S)
        out["S_grid"].append(abs(S - fc.structure_factor(k)))
        if m not in relaxing:
            for key in ("F", "decay_time", "decay_time_grid"):
                out[key].append(None)
            continue
        out["F"].append(f.intermediate(k, spec["times"]).tolist())
        td = f.decay_time(k)
        out["decay_time"].append(td)
        out["decay_time_grid"].append(abs(td - fc.decay_time(k)))
    out.update(modes=list(spec["modes"]), T=f.steady.temperature, K=f.steady.kurtosis,
               nv=f.grid.nv,
               S0=structure_factor_k0(p, steady=f.steady))
    return out


def fluct_shift(spec: dict) -> dict:
    """The mean shift of the particle process at the next order (kinetic.fluctuations.lna,
    MeanShift) on a ring of the given length, at density 1 and Lambda = 1: dT/T and the
    kurtosis shift, with the quadrature's and the grid's error estimates."""
    _, f = _fluctuating(spec)
    _, fc = _fluctuating(spec, coarse=True)
    quadrature = (spec.get("per_decade", 8), spec.get("explicit_modes", 32))
    m = f.mean_shift(spec.get("length"), *quadrature)
    mc = fc.mean_shift(spec.get("length"), *quadrature)
    return {"T": m.temperature, "K": m.kurtosis, "dT_rel": m.relative_temperature_shift,
            "dK": m.kurtosis_shift,
            "dT_rel_err": abs(m.relative_temperature_shift - mc.relative_temperature_shift)
            + m.quadrature_error["temperature"] / m.temperature,
            "dK_err": abs(m.kurtosis_shift - mc.kurtosis_shift) + m.quadrature_error["kurtosis"],
            "modes": m.modes, "wavenumbers": m.wavenumbers, "nv": f.grid.nv}


def exit_worker(spec: dict) -> dict:
    """Ends the worker process at once (tests of the runner's handling of a lost worker)."""
    import os

    os._exit(int(spec.get("code", 1)))


KINDS = {"exit": exit_worker, "ring": ring, "md_bath": md_bath, "ring_wave": ring_wave,
         "walls": walls, "dsmc": dsmc,
         "kinetic_steady": kinetic_steady, "kinetic_wave": kinetic_wave, "kinetic_hcs": kinetic_hcs,
         "kinetic_cooling_run": kinetic_cooling_run, "maxwell_fourier": maxwell_fourier,
         "linear_kramers": linear_kramers, "linear_response": linear_response,
         "linear_map": linear_map, "fluct_run": fluct_run, "fluct_theory": fluct_theory,
         "fluct_shift": fluct_shift,
         "benchmarks": benchmarks, **HCS_KINDS, **WALLS_KINDS, **DIMS_KINDS}


def _numba_config_from_env() -> None:
    """Bring numba's configuration up to date with the environment before anything launches
    its threads. A Dask worker can import numba before its nanny sets the worker's environment
    (NUMBA_NUM_THREADS=1 on a shared machine, validation.runner.SHARED_WORKER_ENV); a parallel
    kernel loaded from numba's cache then launches the stale thread count without reading the
    environment, and the next compilation, which does read it, raises ("Cannot set
    NUMBA_NUM_THREADS to a different value once the threads have been launched"). The
    thread count of this thread's parallel regions is then set to the environment's."""
    import os

    import numba
    from numba.core import config

    config.reload_config()
    wanted = os.environ.get("NUMBA_NUM_THREADS")
    if wanted and wanted.isdigit():
        # the thread pool may be larger (sized at import): use what the environment asks
        numba.set_num_threads(max(1, min(int(wanted), numba.config.NUMBA_NUM_THREADS)))


def run_task(spec: dict) -> dict:
    """Run one spec; errors are returned, not raised, so one failure does not sink the sweep."""
    t0 = time.perf_counter()
    try:
        _numba_config_from_env()
        result = KINDS[spec["kind"]](spec)
        result["wall_s"] = time.perf_counter() - t0
        return {"spec": spec, "ok": True, "result": result}
    except Exception as exc:  # noqa: BLE001 - reported in the summary
        return {"spec": spec, "ok": False, "error": f"{type(exc).__name__}: {exc}",
                "wall_s": time.perf_counter() - t0}
