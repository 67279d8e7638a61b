"""``kinetic run`` between walls: the steady state by stepping and by the direct solve (they
agree within the stepping's measured step error), the file and JSON, resume, the refusals of
bad input (one line, nothing written), and the direct solve's numerics."""

import json
import math
import os

import numpy as np
import pytest

import kinetic
from kinetic import Parameters, VelocityGrid
from kinetic.cli import main
from kinetic.spatial.boundary import Boundary
from kinetic.spatial.newton import BlockTridiagonal, solve_steady_newton, streaming_jacobian
from kinetic.spatial.phase_space import (
    FokkerPlanckBoltzmannPDE,
    homogeneous_initial_state,
    phase_space_grid,
)
from tests.contract import call_cli, inside_empty_directory

WALLS = """[physics]
r = 0.8
tau = "inf"
[grid]
nx = 16
length = 2.0
nv = 48
[boundary]
left = "specular"
right = "thermal"
right_temperature = 1.0
"""


def run_json(d, text: str, *extra) -> tuple[int, dict, str]:
    (d / "w.toml").write_text(text)
    code, out, err = call_cli(main, ["run", "w.toml", "--json", "--no-progress", "--out",
                                     "w.h5", *extra])
    return code, (json.loads(out.strip().splitlines()[-1]) if code in (0, 1) else {}), err


def test_stepping_and_direct_solve_agree_within_the_measured_step_error():
    with inside_empty_directory() as d:
        code, step, err = run_json(d, WALLS + "[run]\nt_end = 2000.0\nsteady_tol = 1e-7\n"
                                   "[output]\ninterval = 2.0\n")
        assert code == 0, err
        code, direct, err = run_json(d, WALLS + "[run]\nsteady_tol = 1e-10\n"
                                     "steady_method = \"newton\"\n")
        assert code == 0, err
    for doc in (step, direct):
        assert doc["converged"] and doc["steady"]["reached"]
        assert abs(doc["total_mass"] / 2.0 - 1) < 1e-12
        assert doc["grid_errors"] == "on" and doc["energy_error"] > 0
        assert doc["wall_heat_left"] == 0.0 and doc["wall_heat_right"] > 0
        assert abs(doc["heat_balance"]) < 0.02
    # at the steady state of the semi-discrete equation dE/dt = 0: the thermal wall's heat is
    # the dissipation up to the energy-balance residual (the grid's unresolved pairs), to the
    # solve's residual (the split step's fixed point differs from it by the step error)
    W = direct["dissipation"]
    assert abs(direct["heat_balance"] * W + direct["energy_balance_residual"]) < 1e-8 * W
    st = step["steady"]
    assert st["phases"] == 2 and st["step_error"]["energy"] > 0
    allowed = st["step_error"]["energy"] + (st["distance"] + 1e-10 * st["relaxation_time"]) \
        * direct["energy"]
    assert abs(step["energy"] - direct["energy"]) <= allowed, (step["energy"],
                                                               direct["energy"], allowed)
    assert step["energy_step_error"] == st["step_error"]["energy"]
    assert step["records"] > 2 and direct["records"] == 1


def test_resume_keeps_the_steady_state_and_the_file_describes_the_run():
    with inside_empty_directory() as d:
        body = WALLS + "[run]\nsteady_tol = 1e-9\nsteady_method = \"newton\"\n"
        code, doc, _ = run_json(d, body)
        assert code == 0
        run = kinetic.load(d / "w.h5")
        assert run.boundary == Boundary("specular", "thermal", None, 1.0)
        assert run.steady["reached"] and run.steady["method"] == "newton"
        assert run.series["heat_flux"].shape == (1, 16)
        code, again, err = run_json(d, body, "--resume")
        assert code == 0 and "already holds the steady state" in err
        assert again["energy"] == doc["energy"]


@pytest.mark.parametrize("body, named", [
    ("[boundary]\nleft = \"thermal\"\nright = \"thermal\"\nleft_temperature = 0.0\n"
     "right_temperature = 1.0\n", "left_temperature"),
    ("[boundary]\nleft = \"thermal\"\nright = \"thermal\"\nleft_temperature = 1.0\n"
     "right_temperature = inf\n", "right_temperature"),
    ("[boundary]\nleft = \"sticky\"\nright = \"thermal\"\nright_temperature = 1.0\n", "left"),
    ("[boundary]\nleft = \"periodic\"\nright = \"specular\"\n", "periodic"),
    ("[boundary]\nleft = \"specular\"\nright = \"thermal\"\n", "right_temperature"),
    ("[boundary]\nleft = \"specular\"\nright = \"specular\"\nleft_temperature = 1.0\n",
     "left_temperature"),
])
def test_bad_walls_are_one_line_and_write_nothing(body, named):
    text = "[physics]\nr = 0.8\ntau = \"inf\"\n[grid]\nnx = 8\nlength = 2.0\nnv = 32\n" + \
        body + "[run]\nt_end = 1.0\n"
    with inside_empty_directory() as d:
        (d / "w.toml").write_text(text)
        code, out, err = call_cli(main, ["run", "w.toml"])
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and named in lines[0], err
        assert os.listdir(d) == ["w.toml"]


@pytest.mark.parametrize("run_table, named", [
    ("s_end = 1.0\n", "s_end"),
    ("t_end = 1.0\nsteady_method = \"newton\"\n", "steady_tol"),
    ("t_end = 1.0\nsteady_tol = 1e-6\nsteady_method = \"newton\"\n", "t_end"),
    ("t_end = 1.0\nsteady_tol = 0.0\n", "steady_tol"),
    ("t_end = 1.0\nsteady_tol = 1e-6\nsteady_method = \"euler\"\n", "steady_method"),
    ("t_end = 1e300\nsteady_tol = 1e-6\n", "t_end"),
])
def test_bad_steady_runs_are_one_line(run_table, named):
    with inside_empty_directory() as d:
        (d / "w.toml").write_text(WALLS + "[run]\n" + run_table)
        code, out, err = call_cli(main, ["run", "w.toml"])
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and named in lines[0], err
        assert os.listdir(d) == ["w.toml"]


def test_boundary_needs_a_phase_space_grid_and_a_ring_has_no_direct_solve():
    with inside_empty_directory() as d:
        (d / "w.toml").write_text("[boundary]\nleft = \"specular\"\nright = \"specular\"\n"
                                  "[run]\nt_end = 1.0\n")
        code, _, err = call_cli(main, ["run", "w.toml"])
        assert code == 2 and "phase-space" in err
        (d / "w.toml").write_text("[grid]\nnx = 8\nlength = 2.0\nnv = 32\n[run]\n"
                                  "steady_tol = 1e-6\nsteady_method = \"newton\"\n")
        code, _, err = call_cli(main, ["run", "w.toml"])
        assert code == 2 and "walls" in err


def test_block_tridiagonal_solve_and_streaming_jacobian_conserve():
    rng = np.random.default_rng(0)
    nx, nv = 5, 6
    blocks = rng.normal(size=(nx, nv, nv))
    lo, up = rng.random(nv), rng.random(nv)
    A = np.zeros((nx * nv, nx * nv))
    for i in range(nx):
        A[i * nv:(i + 1) * nv, i * nv:(i + 1) * nv] = np.eye(nv) / 0.3 - blocks[i]
        if i > 0:
            A[i * nv:(i + 1) * nv, (i - 1) * nv:i * nv] = -np.diag(lo)
        if i < nx - 1:
            A[i * nv:(i + 1) * nv, (i + 1) * nv:(i + 2) * nv] = -np.diag(up)
    b = rng.normal(size=(nx, nv))
    x = BlockTridiagonal(blocks, lo, up, 0.3).solve(b)
    assert np.abs(A @ x.ravel() - b.ravel()).max() < 1e-12
    # every column of the first-order streaming Jacobian sums to zero (mass), walls included
    v = VelocityGrid(16, 4.0).v
    for boundary in (Boundary("specular", "thermal", None, 1.0),
                     Boundary("thermal", "thermal", 1.0, 2.0)):
        diag, lower, upper, wl, wr = streaming_jacobian(v, 0.1, boundary)
        inner = diag + lower          # a v > 0 column streams into the next cell
        assert np.allclose(np.where(v > 0, inner, 0.0), 0.0)
        assert np.allclose(np.where(v < 0, diag + upper, 0.0), 0.0)
        assert np.allclose(diag + wl.sum(axis=0), np.where(v < 0, 0.0, diag))
        assert np.allclose(diag + wr.sum(axis=0), np.where(v > 0, 0.0, diag))


def test_direct_solve_is_a_zero_of_the_semi_discrete_equation_with_the_bath():
    """With the bath between a specular and a thermal wall (r = 0.7): the residual of the
    compiled right-hand side is below the tolerance, the mass is kept, P is positive."""
    p = Parameters(r=0.7, tau=5.0)
    b = Boundary("specular", "thermal", None, 2.0)
    grid = phase_space_grid(3.0, 12, VelocityGrid(32, 9.0), b)
    state = homogeneous_initial_state(p, grid, temperature=1.5)
    out, info = solve_steady_newton(p, state, b, tol=1e-9)
    assert info["reached"] and abs(info["mass_change"]) < 1e-13
    rhs = FokkerPlanckBoltzmannPDE(p, boundary=b).make_evolution_rate(state)
    F = rhs(out.data, 0.0)
    assert np.abs(F).sum() / out.data.sum() < 1e-9
    assert out.data.min() >= 0
    # the elastic gas with the bath and one thermal wall at another temperature is not
    # uniform: the solve is not trivial
    T = (out.data * grid.axes_coords[1] ** 2).sum(axis=1) / out.data.sum(axis=1)
    assert np.ptp(T) > 1e-3 and math.isfinite(T.mean())
