"""Free cooling (no bath, tau = inf) of the ring MD and the 1D DSMC: the temperature history,
the scaled time, Haff's law and the onset of clustering.

Without a bath the gas is never stationary, so the run's averages over snapshots mean
nothing; a free-cooling run reports histories instead. Units: point particles (Lambda = 1 for
the MD), density n = N / L, T the variance of the velocities (the centre of mass is at rest:
free-cooling runs start with zero momentum, which the collisions conserve).

* The scaled time s = int n sqrt(T) dt counts collisions per particle in a molecularly chaotic
  gas (the kinetic solver's s for hard rods, with v0^2 = T), so that Haff's law is
  T(s) = T0 exp(-zeta s).
* Haff's law in real time: d ln T / dt = -zeta n sqrt(T), T(t) = T0 / (1 + zeta n sqrt(T0) t / 2)^2.
  With molecular chaos and a Gaussian law (1D hard points, the energy loss per particle
  n (1 - r^2) T^{3/2} / sqrt(pi)) the rate is zeta_G = 2 (1 - r^2) / sqrt(pi)
  (:func:`gaussian_cooling_rate`); the cooling state's zeta* differs from it by its
  non-Gaussian shape (kinetic.homogeneous.cooling computes zeta*; this package does not import it).
* The clustering index of the box occupancies, Var(N_b) / <N_b>, is 1 - 1/M for M boxes in an
  ideal gas; the onset of clustering is the first record where it reaches
  :data:`CLUSTER_ONSET_INDEX`.
"""

from __future__ import annotations

import math

import numpy as np

#: the box-occupancy index Var(N_b) / <N_b> (1 in an ideal gas) that marks clustering
CLUSTER_ONSET_INDEX = 2.0


def gaussian_cooling_rate(r: float) -> float:
    """zeta_G = 2 (1 - r^2) / sqrt(pi): Haff's cooling rate per unit scaled time of a
    molecularly chaotic Gaussian gas of hard points (1D)."""
    return 2.0 * (1.0 - r * r) / math.sqrt(math.pi)


def haff_temperature(T0: float, rate: float, density: float, t) -> np.ndarray:
    """Haff's law T0 / (1 + rate n sqrt(T0) t / 2)^2 at the times ``t``."""
    return T0 / (1.0 + 0.5 * rate * density * math.sqrt(T0) * np.asarray(t, dtype=float)) ** 2


def clustering_index(occupancy: np.ndarray) -> np.ndarray:
    """Var(N_b) / <N_b> of each row of box occupancies (records x boxes)."""
    occ = np.asarray(occupancy, dtype=float)
    return occ.var(axis=-1) / occ.mean(axis=-1)


def cooling_history(t: np.ndarray, energy: np.ndarray, density: float) -> dict:
    """T and s at the ends of the records from their mean energies per particle.

    ``t`` are the records' end times and ``energy`` each record's time average of E per
    particle (zero momentum: T = 2 E). s accumulates n sqrt(T) over each record (the square
    root of the record's mean: second order in the record's length against the cooling)."""
    t = np.asarray(t, dtype=float)
    T = 2.0 * np.asarray(energy, dtype=float)
    width = np.diff(t, prepend=0.0)
    s = np.cumsum(density * np.sqrt(np.maximum(T, 0.0)) * width)
    return {"t": t, "temperature": T, "scaled_time": s}


def cooling_exponent(t: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    """d ln T / d ln t fitted over the last decade of t (Haff's law: -2 once t >> the
    Haff time; the clustered 1D gas: about -2/3, Ben-Naim et al., PRL 83, 4069 (1999)), with the
    fit's standard error; nan when the run spans less than a decade."""
    t, T = np.asarray(t, dtype=float), np.asarray(T, dtype=float)
    keep = (t >= t[-1] / 10.0) & (T > 0)
    if t[-1] <= 0 or keep.sum() < 4 or t[keep][0] > t[-1] / 9.0:
        return math.nan, math.nan
    x, y = np.log(t[keep]), np.log(T[keep])
    coef, cov = np.polyfit(x, y, 1, cov=True)
    return float(coef[0]), float(math.sqrt(cov[0, 0]))


def summarize_free_cooling(sim, rec: dict[str, np.ndarray]) -> dict:
    """The free-cooling part of a run's summary (``sim`` a ring MD or 1D DSMC without a bath;
    DSMC's s and Haff's law count Lambda n for n).

    Everything is either a history or the state at the end: the final T and kurtosis (from
    the velocities now), s reached, T over Haff's law with the Gaussian rate from the same
    start, the exponent of T(t) over the last decade, the onset of clustering."""
    p = sim.params
    v = np.asarray(sim.v, dtype=float).reshape(-1)
    u = v - v.mean()
    T_now = float(np.mean(u * u))
    out: dict = {"free_cooling": True, "initial_temperature": p.T_F}
    out["temperature"] = T_now
    out["kurtosis"] = float(np.mean(u ** 4) / T_now ** 2) if T_now > 0 else math.nan
    if len(rec["t"]) == 0:
        return out
    collision_density = p.density * getattr(p, "Lambda", 1.0)      # Lambda n
    hist = cooling_history(rec["t"], rec["energy"], collision_density)
    rate = gaussian_cooling_rate(p.r)
    out["scaled_time"] = float(hist["scaled_time"][-1])
    out["gaussian_cooling_rate"] = rate
    out["haff_time"] = 2.0 / (rate * collision_density * math.sqrt(p.T_F))
    haff = haff_temperature(p.T_F, rate, collision_density, sim.t)
    out["temperature_over_haff"] = float(T_now / haff)
    out["cooling_exponent"], out["cooling_exponent_err"] = cooling_exponent(
        hist["t"], hist["temperature"])
    index = clustering_index(rec["occupancy"])
    # occupancies are taken at the start of each record
    starts = np.concatenate(([0.0], hist["t"][:-1]))
    hit = np.flatnonzero(index >= CLUSTER_ONSET_INDEX)
    out["clustering_index"] = float(index[-1])
    out["clustering_onset_t"] = float(starts[hit[0]]) if hit.size else None
    out["clustering_onset_s"] = float(np.concatenate(([0.0], hist["scaled_time"][:-1]))[hit[0]]) \
        if hit.size else None
    return out
