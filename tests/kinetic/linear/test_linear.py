"""The linearised operator L_k: conservation at k = 0, the exact Kramers spectrum at r = 1, the
exact density response of free Brownian particles, the diffusion coefficient against the
moment closure, and the command line."""

import json
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from kinetic import Parameters, VelocityGrid, steady_state
from kinetic.linear.modes import LinearizedFPB, closure_diffusion, kramers_eigenvalues


@pytest.mark.parametrize("kernel", ["hard-rods", "maxwell"])
def test_k0_conservation_null_vector_and_momentum(kernel):
    p = Parameters(r=0.6, tau=5.0, kernel=kernel)
    op = LinearizedFPB(p, 0.0)
    L = op.matrix.real
    scale = np.abs(L).max()
    assert np.max(np.abs(L.sum(axis=0))) < 1e-12 * scale          # 1^T L_0 = 0: mass
    w = op.eigenvalues()
    assert abs(w[0]) < 1e-10 * scale                               # the density branch
    # the null vector is dP_s/dn (a central difference of two steady solves), not P0
    h = 1e-4
    grid = op.grid
    Pp = steady_state(replace(p, density=1 + h), grid, error_estimate=False).P
    Pm = steady_state(replace(p, density=1 - h), grid, error_estimate=False).P
    dP = (Pp - Pm) / (2 * h)
    r0 = op.null_vector()
    assert np.max(np.abs(r0 - dP)) < 1e-6 * np.max(np.abs(dP))
    # P0 is not null: L_0 P0 = Q(P0, P0), ten orders above the null vector's residual
    resid = np.max(np.abs(op.base @ r0)) / np.max(np.abs(r0))
    assert np.max(np.abs(op.base @ op.P0)) / op.P0.max() > 1e8 * resid
    # momentum: conserved by collisions, removed by the bath at 1/tau
    mom = [m for m in op.modes(4) if m.label == "momentum"]
    assert len(mom) == 1 and abs(mom[0].eigenvalue.real * p.tau + 1) < 1e-3


def test_kramers_spectrum_at_r1_second_order():
    """r = 1: Q = 0 and L_k is the Kramers operator, spectrum -n/tau - T_F tau k^2."""
    p = Parameters(r=1.0, tau=1.0, T_F=1.0)
    vmax = VelocityGrid.for_parameters(p).vmax
    exact = kramers_eigenvalues(0.5, 1.0, 1.0, 6)
    errors = []
    for nv in (256, 512, 1024):
        w = LinearizedFPB(p, 0.5, VelocityGrid(nv, vmax)).eigenvalues()[:6]
        assert np.max(np.abs(w.imag)) < 1e-8
        errors.append(np.max(np.abs(w.real / exact - 1)))
    assert errors[0] < 1e-3 and errors[2] < 1e-4, errors
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.8) & (orders < 2.2)), (errors, orders)


def test_density_response_of_free_brownian_particles_is_exact():
    """r = 1: particles are independent Ornstein-Uhlenbeck walkers started in equilibrium, so
    n_k(t)/n_k(0) = exp(-k^2 T tau^2 (t/tau - 1 + exp(-t/tau))) (the displacement's variance)."""
    p = Parameters(r=1.0, tau=2.0, T_F=0.7)
    k = 0.8
    times = np.array([0.0, 0.3, 1.0, 4.0, 10.0])
    op = LinearizedFPB(p, k, VelocityGrid(512, VelocityGrid.for_parameters(p).vmax))
    got = op.density_response(times)
    exact = np.exp(-k * k * 0.7 * 4.0 * (times / 2.0 - 1 + np.exp(-times / 2.0)))
    assert np.max(np.abs(got.imag)) < 1e-12
    assert np.max(np.abs(got.real - exact)) < 2e-4, (got.real, exact)


@pytest.mark.parametrize("params", [Parameters(r=0.7, tau=100.0), Parameters(r=0.3, tau=1.0),
                                    Parameters(r=0.5, tau=10.0, kernel="maxwell")])
def test_diffusion_coefficient_perturbation_closure_and_eigenvalues_agree(params):
    """D from the exact second-order perturbation of the discrete operator, from the moment
    closure tau d(n T_s)/dn (exact at order k^2 for the continuous equations; on the grid the
    bath's momentum relaxation differs from 1/tau at O(dv^2): 4e-5 at the paper's parameters,
    3e-4 at r = 0.3, tau = 1) and from the density branch at small k."""
    op = LinearizedFPB(params, 0.0)
    D = op.diffusion_coefficient()
    assert abs(closure_diffusion(params, op.grid) / D - 1) < 1e-3
    k = 1e-3
    lam = LinearizedFPB(params, k, steady=op.steady).eigenvalues()[0]
    assert abs(-lam.real / (k * k) / D - 1) < 1e-3
    if params.kernel == "maxwell":
        # closed form: T_s(n) = T_F / (1 + a n), a = tau Lambda (1 - r^2)/4
        a = params.tau * params.Lambda * (1 - params.r ** 2) / 4
        assert abs(D / (params.tau * params.T_F / (1 + a) ** 2) - 1) < 1e-3


def test_cli_modes_json_and_bad_input(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "kinetic", "modes", *args], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)

    out = run("--r", "1", "--tau", "1", "--tf", "1", "--k", "0.5", "--json")
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    ev = np.array(d["eigenvalues"][0])
    assert ev.shape[0] >= 8
    exact = kramers_eigenvalues(0.5, 1.0, 1.0, 6)          # the leading six
    assert np.max(np.abs(ev[:6, 0] / exact - 1)) < 1e-3 and d["stable"]
    out = run("--k", "0,0.1", "--times", "0,5", "--json", "--out", "m.h5")
    d = json.loads(out.stdout)
    assert out.returncode == 0 and d["stable"] and len(d["density_response"][1]) == 2
    assert abs(d["density_response"][0][1][0] - 1) < 1e-9       # k = 0: mass conserved
    assert (tmp_path / "m.h5").exists() and (tmp_path / "m.png").exists()
    # (tau = inf is the cooling state's operator, tests/kinetic/test_hcs_linear.py)
    for bad in (["--k", "abc"], [], ["--k", "0.1", "--times", "-1"], ["--k", "0.1",
                                                                        "--critical"]):
        out = run(*bad)
        lines = out.stderr.strip().splitlines()
        assert out.returncode == 2 and len(lines) == 1 and "Traceback" not in out.stderr, bad
    assert math.isfinite(d["diffusion_coefficient"])
