"""Summary of a particle run: the paper's observables from its records and snapshots."""

from __future__ import annotations

import math

import numpy as np

from . import observables as obs
from .free_cooling import summarize_free_cooling
from .models import (
    D2_STEP_FRACTION,
    Simulation,
    collision_speed_unit,
    d2_bath_step,
    grazing_speed,
    reference_time,
    speed_octave_edges,
)


def d2_radii(length: float, n: int, dim: int = 1) -> tuple[np.ndarray, tuple[float, float]]:
    """Radii for C(R) and the stated fit range of MD: 0.01 to 1 mean spacing."""
    spacing = (length ** dim / n) ** (1.0 / dim)
    return np.geomspace(1e-3 * spacing, 10 * spacing, 41), (1e-2 * spacing, spacing)


def coarse_d2_range(length: float, n: int, dim: int = 1,
                    window: float | None = None) -> tuple[float, float]:
    """Fit range above a DSMC collision window l: [l, 10 l] (l = 2 mean spacings by default,
    the 1D DSMC default), capped at L/4. DSMC picks partners uniformly within l, so it has
    no structure below l (C(R) ~ R^dim there whatever the clustering); MD is compared with
    DSMC on this range too."""
    spacing = (length ** dim / n) ** (1.0 / dim)
    lo = 2.0 * spacing if window is None else window
    return lo, min(10.0 * lo, 0.25 * length)


def known_mean(sim: Simulation) -> float | None:
    """The true mean velocity where it is known: 0 with a bath (the ring and DSMC at finite
    tau: the ensemble mean of a system that does not conserve momentum), None otherwise (free
    cooling and the walls model: use each snapshot's mean). See
    :func:`particles.observables.temperature`."""
    tau = getattr(sim.params, "tau", math.inf)
    return 0.0 if sim.model in ("ring", "dsmc") and math.isfinite(tau) and \
        not getattr(sim.params, "walls", False) else None


def collision_rates(sim: Simulation, sel: np.ndarray,
                    rec: dict[str, np.ndarray] | None = None) -> dict:
    """Collision events per particle and unit time over the records ``sel`` (an event involves
    two particles: each particle collides twice as often), with blocking errors
    over the records; for the ring also the resolved rate (approach speed above
    :func:`particles.models.grazing_speed`), the grazing fraction and the speed spectrum."""
    p = sim.params
    rec = sim.records.arrays() if rec is None else rec
    t = rec["t"]
    start = np.concatenate(([0.0], t[:-1]))
    span = float((t - start)[sel].sum())
    width = (t - start)[sel] * p.n

    def rate(counts: np.ndarray) -> tuple[float, float]:
        mean = float(counts[sel].sum() / (p.n * span))
        return mean, obs.blocking_error(counts[sel] / width)[1] if sel.sum() > 1 else math.nan

    out: dict = {}
    out["collision_rate_per_particle"], out["collision_rate_per_particle_err"] = \
        rate(rec["collisions"])
    if sim.model != "ring" or len(rec["grazing"]) != len(t):
        return out
    args = (p.density, p.r, p.tau, p.T_F)
    grazing = rec["grazing"]
    total = rec["collisions"][sel].sum()
    out["grazing_speed"] = grazing_speed(*args)
    out["grazing_collision_fraction"] = float(grazing[sel].sum() / total) if total > 0 \
        else 0.0
    if math.isfinite(p.tau):
        out["collision_rate_resolved"], out["collision_rate_resolved_err"] = \
            rate(rec["collisions"] - grazing)
    spectrum = rec["speed_spectrum"][sel].sum(axis=0) / (p.n * span)
    nz = np.flatnonzero(spectrum > 0)
    lo, hi = (int(nz[0]), int(nz[-1]) + 1) if nz.size else (0, 0)
    out["collision_speed_spectrum"] = {
        "speed_unit": collision_speed_unit(*args),
        "lower_edges_in_speed_unit": speed_octave_edges()[lo:hi].tolist(),
        "rate_per_particle": spectrum[lo:hi].tolist()}
    return out


def summarize(sim: Simulation, t_equil: float = 0.0) -> dict:
    """Temperature, kurtosis, E, W, the energy-balance residual (with errors), d2, rates."""
    p = sim.params
    rec = sim.records.arrays()
    sel = rec["t"] > t_equil + 1e-12
    cooling = is_free_cooling(sim)
    snaps = [k for k, t in enumerate(sim.records.snap_t) if t >= t_equil]
    if cooling:     # not stationary: the snapshot statistics are those of the last snapshot
        snaps = snaps[-1:]
    vs = [sim.records.snap_v[k] for k in snaps]
    xs = [sim.records.snap_x[k] for k in snaps]
    out: dict = {"model": sim.model, "t": sim.t, "t_equil": t_equil, "seed": sim.seed,
                 "n": p.n, "length": p.length, "r": p.r}
    mean = known_mean(sim)
    if vs and sim.model == "dsmc" and getattr(p, "rescale", False):
        for a in (3, 4):
            share = [float(np.mean(np.abs(np.asarray(v)[:, 0] - np.mean(v))
                                   > a * np.std(np.asarray(v)[:, 0]))) for v in vs]
            out[f"tail_mass_{a}"], out[f"tail_mass_{a}_err"] = obs.blocking_error(np.array(share))
    if vs:
        temps = [obs.temperature(v, mean) for v in vs]
        out["temperature"], out["temperature_err"] = obs.blocking_error(np.array(temps))
        out["kurtosis"] = obs.pooled_kurtosis(vs, mean)
        # error of the pooled kurtosis: blocking over the per-snapshot values
        out["kurtosis_err"] = obs.blocking_error(np.array([obs.kurtosis(v, mean)
                                                           for v in vs]))[1]
        out["velocity_mean"] = "0 (bath: the ensemble mean)" if mean == 0.0 else \
            "sample mean of each snapshot (conserved)"
        out["snapshots_used"] = len(vs)
    else:
        out["temperature"] = out["kurtosis"] = float("nan")
    if sel.any():
        tau = getattr(p, "tau", math.inf)
        T_F = p.T_F
        dim = 2 if sim.model == "dsmc" and p.mode == "2d" else 1
        eb = obs.energy_balance(rec["energy"][sel], rec["dissipation"][sel], T_F, tau, dim)
        out.update(energy=eb["energy"], energy_err=eb["energy_err"],
                   dissipation=eb["dissipation"], dissipation_err=eb["dissipation_err"])
        if sim.model == "walls" or getattr(p, "walls", False):
            out.update(wall_heat(rec, sel))
            inj, dinj = out["injection"], out["injection_err"]
            W = eb["dissipation"]
            # the steady balance: walls + bath = W (the bath's power from the records' E)
            bath = (T_F - 2.0 * eb["energy"]) / tau if math.isfinite(tau) else 0.0
            dbath = 2.0 * eb["energy_err"] / tau if math.isfinite(tau) else 0.0
            out["energy_balance_residual"] = (inj + bath - W) / W if W > 0 else float("nan")
            out["energy_balance_residual_err"] = math.sqrt(
                dinj ** 2 + dbath ** 2 + eb["dissipation_err"] ** 2) / W \
                if W > 0 else float("nan")
        elif sim.model == "dsmc" and p.rescale:
            # free cooling held at T = T_F: W is the cooling, dT/dt = -2 W = -zeta* rate T
            rate = p.Lambda * p.density * (math.sqrt(T_F) if p.kernel == "hard-rods" else 1.0)
            out["cooling_rate"] = 2.0 * eb["dissipation"] / (rate * T_F)
            out["cooling_rate_err"] = 2.0 * eb["dissipation_err"] / (rate * T_F)
        else:
            out["energy_balance_residual"] = eb["residual"]
            out["energy_balance_residual_err"] = eb["residual_err"]
        out.update(collision_rates(sim, sel, rec))
    wall = sim.counters["wall_s"]
    out["wall_s"] = wall
    # what a user pays for: simulated time per wall second (the run's whole history)
    out["simulated_time_per_s"] = sim.t / wall if wall > 0 else None
    if sim.model in ("ring", "walls"):
        out["collisions"] = int(sim.counters["collisions"])
        out["collisions_per_s"] = sim.counters["collisions"] / wall if wall > 0 else None
    if sim.model == "ring":
        out["regularised_collisions"] = int(sim.counters["elastic_collisions"])
        out["max_collisions_per_bath_step"] = int(sim.counters["max_collisions_per_step"])
        out["dt_bath"] = p.dt_bath
        out["bath_substeps"] = p.bath_substeps
        # the sub-step kicks of the particles that collided, per particle and unit time
        out["substep_kicks_per_particle"] = sim.counters.get("substep_kicks", 0.0) / (
            p.n * sim.t) if sim.t > 0 else 0.0
    if sim.model == "dsmc":
        out["collisions"] = int(sim.counters["collisions"])
        out["particle_steps_per_s"] = sim.counters["particle_steps"] / wall if wall > 0 \
            else None
        out["max_collision_probability"] = sim.counters["max_p"]
        out["mode"] = p.mode
        if p.mode == "2d":
            # pairs faster than the step's bound: their acceptance saturated at 1
            exceeded = sim.counters.get("g_max_exceeded", 0.0)
            out["g_max_exceeded"] = int(exceeded)
            out["g_max_exceeded_share"] = exceeded / max(sim.counters["collisions"], 1.0)
    if sim.model == "ring" or (sim.model == "dsmc" and p.mode != "homogeneous" and
                               not p.walls):
        # C(R) with minimum-image distances: a ring or a periodic square, not walls
        dim = 2 if sim.model == "dsmc" and p.mode == "2d" else 1
        if xs:
            radii, fit = d2_radii(p.length, p.n, dim)
            window = p.l if sim.model == "dsmc" else None
            coarse = coarse_d2_range(p.length, p.n, dim, window)
            radii = np.union1d(radii, np.geomspace(coarse[0], coarse[1], 21))
            C = obs.correlation_integral(xs, p.length, radii)
            out["d2_coarse"], out["d2_coarse_err"] = obs.correlation_dimension(radii, C, coarse)
            out["d2_coarse_fit_range"] = list(coarse)
            if sim.model == "dsmc":      # no structure below the collision window
                fit = coarse
            out["d2"], out["d2_err"] = obs.correlation_dimension(radii, C, fit)
            out["d2_fit_range"] = list(fit)
            if sim.model == "ring":
                # d2 is first order in the bath step of the particles that collide (dt_bath,
                # or its sub-step h with the multirate bath): resolved to 0.01 at the d2 step
                limit = d2_bath_step(p.n, p.length, p.r, p.tau, p.T_F)
                out["d2_bath_step"] = limit
                out["d2_resolved_by_bath_step"] = bool(p.bath_substep <= D2_STEP_FRACTION * (
                    1 + 1e-9) * reference_time(p.density, p.r, p.tau, p.T_F))
    if cooling:
        for key in STATIONARY_KEYS:
            out.pop(key, None)
        out.update(summarize_free_cooling(sim, rec))
    if sim.model == "ring":
        out["unresolved"] = unresolved(sim, out)
    return out


def wall_heat(rec: dict[str, np.ndarray], sel: np.ndarray) -> dict[str, float]:
    """The heat the walls put in, per particle and unit time, over the records ``sel`` with
    blocking errors: ``injection`` (both walls), ``injection_left`` and ``injection_right``."""
    out: dict[str, float] = {}
    left = rec["injection_left"][sel]
    total = rec["injection"][sel]
    for key, series in (("injection", total), ("injection_left", left),
                        ("injection_right", total - left)):
        out[key], out[key + "_err"] = obs.blocking_error(series)
    return out


#: the averages over t > t_equil that a free-cooling run (no stationary state) does not report
STATIONARY_KEYS = ("temperature_err", "kurtosis_err", "energy", "energy_err", "dissipation",
                   "dissipation_err", "energy_balance_residual", "energy_balance_residual_err",
                   "snapshots_used", "velocity_mean", "collision_rate_per_particle",
                   "collision_rate_per_particle_err", "grazing_speed",
                   "grazing_collision_fraction", "collision_speed_spectrum",
                   # without a bath the step only cuts the flight: d2 does not depend on it
                   "d2_bath_step", "d2_resolved_by_bath_step")


def is_free_cooling(sim: Simulation) -> bool:
    """No bath and no rescaling: the ring MD or the 1D DSMC of hard rods at tau = inf
    (:mod:`particles.free_cooling`)."""
    p = sim.params
    if not math.isinf(getattr(p, "tau", math.inf)) or sim.model not in ("ring", "dsmc") or \
            getattr(p, "walls", False):
        return False
    return sim.model == "ring" or (p.mode == "1d" and not p.rescale
                                   and p.kernel == "hard-rods")


#: the share of regularised collisions above which a free-cooling run says that its cooling
#: may depend on delta
REGULARISED_SHARE = 0.01


def unresolved(sim: Simulation, out: dict) -> dict[str, str]:
    """The printed observables the run's step does not resolve, each with the reason."""
    reasons = {}
    if "collision_rate_per_particle" in out:
        reasons["collision_rate_per_particle"] = (
            "counts grazing collisions (approach speed below grazing_speed), whose number "
            "depends on delta and dt_bath; collision_rate_resolved is the resolved rate"
            if math.isfinite(sim.params.tau) else
            "counts grazing collisions, whose number depends on delta")
    collisions = out.get("collisions", 0)
    if out.get("free_cooling") and collisions:
        share = out.get("regularised_collisions", 0) / collisions
        if share > REGULARISED_SHARE:
            reasons["temperature"] = (
                f"{share:.0%} of the collisions were made elastic by the collapse guard "
                f"(|g| < delta = {sim.params.delta:g}); check the late cooling at another "
                "delta")
    if out.get("d2_resolved_by_bath_step") is False:
        reasons["d2"] = (f"first order in the colliding particles' bath step (dt_bath / "
                         f"bath_substeps); resolved to 0.01 at dt_bath / bath_substeps <= "
                         f"d2_bath_step = {out['d2_bath_step']:.4g}")
    return reasons
