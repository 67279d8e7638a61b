"""The linear noise approximation: the ideal gas, the noise matrices against a long stochastic
simulation of the jump process itself, and the collision window."""

import math

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
from numba import njit

from kinetic import Parameters, VelocityGrid, steady_state
from kinetic.fluctuations.lna import FluctuatingFPB
from kinetic.operators import BathOperator, CollisionOperator


def test_ideal_gas_structure_factor_is_one():
    """r = 1: collisions only exchange velocities (nothing jumps), the bath is in detailed
    balance with the Gaussian: S(k) = 1 at every k and window."""
    for window in (0.0, 3.0):
        f = FluctuatingFPB(Parameters(r=1.0, tau=0.7, T_F=1.3), VelocityGrid(96, 7.0),
                           window=window)
        for k in (0.05, 0.5, 5.0):
            assert abs(f.structure_factor(k) - 1.0) < 1e-8


@njit
def _gillespie(counts, hop_rate, coll_rate, active, hi_t, hi_w, lo_t, lo_w, t_end, dt_sample,
               seed, samples):
    """Exact simulation of the cell-count process: hops k -> k +- 1 at hop_rate[k, dir] per
    particle, pair collisions (cells j, j + d) at coll_rate[d] N_j N_{j+d}, the upper particle
    to hi_t[d] + j (+1 with probability hi_w[d]), the lower to lo_t[d] + j (+1 w.p. lo_w[d]).
    Writes the counts at every dt_sample into samples."""
    np.random.seed(seed)
    nv = counts.shape[0]
    t = 0.0
    next_sample = dt_sample
    s = 0
    props = np.zeros(2 * nv + nv * nv)       # the slots of no channel stay 0
    while s < samples.shape[0]:
        total = 0.0
        for k in range(nv):
            props[2 * k] = hop_rate[k, 0] * counts[k]
            props[2 * k + 1] = hop_rate[k, 1] * counts[k]
            total += props[2 * k] + props[2 * k + 1]
        base = 2 * nv
        for d in range(1, nv):
            for j in range(nv - d):
                p = coll_rate[d] * counts[j] * counts[j + d] if active[d] else 0.0
                props[base + d * nv + j] = p
                total += p
        dt = -math.log(1.0 - np.random.random()) / total
        while t + dt >= next_sample and s < samples.shape[0]:
            samples[s] = counts
            s += 1
            next_sample += dt_sample
        t += dt
        u = np.random.random() * total
        acc = 0.0
        chosen = -1
        for c in range(props.shape[0]):
            acc += props[c]
            if acc > u:
                chosen = c
                break
        if chosen < 0:
            continue
        if chosen < 2 * nv:
            k = chosen // 2
            counts[k] -= 1
            counts[k - 1 if chosen % 2 == 0 else k + 1] += 1
        else:
            d = (chosen - base) // nv
            j = (chosen - base) % nv
            i = j + d
            counts[i] -= 1
            counts[j] -= 1
            counts[j + hi_t[d] + (1 if np.random.random() < hi_w[d] else 0)] += 1
            counts[j + lo_t[d] + (1 if np.random.random() < lo_w[d] else 0)] += 1
    return t


def _simulate_jump_process(p, grid, st, N, n_samples, seed):
    """Cell counts of the homogeneous jump process of N particles, started at the steady
    state, sampled every 0.25: hops at the bath generator's rates, a pair of cells (j, j + d)
    colliding at L dv rate_d P_j P_{j+d} = rate_d N_j N_{j+d} / (N dv) (L = N: unit density)."""
    Lb = BathOperator(p, grid).dense()
    hop = np.zeros((grid.nv, 2))
    for k in range(grid.nv):
        if k > 0:
            hop[k, 0] = Lb[k - 1, k]
        if k < grid.nv - 1:
            hop[k, 1] = Lb[k + 1, k]
    rate, active, hi_t, hi_stencil, lo_t, lo_stencil = CollisionOperator(p, grid).tables
    # the order-2 stencils: two cells from hi_t (lo_t), the second one's weight
    hi_w = np.ascontiguousarray(hi_stencil[:, 1])
    lo_w = np.ascontiguousarray(lo_stencil[:, 1])
    counts = np.rint(st.P * grid.dv * N).astype(np.int64)
    counts[np.argmax(counts)] += N - counts.sum()
    samples = np.zeros((n_samples, grid.nv), dtype=np.int64)
    _gillespie(counts, hop, rate / (N * grid.dv), active, hi_t, hi_w, lo_t, lo_w, 0.0, 0.25, seed,
               samples)
    return samples


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
def test_noise_matrices_against_a_simulation_of_the_jump_process(kernel):
    """N = 600 particles on 16 velocity cells, homogeneous (the mass is fixed): the covariance
    of the cell counts from a long exact simulation of the process the kinetic equation is the
    mean of, against the Lyapunov solution restricted to the mass-conserving subspace, for the
    momentum, energy and fourth-moment fluctuations."""
    p = Parameters(r=0.5, tau=5.0, kernel=kernel)
    grid = VelocityGrid(16, 2.4)
    N = 600
    st = steady_state(p, grid, error_estimate=False)
    f = FluctuatingFPB(p, grid, steady=st)
    L = f.operator(0.0).real
    B = f.noise(0.0) * N                         # length N at density 1: counts
    # the subspace sum(dN) = 0, on which L is invertible
    U = scipy.linalg.null_space(np.ones((1, grid.nv)))
    X = scipy.linalg.solve_continuous_lyapunov(U.T @ L @ U, -(U.T @ B @ U))
    C = U @ X @ U.T
    # the process: hop rates from the bath generator, pair rates rate_d / (L dv) = rate_d/(N dv)
    samples = _simulate_jump_process(p, grid, st, N, 40000, 7)
    S = samples[2000:].astype(float)
    v = grid.v
    for name, w in (("momentum", v), ("energy", v * v), ("fourth", v ** 4)):
        series = S @ w
        x = series - series.mean()
        # the error of a correlated time average of x^2: blocks of 400 samples (100 times
        # the slowest relaxation time, 1/|lambda| < 2.5)
        blocks = (x[: x.size // 400 * 400] ** 2).reshape(-1, 400).mean(axis=1)
        var, err = blocks.mean(), blocks.std(ddof=1) / math.sqrt(blocks.size)
        lna = w @ C @ w
        # tolerance: 4 standard errors plus the LNA's O(1/N) (1/600)
        assert abs(var / lna - 1) < 4 * err / lna + 2.0 / N, (name, var, lna, err)


@pytest.mark.parametrize("params", [Parameters(r=0.7, tau=10.0), Parameters(r=0.5, tau=1.0),
                                    Parameters(r=0.6, tau=5.0, kernel="maxwell")])
def test_long_wavelength_limit_is_fluctuating_hydrodynamics(params):
    """S(k -> 0) = tau T_F / D = T_F / (d(n T_s)/dn): the overdamped density mode driven by the
    bath's momentum noise (collisions conserve momentum); above 1 for a granular gas."""
    from kinetic.fluctuations.lna import structure_factor_k0

    f = FluctuatingFPB(params)
    S0 = structure_factor_k0(params, steady=f.steady)
    assert S0 > 1.0
    assert abs(f.structure_factor(0.01) / S0 - 1) < 2e-3


def test_window_reduces_the_cross_correlations_and_cli(tmp_path):
    """A wide window spreads the partner over many wavelengths (w(k) -> 0): the cross parts
    vanish from L_k and B_k. The CLI reports S(k) and the decay time."""
    import json
    import subprocess
    import sys

    p = Parameters(r=0.7, tau=10.0)
    local = FluctuatingFPB(p)
    wide = FluctuatingFPB(p, window=1e4, steady=local.steady)
    k = 0.3
    assert abs(wide.window_factor(k)) < 1e-3
    assert np.max(np.abs(wide.operator(k) - (local.operator(k) - local.J_cross))) < \
        1e-3 * np.abs(local.J_cross).max()
    out = subprocess.run([sys.executable, "-m", "kinetic", "modes", "--r", "0.7", "--tau", "10",
                          "--k", "0.1,0.5", "--structure-factor", "--window", "2", "--json",
                          "--out", "m.h5"], cwd=tmp_path, capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert len(d["structure_factor"]) == 2 and all(s > 1 for s in d["structure_factor"])
    assert all(0 < t < math.inf for t in d["decay_time"])
    assert len(d["velocity_structure"]) == 2
    bad = subprocess.run([sys.executable, "-m", "kinetic", "modes", "--k", "0", "--structure-"
                          "factor"], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    # the mean shift on a ring, as the API gives it on the same grid
    args = ["--r", "0.7", "--tau", "100", "--nv", "64", "--k", "0.1", "--mean-shift",
            "--window", "0.5", "--length", "200"]
    out = subprocess.run([sys.executable, "-m", "kinetic", "modes", *args, "--json", "--out",
                          "s.h5"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    shift = json.loads(out.stdout)["mean_shift"]
    p = Parameters(r=0.7, tau=100.0)
    api = FluctuatingFPB(p, VelocityGrid.for_parameters(p, 64), window=0.5).mean_shift(200.0)
    assert shift["relative_temperature_shift"] == pytest.approx(
        api.relative_temperature_shift, rel=1e-12)
    assert shift["relative_temperature_shift"] > 0 and shift["length"] == 200.0
    bad = subprocess.run([sys.executable, "-m", "kinetic", "modes", *args[:-1], "-1"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_relaxation_of_the_ideal_gas_is_ornstein_uhlenbeck():
    """r = 1: collisions exchange velocities and leave the density of an ideal gas of
    Ornstein-Uhlenbeck particles, F(k, t)/S(k) = exp(-k^2 T tau^2 (t/tau - 1 + e^{-t/tau}))
    exactly; the velocity grid's error on it is that of the Kramers modes (1e-4 at nv = 256).
    The decay time is the root of that function."""
    p = Parameters(r=1.0, tau=2.0)
    fl = FluctuatingFPB(p)
    for k in (0.05, 0.3, 1.0):
        def exact(t, k=k):
            return math.exp(-k * k * p.T_F * p.tau ** 2 * (t / p.tau - 1 + math.exp(-t / p.tau)))

        times = np.array([0.0, 0.1, 1.0, 3.0, 10.0, 30.0])
        F = fl.intermediate(k, times)
        assert np.abs(F - [exact(t) for t in times]).max() < 5e-4
        root = scipy.optimize.brentq(lambda t, e=exact: e(t) - math.exp(-1), 1e-8, 1e8)
        assert abs(fl.decay_time(k) / root - 1) < 1e-3


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
def test_mean_shift_against_a_simulation_of_the_jump_process(kernel):
    """The next order of the expansion: N = 10 particles on 16 cells, homogeneous. The pairs
    are correlated (covariance C at fixed N, per unit length), so the mean collision rate of
    cells (i, j) carries C_ij / N besides the product of the means: the mean shift
    (B + J) dP = -Q[C / N] (FluctuatingFPB.shift_from_pairs). The simulated <T> (60000 time
    units) against T_kin (1 + dT/T): tolerance 4 standard errors plus the next order, taken as
    (dT/T)^2 (relative order 1/N to the first)."""
    p = Parameters(r=0.5, tau=5.0, kernel=kernel)
    grid = VelocityGrid(16, 2.4)
    N = 10
    st = steady_state(p, grid, error_estimate=False)
    f = FluctuatingFPB(p, grid, steady=st)
    L = f.operator(0.0).real
    U = scipy.linalg.null_space(np.ones((1, grid.nv)))
    X = scipy.linalg.solve_continuous_lyapunov(U.T @ L @ U, -(U.T @ f.noise(0.0) @ U))
    _, dT, _ = f.shift_from_pairs(U @ X @ U.T / N)
    predicted = dT / st.temperature
    assert predicted > 0.05                       # correlated pairs dissipate less
    samples = _simulate_jump_process(p, grid, st, N, 240000, 11)
    T = samples[2000:].astype(float) @ grid.v ** 2 / N
    # blocks of 400 samples: 100 times the slowest relaxation time
    blocks = T[: T.size // 400 * 400].reshape(-1, 400).mean(axis=1)
    measured = blocks.mean() / st.temperature - 1
    err = blocks.std(ddof=1) / math.sqrt(blocks.size) / st.temperature
    assert abs(measured - predicted) < 4 * err + predicted ** 2, (measured, predicted, err)


def test_mean_shift_scales_with_the_particles_per_mean_free_path_and_ring_to_line():
    """At fixed Lambda n the relative shift is c / n (C is of order n, Q[G] of order Lambda n);
    a long ring's mode sum tends to the line's integral (its k = 0 gap is of order one over
    L times the hydrodynamic width); r = 1 has none (the collisions only swap velocities)."""
    grid = VelocityGrid(64, 4.0)
    shifts = {}
    for n in (1.0, 4.0):
        p = Parameters(r=0.5, tau=1.0, density=n, Lambda=1.0 / n)
        f = FluctuatingFPB(p, grid, window=0.5)
        shifts[n] = f.mean_shift(length=200.0)
    c1 = shifts[1.0].relative_temperature_shift
    assert c1 > 0.01
    assert abs(4.0 * shifts[4.0].relative_temperature_shift / c1 - 1) < 1e-6
    f = FluctuatingFPB(Parameters(r=0.5, tau=1.0), grid, window=0.5)
    line = f.mean_shift()
    ring = f.mean_shift(length=5000.0)
    tol = line.quadrature_error["temperature"] + ring.quadrature_error["temperature"]
    assert abs(ring.temperature_shift / line.temperature_shift - 1) < 2e-3 + tol / \
        line.temperature_shift
    ideal = FluctuatingFPB(Parameters(r=1.0, tau=1.0), grid, window=0.5).mean_shift(200.0)
    assert abs(ideal.relative_temperature_shift) < 1e-10
