import json
import os
import subprocess
import sys

import pytest


def run_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "particles", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize("model, extra, keys", [
    ("ring", [], ["collisions", "collisions_per_s", "d2", "collision_rate_resolved",
                  "collision_rate_resolved_err", "collision_rate_per_particle_err",
                  "grazing_collision_fraction", "collision_speed_spectrum", "unresolved",
                  "simulated_time_per_s"]),
    ("walls", [], ["collisions", "collisions_per_s"]),
    ("dsmc", [], ["particle_steps_per_s", "d2"]),
    ("dsmc", ["--homogeneous", "--kernel", "maxwell"], ["particle_steps_per_s"]),
    ("dsmc", ["--mode", "2d", "--length", "14"], ["particle_steps_per_s", "d2"]),
])
def test_json_output(tmp_path, model, extra, keys):
    out = run_cli(model, "--t-end", "100", "--json", "--out", "o.h5", *extra, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    for k in ["temperature", "kurtosis", "energy", "dissipation", "energy_balance_residual",
              "wall_s", *keys]:
        assert k in d, k
    assert (tmp_path / "o.h5").exists()


@pytest.mark.parametrize("args", [
    ["ring", "--n", "1"], ["ring", "--length", "0"], ["ring", "--r", "1.5"],
    ["ring", "--tau", "-2"], ["ring", "--tau", "1", "--dt-bath", "1"],
    ["ring", "--t-end", "-5"], ["dsmc", "--r", "0"], ["walls", "--out", "no/dir.h5"],
    ["dsmc", "--mode", "3d"], ["ring", "--n", "abc"], ["ring", "--bath-substeps", "0"],
    ["ring", "--bath-substeps", "1e9"], ["ring", "--bath-substeps", "2.5"],
])
def test_bad_input(tmp_path, args):
    out = run_cli(*args, cwd=tmp_path)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("particles: error:"), out.stderr
    assert os.listdir(tmp_path) == []


def test_resume_continues(tmp_path):
    assert run_cli("ring", "--t-end", "40", "--out", "a.h5", "--seed", "3",
                   cwd=tmp_path).returncode == 0
    assert run_cli("ring", "--t-end", "20", "--out", "b.h5", "--seed", "3",
                   cwd=tmp_path).returncode == 0
    out = run_cli("ring", "--t-end", "40", "--out", "b.h5", "--seed", "3", "--resume",
                  "--json", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    from particles import io
    a, b = io.restore(tmp_path / "a.h5"), io.restore(tmp_path / "b.h5")
    assert (a.x == b.x).all() and (a.v == b.v).all() and a.t == b.t == 40.0
    # the snapshots too (the symmetric point's half kicks are seeded per snapshot)
    assert len(a.records.snap_v) == len(b.records.snap_v)
    assert all((u == w).all() for u, w in zip(a.records.snap_v, b.records.snap_v, strict=True))


def test_d2_note_when_the_step_does_not_resolve_d2(tmp_path):
    """The default (multirate) bath resolves d2: its sub-step is at most the d2 step, and no
    note. The global step at the default dt_bath (--bath-substeps 1) resolves T and the
    kurtosis, not d2: the summary says so and the CLI prints one note naming the step that
    does; at that step, no note."""
    from particles.models import RingParameters, d2_bath_step
    limit = d2_bath_step(200, 200.0, 0.7, 100.0, 1.0)
    out = run_cli("ring", "--t-end", "30", "--out", "a.h5", "--json", cwd=tmp_path)
    assert out.returncode == 0 and "note" not in out.stderr
    d = json.loads(out.stdout)
    assert d["d2_resolved_by_bath_step"] is True and d["bath_substeps"] > 1
    assert RingParameters().bath_substep <= limit < RingParameters().dt_bath
    out = run_cli("ring", "--t-end", "30", "--out", "b.h5", "--json", "--bath-substeps", "1",
                  cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert d["d2_bath_step"] == limit and d["d2_resolved_by_bath_step"] is False
    assert "d2" in d["unresolved"]
    notes = [ln for ln in out.stderr.splitlines() if ln.startswith("particles: note:")]
    assert len(notes) == 1 and f"<= {limit:g}" in notes[0]
    out = run_cli("ring", "--t-end", "30", "--out", "c.h5", "--json", "--dt-bath", str(limit),
                  "--bath-substeps", "1", cwd=tmp_path)
    assert out.returncode == 0 and "note" not in out.stderr
    assert json.loads(out.stdout)["d2_resolved_by_bath_step"] is True


def test_text_output_gives_the_collision_rates_with_their_errors(tmp_path):
    """Without --json the ring prints the resolved and the total collision rate, each with its
    error bar, and names what the step does not resolve (the total rate; d2 with the global
    step at the default dt_bath)."""
    out = run_cli("ring", "--t-end", "60", "--out", "a.h5", "--bath-substeps", "1",
                  cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    lines = {ln.split()[0]: ln for ln in out.stdout.splitlines() if ln.strip()}
    for key in ("collision_rate_resolved", "collision_rate_per_particle"):
        value, err = (float(w) for w in lines[key].split()[1::2])
        assert 0 < err < value
    unresolved = [ln for ln in out.stdout.splitlines() if "not resolved:" in ln]
    assert any("collision_rate_per_particle" in ln for ln in unresolved)
    assert any(" d2:" in ln for ln in unresolved)
