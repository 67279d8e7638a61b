"""Time stepping of the isotropic equation in d = 2, 3 (kinetic.isotropic.run): the exact
temperature of the elastic driven gas, the direct solves as the long-time limits, Haff's law,
conservation to round-off, bit-for-bit resume, and ``kinetic run`` with ``[physics] dim``."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import h5py
import numpy as np
import pytest

from kinetic.io.hdf5 import load_isotropic_run, save_isotropic_run
from kinetic.isotropic.operators import SpeedGrid
from kinetic.isotropic.run import IsotropicSolver, uniform_ball
from kinetic.isotropic.steady import isotropic_state
from kinetic.params import ParameterError, Parameters


@pytest.mark.parametrize("dim,rule", [(2, "hard-spheres"), (3, "random-direction")])
def test_elastic_driven_temperature_is_exact_and_the_uniform_start_relaxes(dim, rule):
    """r = 1: the collisions conserve energy and the bath's energy rate is exact on the grid,
    so T(t) = T_F + (T0 - T_F) exp(-2 t / tau) to round-off; the uniform ball starts at
    a2 = -2 / (d + 4) (to the grid's resolution of its edge) and relaxes to the elastic state."""
    p = Parameters(r=1.0, tau=2.0)
    grid = SpeedGrid(48, 9.0, dim)
    run = IsotropicSolver(p, dim, rule, grid).run(30.0, temperature=1.5, shape="uniform",
                                                  interval=0.5)
    t, T = np.array(run.series["t"]), np.array(run.series["temperature"])
    exact = 1.0 + 0.5 * np.exp(-t)
    assert np.max(np.abs(T / exact - 1.0)) < 1e-12
    assert run.m.sum() == pytest.approx(1.0, rel=1e-13)
    assert run.series["a2"][0] == pytest.approx(-2.0 / (dim + 4), abs=5e-3)
    # the elastic state of the discrete equations (the Maxwellian to the grid error)
    st = isotropic_state(p, dim, rule, grid, error_estimate=False)
    assert run.series["a2"][-1] == pytest.approx(st.a2, abs=1e-8)
    assert abs(st.a2) < 1e-2


def test_driven_run_ends_at_the_direct_steady_state():
    """Every steady state of the discrete equations is a fixed point of the step, so the run's
    limit is ``isotropic_state`` on the same grid, to the step tolerance's residue."""
    p = Parameters(r=0.7, tau=1.0)
    grid = SpeedGrid(48, 9.0, 2)
    run = IsotropicSolver(p, 2, "hard-spheres", grid).run(50.0, temperature=2.0, interval=5.0)
    st = isotropic_state(p, 2, "hard-spheres", grid, error_estimate=False)
    assert run.series["temperature"][-1] == pytest.approx(st.temperature, rel=1e-9)
    assert run.series["a2"][-1] == pytest.approx(st.a2, abs=1e-9)
    assert run.series["energy_rate"][-1] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("shape", ["gaussian", "uniform"])
def test_cooling_run_follows_haff_and_ends_at_the_cooling_state(shape):
    """Free cooling in scaled variables keeps sum m = 1 and sum c^2 m = d to round-off at every
    step; the shape relaxes to the cooling state of the direct solve, and 1/sqrt(T) grows
    linearly at zeta* Lambda n / 2 (Haff's law) once it has. Near the fixed point the explicit
    steps sit at their stability limit, and the products wander within the local error (a2 by
    about 0.02 rtol, measured at rtol = 1e-3 to 1e-6): the bound is rtol."""
    p = Parameters(r=0.8, tau=math.inf, Lambda=2.0, density=0.5)
    grid = SpeedGrid(64, 8.75, 3)
    solver = IsotropicSolver(p, 3, "hard-spheres", grid)
    run = solver.run(1e9, temperature=3.0, shape=shape, interval=1e8)
    st = isotropic_state(p, 3, "hard-spheres", grid, error_estimate=False)
    for m in run.snapshots:
        assert m.sum() == pytest.approx(1.0, rel=1e-13)
        assert grid.v ** 2 @ m == pytest.approx(3.0, rel=1e-13)
    assert run.series["a2"][-1] == pytest.approx(st.a2, abs=solver.rtol)
    assert run.series["cooling_rate"][-1] == pytest.approx(st.cooling_rate, rel=solver.rtol)
    t = np.array(run.series["t"][-5:])
    slope = np.diff(np.exp(-0.5 * np.array(run.series["log_temperature"][-5:]))) / np.diff(t)
    assert slope == pytest.approx(np.full(4, 0.5 * st.cooling_rate * p.Lambda * p.density),
                                  rel=1e-4)
    assert run.series["t"][-1] == 1e9                  # records land on their times


def test_resume_continues_bit_for_bit(tmp_path):
    """A run stopped at a record, stored and resumed, gives the uninterrupted run's series."""
    for p in (Parameters(r=0.6, tau=0.5), Parameters(r=0.6, tau=math.inf)):
        grid = SpeedGrid(32, 9.0, 2)
        whole = IsotropicSolver(p, 2, "random-direction", grid).run(4.0, interval=1.0)
        half = IsotropicSolver(p, 2, "random-direction", grid).run(2.0, interval=1.0)
        save_isotropic_run(half, tmp_path / "r.h5")
        back = load_isotropic_run(tmp_path / "r.h5")
        rest = IsotropicSolver(p, 2, "random-direction", grid).run(4.0, resume=back)
        for k, v in whole.series.items():
            assert np.array_equal(np.array(v), np.array(rest.series[k]), equal_nan=True), k
        assert rest.steps == whole.steps


def test_grid_error_covers_the_error_against_a_finer_grid():
    p = Parameters(r=0.8, tau=1.0)
    coarse = IsotropicSolver(p, 3, "hard-spheres", SpeedGrid(48, 8.0, 3))
    run = coarse.run(3.0, temperature=0.5, interval=1.0)
    errors = coarse.grid_errors(run, 0.5, "gaussian", 3.0)
    fine = IsotropicSolver(p, 3, "hard-spheres", SpeedGrid(192, 8.0, 3)).run(
        3.0, temperature=0.5, interval=1.0)
    for k in ("temperature", "a2"):
        assert 0 < abs(run.series[k][-1] - fine.series[k][-1]) <= 1.5 * errors[k], k


def test_uniform_ball_has_its_exact_temperature_and_bad_input_is_refused():
    grid = SpeedGrid(64, 8.0, 3)
    m = uniform_ball(grid, 1.3, 2.0)
    assert m.sum() == pytest.approx(2.0, rel=1e-14) and m.min() >= 0.0
    assert grid.v ** 2 @ m / 2.0 == pytest.approx(3 * 1.3, rel=1e-12)
    solver = IsotropicSolver(Parameters(r=0.7, tau=1.0), 3, "hard-spheres", grid)
    with pytest.raises(ParameterError, match="shape = 'shell' is invalid"):
        solver.run(1.0, shape="shell")
    with pytest.raises(ParameterError, match="t_end = -1"):
        solver.run(-1.0)
    with pytest.raises(ParameterError, match="cannot hold the uniform ball"):
        uniform_ball(grid, 20.0)


def _kinetic_run(tmp_path, text: str, *extra: str) -> subprocess.CompletedProcess:
    cfg = tmp_path / "run.toml"
    cfg.write_text(text)
    return subprocess.run([sys.executable, "-m", "kinetic", "run", str(cfg), "--out",
                           str(tmp_path / "run.h5"), "--no-progress", *extra],
                          capture_output=True, text=True, timeout=600)


def test_kinetic_run_with_dim_writes_the_run_and_resumes(tmp_path):
    text = ('[physics]\nr = 0.8\ntau = "inf"\ndim = 2\nrule = "random-direction"\n'
            '[grid]\nnv = 48\n[initial]\nshape = "uniform"\ntemperature = 2.0\n'
            '[run]\nt_end = 5.0\n[output]\ninterval = 1.0\n')
    proc = _kinetic_run(tmp_path, text, "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["dim"] == 2 and doc["rule"] == "random-direction" and doc["t"] == 5.0
    assert doc["a2_error"] > 0 and doc["temperature_error"] > 0
    with h5py.File(tmp_path / "run.h5") as f:
        assert f.attrs["kind"] == "isotropic-run" and "version" in f.attrs
        assert "seed" in f.attrs and "dim = 2" in f.attrs["config"]
        assert f["snapshots"].shape == (6, 49)
    assert (tmp_path / "run-f.png").exists() and (tmp_path / "run-series.png").exists()
    longer = _kinetic_run(tmp_path, text.replace("t_end = 5.0", "t_end = 7.0"), "--resume",
                          "--json")
    assert longer.returncode == 0, longer.stderr
    assert json.loads(longer.stdout)["records"] == 8


@pytest.mark.parametrize("text,message", [
    ('[physics]\ndim = 4\n[run]\nt_end = 1.0\n', "dim = 4 is invalid"),
    ('[physics]\ndim = 2\nrule = "soft"\n[run]\nt_end = 1.0\n', "rule = 'soft' is invalid"),
    ('[physics]\ndim = 2\n[grid]\nnx = 64\nlength = 10.0\n[run]\nt_end = 1.0\n',
     "[grid] nx is not for [physics] dim = 2, 3"),
    ('[physics]\ndim = 3\nkernel = "maxwell"\n[run]\nt_end = 1.0\n',
     "[physics] kernel is not for [physics] dim = 2, 3"),
    ('[physics]\nrule = "hard-spheres"\n[run]\nt_end = 1.0\n',
     "[physics] rule is for [physics] dim = 2 or 3"),
    ('[physics]\ndim = 2\n[initial]\nshape = "shell"\n[run]\nt_end = 1.0\n',
     "shape = 'shell' is invalid"),
])
def test_kinetic_run_refuses_bad_isotropic_input_in_one_line(tmp_path, text, message):
    proc = _kinetic_run(tmp_path, text)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and message in proc.stderr
    assert not (tmp_path / "run.h5").exists()
