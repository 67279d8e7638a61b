"""The isotropic homogeneous equation in d = 2, 3 (kinetic.isotropic): exact conservation and
positivity of the discrete collision integral, the exactness of the bath and the dilation,
identities of the rules, the states against the Gaussian and Sonine theory, and the grid error
against finer grids."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from kinetic.isotropic.operators import (
    IsotropicCollision,
    SpeedGrid,
    bath_generator,
    dilation_matrix,
    discrete_gaussian,
    gaussian_dissipation,
)
from kinetic.isotropic.steady import isotropic_state, mass_beyond
from kinetic.params import ParameterError, Parameters

CASES = [(2, "hard-spheres"), (2, "random-direction"), (3, "hard-spheres"),
         (3, "random-direction")]


def _random_state(grid: SpeedGrid, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return discrete_gaussian(grid, 1.0) * rng.uniform(0.2, 1.8, grid.nodes + 1)


@pytest.mark.parametrize("dim,rule", CASES)
@pytest.mark.parametrize("r", [0.1, 0.6, 1.0])
def test_collisions_conserve_mass_and_only_dissipate_energy(dim, rule, r):
    """sum Q = 0 to round-off for any state; sum v^2 Q = 0 at r = 1 and < 0 below; the gain
    tables are non-negative (so the gain of a non-negative state is)."""
    grid = SpeedGrid(32, 7.0, dim)
    coll = IsotropicCollision(grid, r, rule)
    assert coll.gain.min() >= 0.0 and coll.rate.min() >= 0.0
    for seed in range(3):
        m = _random_state(grid, seed)
        Q = coll(m)
        scale = float(np.abs(m * (coll.rate @ m)).sum())
        assert abs(Q.sum()) <= 1e-13 * scale
        energy = float(grid.v ** 2 @ Q)
        if r == 1.0:
            assert abs(energy) <= 1e-13 * scale * grid.vmax ** 2
        else:
            assert energy < 0
        # the Jacobian is exact: Q is quadratic, so Q(m + e) - Q(m) - J e = Q(e)
        e = 1e-3 * _random_state(grid, seed + 10)
        assert np.allclose(coll(m + e) - Q - coll.jacobian(m) @ e, coll(e), atol=1e-15 * scale)


def test_elastic_hard_spheres_scatter_isotropically():
    """In d = 3 elastic hard spheres with the impact direction weighted by g . s scatter
    isotropically, so at r = 1 their tables are those of the random-direction rule."""
    grid = SpeedGrid(24, 6.0, 3)
    hs = IsotropicCollision(grid, 1.0, "hard-spheres", window_nodes=16)
    rd = IsotropicCollision(grid, 1.0, "random-direction", window_nodes=16)
    assert np.allclose(hs.gain, rd.gain, rtol=0, atol=1e-14 * hs.gain.max())


@pytest.mark.parametrize("dim,rule", CASES)
def test_dissipation_of_a_gaussian_converges_to_the_exact_one(dim, rule):
    """W of the discrete Gaussian against Lambda n (1 - r^2) <|g|^3> <mu^2> / 8: second order
    in the spacing (the error falls about 4x per halving)."""
    p = Parameters(r=0.7, tau=1.0)
    exact = gaussian_dissipation(p, dim, rule, 1.0)
    errors = []
    for nodes in (32, 64):
        grid = SpeedGrid(nodes, 8.0, dim)
        m = discrete_gaussian(grid, 1.0)
        errors.append(abs(IsotropicCollision(grid, 0.7, rule).dissipation(m) - exact) / exact)
    assert errors[1] < 2e-3 and errors[1] < errors[0] / 2.5, errors


@pytest.mark.parametrize("dim", [2, 3])
def test_bath_is_an_exact_energy_conserving_generator(dim):
    """Columns sum to zero (mass), off-diagonals >= 0 (positivity), the discrete Gaussian is its
    null vector, and d<v^2>/dt = (2/tau)(d T_F - <v^2>) holds for any state to round-off."""
    grid = SpeedGrid(48, 6.0, dim)
    tau, T_F = 2.5, 0.8
    B = bath_generator(grid, tau, T_F)
    assert np.abs(B.sum(axis=0)).max() <= 1e-12 * np.abs(B).max()
    assert (B - np.diag(np.diag(B))).min() >= 0.0
    pi = discrete_gaussian(grid, T_F)
    assert np.abs(B @ pi).max() <= 1e-13 * np.abs(B).max() * pi.max()
    m = _random_state(grid, 4)
    v2 = grid.v ** 2
    assert v2 @ (B @ m) == pytest.approx(2.0 / tau * (dim * T_F * m.sum() - v2 @ m),
                                         rel=1e-11)


@pytest.mark.parametrize("dim", [2, 3])
def test_dilation_conserves_mass_and_grows_the_energy_at_its_rate(dim):
    """sum A m = 0 to round-off for any state, and sum v^2 A m = sum v^2 m (d<c^2>/ds = <c^2>
    per unit zeta) but for the upwind last face: to round-off for a Gaussian, and within
    1e-11 for rough states whose density at the edge is 1e-17 of the peak (M^-1 of a rough
    m rings up to the edge); A of a Gaussian is its exact dilation to O(h^2)."""
    grid = SpeedGrid(40, 9.0, dim)
    A = dilation_matrix(grid)
    v2 = grid.v ** 2
    g = discrete_gaussian(grid, 1.0)
    assert v2 @ (A @ g) == pytest.approx(v2 @ g, rel=2e-14)
    for seed in range(3):
        m = _random_state(grid, seed)
        assert abs((A @ m).sum()) <= 1e-14 * m.sum()
        assert v2 @ (A @ m) == pytest.approx(v2 @ m, rel=1e-11)
    # d/ds of the Gaussian of variance T under the dilation is d/dT of it at the rate T:
    # A g_T = T dg_T/dT, here by a difference of discrete Gaussians
    errors = []
    for nodes in (32, 64):
        grid = SpeedGrid(nodes, 9.0, dim)
        g = discrete_gaussian(grid, 1.0)
        dg = (discrete_gaussian(grid, 1.0 + 1e-5) - discrete_gaussian(grid, 1.0 - 1e-5)) / 2e-5
        errors.append(np.abs(dilation_matrix(grid) @ g - dg).max() / np.abs(dg).max())
    assert errors[1] < 2e-2 and errors[1] < errors[0] / 3, errors


@pytest.mark.parametrize("dim,rule", CASES)
def test_elastic_states_are_maxwellians(dim, rule):
    """r = 1: the driven state is the bath's Maxwellian (T = T_F to round-off: the bath's energy
    rate is exact and there is no dissipation) and a2 = 0 within its grid error; the cooling
    state does not cool (zeta = 0) and is Gaussian within its grid error."""
    driven = isotropic_state(Parameters(r=1.0, tau=0.7, T_F=1.3), dim, rule,
                             SpeedGrid(48, 10.0, dim))
    assert driven.converged
    assert driven.temperature == pytest.approx(1.3, rel=1e-12)
    assert abs(driven.a2) <= max(driven.errors["a2"], 1e-12) * 1.5
    cooling = isotropic_state(Parameters(r=1.0, tau=math.inf), dim, rule,
                              SpeedGrid(48, 8.0, dim))
    assert cooling.converged and abs(cooling.cooling_rate) < 1e-12
    assert abs(cooling.a2) < 3e-3


@pytest.mark.parametrize("dim,rule", [(2, "hard-spheres"), (3, "hard-spheres")])
def test_cooling_rate_obeys_the_first_sonine_relation(dim, rule):
    """zeta* = zeta_Gauss (1 + 3 a2 / 16) for hard spheres and disks (van Noije and Ernst
    1998) holds to O(a2^2): within 1e-3 relative at r = 0.9 (a2 of about -0.02)."""
    s = isotropic_state(Parameters(r=0.9, tau=math.inf), dim, rule)
    gauss = (2.0 / dim) * gaussian_dissipation(Parameters(r=0.9, tau=math.inf), dim, rule, 1.0)
    assert s.cooling_rate == pytest.approx(gauss * (1 + 3 * s.a2 / 16), rel=1e-3)
    assert s.negative_mass <= 1e-12


def test_driven_energy_balance_is_exact_and_the_error_estimate_covers_the_error():
    """The driven state's energy balance (d / tau)(T_F - T) = W holds to the solve's residual;
    the reported grid errors of T and a2 (the difference from the half grid) cover the
    actual error against a grid four times finer."""
    p = Parameters(r=0.7, tau=1.0)
    s = isotropic_state(p, 3, "hard-spheres", SpeedGrid(48, 7.0, 3))
    fine = isotropic_state(p, 3, "hard-spheres", SpeedGrid(192, 7.0, 3), error_estimate=False)
    assert abs(s.energy_balance_residual) < 1e-10
    for key in ("temperature", "a2"):
        assert abs(getattr(s, key) - getattr(fine, key)) <= s.errors[key], key


def test_the_state_is_smooth_at_the_origin():
    """f at the lowest speeds follows its neighbours (the theta rule resolves the collisions
    that leave a particle at rest): the cooling state's peak is at v = 0, within 2 %."""
    for dim, rule in CASES:
        s = isotropic_state(Parameters(r=0.9, tau=math.inf), dim, rule,
                            SpeedGrid(128, 8.0, dim), error_estimate=False)
        f = s.density()
        assert f[:4].max() / f.max() > 0.999 and f[1] / f[0] > 0.98, (dim, rule, f[:4])


def test_tail_is_held_to_the_floor_and_the_tail_mass_is_exact_for_a_gaussian():
    s = isotropic_state(Parameters(r=0.7, tau=math.inf), 3, "hard-spheres",
                        SpeedGrid(64, 6.0, 3), error_estimate=False)
    assert s.edge_ratio <= 1e-12 and s.grid.vmax > 6.0
    grid = SpeedGrid(400, 10.0, 3)
    m = discrete_gaussian(grid, 1.0)
    # the mass of a Maxwellian beyond 3 thermal speeds in d = 3: erfc(3/sqrt2) + ...
    x = 3.0
    exact = math.erfc(x / math.sqrt(2)) + math.sqrt(2 / math.pi) * x * math.exp(-x * x / 2)
    assert mass_beyond(grid, m, 3.0) == pytest.approx(exact, rel=2e-3)


@pytest.mark.parametrize("bad,message", [
    (dict(dim=4), "dim = 4 is invalid"),
    (dict(dim=2, rule="soft"), "rule = 'soft' is invalid"),
])
def test_bad_dimension_or_rule_is_refused(bad, message):
    with pytest.raises(ParameterError, match=message):
        isotropic_state(Parameters(r=0.7, tau=1.0), bad["dim"], bad.get("rule", "hard-spheres"))


@pytest.mark.parametrize("argv,message", [
    (["--dim", "4"], "dim = 4 is invalid"),
    (["--dim", "2", "--rule", "soft"], "rule = 'soft' is invalid"),
    (["--rule", "hard-spheres"], "--rule is for --dim 2 or 3"),
    (["--dim", "3", "--kernel", "maxwell"], "--kernel maxwell is for --dim 1"),
    (["--dim", "3", "--nv", "4"], "nv = 4 is invalid"),
])
def test_cli_refuses_bad_input_in_one_line(argv, message, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "kinetic", "steady", *argv, "--out",
                           str(tmp_path / "x.h5")], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and message in proc.stderr
    assert not (tmp_path / "x.h5").exists()


def test_cli_writes_the_state_and_its_json(tmp_path):
    import json

    import h5py

    out = tmp_path / "c.h5"
    proc = subprocess.run([sys.executable, "-m", "kinetic", "steady", "--dim", "3", "--tau",
                           "inf", "--r", "0.8", "--nv", "48", "--out", str(out), "--json"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["dim"] == 3 and summary["rule"] == "hard-spheres"
    assert summary["a2_error"] > 0 and summary["cooling_rate"] > 0
    with h5py.File(out) as f:
        assert f.attrs["kind"] == "isotropic-cooling-state" and "version" in f.attrs
        assert json.loads(f.attrs["grid"])["dim"] == 3
        assert f["m"][()].sum() == pytest.approx(1.0, rel=1e-12)
    assert out.with_suffix(".png").exists()
