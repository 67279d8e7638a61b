"""HDF5 round trip, atomic writes, the command line (JSON, bad input, run and resume)."""

import json
import math
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

import kinetic
from kinetic import Parameters, steady_state
from kinetic.io.hdf5 import atomic_path


def run_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "kinetic", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_steady_roundtrip(tmp_path):
    res = steady_state(Parameters(r=0.8, tau=5.0))
    path = tmp_path / "s.h5"
    kinetic.save_steady(res, path)
    back = kinetic.load(path)
    assert np.array_equal(back.P, res.P) and back.params == res.params
    assert back.temperature == res.temperature and back.grid == res.grid
    with h5py.File(path) as f:
        assert f.attrs["version"] == kinetic.__version__
        assert json.loads(f.attrs["parameters"])["r"] == 0.8
        assert "seed" in f.attrs and f["grid"].attrs["nv"] == res.grid.nv


def test_interrupted_write_leaves_nothing(tmp_path):
    path = tmp_path / "x.h5"
    with pytest.raises(KeyboardInterrupt), atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            f["a"] = np.arange(3)
        raise KeyboardInterrupt
    assert os.listdir(tmp_path) == []


def test_cli_steady_json(tmp_path):
    out = run_cli("steady", "--r", "0.7", "--tau", "100", "--json", "--out", "s.h5",
                  cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)             # exactly one JSON object
    for key in ("temperature", "kurtosis", "density", "momentum", "dissipation",
                "energy_balance_residual", "converged", "residual", "nv", "vmax", "wall_s",
                "temperature_error", "kurtosis_error", "warnings"):
        assert key in d
    assert 0 < d["temperature_error"] < 1e-4 and 0 < d["kurtosis_error"] < 1e-2
    assert d["converged"] and d["residual"] < 1e-10 and abs(d["energy_balance_residual"]) < 1e-4
    assert (tmp_path / "s.h5").exists() and (tmp_path / "s.png").exists()
    assert kinetic.load(tmp_path / "s.h5").temperature == d["temperature"]


@pytest.mark.parametrize("args", [
    ["steady", "--r", "1.5"], ["steady", "--tau", "-1"], ["steady", "--nv", "3"],
    ["steady", "--kernel", "bgk"], ["steady", "--out", "nodir/s.h5"], ["steady", "--tau", "x"],
    ["run", "missing.toml"], ["run", "bad.toml"], ["run", "unknown.toml"],
    ["run", "ok.toml", "--out", "nodir/r.h5"],
    # a grid too coarse for the bath temperature; a memory request beyond the machine
    ["steady", "--tf", "0.01", "--vmax", "10", "--nv", "16"], ["steady", "--nv", "100000000"],
    ["steady", "--tau", "inf", "--nv", "100000000"], ["steady", "--tol", "2"],
    ["steady", "--tau", "inf", "--r", "1"], ["run", "cfl.toml"], ["run", "huge.toml"],
    ["steady", "--order", "3"], ["run", "order.toml"],
    ["steady", "--order", "4", "--extrapolate", "--nv", "1024"],
])
def test_cli_bad_input(tmp_path, args):
    (tmp_path / "bad.toml").write_text("[physics\nr = 0.7\n")
    (tmp_path / "unknown.toml").write_text("[physics]\nr = 0.7\nrr = 1\n[run]\nt_end = 1\n")
    (tmp_path / "ok.toml").write_text("[run]\nt_end = 1\n")
    (tmp_path / "cfl.toml").write_text("[run]\nt_end = 1\ncfl = 0.5\n")
    (tmp_path / "huge.toml").write_text("[grid]\nnv = 100000000\n[run]\nt_end = 1\n")
    (tmp_path / "order.toml").write_text("[grid]\norder = 3\n[run]\nt_end = 1\n")
    before = set(os.listdir(tmp_path))
    out = run_cli(*args, cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("kinetic: error:"), out.stderr
    assert "Traceback" not in out.stderr and out.stdout == ""
    assert set(os.listdir(tmp_path)) == before


def test_cli_cooling_state_json(tmp_path):
    out = run_cli("steady", "--tau", "inf", "--r", "0.5", "--json", "--out", "h.h5",
                  cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    for key in ("kurtosis", "kurtosis_error", "cooling_rate", "cooling_rate_error",
                "tail_mass_3", "tail_mass_3_error", "tail_mass_4", "tail_mass_4_error"):
        assert isinstance(d[key], float), key
    assert d["converged"] and d["warnings"] == []
    back = kinetic.load(tmp_path / "h.h5")
    assert back.kurtosis == d["kurtosis"] and (tmp_path / "h.png").exists()
    out = run_cli("steady", "--tau", "inf", "--kernel", "maxwell", "--json", "--out", "m.h5",
                  cwd=tmp_path)
    d = json.loads(out.stdout)
    assert out.returncode == 0 and d["kurtosis"] == "inf" and "infinite" in out.stderr


def test_unknown_key_lists_valid_ones(tmp_path):
    (tmp_path / "u.toml").write_text("[grid]\nnz = 4\n[run]\nt_end = 1\n")
    out = run_cli("run", "u.toml", cwd=tmp_path)
    assert out.returncode == 2 and "valid keys: nv, vmax, nx, length, order" in out.stderr


CONFIG = """
[physics]
r = 0.6
tau = 5.0
T_F = 1.0
density = 1.0
lambda = 1.0
kernel = "hard-rods"
[grid]
nv = 64
vmax = 6.0
[initial]
temperature = 1.0
[run]
t_end = {t_end}
[output]
file = "{file}"
interval = 1.0
"""


def test_cli_run_and_resume_equal_uninterrupted(tmp_path):
    (tmp_path / "full.toml").write_text(CONFIG.format(t_end=6.0, file="full.h5"))
    (tmp_path / "part.toml").write_text(CONFIG.format(t_end=3.0, file="part.h5"))
    (tmp_path / "rest.toml").write_text(CONFIG.format(t_end=6.0, file="part.h5"))
    assert run_cli("run", "full.toml", cwd=tmp_path).returncode == 0
    assert run_cli("run", "part.toml", cwd=tmp_path).returncode == 0
    out = run_cli("run", "rest.toml", "--resume", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    full, part = kinetic.load(tmp_path / "full.h5"), kinetic.load(tmp_path / "part.h5")
    assert np.array_equal(full.series["t"], part.series["t"])      # no time lost or doubled
    assert np.array_equal(full.series["t"], np.arange(7.0))
    assert np.max(np.abs(full.P - part.P)) <= 1e-14 * full.P.max()
    assert full.steps == part.steps
    for name in ("full-P.png", "full-series.png"):
        assert (tmp_path / name).exists()
    # a resume with other physics is refused
    (tmp_path / "other.toml").write_text(CONFIG.format(t_end=6.0, file="part.h5")
                                         .replace("r = 0.6", "r = 0.5"))
    assert run_cli("run", "other.toml", "--resume", cwd=tmp_path).returncode == 2


def test_cli_free_cooling_run(tmp_path):
    (tmp_path / "fc.toml").write_text(
        '[physics]\nr = 0.8\ntau = "inf"\n[run]\nt_end = 1e4\n'
        '[output]\nfile = "fc.h5"\ninterval = 1e3\n')
    out = run_cli("run", "fc.toml", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["temperature"] < 0.05 and d["warnings"] == []
    # Haff's law with the cooling state's rate, T0 = T_F = 1
    from kinetic.homogeneous.cooling import cooling_state
    zeta = cooling_state(kinetic.Parameters(r=0.8, tau=math.inf)).cooling_rate
    run = kinetic.load(tmp_path / "fc.h5")
    assert abs(d["cooling_rate"] / zeta - 1) < 1e-3     # the shape has reached the HCS
    assert len(run.snapshots) == len(run.series["t"]) == 11


PHASE = """
[physics]
r = 0.7
tau = 100.0
[grid]
nv = 48
nx = 32
length = 100.0
[initial]
perturbation = {pert}
[run]
t_end = {t_end}
[output]
file = "{file}"
interval = 4.0
"""

WAVE = "{mode = 1, amplitude = 0.05}"


def write_resume_configs(tmp_path, t_end: float, edit=lambda text: text) -> None:
    """full.toml (to t_end, f.h5), part.toml (to t_end / 2, p.h5) and rest.toml (to t_end,
    p.h5, for --resume) of the PHASE case with a mode-1 wave, each passed through ``edit``."""
    for name, t, file in (("full", t_end, "f.h5"), ("part", t_end / 2, "p.h5"),
                          ("rest", t_end, "p.h5")):
        (tmp_path / f"{name}.toml").write_text(edit(PHASE.format(pert=WAVE, t_end=t,
                                                                 file=file)))


def test_cli_phase_space_run_and_resume(tmp_path):
    pert = "{mode = 1, amplitude = 0.05}"
    (tmp_path / "full.toml").write_text(PHASE.format(pert=pert, t_end=24.0, file="f.h5"))
    (tmp_path / "part.toml").write_text(PHASE.format(pert=pert, t_end=12.0, file="p.h5"))
    (tmp_path / "rest.toml").write_text(PHASE.format(pert=pert, t_end=24.0, file="p.h5"))
    out = run_cli("run", "full.toml", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert abs(d["total_mass"] - 100.0) < 1e-10 and d["records"] == 7
    assert 0 < d["mode1_amplitude"] < 0.05
    for name in ("f.h5", "f-density.png", "f-P.png"):
        assert (tmp_path / name).exists()
    assert run_cli("run", "part.toml", cwd=tmp_path).returncode == 0
    assert run_cli("run", "rest.toml", "--resume", cwd=tmp_path).returncode == 0
    from kinetic.spatial.run import load_phase_run
    a, b = load_phase_run(tmp_path / "f.h5"), load_phase_run(tmp_path / "p.h5")
    assert np.array_equal(a["series"]["t"], np.arange(0.0, 25.0, 4.0)[:7])
    assert np.array_equal(a["series"]["t"], b["series"]["t"])      # none lost or doubled
    assert np.array_equal(a["P"], b["P"])


def test_cli_phase_space_shift_transport_resume_equals_uninterrupted(tmp_path):
    """transport = "shift": the controller's state (split level, local sub-step, the step
    counter of the next estimate) is checkpointed, so a resumed run is the uninterrupted one
    bit for bit; the summary carries the splitting error estimate."""
    write_resume_configs(tmp_path, 24.0,
                         lambda text: text.replace("[run]\n", "[run]\ntransport = \"shift\"\n"))
    out = run_cli("run", "full.toml", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["transport"] == "shift" and d["dt"] is None
    assert 0 <= d["splitting_error_estimate"] < 1 and d["splitting_estimates"] >= 1
    assert abs(d["total_mass"] - 100.0) < 1e-10
    assert run_cli("run", "part.toml", cwd=tmp_path).returncode == 0
    out = run_cli("run", "rest.toml", "--resume", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    from kinetic.spatial.run import load_phase_run
    a, b = load_phase_run(tmp_path / "f.h5"), load_phase_run(tmp_path / "p.h5")
    assert np.array_equal(a["series"]["t"], b["series"]["t"])
    assert np.array_equal(a["P"], b["P"])
    assert np.array_equal(a["series"]["density"], b["series"]["density"])
    # an explicit-transport config cannot resume a shift run, nor take dt with shift;
    # transport = "auto" (the default) resumes with the stored run's transport
    (tmp_path / "expl.toml").write_text(PHASE.format(pert=WAVE, t_end=30.0, file="p.h5")
                                        .replace("[run]\n", "[run]\ntransport = \"explicit\"\n"))
    bad = run_cli("run", "expl.toml", "--resume", cwd=tmp_path)
    assert bad.returncode == 2 and "transport" in bad.stderr
    (tmp_path / "auto.toml").write_text(PHASE.format(pert=WAVE, t_end=28.0, file="p.h5"))
    out = run_cli("run", "auto.toml", "--resume", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["transport"] == "shift" and d["transport_requested"] == "auto"
    assert d["transport_choice"]["reason"].startswith("resumed")
    (tmp_path / "dt.toml").write_text((tmp_path / "full.toml").read_text().replace(
        "[run]\n", "[run]\ndt = 0.1\n"))
    bad = run_cli("run", "dt.toml", "--out", "x.h5", cwd=tmp_path)
    assert bad.returncode == 2 and "rtol" in bad.stderr and not (tmp_path / "x.h5").exists()


@pytest.mark.parametrize("body, message", [
    ("[grid]\nnx = 3\nlength = 10.0\nnv = 32\n[run]\nt_end = 1\n", "nx"),
    ("[grid]\nnx = 16\nlength = 10.0\nnv = 32\n[initial]\n"
     "perturbation = {mode = 1, amplitude = 2.0}\n[run]\nt_end = 1\n", "negative"),
    ("[grid]\nnx = 16\nlength = 10.0\nnv = 32\n[run]\nt_end = 1\ndt = 5.0\n", "CFL"),
    ("[grid]\nnx = 16\nnv = 32\n[run]\nt_end = 1\n", "go together"),
    ("[grid]\nnx = 16\nlength = 10.0\n[initial]\nperturbation = {mod = 1}\n[run]\nt_end = 1\n",
     "valid keys"),
])
def test_cli_phase_space_bad_input(tmp_path, body, message):
    (tmp_path / "c.toml").write_text(body)
    out = run_cli("run", "c.toml", cwd=tmp_path)
    assert out.returncode == 2 and message in out.stderr, out.stderr
    assert sorted(os.listdir(tmp_path)) == ["c.toml"]


def test_cli_phase_space_vmax_warning(tmp_path):
    (tmp_path / "c.toml").write_text("[physics]\ntau = 10.0\n[grid]\nnx = 8\nlength = 10.0\n"
                                     "nv = 32\nvmax = 0.8\n[run]\nt_end = 0.5\n")
    out = run_cli("run", "c.toml", cwd=tmp_path)
    assert out.returncode == 0 and "too small for the initial state" in out.stderr


def test_cli_phase_space_snapshots_resume_figure_and_gif(tmp_path):
    """[output] snapshots = K stores P every K records (chunked, compressed); load gives
    phase_snapshot(i); a resumed run keeps the snapshots and equals the uninterrupted one;
    `kinetic snapshots` writes the figure and a GIF; a file without snapshots is refused."""
    write_resume_configs(tmp_path, 24.0, lambda text: text.replace(
        "interval = 4.0", "interval = 4.0\nsnapshots = 2"))
    assert run_cli("run", "full.toml", cwd=tmp_path).returncode == 0
    assert run_cli("run", "part.toml", cwd=tmp_path).returncode == 0
    assert run_cli("run", "rest.toml", "--resume", cwd=tmp_path).returncode == 0
    full, resumed = kinetic.load(tmp_path / "f.h5"), kinetic.load(tmp_path / "p.h5")
    assert np.array_equal(full.snapshot_times, [0.0, 8.0, 16.0, 24.0])
    assert np.array_equal(resumed.snapshot_times, full.snapshot_times)
    for i in range(full.snapshots):
        assert np.array_equal(full.phase_snapshot(i)[2], resumed.phase_snapshot(i)[2])
    x, v, P, t = full.phase_snapshot(-1)
    assert t == 24.0 and np.array_equal(P, full.P)          # the last record is t_end
    n = P.sum(axis=1) * (v[1] - v[0])
    assert np.allclose(n, full.series["density"][-1], rtol=0, atol=1e-14)
    with h5py.File(tmp_path / "f.h5") as f:
        d = f["snapshots/P"]
        assert d.chunks == (1,) + P.shape and d.compression == "gzip"
    with pytest.raises(kinetic.ParameterError):
        full.phase_snapshot(4)
    out = run_cli("snapshots", "f.h5", "--records", "0,3", "--gif", "f.gif", "--json",
                  cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["snapshots"] == 4
    assert (tmp_path / "f-snapshots.png").exists()
    assert (tmp_path / "f.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    (tmp_path / "plain.toml").write_text(PHASE.format(pert=WAVE, t_end=8.0, file="n.h5"))
    assert run_cli("run", "plain.toml", cwd=tmp_path).returncode == 0
    out = run_cli("snapshots", "n.h5", cwd=tmp_path)
    assert out.returncode == 2 and "snapshots = K" in out.stderr
    assert not (tmp_path / "n-snapshots.png").exists()


def test_cli_phase_space_grid_errors_on_by_default_off_by_option_and_resumed(tmp_path):
    """The grid errors of a phase-space run (kinetic.spatial.errors): in the JSON (the largest
    over the records, x + v) and per record in the file; the same after a resume as in the
    uninterrupted run (the companions start from the stored initial density); off with
    [output] grid_errors = false; asked for on a grid without companions, a one-line error."""
    write_resume_configs(tmp_path, 8.0)
    pert = "{mode = 1, amplitude = 0.05}"
    d = json.loads(run_cli("run", "full.toml", "--json", cwd=tmp_path).stdout)
    assert d["grid_errors"] == "on"
    for key in ("density", "energy", "dissipation"):
        ex, ev = d[f"{key}_error_x"], d[f"{key}_error_v"]
        assert 0 < max(ex, ev) <= d[f"{key}_error"] <= ex + ev
    assert run_cli("run", "part.toml", cwd=tmp_path).returncode == 0
    assert run_cli("run", "rest.toml", "--resume", cwd=tmp_path).returncode == 0
    a, b = kinetic.load(tmp_path / "f.h5"), kinetic.load(tmp_path / "p.h5")
    assert a.grid_errors.keys() == b.grid_errors.keys() and len(a.grid_errors) == 6
    for key, series in a.grid_errors.items():
        assert series.shape == (3,) and np.array_equal(series, b.grid_errors[key]), key
    off = PHASE.format(pert=pert, t_end=4.0, file="o.h5") + "grid_errors = false\n"
    (tmp_path / "off.toml").write_text(off)
    d = json.loads(run_cli("run", "off.toml", "--json", cwd=tmp_path).stdout)
    assert d["grid_errors"].startswith("off") and "density_error" not in d
    assert kinetic.load(tmp_path / "o.h5").grid_errors is None
    small = off.replace("nv = 48", "nv = 24").replace("false", "true")
    (tmp_path / "small.toml").write_text(small)
    out = run_cli("run", "small.toml", cwd=tmp_path)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "nv >= 32" in out.stderr


def test_cli_fourth_order_steady_and_phase_space_run(tmp_path):
    """--order 4: the cooling state's JSON names its grid's order and negative mass; a
    phase-space run with [grid] order = 4 conserves mass, records the order, and its resume
    repeats the uninterrupted run."""
    out = run_cli("steady", "--tau", "inf", "--r", "0.7", "--order", "4", "--json",
                  "--out", "h.h5", "--no-plot", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["converged"] and 0 <= d["negative_mass"] <= 1e-8
    assert abs(d["kurtosis"] - 2.93379) < 3e-4 and d["kurtosis_error"] < 1e-3
    assert kinetic.load(tmp_path / "h.h5").grid.order == 4

    # 24 cells on the default range (14 decades of the peak) do not resolve the far tail at
    # order 4: the steady state has negative mass, and the run says so in one line; on 48
    # cells the run's own grid does, its companion on 24 does not: no grid errors, and why
    coarse = PHASE.format(pert=WAVE, t_end=4.0, file="c.h5").replace("[grid]\n",
                                                                   "[grid]\norder = 4\n")
    (tmp_path / "coarse.toml").write_text(coarse.replace("nv = 48", "nv = 24"))
    out = run_cli("run", "coarse.toml", cwd=tmp_path)
    assert out.returncode == 2 and out.stderr.count("\n") == 1, out.stderr
    assert "order 4" in out.stderr and "shorter range" in out.stderr
    assert not (tmp_path / "c.h5").exists()
    (tmp_path / "coarse.toml").write_text(coarse)
    out = run_cli("run", "coarse.toml", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["grid_errors"].startswith("off: order 4")

    def order4(text: str) -> str:       # a range of 8 decades of the peak
        return text.replace("[grid]\n", "[grid]\norder = 4\nvmax = 2.0\n")

    write_resume_configs(tmp_path, 16.0, order4)
    out = run_cli("run", "full.toml", "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert abs(json.loads(out.stdout)["total_mass"] - 100.0) < 1e-10
    assert run_cli("run", "part.toml", cwd=tmp_path).returncode == 0
    assert run_cli("run", "rest.toml", "--resume", cwd=tmp_path).returncode == 0
    from kinetic.spatial.run import load_phase_run
    a, b = load_phase_run(tmp_path / "f.h5"), load_phase_run(tmp_path / "p.h5")
    assert np.array_equal(a["P"], b["P"])
    with h5py.File(tmp_path / "f.h5") as f:
        assert json.loads(f.attrs["grid"])["order"] == 4
