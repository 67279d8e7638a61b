"""Linear modes of the homogeneous cooling state against their exact k -> 0 values."""

import json
import math

import numpy as np
import pytest

from kinetic.grid import VelocityGrid
from kinetic.homogeneous.cooling import CoolingEquation, scaled_grid
from kinetic.linear.hcs import (
    critical_wavenumber,
    exact_k0_eigenvalues,
    hcs_operator,
    k0_eigenvalues,
    largest_growth_rate,
    momentum_mode_curvature,
)
from kinetic.linear.modes import LinearizedFPB
from kinetic.params import ParameterError, Parameters


@pytest.fixture(scope="module")
def rods():
    return hcs_operator(Parameters(r=0.7, tau=math.inf))


@pytest.fixture(scope="module")
def rods_coarse():
    """Twice the default spacing (dc = 0.1): the companion of the error estimates."""
    p = Parameters(r=0.7, tau=math.inf)
    g = scaled_grid(p)
    return hcs_operator(p, VelocityGrid(g.nv // 2 + g.nv // 2 % 2, g.vmax))


@pytest.fixture(scope="module")
def maxwell():
    return hcs_operator(Parameters(r=0.5, tau=math.inf, kernel="maxwell"))


@pytest.mark.parametrize("which", ["rods", "maxwell"])
def test_density_and_momentum_eigenvalues_are_exact_at_k0(which, request):
    """1^T L_0 = 0 and c^T L_0 = (zeta/2) c^T on the discrete operator (conservation of mass
    and momentum by J, the dilation's moment identities), so the density and momentum
    eigenvalues are 0 and zeta/2 to round-off: far inside the issue's 1e-6 zeta."""
    op = request.getfixturevalue(which)
    c, L0, zeta = op.grid.v, op.base, op.zeta
    scale = np.abs(L0).max()
    assert np.abs(L0.sum(axis=0)).max() <= 1e-12 * scale
    assert np.abs(c @ L0 - 0.5 * zeta * c).max() <= 1e-12 * scale * op.grid.vmax
    values = k0_eigenvalues(op)
    exact = exact_k0_eigenvalues(op.params.kernel, zeta)
    for mode in ("density", "momentum"):
        assert abs(values[mode] - exact[mode]) <= 1e-10 * zeta, mode


def test_the_dilation_alone_breaks_the_momentum_value(rods):
    """Without the rank-one term the cooling solver's dilation misses c^T A = c^T / 2 at its
    band edges, its upwind switch and its zero-flux edges: the momentum eigenvalue is then off
    by far more than round-off (what the exact test above would catch)."""
    p = rods.params
    eq = CoolingEquation(p, rods.grid)
    eq.set_dilation(rods.f)
    L0 = eq.collision.jacobian(rods.f) + rods.zeta * eq.A.toarray()
    w = np.linalg.eigvals(L0).real
    assert np.min(np.abs(w - 0.5 * rods.zeta)) > 1e-7 * rods.zeta


def test_temperature_eigenvalue_within_its_grid_error_at_order_two(rods, rods_coarse):
    """-zeta/2 rests on the scaling of Q, which the grid keeps to second order in dc: the
    deviation at the default dc is below |lambda(dc) - lambda(2 dc)| (the package's error
    estimate), and it falls about 4x from dc = 0.2 to 0.1 to 0.05."""
    p, g = rods.params, rods.grid
    coarsest = hcs_operator(p, VelocityGrid(2 * round(g.nv / 8), g.vmax))
    lam = [k0_eigenvalues(op)["temperature"] for op in (coarsest, rods_coarse, rods)]
    dev = [x + 0.5 * op.zeta for x, op in zip(lam, (coarsest, rods_coarse, rods), strict=True)]
    assert abs(dev[2]) <= abs(lam[2] - lam[1])
    assert 3.0 < dev[0] / dev[1] < 5.0 and 3.0 < dev[1] / dev[2] < 5.0
    assert abs(dev[2]) < 2e-3 * rods.zeta


def test_maxwell_temperature_value_converges_with_the_range(maxwell):
    """Maxwell molecules: 0 for the temperature mode too. Their HCS has the power-law tail
    2 / (pi (1 + c^2)^2), so the truncated range sets this value's error: doubling cmax cuts
    it by more than half."""
    p, g = maxwell.params, maxwell.grid
    wide = hcs_operator(p, VelocityGrid(2 * g.nv, 2 * g.vmax))
    here, there = (abs(k0_eigenvalues(op)["temperature"]) for op in (maxwell, wide))
    assert there < 0.5 * here and here < 0.02 * maxwell.zeta


def test_critical_wavenumber_is_where_the_top_growth_rate_changes_sign(rods_coarse):
    op = rods_coarse
    kc = critical_wavenumber(op.params, op=op, error_estimate=False)
    assert abs(largest_growth_rate(op, kc.k_c)) < 1e-8 * op.zeta
    assert largest_growth_rate(op, 0.9 * kc.k_c) > 0 > largest_growth_rate(op, 1.1 * kc.k_c)
    assert largest_growth_rate(op, 0.0) == pytest.approx(0.5 * op.zeta, rel=1e-10)
    # the k^2 coefficient by perturbation theory against the eigenvalues at small k
    # (Richardson on k = 0.01, 0.02: the k^4 term cancels)
    lam = [(largest_growth_rate(op, k) - 0.5 * op.zeta) / k ** 2 for k in (0.01, 0.02)]
    lam2 = momentum_mode_curvature(op)
    assert (4 * lam[0] - lam[1]) / 3 == pytest.approx(lam2, rel=1e-4)
    assert kc.hydrodynamic_k_c == pytest.approx(math.sqrt(-0.5 * op.zeta / lam2))


def test_linearized_fpb_for_tau_inf(rods_coarse):
    """The public operator: at k = 0 the three hydrodynamic modes are named, and the density
    response keeps the mass exactly (1^T L_0 = 0)."""
    rods = rods_coarse
    lin = LinearizedFPB(rods.params, 0.0, steady=rods)
    labels = [m.label for m in lin.modes(3)]
    assert labels == ["momentum", "density", "energy"]
    resp = lin.density_response([1.0, 5.0])
    assert np.allclose(resp, 1.0, rtol=0, atol=1e-12)
    assert abs(LinearizedFPB(rods.params, 0.2, steady=rods).eigenvalues()[0].real
               - largest_growth_rate(rods, 0.2)) < 1e-12
    with pytest.raises(ParameterError):
        lin.diffusion_coefficient()
    with pytest.raises(ParameterError):
        LinearizedFPB(rods.params, 1e300, steady=rods)


def test_cli_modes_tau_inf(tmp_path, capsys, monkeypatch):
    """In process (the subprocess contract is tests/kinetic/test_contract.py's)."""
    from kinetic.cli import main

    monkeypatch.chdir(tmp_path)
    code = main(["modes", "--tau", "inf", "--r", "0.7", "--nv", "292", "--k", "0,0.2",
                 "--json", "--no-plot"])
    out = capsys.readouterr()
    assert code == 0, out.err
    d = json.loads(out.out)
    dev = d["k0_deviation_over_zeta"]
    assert abs(dev["density"]) < 1e-10 and abs(dev["momentum"]) < 1e-10
    assert d["growth_rate"][0] == pytest.approx(0.5 * d["zeta"], rel=1e-10)
    assert d["labels"][0][:3] == ["momentum", "density", "energy"]
    for bad in (["--tau", "inf", "--k", "0.1", "--structure-factor"],
                ["--tau", "10", "--k", "0.1", "--critical"]):
        code = main(["modes", *bad, "--no-plot"])
        err = capsys.readouterr().err
        assert code == 2 and len(err.strip().splitlines()) == 1, err
