"""Phase-space free cooling (kinetic.spatial.cooling): the HCS as a fixed point, the linear modes
of the HCS followed by the nonlinear solver, conservation, resume and the configuration."""

import json
import math
import os

import numpy as np
import pytest
import scipy.linalg

from kinetic import Parameters
from kinetic.cli import main
from kinetic.homogeneous.cooling import scaled_grid
from kinetic.linear.hcs import hcs_operator
from kinetic.spatial.cooling import PhaseCoolingSolver, haff_temperature, resolution
from kinetic.spatial.cooling_run import PhaseCoolingRun

from ...contract import call_cli, inside_empty_directory

P07 = Parameters(r=0.7, tau=math.inf)


@pytest.fixture(scope="module")
def grid07():
    return scaled_grid(P07, dc=0.1)


@pytest.fixture(scope="module")
def operator07(grid07):
    return hcs_operator(P07, grid07)


def test_cooling_state_is_a_fixed_point_and_cools_by_haffs_law(grid07):
    """Every cell in the HCS: streaming moves nothing and the local step is the HCS's own
    step, so f stays put to round-off, and T(t) is Haff's law of the same state."""
    sol = PhaseCoolingSolver(P07, 20.0, 8, grid07, rtol=1e-4)
    st = sol.initial_state(temperature=2.0)
    f0 = st.f.copy()
    hcs = sol.cooling_state()
    for _ in range(3):
        sol.advance(st, 1.5)
    assert np.max(np.abs(st.f - f0)) <= 1e-12 * f0.max()
    rec = sol.record(st)
    assert rec["mass"] == pytest.approx(20.0, rel=1e-13)
    haff = haff_temperature(2.0, hcs.cooling_rate, P07, rec["t"])
    assert rec["temperature"] == pytest.approx(float(haff), rel=1e-9)
    assert rec["temperature"] < 0.2                 # it did cool (s = 4.5)


def _mode_rate(sol: PhaseCoolingSolver, op, k: float, s_fit: tuple[float, float],
               steps: int = 10) -> tuple[float, complex]:
    """Start from the HCS plus a small eigenmode of L_k (its top eigenvalue) and fit the growth
    rate of its amplitude (the projection of the e^{ikx} component on the eigenvector)."""
    w, V = scipy.linalg.eig(op.matrix(k))
    top = int(np.argmax(w.real))
    vec = V[:, top]
    fstar = op.f / (op.f.sum() * op.grid.dv)
    eps = min(1e-4 * fstar.max() / np.abs(vec).max(),
              0.5 * float(np.min(fstar / np.maximum(np.abs(vec), 1e-300))))
    phase = np.exp(1j * k * sol.x)
    st = sol.initial_state(perturbation=eps * np.real(vec[None, :] * phase[:, None]))
    s, amp = [], []
    ds = s_fit[1] / steps
    for _ in range(steps):
        sol.advance(st, ds)
        d = st.f - st.f.mean(axis=0)
        s.append(st.s)
        amp.append(abs(np.vdot(vec, (np.conj(phase)[:, None] * d).sum(axis=0))))
    s, amp = np.array(s), np.array(amp)
    keep = s >= s_fit[0]
    return float(np.polyfit(s[keep], np.log(amp[keep]), 1)[0]), complex(w[top])


def test_growing_mode_below_kc_grows_at_its_eigenvalue_with_order_two(grid07, operator07):
    """k = 0.15 / l < k_c = 0.278 / l (r = 0.7): the top eigenvalue of L_k is real and
    positive (about 0.208). The solver's growth rate converges to it at order 2 in dx: the
    observed order from nx = 16 and 32 is at least 1.7, and the Richardson value
    (4 rate_32 - rate_16) / 3 is closer to the eigenvalue than half the nx = 32 error."""
    k = 0.15
    rates = {}
    for nx in (16, 32):
        sol = PhaseCoolingSolver(P07, 2 * math.pi / k, nx, grid07, rtol=1e-5)
        rates[nx], lam = _mode_rate(sol, operator07, k, (6.0, 20.0))
    assert lam.real > 0.1 and abs(lam.imag) < 1e-10
    e16, e32 = rates[16] - lam.real, rates[32] - lam.real
    assert abs(e32) < 0.005 * lam.real
    assert math.log2(abs(e16 / e32)) >= 1.7
    assert abs((4 * rates[32] - rates[16]) / 3 - lam.real) < 0.5 * abs(e32)


def test_mode_above_kc_decays_at_its_eigenvalue(grid07, operator07):
    """k = 0.45 / l > k_c: the top eigenvalues are a damped pair, -0.386 +- 0.199 i; the
    amplitude decays at the real part (nx = 32, 22 cells per wavelength: within 1 %)."""
    k = 0.45
    sol = PhaseCoolingSolver(P07, 2 * math.pi / k, 32, grid07, rtol=1e-4)
    rate, lam = _mode_rate(sol, operator07, k, (6.0, 16.0), steps=8)
    assert lam.real < -0.3
    assert rate == pytest.approx(lam.real, rel=0.01)


def test_perturbed_ring_conserves_mass_momentum_and_the_scaled_energy(grid07):
    """A random 5 % density perturbation on a ring of 200 mean free paths (k_c L / 2 pi = 9
    unstable modes; the growth itself is the eigenmode test's): mass is conserved to
    round-off, the ring's momentum stays zero, the ring's second moment in c is exactly
    fixed, and ln E falls at the recorded cooling rate (trapezoid in s, to the rule's
    error)."""
    sol = PhaseCoolingSolver(P07, 200.0, 32, grid07, rtol=1e-3)
    st = sol.initial_state(random=0.05, seed=3)
    c2 = float((st.f @ sol.equation.c2).sum())
    recs = [sol.record(st)]
    for _ in range(12):
        sol.advance(st, 1.0)
        recs.append(sol.record(st))
    assert recs[-1]["mass"] == pytest.approx(recs[0]["mass"], rel=1e-13)
    assert abs(recs[-1]["momentum"]) <= 1e-12 * recs[-1]["mass"] * math.sqrt(
        recs[-1]["temperature"])
    assert float((st.f @ sol.equation.c2).sum()) == pytest.approx(c2, rel=1e-12)
    s = np.array([r["s"] for r in recs])
    logE = np.log([r["energy"] for r in recs])
    zeta = np.array([r["cooling_rate"] for r in recs])
    predicted = -np.cumsum(np.r_[0.0, 0.5 * (zeta[1:] + zeta[:-1]) * np.diff(s)])
    curvature = np.max(np.abs(np.diff(zeta, 2)))     # the trapezoid's error per interval
    assert np.max(np.abs(logE - logE[0] - predicted)) <= 12 * curvature + 1e-10


def test_resolution_measures_widths_in_cells():
    grid = scaled_grid(P07, dc=0.1)
    c = grid.v
    nx = 40
    density = np.where(np.abs(np.arange(nx) - 20) <= 3, 5.0, 1.0)       # 7 cells at 5x
    width = np.where(density > 1, 0.5, 1.0)                              # colder inside
    f = density[:, None] * np.exp(-0.5 * (c[None, :] / width[:, None]) ** 2)
    res = resolution(f, grid)
    assert res["cluster_width_cells"] == 7
    assert res["thermal_width_cells"] == pytest.approx(0.5 / grid.dv, rel=1e-6)


CONFIG = """[physics]
r = 0.7
tau = "inf"
[grid]
nx = 16
length = 60.0
nv = 146
[initial]
perturbation = {mode = 1, amplitude = 0.01}
[run]
s_end = %s
rtol = 1e-3
[output]
interval = 1.0
"""


def test_cli_run_resumes_bit_for_bit():
    with inside_empty_directory() as d:
        (d / "full.toml").write_text(CONFIG % "4.0")
        code, out, err = call_cli(main, ["run", "full.toml", "--json", "--no-progress",
                                         "--out", "full.h5"])
        assert code == 0, err
        doc = json.loads(out.strip().splitlines()[-1])
        assert doc["s"] == 4.0 and doc["records"] == 5 and doc["mode1_amplitude"] > 0
        (d / "half.toml").write_text(CONFIG % "2.0")
        assert call_cli(main, ["run", "half.toml", "--no-progress", "--out", "r.h5"])[0] == 0
        code, out, err = call_cli(main, ["run", "full.toml", "--resume", "--no-progress",
                                         "--out", "r.h5"])
        assert code == 0, err
        a, b = PhaseCoolingRun.from_file(d / "full.h5"), PhaseCoolingRun.from_file(d / "r.h5")
        assert np.array_equal(a.state.f, b.state.f)
        assert a.state.t == b.state.t and a.state.log_scale == b.state.log_scale
        for key in ("t", "temperature", "density"):
            assert np.array_equal(a.series[key], b.series[key])


@pytest.mark.parametrize("body, named", [
    ('tau = "inf"\n[grid]\nnx = 8\nlength = 10.0\n[run]\nt_end = 1.0\n', "s_end"),
    ('tau = "inf"\nkernel = "maxwell"\n[grid]\nnx = 8\nlength = 10.0\n[run]\ns_end = 1.0\n',
     "hard rods"),
    ('tau = "inf"\n[grid]\nnx = 8\nlength = 10.0\n[run]\ns_end = 1e4\n', "s_end"),
    ('tau = "inf"\n[grid]\nnx = 8\nlength = 10.0\n[run]\ns_end = 1.0\ntransport = '
     '"explicit"\n', "shift"),
    ('tau = 1.0\n[run]\ns_end = 1.0\n', "s_end"),
    ('tau = "inf"\n[grid]\nnx = 8\nlength = 10.0\n[initial]\nperturbation = {flow = "x"}\n'
     '[run]\ns_end = 1.0\n', "flow"),
    # found while writing the above: a string in a bath run's perturbation was a traceback
    ('tau = 1.0\n[grid]\nnx = 8\nlength = 10.0\n[initial]\nperturbation = {mode = 1, '
     'amplitude = "a"}\n[run]\nt_end = 1.0\n', "amplitude"),
    ('tau = 1.0\n[grid]\nnx = 8\nlength = 10.0\n[initial]\nperturbation = {random = 0.1, '
     'seed = -1}\n[run]\nt_end = 1.0\n', "seed"),
])
def test_cli_refuses_what_free_cooling_in_phase_space_does_not_do(body, named):
    with inside_empty_directory() as d:
        (d / "c.toml").write_text("[physics]\n" + body)
        code, out, err = call_cli(main, ["run", "c.toml"])
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and named in lines[0], err
        assert sorted(os.listdir(d)) == ["c.toml"]


@pytest.mark.parametrize("nv", [40, 41])
def test_row_dilation_bands_are_the_dilation_matrix_and_solve_it(nv):
    """Each row's bands are :func:`dilation_matrix` of that row (rough faces included), and
    the solver without pivoting gives LAPACK's banded solution with partial pivoting, at
    small and at large theta."""
    import scipy.linalg

    from kinetic.kernels.dilation import (
        apply_bands,
        banded_form,
        dilation_bands,
        dilation_matrix,
        solve_bands,
    )

    rng = np.random.default_rng(nv)
    cmax = 6.0
    c = np.linspace(-cmax, cmax, nv)
    f = np.exp(-c ** 2 / 2)[None, :] * (1 + 0.3 * rng.random((3, nv)))
    f[1, 30:] = 0.0                                  # a row with rough faces
    bands = dilation_bands(nv, cmax, f)
    for theta in (0.01, 3.0, 300.0):
        Y = solve_bands(bands, theta, f)
        for row in range(3):
            A = dilation_matrix(nv, cmax, f[row])
            assert np.allclose(A @ f[row], apply_bands(bands, f)[row], rtol=0, atol=1e-15)
            ref = scipy.linalg.solve_banded((2, 2), banded_form(A, theta), f[row])
            assert np.allclose(Y[row], ref, rtol=1e-12, atol=1e-14 * np.abs(ref).max())


WAVE = """[physics]
r = 0.5
tau = "inf"
[grid]
nx = 32
length = 200.0
nv = %d
vmax = 8.0
[initial]
perturbation = {mode = 3, amplitude = 1e-5}
[run]
s_end = 35.0
[output]
interval = 5.0
grid_errors = %s
"""


def test_grid_errors_of_a_free_cooling_ring_cover_or_warn():
    """A plain density wave of the cooling state (r = 0.5, mode 3 of L = 200 l, s = 35) on a
    coarse v grid: the grid errors are reported in the JSON and the file; the density
    field's departure from the run on twice the cells in v is within the estimate, and the
    run warns that its waves are unresolved (the estimate is many times the wave)."""
    with inside_empty_directory() as d:
        (d / "c.toml").write_text(WAVE % (64, "true"))
        code, out, err = call_cli(main, ["run", "c.toml", "--json", "--no-progress",
                                         "--out", "c.h5"])
        assert code == 0, err
        doc = json.loads(out.strip().splitlines()[-1])
        (d / "f.toml").write_text(WAVE % (128, "false"))
        code, out, err2 = call_cli(main, ["run", "f.toml", "--json", "--no-progress",
                                          "--out", "f.h5"])
        assert code == 0, err2
        fine = json.loads(out.strip().splitlines()[-1])
        a, b = PhaseCoolingRun.from_file(d / "c.h5"), PhaseCoolingRun.from_file(d / "f.h5")
    assert doc["grid_errors"] == "on" and fine["grid_errors"].startswith("off")
    assert set(a.grid_errors) >= {"density_error_v", "density_error_x"}
    departure = np.sqrt(np.mean((a.series["density"][-1] - b.series["density"][-1]) ** 2))
    assert departure <= doc["density_error"]
    assert "not resolved" in err and any("density grid error" in w for w in doc["warnings"])
