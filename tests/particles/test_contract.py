"""Property-based contract of ``particles ring | walls | dsmc`` and the particle models'
parameters (see tests/contract.py). Valid draws are short runs (t_end <= 20, N <= 64)."""

from __future__ import annotations

import math
import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from particles.cli import main
from particles.models import (
    DSMCParameters,
    ParticleParameterError,
    RingParameters,
    WallsParameters,
)
from tests.contract import (
    any_float,
    call_cli,
    check_cli_contract,
    examples,
    inside_empty_directory,
    number_text,
    option,
    time_bound,
)

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])

common = (option("--n", number_text(st.integers(2, 64))),
          option("--length", number_text(st.floats(1.0, 100.0))),
          option("--r", number_text(st.floats(0.3, 1.0))),
          option("--tf", number_text(st.sampled_from([1.0, 0.5, 1e-30, 1e30]))),
          option("--seed", number_text(st.integers(0, 2**31))),
          option("--sample", number_text(st.floats(0.5, 5.0))),
          option("--n-boxes", number_text(st.integers(1, 50))))
t_end = number_text(st.floats(1.0, 20.0))


def run_particles(argv: list[str]) -> None:
    with inside_empty_directory() as d:
        before = set(os.listdir(d))
        code, out, err = call_cli(main, argv)
        check_cli_contract(code, out.strip().splitlines()[-1] if out.strip() else "{}", err,
                           "particles", d, before, json_out=code in (0, 1))


def _argv(model: str, opts) -> list[str]:
    argv = [model, "--json", "--no-progress", "--out", "p.h5"] + [x for o in opts for x in o]
    if not any(a.startswith("--t-end") for a in argv):
        argv += ["--t-end", "10"]
    return argv


@settings(**SETTINGS, max_examples=examples(0.6))
@given(st.tuples(*common, option("--t-end", t_end),
                 option("--tau", number_text(st.sampled_from([1.0, 10.0, 100.0]))),
                 option("--delta", number_text(st.sampled_from([1e-3, 0.0, 0.1]))),
                 option("--dt-bath", number_text(st.sampled_from([0.01, 0.1, 0.5]))),
                 option("--bath-substeps", st.sampled_from(["1", "3", "64", "0", "x"]))))
def test_ring_contract(opts):
    run_particles(_argv("ring", opts))


wall_kind = st.sampled_from(["specular", "thermal", "thermal", "periodic", "sticky", ""])
wall_temperature = number_text(st.sampled_from([1.0, 2.0, 0.5, 1e-30, 1e30]))


@settings(**SETTINGS, max_examples=examples(0.6))
@given(st.tuples(*common, option("--t-end", t_end),
                 option("--delta", number_text(st.sampled_from([1e-3, 0.0, 0.1]))),
                 option("--left", wall_kind),
                 option("--left-temperature", wall_temperature)))
def test_walls_contract(opts):
    run_particles(_argv("walls", opts))


@settings(**SETTINGS, max_examples=examples(0.6))
@given(st.tuples(*common, option("--t-end", t_end),
                 option("--tau", number_text(st.sampled_from([1.0, 10.0, 100.0]))),
                 option("--mode", st.sampled_from(["1d", "homogeneous", "2d", "3d"])),
                 option("--kernel", st.sampled_from(["hard-rods", "maxwell", "x"])),
                 option("--dt", number_text(st.sampled_from([0.01, 0.1]))),
                 option("--l", number_text(st.sampled_from([0.5, 2.0]))),
                 option("--left", wall_kind), option("--right", wall_kind),
                 option("--left-temperature", wall_temperature),
                 option("--right-temperature", wall_temperature)))
def test_dsmc_contract(opts):
    run_particles(_argv("dsmc", opts))


@settings(**SETTINGS, max_examples=examples(0.4))
@given(st.tuples(*common, option("--t-end", t_end),
                 option("--tau", number_text(st.sampled_from([1.0, 10.0, math.inf]))),
                 option("--mode", st.sampled_from(["homogeneous", "homogeneous", "1d", "2d"])),
                 option("--dim", st.sampled_from(["2", "3", "3", "1", "4", "x"])),
                 option("--rule", st.sampled_from(["hard-spheres", "random-direction", "x"])),
                 option("--dt", number_text(st.sampled_from([0.01, 0.1, 2.0]))),
                 option("--checkpoint", number_text(st.sampled_from([0.5, 1e-300, -1.0]))),
                 st.sampled_from([[], ["--rescale"]]), st.sampled_from([[], [], ["--resume"]])))
def test_dsmc_contract_in_two_and_three_dimensions(opts):
    """``particles dsmc --mode homogeneous --dim 2|3 --rule R``, everything else drawn (with
    ``--resume`` in a directory that has no checkpoint, and ``--checkpoint``): one JSON object
    or a one-line refusal, never a traceback, nothing half-written."""
    run_particles(_argv("dsmc", opts))


anything = st.one_of(any_float(), st.integers(-10**30, 10**30), st.text(max_size=4),
                     st.binary(max_size=4), st.none(), st.booleans())


@settings(**SETTINGS)
@given(st.sampled_from([RingParameters, WallsParameters, DSMCParameters]),
       st.fixed_dictionaries({}, optional={
           "n": st.one_of(st.integers(-5, 10**12), anything), "length": anything,
           "r": anything, "delta": anything, "n_boxes": st.one_of(st.integers(-2, 10), anything)}))
def test_model_parameters_contract(cls, kw):
    if cls is DSMCParameters:
        kw.pop("delta", None)
    with time_bound(30):
        try:
            p = cls(**kw)
        except ParticleParameterError as exc:
            assert str(exc) and "\n" not in str(exc)
            return
    assert p.n >= 2 and p.length > 0 and 0 < p.r <= 1
