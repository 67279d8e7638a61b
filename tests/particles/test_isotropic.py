"""Homogeneous DSMC in d = 2, 3 (particles.isotropic): the collision rules conserve momentum and
lose exactly their energy, the elastic driven gas is the bath's Maxwellian, the rates follow
the Gaussian estimate at r near 1, and bad input is refused in one line."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from particles.isotropic import IsotropicDSMCParameters, run_isotropic_dsmc
from particles.kernels.dsmc_isotropic import RULE_CODES, dsmc_isotropic_chunk
from particles.models import ParticleParameterError

CASES = [(2, "hard-spheres"), (2, "random-direction"), (3, "hard-spheres"),
         (3, "random-direction")]


@pytest.mark.parametrize("dim,rule", CASES)
@pytest.mark.parametrize("r", [1.0, 0.5])
def test_collisions_keep_momentum_and_lose_the_energy_they_count(dim, rule, r):
    """Free cooling without rescaling (the kernel alone): total momentum is conserved to
    round-off, and the kinetic energy falls by exactly the dissipation the kernel counts
    (zero at r = 1)."""
    rng = np.random.default_rng(3)
    v = rng.normal(size=(400, dim))
    p0, e0 = v.sum(axis=0), 0.5 * (v ** 2).sum()
    stats = np.zeros(8)
    records = np.zeros((50, 4))
    dsmc_isotropic_chunk(v, 1.0, r, 1.0, RULE_CODES[rule], math.inf, 1.0, 0.02, 50,
                         np.uint64(5), stats, records, False)
    assert stats[0] > 100
    assert np.abs(v.sum(axis=0) - p0).max() < 1e-11
    assert 0.5 * (v ** 2).sum() == pytest.approx(e0 - stats[1], rel=1e-12)
    if r == 1.0:
        assert abs(stats[1]) < 1e-10 * e0


@pytest.mark.parametrize("dim,rule", [(2, "random-direction"), (3, "hard-spheres")])
def test_elastic_driven_gas_is_the_bath_maxwellian(dim, rule):
    out = run_isotropic_dsmc(IsotropicDSMCParameters(dim=dim, rule=rule, n=4000, r=1.0,
                                                     tau=1.0, T_F=1.7), 60.0, 10.0, seed=1)
    assert abs(out["temperature"] - 1.7) < 4 * out["temperature_error"]
    assert abs(out["a2"]) < 4 * out["a2_error"]
    assert out["collisions"] > 1e5


@pytest.mark.parametrize("dim,rule", CASES)
def test_cooling_rate_near_elastic_is_the_gaussian_one(dim, rule):
    """At r = 0.99 the cooling state is Gaussian to O(1 - r) (a2 ~ 1e-3), so zeta* is the
    Gaussian closure's, (2/d) Lambda n (1 - r^2) <|g|^3> <mu^2> / 8 / T^(3/2), within 4 sigma
    plus 1 % (the O(a2) and O(dt) terms)."""
    r = 0.99
    out = run_isotropic_dsmc(IsotropicDSMCParameters(dim=dim, rule=rule, n=4000, r=r,
                                                     tau=math.inf, rescale=True),
                             60.0, 10.0, seed=2)
    g3 = 2 ** 1.5 * 2 ** 1.5 * math.exp(math.lgamma((dim + 3) / 2) - math.lgamma(dim / 2))
    mu2 = 1.0 if rule == "random-direction" else 2.0 / (dim + 1)
    gauss = (2.0 / dim) * (1 - r * r) * g3 * mu2 / 8
    assert abs(out["cooling_rate"] - gauss) < 4 * out["cooling_rate_error"] + 0.01 * gauss


@pytest.mark.parametrize("argv,message", [
    (["--dim", "3"], "--dim is for --mode homogeneous"),
    (["--mode", "homogeneous", "--dim", "4"], "dim = 4 is invalid"),
    (["--mode", "homogeneous", "--dim", "2", "--rule", "soft"], "rule = 'soft' is invalid"),
    (["--mode", "homogeneous", "--dim", "2", "--tau", "inf"], "needs --rescale"),
    (["--mode", "homogeneous", "--dim", "3", "--kernel", "maxwell"], "takes no --kernel"),
    (["--mode", "homogeneous", "--rule", "hard-spheres"], "--rule is for"),
])
def test_cli_refuses_bad_input_in_one_line(argv, message, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "particles", "dsmc", *argv, "--out",
                           str(tmp_path / "d.h5")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and message in proc.stderr
    assert not (tmp_path / "d.h5").exists()


def test_cli_runs_and_writes_its_summary(tmp_path):
    import h5py

    out = tmp_path / "d.h5"
    proc = subprocess.run([sys.executable, "-m", "particles", "dsmc", "--mode", "homogeneous",
                           "--dim", "2", "--tau", "inf", "--rescale", "--r", "0.8", "--n",
                           "1000", "--length", "1000", "--t-end", "20", "--seed", "4",
                           "--out", str(out), "--json"], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["dim"] == 2 and doc["cooling_rate_error"] > 0 and doc["seed"] == 4
    with h5py.File(out) as f:
        assert f.attrs["model"] == "dsmc-isotropic" and f.attrs["seed"] == 4
        assert json.loads(f.attrs["parameters"])["rule"] == "hard-spheres"


def test_parameters_refuse_a_step_beyond_tau():
    with pytest.raises(ParticleParameterError, match="dt = 2 is out of range"):
        IsotropicDSMCParameters(dim=3, tau=1.0, dt=2.0)


def _same_products(a: dict, b: dict) -> None:
    timing = {"wall_s", "particle_steps_per_s", "output"}
    assert a.keys() - timing == b.keys() - timing
    for k in a.keys() - timing:
        assert a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]), k   # NaN equals NaN here


@pytest.mark.parametrize("rescale", [False, True])
def test_a_resumed_run_is_the_run_not_interrupted(tmp_path, rescale):
    """Stop after a checkpoint, store it, load it and go on: every product (the histogram
    too) is bit for bit the uninterrupted run's."""
    from particles.isotropic import initial_state, load_isotropic, save_isotropic

    p = IsotropicDSMCParameters(dim=3, n=500, r=0.8, tau=math.inf if rescale else 1.0,
                                rescale=rescale)
    whole = run_isotropic_dsmc(p, 8.0, 2.0, seed=5, histogram_bins=16)
    path = tmp_path / "c.h5"

    class StopRunError(Exception):
        pass

    def stop(state):
        save_isotropic(None, path, p, state)
        raise StopRunError

    state = initial_state(p, 8.0, 2.0, seed=5, histogram_bins=16)
    with pytest.raises(StopRunError):
        run_isotropic_dsmc(p, 8.0, 2.0, seed=5, histogram_bins=16, resume=state,
                           checkpoint_interval=3.0, on_checkpoint=stop)
    stored, state, summary = load_isotropic(path)
    assert stored == p and summary is None and 0 < state.done < state.steps
    resumed = run_isotropic_dsmc(p, 8.0, 2.0, seed=5, histogram_bins=16, resume=state)
    _same_products(whole, resumed)
    with pytest.raises(ParticleParameterError, match="cannot resume"):
        run_isotropic_dsmc(p, 9.0, 2.0, seed=5, histogram_bins=16, resume=state)


def test_cli_resumes_a_killed_run(tmp_path):
    """``particles dsmc --dim 3 --resume`` after SIGKILL mid-run: the stored checkpoint is whole
    and the resumed run's summary is the uninterrupted run's; a complete file resumes to its
    summary, and other parameters are refused in one line."""
    import signal
    import time

    base = [sys.executable, "-m", "particles", "dsmc", "--mode", "homogeneous", "--dim", "3",
            "--r", "0.8", "--n", "4000", "--length", "4000", "--t-end", "40", "--seed", "7",
            "--json", "--no-progress"]
    ref = subprocess.run(base + ["--out", str(tmp_path / "ref.h5")], capture_output=True,
                         text=True, timeout=300)
    assert ref.returncode == 0, ref.stderr
    out = tmp_path / "run.h5"
    run = base + ["--out", str(out), "--checkpoint", "2"]
    proc = subprocess.Popen(run, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not out.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.02)
    killed = proc.poll() is None
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert out.exists()
    resumed = subprocess.run(run + ["--resume"], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    _same_products(json.loads(ref.stdout), json.loads(resumed.stdout))
    again = subprocess.run(run + ["--resume"], capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "is complete" in again.stderr
    _same_products(json.loads(ref.stdout), json.loads(again.stdout))
    other = subprocess.run([*run, "--resume", "--seed", "8"], capture_output=True, text=True,
                           timeout=300)
    assert other.returncode == 2 and other.stderr.count("\n") == 1
    assert "cannot resume" in other.stderr
    assert killed, "the run ended before it could be killed: lengthen it"
