"""Free cooling in self-similar variables and the homogeneous cooling state (HCS).

References are exact: the 1D inelastic Maxwell model's moment equations (every even moment
obeys a closed linear system) and its scaling solution 2/(pi (1+c^2)^2), Haff's law, the
fixed-point property of the scheme, and the dilation operator's discrete identities.
"""

import math

import numpy as np
import pytest

from kinetic import Parameters, VelocityGrid, load, save_run
from kinetic.homogeneous.cooling import (
    CoolingEquation,
    cooling_state,
    maxwell_scaling_solution,
    maxwell_scaling_tail_mass,
    scaled_grid,
)
from kinetic.homogeneous.cooling_run import FreeCoolingSolver
from kinetic.kernels.dilation import dilation_matrix


def maxwell_moments(r: float, t: float) -> tuple[float, float]:
    """T(t)/T0 and the kurtosis of the 1D inelastic Maxwell model from a Gaussian (Lambda n = 1).

    A particle's velocity after a collision is q v + p w (p = (1-r)/2, q = (1+r)/2, w an
    independent partner), at rate 1, so d<v^2>/dt = -(1 - p^2 - q^2) <v^2> and
    d<v^4>/dt = -(1 - p^4 - q^4) <v^4> + 6 p^2 q^2 <v^2>^2; with 1 - p^2 - q^2 = 2pq the
    kurtosis is K = (K0 + 3) exp(2 p^2 q^2 t) - 3, K0 = 3."""
    p, q = (1 - r) / 2, (1 + r) / 2
    return math.exp(-2 * p * q * t), 6.0 * math.exp(2 * p * p * q * q * t) - 3.0


def test_dilation_identities_and_order():
    """A = -(1/2) d(cf)/dc: columns sum to zero (mass), second order on a Gaussian, where
    A f = -(1/2)(1 - c^2) f exactly."""
    errors = []
    for nv in (160, 320, 640):
        g = VelocityGrid(nv, 8.0)
        A = dilation_matrix(nv, 8.0)
        assert np.max(np.abs(np.asarray(A.sum(axis=0)))) < 1e-12 * abs(A).max()
        f = np.exp(-0.5 * g.v ** 2) / math.sqrt(2 * math.pi)
        exact = -0.5 * (1 - g.v ** 2) * f
        errors.append(np.max(np.abs(A @ f - exact)))
        eq = CoolingEquation(Parameters(r=0.5, tau=math.inf), g)
        eq.set_dilation(f)
        assert abs(eq.w @ f - eq.c2 @ (eq.A @ f)) < 1e-13
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(orders > 1.9), (errors, orders)


def test_maxwell_free_cooling_follows_the_exact_moment_equations():
    """Defaults, r = 0.5, to t = 8 across several range extensions: the kurtosis within 1e-3
    of the exact moment equation (it doubles), T exact (for Maxwell molecules W = (1-r^2)/2 T
    for any shape), mass exact, nothing lost silently."""
    p = Parameters(r=0.5, tau=math.inf, kernel="maxwell")
    run = FreeCoolingSolver(p).run(8.0, interval=1.0, progress=False)
    s = run.series
    for t, T, K in zip(s["t"], s["temperature"], s["kurtosis"], strict=True):
        T_x, K_x = maxwell_moments(0.5, t)
        assert abs(T / T_x - 1) < 1e-9, t
        assert abs(K / K_x - 1) < 1e-3, (t, K, K_x)
    assert np.max(np.abs(s["density"] - 1)) < 1e-12
    assert s["nv"][-1] > s["nv"][0]                 # the range followed the tail
    assert run.warnings == []
    assert np.max(s["tail_fraction"]) < 1e-6


def test_cooling_state_is_the_fixed_point_of_free_cooling():
    """r = 0.3 (< 1/3: odd pairs up to d = 3 unresolved): a long free-cooling run ends on the
    Newton cooling state, whose cooling rate gives Haff's law."""
    p = Parameters(r=0.3, tau=math.inf)
    hcs = cooling_state(p)
    assert hcs.converged and hcs.residual < 1e-10
    run = FreeCoolingSolver(p).run(1e6, interval=1e5, progress=False)
    s = run.series
    assert abs(s["kurtosis"][-1] - hcs.kurtosis) < 1e-8
    assert abs(s["cooling_rate"][-1] / hcs.cooling_rate - 1) < 1e-8
    late = s["t"] >= 2e5
    haff = 4.0 / (hcs.cooling_rate * s["t"][late]) ** 2
    assert np.max(np.abs(s["temperature"][late] / haff - 1)) < 1e-4


def test_hcs_kurtosis_converges_monotonically_with_an_honest_estimate():
    """r = 0.1: every odd separation d < 10 was unresolved once (a band of ten cells left
    without collisions, non-monotone in nv). Now the kurtosis converges monotonically at
    second order, and the estimate covers the error against the finest grid."""
    p = Parameters(r=0.1, tau=math.inf)
    cmax = scaled_grid(p).vmax
    res = [cooling_state(p, VelocityGrid(2 * round(cmax / dc), cmax))
           for dc in (0.2, 0.1, 0.05, 0.025)]
    K = np.array([r.kurtosis for r in res])
    d = np.diff(K)
    assert np.all(d > 0) or np.all(d < 0), K
    assert np.all(np.abs(d[1:]) < np.abs(d[:-1]) / 3), K
    for r in res[1:-1]:
        assert abs(r.kurtosis - K[-1]) <= r.kurtosis_error, (r.kurtosis, r.kurtosis_error, K)
    # the unresolved pairs' missing dissipation falls at least as dc^3
    miss = np.array([r.missing_dissipation for r in res])
    assert np.all(np.log2(miss[:-1] / miss[1:]) > 2.9), miss


def test_maxwell_cooling_state_approaches_the_exact_scaling_solution():
    """The grid state converges to 2/(pi (1+c^2)^2) as the range grows (the truncated energy
    tail is 4/(pi cmax)); the kurtosis is reported infinite and the grid value grows with
    cmax; the tail masses approach the exact ones."""
    p = Parameters(r=0.5, tau=math.inf, kernel="maxwell")
    errs = []
    for cmax in (20.0, 40.0):
        st = cooling_state(p, VelocityGrid(int(20 * cmax), cmax), error_estimate=False)
        c = st.c
        core = np.abs(c) < 3
        errs.append(np.max(np.abs(st.f[core] / maxwell_scaling_solution(c[core]) - 1)))
        assert st.kurtosis == math.inf and any("infinite" in w for w in st.warnings)
        assert abs(st.cooling_rate - (1 - 0.5 ** 2) / 2) < 1e-12
        assert abs(st.tail_mass_3 / maxwell_scaling_tail_mass(3.0) - 1) < 4.0 / cmax
    assert errs[1] < 0.6 * errs[0] and errs[1] < 0.07, errs


def test_no_overflow_at_extreme_times_and_resume_bit_for_bit(tmp_path):
    """Hard rods to t = 1e20 (T ~ 1e-39): the scaled state stays of order one; a run
    stopped at t = 1e10 and resumed from its file ends bit for bit on the uninterrupted one."""
    p = Parameters(r=0.7, tau=math.inf)
    full = FreeCoolingSolver(p).run(1e20, interval=1e19, progress=False)
    s = full.series
    assert np.all(np.isfinite(s["log_temperature"])) and s["temperature"][-1] > 0
    hcs = cooling_state(p, error_estimate=False)
    assert abs(s["kurtosis"][-1] - hcs.kurtosis) < 1e-8
    assert abs(s["temperature"][-1] * (hcs.cooling_rate * 1e20) ** 2 / 4 - 1) < 1e-6
    part = FreeCoolingSolver(p).run(2e19, interval=1e19, progress=False)
    save_run(part, tmp_path / "c.h5")
    back = load(tmp_path / "c.h5")
    rest = FreeCoolingSolver(p).run(1e20, back.checkpoint, interval=1e19, progress=False,
                                    initial_records=back)
    for k in ("t", "log_temperature", "kurtosis"):
        assert np.array_equal(rest.series[k], s[k]), k
    assert np.array_equal(rest.checkpoint.f, full.checkpoint.f)


@pytest.mark.parametrize("r", [0.9, 0.5])
def test_cooling_state_error_estimate_is_honest(r):
    """The estimate at the default spacing covers the difference to a grid four times finer
    and is not more than 10 times pessimistic."""
    p = Parameters(r=r, tau=math.inf)
    st = cooling_state(p)
    g = scaled_grid(p)
    fine = cooling_state(p, VelocityGrid(4 * g.nv, g.vmax), error_estimate=False)
    err = abs(st.kurtosis - fine.kurtosis)
    assert err <= st.kurtosis_error <= 10 * max(err, 1e-6), (err, st.kurtosis_error)


def test_near_elastic_cooling_state_converges_on_its_default_grid_with_error_estimates():
    """Above r = 0.9 the default spacing follows the HCS's two narrowing peaks (88 cells per
    width): at r = 0.97 the state and its companion at twice the spacing converge, so every
    number has a finite error estimate; the kurtosis falls towards the two-delta limit 1
    (1D elastic collisions only exchange velocities, so nothing rounds the peaks off)."""
    from kinetic.homogeneous.cooling import cooling_state, default_dc, peak_width, scaled_grid

    p = Parameters(r=0.97, tau=math.inf)
    grid = scaled_grid(p)
    assert grid.dv == pytest.approx(default_dc(p), rel=0.01) and grid.dv < 0.05
    assert peak_width(p.r) / grid.dv == pytest.approx(88.0, rel=0.01)
    st = cooling_state(p, grid)
    assert st.converged and not st.warnings
    assert 0 < st.kurtosis_error < 0.05 and 0 < st.cooling_rate_error < 1e-3 * st.cooling_rate
    assert 1.0 < st.kurtosis < 1.6
    half = st.f[grid.v > 0] > 0.5 * st.f.max()
    assert half.sum() * grid.dv == pytest.approx(peak_width(p.r), rel=0.1)
