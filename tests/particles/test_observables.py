"""Observables against exact results for synthetic data."""

import math

import numpy as np
import pytest

from particles import observables as obs


def test_blocking_error_of_ar1_process():
    rng = np.random.default_rng(0)
    phi, n = 0.9, 2 ** 16
    x = np.empty(n)
    x[0] = 0
    noise = rng.normal(size=n)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + noise[k]
    mean, err = obs.blocking_error(x)
    # exact standard error of the mean of an AR(1) process (unit innovations), large n
    exact = math.sqrt(1 / (1 - phi ** 2) * (1 + phi) / (1 - phi) / n)
    assert 0.8 < err / exact < 1.25
    assert abs(mean) < 5 * exact


def test_error_of_short_correlated_series_is_calibrated():
    """n = 121 samples with tau_int = 3.5 (AR(1), phi = 0.75): the regime of a validation run
    (snapshots every time unit, energy correlation time of a few units). Blocking alone
    reports about 0.55 of the true standard error here; the windowed estimate about 0.87."""
    from scipy.signal import lfilter

    rng = np.random.default_rng(7)
    phi, n, reps = 0.75, 121, 600
    x = lfilter([1.0], [1.0, -phi], rng.normal(size=(reps, n + 100)), axis=1)[:, 100:]
    means, errs = np.array([obs.blocking_error(row) for row in x]).T
    ratio = errs.mean() / means.std()
    assert 0.8 < ratio < 1.2, ratio
    assert abs(obs.integrated_autocorrelation_time(x.ravel()[: 200000]) - 3.5) < 0.3


def test_correlation_integral_of_poisson_points_is_one_dimensional():
    rng = np.random.default_rng(1)
    L, N = 200.0, 400
    snaps = [rng.uniform(0, L, N) for _ in range(50)]
    radii = np.geomspace(0.05, 5.0, 12)
    C = obs.correlation_integral(snaps, L, radii)
    exact = (N - 1) / N * radii / L          # pairs within R: N(N-1)/2 * 2R/L, over N^2
    assert np.max(np.abs(C / exact - 1)) < 0.05
    d2, err = obs.correlation_dimension(radii, C, (0.05, 5.0))
    assert abs(d2 - 1) < 0.02


def test_correlation_integral_2d_minimum_image():
    rng = np.random.default_rng(2)
    L, N = 10.0, 300
    snaps = [rng.uniform(0, L, (N, 2)) for _ in range(30)]
    radii = np.array([0.2, 0.5, 1.0])
    C = obs.correlation_integral(snaps, L, radii)
    exact = (N - 1) / (2 * N) * math.pi * radii ** 2 / L ** 2
    assert np.max(np.abs(C / exact - 1)) < 0.05


def test_box_statistics_of_poisson_points():
    rng = np.random.default_rng(3)
    L, N = 100.0, 200
    xs = [rng.uniform(0, L, N) for _ in range(300)]
    vs = [rng.normal(0, 1.0, N) for _ in range(300)]
    st = obs.box_statistics(xs, vs, L, n_boxes=100)
    lam = N / 100
    poisson = np.array([100 * math.exp(-lam) * lam ** m / math.factorial(m) for m in range(6)])
    assert np.max(np.abs(st["N_box"][:6] - poisson)) < 0.03 * 100 * 0.3
    # velocities independent of positions: sigma^2(m) = 1, v_rel(m) = 2/sqrt(pi)
    assert np.allclose(st["sigma2"][1:5], 1.0, atol=0.05)
    assert np.allclose(st["v_rel"][2:5], 2 / math.sqrt(math.pi), atol=0.05)


def test_fit_box_exponents_recovers_synthetic_laws():
    m = np.arange(0, 40)
    stats = {"m": m, "N_box": np.where(m > 0, np.exp(-0.14 * m) / np.maximum(m, 1), 0.0) * 10,
             "sigma2": np.where(m > 0, np.maximum(m, 1) ** -0.5, np.nan),
             "v_rel": np.where(m > 1, np.maximum(m, 1) ** -0.3, np.nan)}
    fit = obs.fit_box_exponents(stats)
    assert abs(fit["alpha"] - 0.14) < 1e-10 and abs(fit["beta"] - 0.5) < 1e-10
    assert abs(fit["gamma"] - 0.3) < 1e-10


def test_collisions_vs_density_exponent():
    rng = np.random.default_rng(4)
    occ = rng.poisson(3.0, (500, 50))
    coll = rng.poisson(0.1 * occ ** 2)
    res = obs.collisions_vs_density(occ, coll, np.ones(500), box_length=2.0)
    assert abs(res["exponent"] - 2) < 0.1


def test_toy_model_normalised_and_gaussian_limit():
    v = np.linspace(-30, 30, 20001)
    p = obs.toy_model_distribution(v, 0.14, 0.5)
    assert abs(np.trapezoid(p, v) - 1) < 1e-6
    u = np.linspace(-12, 12, 4001)
    q = obs.toy_model_scaled(u, 0.14, 0.5)
    assert abs(np.trapezoid(q, u) - 1) < 1e-6 and abs(np.trapezoid(q * u * u, u) - 1) < 1e-6
    # 2e5 Gaussian values: the kurtosis' standard error is sqrt(24 / n) = 0.011
    assert abs(obs.kurtosis(np.random.default_rng(5).normal(size=200000)) - 3) < 4 * 0.011


def test_estimators_against_exact_finite_n_expectations():
    """20000 Gaussian snapshots of N = 200 with variance 0.7 and true mean 0 (as with a bath).
    About the known mean, E[T] = 0.7 exactly and E[m4/m2^2] = 3 N/(N+2); about the sample mean
    E[T] = 0.7 (1 - 1/N): a 0.5 % bias, about 7 standard errors here."""
    rng = np.random.default_rng(21)
    n, trials, T0 = 200, 20000, 0.7
    snaps = rng.normal(0.0, math.sqrt(T0), size=(trials, n))
    known = np.array([obs.temperature(v, 0.0) for v in snaps])
    sample = np.array([obs.temperature(v) for v in snaps])
    se = known.std(ddof=1) / math.sqrt(trials)            # 5e-4
    assert abs(known.mean() - T0) < 4 * se
    assert abs(sample.mean() - T0 * (1 - 1 / n)) < 4 * se
    assert abs(sample.mean() - T0) > 4 * se               # the bias the known mean removes
    K = np.array([obs.kurtosis(v, 0.0) for v in snaps])
    se_K = K.std(ddof=1) / math.sqrt(trials)
    assert abs(K.mean() - 3 * n / (n + 2)) < 4 * se_K
    # pooled over snapshots about the known mean: no O(1/N) bias left
    pooled = obs.pooled_kurtosis(list(snaps[:2000]), mean=0.0)
    assert abs(pooled - 3.0) < 4 * math.sqrt(24 / (2000 * n))


def test_energy_balance_residual():
    E = np.full(100, 0.4)
    W = np.full(100, (1.0 - 0.8) / 10.0)
    eb = obs.energy_balance(E, W, 1.0, 10.0)
    assert abs(eb["residual"]) < 1e-12


def test_pooled_kurtosis_equals_the_kurtosis_of_the_pooled_sample():
    """Streaming power sums give the kurtosis of all snapshots pooled, each centred on its own
    mean (the direct definition, computed here from the concatenated array)."""
    rng = np.random.default_rng(11)
    for shape in ((300,), (300, 1), (200, 2)):
        snaps = [rng.standard_t(5, size=shape) + rng.normal(size=shape[1:]) for _ in range(40)]
        pooled = np.concatenate([np.asarray(s).reshape(len(s), -1)
                                 - np.asarray(s).reshape(len(s), -1).mean(axis=0)
                                 for s in snaps])
        c = pooled - pooled.mean(axis=0)
        direct = np.mean((c ** 4).mean(axis=0) / (c ** 2).mean(axis=0) ** 2)
        assert obs.pooled_kurtosis(snaps) == pytest.approx(direct, rel=1e-12)
    # snapshots with different means: centring each one matters (pooling raw values would
    # see a bimodal sample, kurtosis far below 3)
    gauss = [rng.normal(loc, 1.0, 20000) for loc in (-5.0, 5.0) * 10]
    # 2e5 Gaussian values: the standard error of the kurtosis is sqrt(24 / n) = 0.011
    assert obs.pooled_kurtosis(gauss) == pytest.approx(3.0, abs=3.5 * 0.011)
    with pytest.raises(ValueError):
        obs.pooled_kurtosis([])


def test_structure_factor_of_the_ideal_gas_is_one():
    """Independent uniform positions: <|n_k|^2> = N exactly at every k != 0; the error of the
    time average is that of an exponential variable (mean 1, sd 1) over M samples."""
    rng = np.random.default_rng(11)
    m, n, length = 3000, 200, 50.0
    snaps = [rng.uniform(0, length, n) for _ in range(m)]
    S, dS = obs.structure_factor(snaps, length, [1, 3, 17])
    assert np.all(np.abs(S - 1) < 4 * dS)
    assert np.all(np.abs(dS * math.sqrt(m) - 1) < 0.3)


def test_intermediate_scattering_of_ornstein_uhlenbeck_particles():
    """Free OU particles (tau = 1, T = 1): F(k, t)/S(k) = exp(-k^2 T tau^2 (t/tau - 1 +
    e^{-t/tau})) exactly; the velocities by the exact OU step, positions by the trapezoid rule
    (O(dt^2), far below the statistical error)."""
    rng = np.random.default_rng(5)
    n, length, dt, every, m = 200, 50.0, 0.05, 10, 4000
    x = rng.uniform(0, length, n)
    v = rng.normal(size=n)
    decay = math.exp(-dt)
    kick = math.sqrt(1 - decay * decay)
    snaps = []
    for step in range(m * every):
        v_new = v * decay + kick * rng.normal(size=n)
        x = (x + 0.5 * (v + v_new) * dt) % length
        v = v_new
        if step % every == every - 1:
            snaps.append(x.copy())
    modes, lags = [1, 2, 4], [0, 2, 4, 8, 12, 20]
    F, dF = obs.intermediate_scattering(snaps, length, modes, lags)
    for j, mode in enumerate(modes):
        k = 2 * math.pi * mode / length
        t = np.array(lags) * dt * every
        exact = np.exp(-k * k * (t - 1 + np.exp(-t)))
        assert np.all(np.abs(F[j] - exact) < 4 * dF[j] + 1e-3), (mode, F[j], exact, dF[j])
        # the error of the time average of |n_k|^2/N (an exponential variable whose
        # autocorrelation is F^2 for Gaussian n_k): sqrt(2 int_0^inf F^2 dt / T)
        s = np.linspace(0, 40 / (k * k) ** 0.5 + 40, 200001)
        corr = np.exp(-2 * k * k * (s - 1 + np.exp(-s)))
        expected = math.sqrt(2 * np.sum(corr) * (s[1] - s[0]) / (m * every * dt))
        assert 0.6 < dF[j][0] / expected < 1.5, (mode, dF[j][0], expected)


def test_moments_after_an_ou_kick_equal_an_explicit_kick():
    """The expectation over the kick (no draw) against kicks drawn explicitly: T and the
    kurtosis of a v + b xi from non-Gaussian velocities (uniform, K = 1.8)."""
    rng = np.random.default_rng(3)
    snaps = [rng.uniform(-1.0, 1.0, 400) for _ in range(2000)]
    a, T_F = 0.7, 2.0
    T, dT, K, dK = obs.after_ou_kick(snaps, a, T_F)
    b = math.sqrt(T_F * (1 - a * a))
    exact_T = a * a / 3 + b * b
    exact_K = (a ** 4 / 5 + 6 * a * a * b * b / 3 + 3 * b ** 4) / exact_T ** 2
    assert abs(T - exact_T) < 4 * dT and abs(K - exact_K) < 4 * dK
    # kicks drawn explicitly (their own noise: the errors of the drawn sample)
    kicked = [a * v + b * rng.normal(size=v.size) for v in snaps]
    dK_drawn = obs.blocking_error(np.array([obs.kurtosis(v, 0.0) for v in kicked]))[1]
    T_drawn, dT_drawn = obs.blocking_error(np.array([np.mean(v * v) for v in kicked]))
    assert abs(obs.pooled_kurtosis(kicked, 0.0) - K) < 4 * math.hypot(dK, dK_drawn)
    assert abs(T_drawn - T) < 4 * math.hypot(dT, dT_drawn)
    # no kick at all: the snapshots' own moments
    T0, _, K0, _ = obs.after_ou_kick(snaps, 1.0, T_F)
    assert T0 == pytest.approx(np.mean([np.mean(v * v) for v in snaps]), rel=1e-12)
    assert K0 == pytest.approx(obs.pooled_kurtosis(snaps, 0.0), rel=1e-12)


def test_close_pair_excess_of_the_ideal_gas_and_of_doublets():
    """Uniform independent points: pairs closer than R number N (N - 1) R / L on average, so
    the excess is 1 (within its error, on the ring's seam too). Points in doublets of spacing
    s < R (and doublets farther apart than R) hold exactly N / 2 close pairs: the excess is
    (N / 2) / (N (N - 1) R / L), whatever R in (s, the doublets' distance)."""
    rng = np.random.default_rng(4)
    L, n = 50.0, 500
    xs = [rng.uniform(0.0, L, n) for _ in range(400)]
    for R in (0.01, 0.5, 3.0):
        e = obs.close_pair_excess(xs, L, R)
        assert abs(e.mean() - 1.0) < 4 * e.std() / math.sqrt(e.size)
    centres = np.arange(n // 2) * (2 * L / n) - 0.01      # the first one crosses 0
    doublets = np.mod(np.concatenate((centres, centres + 0.02)), L)
    for R in (0.03, 0.1):
        e = obs.close_pair_excess([doublets], L, R)[0]
        assert e == pytest.approx((n / 2) / (n * (n - 1) * R / L), rel=1e-12)


def test_correlation_integral_on_a_ring_counts_what_the_periodic_tree_counts():
    """The sorted-positions count on a ring equals scipy's periodic cKDTree pair count, for
    clustered points, points across the seam, ties at exact radii, and tiny N."""
    from scipy.spatial import cKDTree

    rng = np.random.default_rng(5)
    L = 50.0
    cases = [rng.uniform(0, L, 300),
             np.concatenate([rng.normal(10, 0.05, 100), rng.normal(30, 1.0, 100)]) % L,
             np.concatenate([rng.uniform(0, 0.5, 20), rng.uniform(L - 0.5, L, 20)]),
             np.arange(0.0, L, 0.5),               # gaps equal to radii (ties, <= counts them)
             np.array([1.0, 2.0])]
    radii = np.array([0.01, 0.1, 0.5, 1.0, 2.5, 10.0, 24.9])
    for x in cases:
        C = obs.correlation_integral([x], L, radii)
        xx = np.minimum(np.mod(x, L), np.nextafter(L, 0)).reshape(-1, 1)
        tree = cKDTree(xx, boxsize=L)
        want = (tree.count_neighbors(tree, radii) - x.size) / 2.0 / x.size ** 2
        np.testing.assert_array_equal(C, want)
        np.testing.assert_array_equal(obs.correlation_integral([x], L, radii[::-1]),
                                      want[::-1])
