"""Observables of the paper, as plain functions over arrays (no hidden state).

Every function takes positions/velocities (one snapshot or a list of them) and returns numbers
or arrays; time averages come with error bars from blocking (Flyvbjerg & Petersen 1989) or from
the spread over snapshots/seeds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.spatial import cKDTree

from .kernels.pairs import ring_pair_counts


def integrated_autocorrelation_time(series: np.ndarray, c: float = 5.0) -> float:
    """tau_int = 1/2 + sum_{t=1}^{W} rho(t) with Sokal's automatic window: the smallest W with
    W >= c tau_int(W). The variance of the mean of n samples is then 2 tau_int var / n."""
    x = np.asarray(series, dtype=np.float64)
    n = x.size
    if n < 4:
        return 0.5
    d = x - x.mean()
    var = float(d @ d) / n
    if var == 0.0:
        return 0.5
    f = np.fft.rfft(d, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / (n * var)
    tau = 0.5
    for w in range(1, n):
        tau += acf[w]
        if w >= c * tau:
            break
    return max(float(tau), 0.5)


def blocking_error(series: np.ndarray) -> tuple[float, float]:
    """Mean and its standard error for a correlated time series: the larger of two estimates,
    Flyvbjerg-Petersen blocking (the maximum over levels with >= 16 blocks) and Sokal's
    windowed integrated autocorrelation time, sqrt(2 tau_int var / (n (1 - 2 tau_int / n))),
    with the bias of the sample variance undone. Blocking alone is
    biased low for short series (n of order 100 samples with tau_int of a few samples: its last
    level still has blocks shorter than the correlation time); the windowed estimate is not.
    """
    x = np.asarray(series, dtype=np.float64)
    x = x[np.isfinite(x)]
    n = x.size
    if n < 2:
        return (float(x.mean()) if n else float("nan")), float("nan")
    mean = float(x.mean())
    tau = integrated_autocorrelation_time(x)
    # E[sample variance] = var (1 - 2 tau / n) for a correlated series: undo that bias
    windowed = math.sqrt(2.0 * tau * x.var() / n / max(1.0 - 2.0 * tau / n, 0.25))
    best = float(x.std(ddof=1) / math.sqrt(n))
    while x.size >= 32:
        x = 0.5 * (x[: x.size // 2 * 2 : 2] + x[1 : x.size // 2 * 2 : 2])
        best = max(best, float(x.std(ddof=1) / math.sqrt(x.size)))
    return mean, max(best, windowed)


def _centred(v: np.ndarray, mean: float | None) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64).reshape(len(v), -1)
    return a - (a.mean(axis=0) if mean is None else mean)


def temperature(v: np.ndarray, mean: float | None = None) -> float:
    """Granular temperature of one snapshot, per component, averaged over components.

    ``mean``: the true mean velocity when it is known. With a bath (the ring, DSMC at finite
    tau) the total momentum is not conserved and the ensemble mean is 0, while the sample mean
    of a snapshot fluctuates by sqrt(T/N): the variance about the sample mean is biased low by
    the factor 1 - 1/N (0.5 % at N = 200), the mean square about 0 is not. Without a bath
    (free cooling) the mean is conserved and the sample mean *is* the true one: pass None."""
    c = _centred(v, mean)
    return float(np.mean((c * c).mean(axis=0)))


def kurtosis(v: np.ndarray, mean: float | None = None) -> float:
    """<c^4> / <c^2>^2 of one snapshot, c = v - mean (the sample mean if None), per component
    and averaged over components; 3 for a Gaussian. A ratio of sample moments: biased by
    O(1/N) (for N Gaussian samples about the true mean E[K] = 3 N / (N + 2)); pool snapshots
    (:func:`pooled_kurtosis`) for an estimate without it."""
    c = _centred(v, mean)
    return float(np.mean((c ** 4).mean(axis=0) / (c ** 2).mean(axis=0) ** 2))


def after_ou_kick(snapshots_v: Sequence[np.ndarray], decay, T_F: float
                  ) -> tuple[float, float, float, float]:
    """T and the kurtosis of the snapshots' velocities after an exact Ornstein-Uhlenbeck kick
    v -> a v + b xi (a = ``decay``, b^2 = T_F (1 - a^2)), in expectation over the kick, with no
    draw (so the run's events are untouched): about the bath's known mean 0,

        <v'^2> = <a^2 v^2 + b^2>,      <v'^4> = <a^4 v^4 + 6 a^2 b^2 v^2 + 3 b^4>.

    With the ring MD's snapshots, taken at the end of a flight before the next kick, a =
    e^{-dt/(2 tau)} gives the symmetric point of the splitting (half a kick: the samples of the
    Strang splitting) and a = e^{-dt/tau} the point after the kick. ``decay`` is one number,
    or one array per snapshot with each particle's a (the multirate bath, whose particles
    have kicks of their own lengths pending). Returns (T, its error, the pooled kurtosis, its
    error); errors by :func:`blocking_error` over the snapshots."""
    k2 = np.empty(len(snapshots_v))
    k4 = np.empty(len(snapshots_v))
    # decided once: np.ndim of a list of arrays converts the whole list
    per_snapshot = isinstance(decay, (list, tuple)) or np.ndim(decay) > 0
    for s_, v in enumerate(snapshots_v):
        v = np.asarray(v, dtype=np.float64)
        a = np.asarray(decay[s_] if per_snapshot else decay, dtype=np.float64)
        a2 = a * a
        b2 = T_F * (1.0 - a2)
        v2 = v * v
        k2[s_] = float(np.mean(a2 * v2 + b2))
        k4[s_] = float(np.mean(a2 * a2 * v2 * v2 + 6.0 * a2 * b2 * v2 + 3.0 * b2 * b2))
    T, dT = blocking_error(k2)
    K = float(k4.mean() / k2.mean() ** 2)
    return T, dT, K, blocking_error(k4 / k2 ** 2)[1]


def pooled_kurtosis(snapshots: Sequence[np.ndarray], mean: float | None = None) -> float:
    """Kurtosis <c^4> / <c^2>^2 of the snapshots pooled (per component, averaged over
    components as :func:`kurtosis`). With a known ``mean`` the moments are taken about it (no
    bias but the O(1/(N n_snapshots)) of the ratio); with None each snapshot is centred on its
    own mean, which biases both moments by O(1/N).

    Accumulated snapshot by snapshot from the power sums of c, so memory stays O(N) whatever
    the number of snapshots; the moments are taken about the pooled mean of c."""
    count = 0
    sums = None
    for v in snapshots:
        a = np.asarray(v, dtype=np.float64).reshape(len(v), -1)
        c = _centred(a, mean)
        c2 = c * c
        part = np.stack([c.sum(axis=0), c2.sum(axis=0), (c2 * c).sum(axis=0),
                         (c2 * c2).sum(axis=0)])
        sums = part if sums is None else sums + part
        count += a.shape[0]
    if sums is None:
        raise ValueError("pooled_kurtosis needs at least one snapshot")
    m1, m2, m3, m4 = sums / count
    if mean is not None:          # moments about the known mean, not about the pooled one
        return float(np.mean(m4 / m2 ** 2))
    mu2 = m2 - m1 * m1
    mu4 = m4 - 4.0 * m1 * m3 + 6.0 * m1 * m1 * m2 - 3.0 * m1 ** 4
    return float(np.mean(mu4 / mu2 ** 2))


def velocity_histogram(snapshots: Sequence[np.ndarray], bins: int | np.ndarray = 60,
                       scale: bool = False, vrange: tuple[float, float] | None = None,
                       mean: float | None = None):
    """P(v) (or P(v / sigma) with ``scale``) pooled over snapshots, with error bars.

    Each snapshot is centred on ``mean`` (its own mean if None; see :func:`temperature`) and
    divided by its sigma about that mean if ``scale``. The error of each bin is the standard
    error over snapshots, blocked (snapshots are correlated in time).
    Returns (centres, density, error).
    """
    def centred(v):
        c = np.asarray(v, dtype=np.float64).ravel()
        c = c - (c.mean() if mean is None else mean)
        return c / math.sqrt(np.mean(c * c)) if scale else c

    # two passes over the snapshots (the range, then the counts) rather than a copy of all
    if vrange is None:
        m = max(float(np.max(np.abs(centred(v)))) for v in snapshots)
        vrange = (-m, m)
    edges = np.histogram_bin_edges(np.asarray(vrange, dtype=np.float64), bins=bins,
                                   range=vrange)
    width = np.diff(edges)
    per = []
    for v in snapshots:
        c = centred(v)
        per.append(np.histogram(c, bins=edges)[0] / (c.size * width))
    per = np.array(per)
    dens = per.mean(axis=0)
    err = np.array([blocking_error(per[:, k])[1] for k in range(per.shape[1])])
    return 0.5 * (edges[1:] + edges[:-1]), dens, err


def correlation_integral(snapshots: Sequence[np.ndarray], length: float,
                         radii: np.ndarray) -> np.ndarray:
    """C(R) = (1/N^2) < sum_{i<j} theta(R - |x_i - x_j|) > over snapshots (paper eq. 4),
    with minimum-image distances on the ring / periodic box.

    On a ring with every R below L / 2 the pairs come from the sorted positions (each pair
    once, at its forward gap; O(N log N) per snapshot and radius set); otherwise (a 2D box,
    or larger R) from scipy's periodic cKDTree. Both count the pairs at distance <= R."""
    radii = np.asarray(radii, dtype=np.float64)
    total = np.zeros(radii.size)
    for x in snapshots:
        x = np.mod(np.asarray(x, dtype=np.float64).reshape(len(x), -1), length)
        x = np.minimum(x, np.nextafter(length, 0))
        n = x.shape[0]
        if x.shape[1] == 1 and radii.size and radii.max() < 0.5 * length:
            pairs = _ring_pairs_within(np.sort(x[:, 0]), length, radii)
        else:
            tree = cKDTree(x, boxsize=length)
            pairs = (tree.count_neighbors(tree, radii) - n) / 2.0   # ordered pairs incl. self
        total += pairs / n ** 2
    return total / len(snapshots)


def _ring_pairs_within(x: np.ndarray, length: float, radii: np.ndarray) -> np.ndarray:
    """The number of pairs of the sorted ring positions ``x`` with minimum-image distance at
    most each of ``radii`` (all below length / 2), in the order of ``radii``
    (:func:`particles.kernels.pairs.ring_pair_counts`)."""
    order = np.argsort(radii, kind="stable")
    counts = np.empty(radii.size)
    counts[order] = ring_pair_counts(np.ascontiguousarray(x), float(length),
                                     np.ascontiguousarray(radii[order]))
    return counts


def close_pair_excess(snapshots_x: Sequence[np.ndarray], length: float,
                      radius: float) -> np.ndarray:
    """Per snapshot of a ring, the number of pairs closer than ``radius`` over its value for
    uniform independent positions, N (N - 1) radius / L: g(r) averaged over [0, radius), the
    short-distance pair correlation (1 for an ideal gas; > 1 where the gas clusters).
    Pairs come from the sorted positions (O(N log N) per snapshot, no tree)."""
    out = np.empty(len(snapshots_x))
    for k, x in enumerate(snapshots_x):
        xs = np.sort(np.mod(np.asarray(x, dtype=np.float64).ravel(), length))
        n = xs.size
        ext = np.concatenate((xs, xs + length))          # the ring unrolled once
        pairs = np.searchsorted(ext, xs + radius, side="left") - np.arange(n) - 1
        out[k] = pairs.sum() / (0.5 * n * (n - 1) * 2.0 * radius / length)
    return out


def correlation_dimension(radii: np.ndarray, C: np.ndarray,
                          fit_range: tuple[float, float]) -> tuple[float, float]:
    """d2 and its standard error: the least-squares slope of log C against log R on
    ``fit_range`` (inclusive)."""
    radii = np.asarray(radii)
    sel = (radii >= fit_range[0]) & (radii <= fit_range[1]) & (C > 0)
    if sel.sum() < 3:
        return float("nan"), float("nan")
    coef, cov = np.polyfit(np.log(radii[sel]), np.log(C[sel]), 1, cov=True)
    return float(coef[0]), float(math.sqrt(cov[0, 0]))


def box_statistics(snapshots_x: Sequence[np.ndarray], snapshots_v: Sequence[np.ndarray],
                   length: float, n_boxes: int = 100, m_max: int | None = None) -> dict:
    """N_box(m), sigma^2(m) and v_rel(m) with the ring cut into ``n_boxes`` boxes.

    N_box(m): mean number of boxes holding m particles; sigma^2(m): mean of <v^2> over the
    particles of boxes holding m (paper: E_kin(m) = sigma^2(m)/2); v_rel(m): mean |v_i - v_j|
    over pairs within boxes holding m.
    """
    occ_hist: dict[int, float] = {}
    sig: dict[int, list] = {}
    rel: dict[int, list] = {}
    for x, v in zip(snapshots_x, snapshots_v, strict=True):
        xs = np.mod(np.asarray(x, dtype=np.float64).ravel(), length)
        vs = np.asarray(v, dtype=np.float64).ravel()
        b = np.minimum((xs / length * n_boxes).astype(np.int64), n_boxes - 1)
        counts = np.bincount(b, minlength=n_boxes)
        for m in np.unique(counts):
            occ_hist[int(m)] = occ_hist.get(int(m), 0.0) + float(np.sum(counts == m))
        order = np.argsort(b, kind="stable")
        bs, vsorted = b[order], vs[order]
        starts = np.searchsorted(bs, np.arange(n_boxes))
        ends = np.searchsorted(bs, np.arange(n_boxes), side="right")
        for k in range(n_boxes):
            m = ends[k] - starts[k]
            if m == 0:
                continue
            vv = vsorted[starts[k]:ends[k]]
            sig.setdefault(m, []).append(float(np.mean(vv ** 2)))
            if m >= 2:
                d = np.abs(vv[:, None] - vv[None, :])
                rel.setdefault(m, []).append(float(d.sum() / (m * (m - 1))))
    n_snap = len(snapshots_x)
    ms = np.arange(0, (m_max or max(occ_hist)) + 1)
    N_box = np.array([occ_hist.get(int(m), 0.0) / n_snap for m in ms])
    sigma2 = np.array([np.mean(sig[m]) if m in sig else np.nan for m in ms])
    v_rel = np.array([np.mean(rel[m]) if m in rel else np.nan for m in ms])
    return {"m": ms, "N_box": N_box, "sigma2": sigma2, "v_rel": v_rel}


def fit_box_exponents(stats: dict, m_min: int = 1, m_max: int | None = None,
                      min_boxes: float = 0.05) -> dict:
    """alpha from N_box(m) ~ exp(-alpha m)/m, beta from sigma^2(m) ~ m^-beta, gamma from
    v_rel(m) ~ m^-gamma, fitted over m_min <= m <= m_max where N_box(m) >= min_boxes
    (per snapshot); each with its least-squares standard error."""
    m = stats["m"].astype(float)
    sel = (m >= m_min) & (stats["N_box"] >= min_boxes)
    if m_max is not None:
        sel &= m <= m_max

    def slope(xv, yv):
        ok = np.isfinite(yv) & (yv > 0)
        if ok.sum() < 3:
            return float("nan"), float("nan")
        c, cov = np.polyfit(xv[ok], np.log(yv[ok]), 1, cov=True)
        return float(c[0]), float(math.sqrt(cov[0, 0]))

    a, da = slope(m[sel], m[sel] * stats["N_box"][sel])
    b, db = slope(np.log(m[sel]), stats["sigma2"][sel])
    sel2 = sel & (m >= 2)
    g, dg = slope(np.log(m[sel2]), stats["v_rel"][sel2])
    return {"alpha": -a, "alpha_err": da, "beta": -b, "beta_err": db,
            "gamma": -g, "gamma_err": dg}


def collisions_vs_density(occupancy: np.ndarray, coll_box: np.ndarray, interval: np.ndarray,
                          box_length: float) -> dict:
    """N_coll(rho): collisions per box and unit time against the box density rho = m / box,
    from per-interval box occupancies (at the interval start) and collision counts; with the
    exponent of N_coll ~ rho^k fitted over m >= 1."""
    occupancy = np.asarray(occupancy)
    coll_box = np.asarray(coll_box)
    dt = np.asarray(interval)[:, None] * np.ones_like(occupancy)
    ms = np.arange(1, int(occupancy.max()) + 1)
    rate = []
    for m in ms:
        sel = occupancy == m
        rate.append(coll_box[sel].sum() / dt[sel].sum() if sel.any() else np.nan)
    rate = np.asarray(rate)
    rho = ms / box_length
    ok = np.isfinite(rate) & (rate > 0)
    k, dk = (float("nan"), float("nan"))
    if ok.sum() >= 3:
        c, cov = np.polyfit(np.log(rho[ok]), np.log(rate[ok]), 1, cov=True)
        k, dk = float(c[0]), float(math.sqrt(cov[0, 0]))
    return {"rho": rho, "rate": rate, "exponent": k, "exponent_err": dk}


def energy_balance(energy: np.ndarray, dissipation: np.ndarray, T_F: float, tau: float,
                   dim: int = 1) -> dict:
    """Time averages of E and W with blocking errors and the relative residual of
    W = (d T_F - 2E)/tau (paper eq. 3 for d = 1; E = sum |v|^2 / 2N), with its error."""
    E, dE = blocking_error(energy)
    W, dW = blocking_error(dissipation)
    pred = (dim * T_F - 2 * E) / tau if math.isfinite(tau) else 0.0
    dpred = 2 * dE / tau if math.isfinite(tau) else 0.0
    res = (W - pred) / W if W > 0 else float("nan")
    # errors of E and W are correlated; the uncorrelated sum is a conservative bound
    dres = math.hypot(dW, dpred) / W if W > 0 else float("nan")
    return {"energy": E, "energy_err": dE, "dissipation": W, "dissipation_err": dW,
            "predicted_dissipation": pred, "residual": res, "residual_err": dres}


def toy_model_distribution(v: np.ndarray, alpha: float, beta: float,
                           m_max: int = 2000) -> np.ndarray:
    """The paper's toy model P_inel(v) ~ sum_{m>=1} exp(-v^2 m^beta / 2) exp(-alpha m),
    normalised to unit integral (v in units of the box-scale velocity)."""
    m = np.arange(1, m_max + 1, dtype=np.float64)
    w = np.exp(-alpha * m)
    v = np.asarray(v, dtype=np.float64)
    p = (w[None, :] * np.exp(-0.5 * v[:, None] ** 2 * m[None, :] ** beta)).sum(axis=1)
    # analytic normalisation: each term integrates to sqrt(2 pi / m^beta)
    return p / (w * np.sqrt(2 * np.pi / m ** beta)).sum()


def toy_model_scaled(u: np.ndarray, alpha: float, beta: float) -> np.ndarray:
    """The toy model as a density of u = v / sigma (sigma its own standard deviation)."""
    m = np.arange(1, 2001, dtype=np.float64)
    w = np.exp(-alpha * m) * np.sqrt(2 * np.pi / m ** beta)
    var = (w * m ** -beta).sum() / w.sum()
    sigma = math.sqrt(var)
    return sigma * toy_model_distribution(np.asarray(u) * sigma, alpha, beta)


def density_modes(snapshots_x: Sequence[np.ndarray], length: float,
                  modes: Sequence[int]) -> np.ndarray:
    """n_k(t) = sum_i exp(-i k x_i) for k = 2 pi m / L, one row per snapshot (complex)."""
    ks = 2.0 * np.pi * np.asarray(modes, dtype=np.float64) / length
    out = np.empty((len(snapshots_x), ks.size), dtype=np.complex128)
    for s, x in enumerate(snapshots_x):
        xs = np.asarray(x, dtype=np.float64).ravel()
        out[s] = np.exp(-1j * np.outer(ks, xs)).sum(axis=1)
    return out


def mode_statistics(nk: np.ndarray, n: int, lags: Sequence[int]
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """S(k) = <|n_k|^2>/N and F(k, t) = <Re n_k(t0 + t) n_k(t0)^*>/N from the density modes
    n_k(t) of :func:`density_modes` (one row per equally spaced snapshot of a stationary run),
    at the lags given in snapshot intervals: (S, its error, F, its error), F one row per mode.
    Each is a time average over a correlated series, its error :func:`blocking_error`'s."""
    m, n_modes = nk.shape
    S, dS = np.empty(n_modes), np.empty(n_modes)
    F, dF = np.empty((n_modes, len(lags))), np.empty((n_modes, len(lags)))
    for j in range(n_modes):
        z = nk[:, j]
        S[j], dS[j] = blocking_error(np.abs(z) ** 2 / n)
        for i, lag in enumerate(lags):
            F[j, i], dF[j, i] = blocking_error((z[lag:] * np.conj(z[:m - lag])).real / n)
    return S, dS, F, dF


def structure_factor(snapshots_x: Sequence[np.ndarray], length: float,
                     modes: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """S(k) = <|n_k|^2> / N over the snapshots of a stationary run, for k = 2 pi m / L, and its
    error (:func:`mode_statistics`)."""
    n = np.asarray(snapshots_x[0]).size
    S, dS, _, _ = mode_statistics(density_modes(snapshots_x, length, modes), n, [])
    return S, dS


def intermediate_scattering(snapshots_x: Sequence[np.ndarray], length: float,
                            modes: Sequence[int], lags: Sequence[int]
                            ) -> tuple[np.ndarray, np.ndarray]:
    """F(k, t) = <Re n_k(t0 + t) n_k(t0)^*> / N over the time origins t0 of equally spaced
    snapshots, at the lags given in snapshot intervals, one row per mode, and its error
    (:func:`mode_statistics`)."""
    n = np.asarray(snapshots_x[0]).size
    _, _, F, dF = mode_statistics(density_modes(snapshots_x, length, modes), n, lags)
    return F, dF


def segment_profiles(snapshots_x: Sequence[np.ndarray], snapshots_v: Sequence[np.ndarray],
                     length: float, bins: int) -> dict[str, np.ndarray]:
    """Profiles of a gas between walls on ``bins`` equal bins of [0, L], averaged over the
    snapshots (each a stationary sample): the number density n (particles per unit length),
    the mean velocity u, the temperature T = <v^2> - <v>^2 and the heat flux
    q = n <(v - u)^3> / 2 of every bin, pooled over the snapshots (the moments of all the
    particles that were in the bin), each with the standard error of the blocking of its
    per-snapshot values (the same pooled ratio computed snapshot by snapshot would be biased
    for sparse bins; their fluctuation is what sets the error). Returns ``n``, ``u``, ``T``,
    ``q`` and ``*_err``, and the bin edges."""
    edges = np.linspace(0.0, length, bins + 1)
    width = length / bins
    sums = np.zeros((len(snapshots_x), 4, bins))
    for s, (x, v) in enumerate(zip(snapshots_x, snapshots_v, strict=True)):
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        v = np.asarray(v, dtype=np.float64).reshape(-1)
        b = np.minimum((x / width).astype(np.int64), bins - 1)
        for p in range(4):
            sums[s, p] = np.bincount(b, weights=v ** p, minlength=bins)[:bins]

    def moments(t: np.ndarray) -> tuple[np.ndarray, ...]:
        count, s1, s2, s3 = t
        with np.errstate(invalid="ignore", divide="ignore"):
            u = s1 / count
            T = s2 / count - u * u
            q = 0.5 * (s3 - 3 * u * s2 + 2 * u * u * s1) / count
        return count, u, T, q

    total = sums.sum(axis=0) / len(snapshots_x)
    count, u, T, q = moments(total)
    out = {"edges": edges, "n": count / width, "u": u, "T": T, "q": q * count / width}
    per = [moments(sums[s]) for s in range(len(snapshots_x))]
    for key, k in (("n", 0), ("u", 1), ("T", 2), ("q", 3)):
        series = np.array([p[k] * (p[0] / width if key == "q" else 1.0) / (
            width if key == "n" else 1.0) for p in per])
        out[f"{key}_err"] = np.array([blocking_error(series[:, b])[1] for b in range(bins)])
    return out
