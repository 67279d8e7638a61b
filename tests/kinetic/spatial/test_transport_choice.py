"""transport = "auto": the choice against the counts of real runs with both transports, and
how a configuration resolves it (dt or cfl given, resume, the JSON)."""

import json
import math
import subprocess
import sys

import pde
import pytest
from pde.trackers.base import TrackerBase

from kinetic import Parameters, VelocityGrid
from kinetic.spatial.phase_space import (
    FokkerPlanckBoltzmannPDE,
    StrangSplittingSolver,
    default_dt,
    homogeneous_initial_state,
    phase_space_grid,
)
from kinetic.spatial.transport_choice import AUTO_RATIO, choose_transport


class _Records(TrackerBase):
    def handle(self, field, t):
        pass


def _local_substeps(p, state, transport, t_end, interval, dt, rtol):
    solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p), rtol=rtol, transport=transport)
    pde.Controller(solver, t_range=t_end, tracker=[_Records(interrupts=interval)]).run(
        state.copy(), dt=dt)
    return solver.info["local_substeps"] + solver.info["rejected_steps"]


@pytest.mark.parametrize("length, tau, rtol, expect", [
    (5.0, 10.0, 1e-3, "shift"),       # dx = 0.04: the CFL step is 16x below the local one
    (50.0, 100.0, 1e-4, "explicit"),  # dx = 0.39 (the paper's): the two are alike
])
def test_auto_chooses_the_transport_that_takes_fewer_local_substeps(length, tau, rtol, expect):
    """Both transports run the case (8 records of a mode-1 wave at 10 %, nx = 128, nv = 64):
    where explicit takes at least AUTO_RATIO times as many local sub-steps the choice is
    shift, where it takes fewer it is explicit, and the predicted ratio is the measured one
    within a factor 2 (the start of a shift run, finding its step, is not in the model)."""
    p = Parameters(r=0.7, tau=tau)
    grid = phase_space_grid(length, 128, VelocityGrid(64, p.expected_vmax()))
    state = homogeneous_initial_state(p, grid, mode=1, amplitude=0.1)
    interval = 64 * grid.discretization[0] / grid.axes_bounds[1][1]
    dt = interval / math.ceil(interval / default_dt(p, grid, state.data))
    choice = choose_transport(p, grid, state.data, rtol=rtol, interval=interval,
                              dt_explicit=dt)
    measured = (_local_substeps(p, state, "explicit", 8 * interval, interval, dt, rtol)
                / _local_substeps(p, state, "shift", 8 * interval, interval, dt, rtol))
    assert choice.transport == expect, (choice.reason, measured)
    if expect == "shift":
        assert measured >= AUTO_RATIO, (choice.reason, measured)
        assert 0.5 < choice.ratio / measured < 2.0, (choice.reason, measured)
    else:
        assert measured < AUTO_RATIO, (choice.reason, measured)
    assert choice.probe_wall_s > 0 and choice.reason


def test_auto_is_explicit_when_records_are_shorter_than_the_ratio_of_cfl_steps():
    p = Parameters(r=0.7, tau=10.0)
    grid = phase_space_grid(5.0, 64, VelocityGrid(48, p.expected_vmax()))
    state = homogeneous_initial_state(p, grid, mode=1, amplitude=0.1)
    dt = default_dt(p, grid, state.data)
    choice = choose_transport(p, grid, state.data, rtol=1e-4, interval=2 * dt, dt_explicit=dt)
    assert choice.transport == "explicit" and "record interval" in choice.reason


CONFIG = """
[physics]
r = 0.7
tau = 10.0
[grid]
nv = 48
nx = 64
length = 5.0
[initial]
perturbation = {{mode = 1, amplitude = 0.1}}
[run]
t_end = 1.0
{run}
[output]
file = "a.h5"
interval = 0.5
grid_errors = false
"""


def _run(tmp_path, run, *args):
    (tmp_path / "c.toml").write_text(CONFIG.format(run=run))
    return subprocess.run([sys.executable, "-m", "kinetic", "run", "c.toml", "--json", *args],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("run, transport, why", [
    ("", "shift", "fewer local sub-steps"),
    ("dt = 0.001", "explicit", "[run] dt"),
    ("cfl = 0.25", "explicit", "[run] cfl"),
    ('transport = "explicit"', "explicit", "asked for"),
])
def test_a_run_reports_its_transport_and_why(tmp_path, run, transport, why):
    out = _run(tmp_path, run)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["transport"] == transport and d["transport_choice"]["transport"] == transport
    assert d["transport_requested"] == ("explicit" if "explicit" in run else "auto")
    assert why in d["transport_choice"]["reason"], d["transport_choice"]
    import h5py
    with h5py.File(tmp_path / "a.h5") as f:
        assert f["checkpoint"].attrs["transport"] == transport
        assert json.loads(f["checkpoint"].attrs["transport_choice"]) == d["transport_choice"]


def test_an_unknown_transport_is_refused_with_the_valid_ones(tmp_path):
    out = _run(tmp_path, 'transport = "fast"')
    assert out.returncode == 2 and "auto, explicit, shift" in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and not (tmp_path / "a.h5").exists()



def test_auto_between_walls_predicts_the_measured_ratio():
    """A specular and a thermal wall at T = 1 around a gas in its bath's steady state (T = 0.13,
    nx = 64 on L = 5): the local step is easy and the thermal wall's layer makes the
    splitting's step short, so the probe, run with the walls, says explicit, and explicit does
    take fewer local sub-steps than shift in the real runs (0.39 of them to t = 2)."""
    from kinetic.spatial.boundary import Boundary

    p = Parameters(r=0.7, tau=10.0)
    walls = Boundary("specular", "thermal", right_temperature=1.0)
    grid = phase_space_grid(5.0, 64, VelocityGrid(48, p.expected_vmax()), walls)
    state = homogeneous_initial_state(p, grid)
    interval = 0.5
    dt = interval / math.ceil(interval / default_dt(p, grid, state.data))
    choice = choose_transport(p, grid, state.data, rtol=1e-4, interval=interval,
                              dt_explicit=dt, boundary=walls)

    def count(transport):
        solver = StrangSplittingSolver(FokkerPlanckBoltzmannPDE(p, boundary=walls), rtol=1e-4,
                                       transport=transport)
        pde.Controller(solver, t_range=2.0, tracker=[_Records(interrupts=interval)]).run(
            state.copy(), dt=dt)
        return solver.info["local_substeps"] + solver.info["rejected_steps"]

    measured = count("explicit") / count("shift")
    assert choice.transport == "explicit", (choice.reason, measured)
    # explicit is the cheaper one (the probe's 0.9 is an upper bound here: the wall's layer
    # grows after the initial state the probe sees, and shrinks the split step further)
    assert measured < 1.0 and measured <= choice.ratio, (choice.reason, measured)


def test_the_text_output_names_the_transport_and_the_grid_error(tmp_path):
    """Without --json the run's line says which transport ran and why, and gives the density
    field's grid error or says that there is none."""
    (tmp_path / "c.toml").write_text(CONFIG.format(run=""))
    out = subprocess.run([sys.executable, "-m", "kinetic", "run", "c.toml"], cwd=tmp_path,
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    line = out.stdout.strip().splitlines()[-1]
    assert "shift transport (" in line and "fewer local sub-steps" in line, line
    assert "no grid error estimate: off" in line, line
