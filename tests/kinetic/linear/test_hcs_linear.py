"""Linear modes of the homogeneous cooling state against their exact k -> 0 values."""

import json
import math

import numpy as np
import pytest

from kinetic.grid import VelocityGrid
from kinetic.homogeneous.cooling import CoolingEquation, scaled_grid
from kinetic.kernels.dilation import with_momentum_identity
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


def plain_operator(op):
    """J + zeta* A' without the scaling identities (the grid's own structure)."""
    eq = CoolingEquation(op.params, op.grid)
    eq.set_dilation(op.f)
    return eq.collision.jacobian(op.f) + op.zeta * with_momentum_identity(
        eq.A.toarray(), op.grid.v, op.f)


def test_temperature_eigenvalue_exact_with_the_identities(rods, rods_coarse):
    """-zeta/2 rests on the scaling of Q, which the grid keeps to second order in dc (the
    plain operator's deviation falls about 4x from dc = 0.2 to 0.1 to 0.05); the rank-two
    correction makes it exact, leaves the mass and the momentum sector as they were, and is
    itself vanishes with dc at least as dc^2."""
    p, g = rods.params, rods.grid
    coarsest = hcs_operator(p, VelocityGrid(2 * round(g.nv / 8), g.vmax))
    ops = (coarsest, rods_coarse, rods)
    dev = []
    for op in ops:
        w = np.linalg.eigvals(plain_operator(op)).real
        dev.append(float(w[np.argmin(np.abs(w + 0.5 * op.zeta))] + 0.5 * op.zeta))
        assert abs(k0_eigenvalues(op)["temperature"] + 0.5 * op.zeta) < 1e-9 * op.zeta
    assert 3.0 < dev[0] / dev[1] < 5.0 and 3.0 < dev[1] / dev[2] < 5.0
    correction = [np.abs(op.base - plain_operator(op)).max() for op in ops]
    assert correction[1] / correction[2] > 3.0 and correction[0] / correction[1] > 3.0
    c = rods.grid.v
    odd = c * rods.f
    assert np.abs((rods.base - plain_operator(rods)) @ odd).max() <= 1e-13 * np.abs(odd).max()


def test_density_wave_response_converges_and_its_error_covers(rods):
    """The start a user makes, a pure density perturbation f* e^{ikx} (r = 0.5, k l = 0.0942,
    s = 35): on the default grid within 5 % of the Richardson limit of the plain operator on
    nv/2 and nv (an independent route, order 2), within its own grid error of it, while the
    plain default grid is more than 30 % off (the spurious O(dc^2 k^2) coupling)."""
    import scipy.linalg

    p = Parameters(r=0.5, tau=math.inf)
    g = scaled_grid(p)
    k, s = 0.0942, [35.0]
    fine = hcs_operator(p, g)
    half = hcs_operator(p, VelocityGrid(g.nv // 2 + g.nv // 2 % 2, g.vmax))

    def response(L, op):
        x = scipy.linalg.expm((L - 1j * k * np.diag(op.grid.v)) * s[0]) @ op.f
        return float(x.sum().real / op.f.sum())

    plain = [response(plain_operator(op), op) for op in (half, fine)]
    reference = plain[1] + (plain[1] - plain[0]) / 3.0
    here = LinearizedFPB(p, k, steady=fine).density_response(s)[0].real
    error = abs(here - LinearizedFPB(p, k, steady=half).density_response(s)[0].real)
    assert abs(here - reference) <= 0.05 * reference, (here, reference)
    assert abs(here - reference) <= error, (here, reference, error)
    assert abs(plain[1] - reference) > 0.3 * reference


@pytest.mark.parametrize("r", [0.1, 0.9])
def test_small_k_density_response_is_euler_hydrodynamics(r):
    """At k l = 0.001 and 0.002, s = 10: the k^2 coefficient of the response (Richardson in
    k removes the k^4 term) equals the exact Euler-order R2(s) within 1e-4 relative; the plain
    operator is further off (the broken cancellation: 8 % at r = 0.1)."""
    import scipy.linalg

    from kinetic.linear.hcs import small_k_density_response

    p = Parameters(r=r, tau=math.inf)
    op = hcs_operator(p, VelocityGrid(200, scaled_grid(p).vmax))
    c, s = op.grid.v, 10.0
    R2 = small_k_density_response(op.zeta, -0.5 * op.zeta, [s])[0]

    def coefficient(L):
        X = [((scipy.linalg.expm((L - 1j * k * np.diag(c)) * s) @ op.f).sum().real
              / op.f.sum() - 1.0) / k ** 2 for k in (1e-3, 2e-3)]
        return (4 * X[0] - X[1]) / 3

    corrected = abs(coefficient(op.base) / R2 - 1)
    assert corrected < 1e-4
    assert abs(coefficient(plain_operator(op)) / R2 - 1) > 3 * corrected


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
