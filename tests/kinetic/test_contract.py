"""Property-based contract of the kinetic entry points (see tests/contract.py): the commands
``kinetic steady | run | modes``, the TOML parser, and the public constructors."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from kinetic import ParameterError, Parameters, VelocityGrid
from kinetic.cli import main
from kinetic.io.config import SCHEMA, ConfigError, parse_config
from kinetic.spatial.phase_space import phase_space_grid
from tests.contract import (
    any_float,
    call_cli,
    check_cli_contract,
    examples,
    inside_empty_directory,
    number_text,
    option,
    time_bound,
    toml_literal,
    toml_value,
    weighted,
)

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])

# r near 1 too: above r = 0.99937 the cooling state's default grid is refused up front
r_text = number_text(st.one_of(st.floats(0.05, 1.0), st.sampled_from([0.9999, 0.99999])))
tau_text = number_text(st.sampled_from([0.01, 1.0, 100.0, 1e-30, 1e30, math.inf]))
scale_text = number_text(st.sampled_from([1.0, 0.5, 2.0, 1e-30, 1e30]))
small_nv = number_text(st.integers(16, 48))


def _json_line(stdout: str) -> str:
    return stdout.strip().splitlines()[-1] if stdout.strip() else "{}"


def run_kinetic(argv: list[str], json_out: bool = True):
    with inside_empty_directory() as d:
        before = set(os.listdir(d))
        code, out, err = call_cli(main, argv)
        return check_cli_contract(code, _json_line(out), err, "kinetic", d, before,
                                  json_out=json_out and code in (0, 1))


@settings(**SETTINGS)
@given(st.tuples(option("--r", r_text), option("--tau", tau_text), option("--tf", scale_text),
                 option("--density", scale_text), option("--lambda", scale_text),
                 option("--kernel", st.sampled_from(["hard-rods", "maxwell"] * 3 + ["x", ""])),
                 option("--nv", small_nv), option("--vmax", number_text(st.floats(0.5, 20))),
                 option("--tol", number_text(st.sampled_from([0.1, 0.02, 1e-3]))),
                 option("--nv-max", number_text(st.integers(256, 1024))),
                 option("--residual-tol", number_text(st.sampled_from([1e-10, 1e-6]))),
                 st.sampled_from([[], [], ["--extrapolate"]])))
def test_steady_contract(opts):
    argv = ["steady", "--json", "--no-plot", "--out", "s.h5"] + [x for o in opts for x in o]
    doc = run_kinetic(argv)
    if doc and doc.get("converged"):
        for key in ("temperature", "kurtosis", "temperature_error", "kurtosis_error") \
                if doc.get("kind") != "homogeneous cooling state" else \
                ("cooling_rate", "cooling_rate_error", "kurtosis_error"):
            assert key in doc, f"{key} missing from a converged state"


@settings(**SETTINGS, max_examples=examples(0.3))
@given(st.tuples(option("--dim", st.sampled_from(["2", "3", "3", "1", "4", "0", "x", ""])),
                 option("--rule", st.sampled_from(["hard-spheres", "random-direction",
                                                   "hard-rods", ""])),
                 option("--r", r_text), option("--tau", tau_text), option("--tf", scale_text),
                 option("--density", scale_text), option("--lambda", scale_text),
                 option("--kernel", st.sampled_from(["hard-rods", "maxwell"])),
                 option("--nv", number_text(st.integers(4, 40))),
                 option("--vmax", number_text(st.floats(0.5, 20))),
                 option("--tol", number_text(st.sampled_from([0.1, 0.02, 1e-3])))))
def test_steady_contract_in_two_and_three_dimensions(opts):
    """``kinetic steady --dim 2|3 --rule R`` with everything else drawn: one JSON object or a
    one-line refusal (exit 2), never a traceback; a converged state has a2 with its error."""
    argv = ["steady", "--json", "--no-plot", "--out", "s.h5"] + [x for o in opts for x in o]
    doc = run_kinetic(argv)
    if doc and doc.get("converged") and doc.get("dim") in (2, 3):
        assert "a2" in doc and "a2_error" in doc and "temperature_error" in doc


#: the driven gas's modes; tau = inf (the cooling state's operator, a Newton solve and dense
#: eigenproblems on its own grid) has a contract test of its own, with fewer examples
driven_tau_text = number_text(st.sampled_from([0.01, 1.0, 100.0, 1e-30, 1e30]))


@settings(**SETTINGS, max_examples=examples(0.2))
@given(st.tuples(option("--r", r_text), option("--kernel", st.sampled_from(
                     ["hard-rods", "maxwell", "x"])),
                 # always a small grid: the default one (a Newton solve and dense eigenproblems
                 # at nv ~ 600) is tests/kinetic/test_hcs_linear.py's
                 number_text(st.sampled_from([16, 48, 146, 146])).map(lambda v: ["--nv", v]),
                 option("--vmax", number_text(st.floats(0.5, 20))),
                 option("--k", st.one_of(number_text(st.floats(0.0, 2.0)),
                                         st.sampled_from(["0,0.3", "0.1,1e300", ","]))),
                 option("--count", number_text(st.integers(6, 40))),
                 st.sampled_from([[], ["--structure-factor"]])))
def test_modes_contract_cooling_state(opts):
    argv = ["modes", "--tau", "inf", "--json", "--no-plot", "--out", "m.h5"] + \
        [x for o in opts for x in o]
    if "--k" not in argv:
        argv += ["--k", "0.5"]
    run_kinetic(argv)


@settings(**SETTINGS)
@given(st.tuples(option("--r", r_text), option("--tau", driven_tau_text),
                 option("--k", st.one_of(number_text(st.floats(0.0, 2.0)),
                                         st.sampled_from(["0.1,1e300", "0.1,,0.2", ","]))),
                 option("--nv", small_nv), option("--count", number_text(st.integers(6, 40))),
                 option("--window", number_text(st.floats(0.0, 4.0))),
                 option("--times", number_text(st.floats(0.0, 10.0))),
                 st.sampled_from([[], ["--structure-factor"]])))
def test_modes_contract(opts):
    argv = ["modes", "--json", "--no-plot", "--out", "m.h5"] + [x for o in opts for x in o]
    if "--k" not in argv:
        argv += ["--k", "0.5"]
    run_kinetic(argv)


def toml_document() -> st.SearchStrategy[str]:
    """A TOML run configuration: schema keys with valid, edge or wrong-type values, unknown
    keys and sections now and then; phase-space grids kept small."""
    valid = {
        ("physics", "r"): st.floats(0.1, 1.0), ("physics", "tau"): st.sampled_from(
            [1.0, 100.0, "inf", 1e-30, 1e30]),
        ("grid", "nv"): st.integers(16, 32), ("grid", "nx"): st.integers(4, 16),
        ("grid", "length"): st.floats(1.0, 20.0), ("grid", "vmax"): st.floats(1.0, 8.0),
        ("run", "t_end"): st.one_of(st.floats(0.01, 2.0), st.sampled_from([1e12, 1e300])),
        ("run", "s_end"): st.one_of(st.floats(0.01, 2.0), st.just(1e300)),
        ("run", "rtol"): st.sampled_from([1e-3, 1e-4, 0.5]),
        ("output", "interval"): st.one_of(st.floats(0.01, 1.0), st.just(1e-12)),
        # walls: the kinds (and bad ones), temperatures at and beyond the valid range
        ("boundary", "left"): st.sampled_from(["specular", "thermal", "thermal", "periodic",
                                               "sticky"]),
        ("boundary", "right"): st.sampled_from(["specular", "thermal", "thermal", "periodic",
                                                "sticky"]),
        ("boundary", "left_temperature"): st.sampled_from([1.0, 2.0, 0.5, 0.0, -1.0, 1e30,
                                                           1e31]),
        ("boundary", "right_temperature"): st.sampled_from([1.0, 4.0, 0.5, 0.0, -2.0, 1e30,
                                                            1e-31]),
        ("run", "steady_tol"): st.sampled_from([1e-2, 1e-3, 1e-6, 0.0, 1.5]),
        ("run", "steady_method"): st.sampled_from(["stepping", "newton", "newton", "euler"]),
        ("run", "transport"): st.sampled_from(["auto", "auto", "explicit", "shift", "fast"]),
    }
    entries = []
    for (section, key) in [(s, k) for s in SCHEMA for k in SCHEMA[s]]:
        if (section, key) in (("initial", "perturbation"), ("output", "file")):
            continue                                # drawn below / named by the test
        wrong = st.one_of(toml_value(), any_float().filter(math.isfinite))
        if (section, key) == ("run", "t_end"):      # required: present nine times in ten
            entries.append(weighted(valid[(section, key)], st.one_of(st.none(), wrong), 0.1)
                           .map(lambda v: None if v is None else ("run", "t_end", v)))
            continue
        if (section, key) in valid:
            value = weighted(weighted(st.none(), valid[(section, key)], 0.5), wrong, 0.1)
        else:
            value = weighted(st.none(), wrong, 0.05)
        entries.append(value.map(lambda v, s=section, k=key: None if v is None else (s, k, v)))
    extras = st.sampled_from([None] * 8 + [("physics", "colour", 1), ("nonsense", "a", 1)])
    pert = st.sampled_from([None] * 3 + [{"mode": 1, "amplitude": 0.01},
                                         {"random": 0.01, "seed": 1}] * 2 +
                           [{"mode": 0, "amplitude": 0.5}, {"amplitude": 2.0, "mode": 1},
                            {"mode": 100, "amplitude": 0.01}, {"colour": 1}])

    def render(items, extra, perturbation) -> str:
        sections: dict[str, list[str]] = {}
        for item in [*items, extra]:
            if item is None:
                continue
            s, k, v = item
            sections.setdefault(s, []).append(f"{k} = {toml_literal(v)}")
        if perturbation is not None:
            inner = ", ".join(f"{k} = {toml_literal(v)}" for k, v in perturbation.items())
            sections.setdefault("initial", []).append(f"perturbation = {{{inner}}}")
        return "\n".join(f"[{s}]\n" + "\n".join(lines) for s, lines in sections.items()) + "\n"

    return st.builds(render, st.tuples(*entries), extras, pert)


@settings(**SETTINGS)
@given(toml_document())
def test_run_contract(text):
    with inside_empty_directory() as d:
        (d / "run.toml").write_text(text)
        before = set(os.listdir(d))
        code, out, err = call_cli(main, ["run", "run.toml", "--json", "--no-progress",
                                         "--out", "run.h5"])
        check_cli_contract(code, _json_line(out), err, "kinetic", d, before,
                           json_out=code in (0, 1))


def isotropic_toml_document() -> st.SearchStrategy[str]:
    """A ``kinetic run`` configuration with ``[physics] dim`` drawn (2 and 3 mostly, and 1, 4, 0
    and wrong types), the isotropic keys with valid, edge or wrong values, and now and then a
    key that is phase-space or 1D only (which must be refused in one line); small speed grids."""
    valid_bad = {                                   # (valid values, bad or edge values)
        ("physics", "dim"): ([2, 3, 3], [1, 4, 0, "3", 2.0]),
        ("physics", "rule"): (["hard-spheres", "hard-spheres", "random-direction"],
                              ["hard-rods", ""]),
        ("physics", "r"): ([0.7, 0.9, 1.0, 0.1], [0.0, 1.5]),
        ("physics", "tau"): ([1.0, 100.0, "inf", "inf", 1e-30, 1e30], ["x", -1.0]),
        ("physics", "T_F"): ([1.0, 2.0], [0.0, 1e30]),
        ("grid", "nv"): ([16, 24, 32], [4, 10 ** 9]),
        ("grid", "vmax"): ([6.0, 10.0], [0.0, -1.0, 1e30]),
        ("initial", "temperature"): ([1.0, 0.5, 4.0], [0.0, -1.0, math.inf]),
        ("initial", "shape"): (["gaussian", "uniform"], ["box"]),
        ("run", "t_end"): ([0.5, 1.0, 2.0], [0.0, -1.0, 1e300]),
        ("run", "rtol"): ([1e-3, 1e-2], [0.0, 2.0]),
        ("output", "interval"): ([0.25, 0.5], [1e-12, 10.0]),
        ("output", "grid_errors"): ([True, False, False], ["yes"]),
    }
    one_d_only = {("grid", "nx"): 8, ("physics", "kernel"): "maxwell",  # refused in d = 2, 3
                  ("boundary", "left"): "thermal", ("run", "dt"): 0.01}
    entries = []
    for key, (valid, bad) in valid_bad.items():
        value = weighted(st.sampled_from(valid), st.sampled_from(bad), 0.04)
        absent = 0.05 if key in (("physics", "dim"), ("run", "t_end")) else 0.3
        entries.append(weighted(value, st.none(), absent).map(
            lambda v, k=key: None if v is None else (*k, v)))
    for key, v in one_d_only.items():               # present one time in twenty-five
        entries.append(weighted(st.none(), st.just((*key, v)), 0.04))

    def render(drawn) -> str:
        sections: dict[str, list[str]] = {}
        for item in drawn:
            if item is not None:
                s, k, v = item
                sections.setdefault(s, []).append(f"{k} = {toml_literal(v)}")
        return "\n".join(f"[{s}]\n" + "\n".join(lines) for s, lines in sections.items()) + "\n"

    return st.builds(render, st.tuples(*entries))


@settings(**SETTINGS, max_examples=examples(0.3))
@given(isotropic_toml_document())
def test_run_contract_in_two_and_three_dimensions(text):
    """``kinetic run`` with ``[physics] dim`` drawn: one JSON summary (its a2, and its grid errors
    when asked for) or a one-line refusal with exit status 2; nothing written on refusal."""
    with inside_empty_directory() as d:
        (d / "run.toml").write_text(text)
        before = set(os.listdir(d))
        code, out, err = call_cli(main, ["run", "run.toml", "--json", "--no-progress",
                                         "--out", "run.h5"])
        doc = check_cli_contract(code, _json_line(out), err, "kinetic", d, before,
                                 json_out=code in (0, 1))
        if code == 0 and doc and doc.get("dim") in (2, 3):
            assert "a2" in doc and math.isfinite(doc["temperature"])
            if "grid_errors = false" not in text:
                assert "a2_error" in doc


@settings(**SETTINGS)
@given(st.one_of(st.binary(max_size=64), st.text(max_size=64).map(str.encode),
                 toml_document().map(str.encode)))
def test_config_parser_contract(data):
    """Any bytes: a RunConfig or one ConfigError line, never another exception."""
    with inside_empty_directory() as d:
        (d / "c.toml").write_bytes(data)
        with time_bound(30):
            try:
                cfg = parse_config(d / "c.toml")
            except ConfigError as exc:
                assert "\n" not in str(exc)
                return
        assert cfg.t_end > 0 and math.isfinite(cfg.t_end)
        assert cfg.interval > 0 and 0 < cfg.rtol < 1


def test_config_parser_bad_paths(tmp_path):
    for path in (tmp_path / "missing.toml", tmp_path, "\0bad"):
        with pytest.raises(ConfigError):
            parse_config(path)


def _api_call(build):
    """Either a result or one ParameterError line."""
    with time_bound(60):
        try:
            return build()
        except ParameterError as exc:
            assert str(exc) and "\n" not in str(exc)
            return None


anything = st.one_of(any_float(), st.integers(-10**30, 10**30), st.text(max_size=5),
                     st.binary(max_size=5), st.none(), st.booleans())


@settings(**SETTINGS)
@given(st.fixed_dictionaries({}, optional={
    "r": st.one_of(any_float(), anything), "tau": st.one_of(any_float(), anything),
    "T_F": any_float(), "density": any_float(), "Lambda": st.one_of(any_float(), anything),
    "kernel": st.one_of(st.sampled_from(["hard-rods", "maxwell"]), anything)}))
def test_parameters_contract(kw):
    p = _api_call(lambda: Parameters(**kw))
    if p is None:
        return
    assert 0 < p.r <= 1 and p.tau > 0 and p.T_F > 0 and p.density > 0 and p.Lambda > 0
    for value in (p.expected_temperature(), p.expected_vmax()):
        assert math.isfinite(value) and value > 0


@settings(**SETTINGS)
@given(st.one_of(st.integers(-5, 100_000), anything), st.one_of(any_float(), anything),
       st.one_of(any_float(), anything), st.one_of(st.integers(-3, 64), anything))
def test_grids_contract(nv, vmax, length, nx):
    grid = _api_call(lambda: VelocityGrid(nv, vmax))
    if grid is None:
        return
    assert grid.nv >= 1 and math.isfinite(grid.dv) and grid.dv > 0
    assert np.all(np.isfinite(grid.v))
    if grid.nv <= 4096:
        ps = _api_call(lambda: phase_space_grid(length, nx, grid))
        if ps is not None:
            assert ps.shape == (int(nx), grid.nv)


@settings(**SETTINGS, max_examples=examples(0.5))
@given(st.floats(0.2, 1.0), st.sampled_from([1.0, 10.0, 100.0, 1e-30, 1e30]),
       st.one_of(any_float(), st.floats(-3, 3)), st.one_of(any_float(), st.floats(0, 5)))
def test_linear_and_fluctuating_contract(r, tau, k, window):
    from kinetic.fluctuations.lna import FluctuatingFPB
    from kinetic.linear.modes import LinearizedFPB

    p = Parameters(r=r, tau=tau)
    grid = VelocityGrid(32, p.expected_vmax())
    op = _api_call(lambda: LinearizedFPB(p, k, grid))
    if op is not None:
        w = op.eigenvalues()
        assert np.all(np.isfinite(w))
    fl = _api_call(lambda: FluctuatingFPB(p, grid, window=window))
    if fl is not None and op is not None and k != 0:
        s = _api_call(lambda: fl.structure_factor(k))
        assert s is None or (math.isfinite(s) and s > 0)


# ------------------------------------------------ the inputs that broke the contract (issue)
@pytest.mark.parametrize("argv, named", [
    (["steady", "--tau", "inf", "--r", "0.9999"], "r"),    # ran past 120 s with no word
    (["modes", "--tau", "inf", "--r", "0.9999", "--k", "0.1"], "r"),
    (["steady", "--tf", "1e300"], "T_F"),                  # was an OverflowError
    (["steady", "--tau", "1e-300"], "tau"),                # was converged with residual 2e287
    (["modes", "--k", "1e300"], "k"),                      # was round-off as growth rates
    (["steady", "--tau", "inf", "--vmax", "inf"], "vmax"),  # found by the harness
    (["modes", "--k", "1", "--window=--"], "--window"),     # argparse's [] (harness)
])
def test_refused_with_the_parameter_named(argv, named):
    with inside_empty_directory() as d:
        code, out, err = call_cli(main, argv + ["--no-plot", "--out", "x.h5"])
        assert code == 2 and os.listdir(d) == []
        lines = err.strip().splitlines()
        assert len(lines) == 1 and named in lines[0] and "valid" in lines[0], err


def test_config_that_is_not_utf8_is_one_line():
    with inside_empty_directory() as d:
        (d / "bad.toml").write_bytes(b"[physics]\nr = 0.7\xff\n")
        code, out, err = call_cli(main, ["run", "bad.toml"])
        assert code == 2 and "UTF-8" in err and len(err.strip().splitlines()) == 1
        assert sorted(os.listdir(d)) == ["bad.toml"]


def test_cooling_state_meets_its_error_target():
    """--tol for the cooling state: the grid is refined until the target is met (r = 0.9:
    the default grid's bound is 1.6 %), or converged is false with the reason (exit 1)."""
    import json

    doc = run_kinetic(["steady", "--tau", "inf", "--r", "0.9", "--tol", "1e-3", "--json",
                       "--no-plot", "--out", "c.h5"])
    assert doc["converged"] and doc["kurtosis_error"] / doc["kurtosis"] <= 1e-3
    assert doc["cooling_rate_error"] / doc["cooling_rate"] <= 1e-3
    assert doc["nv"] > 344 and "refined" in doc["message"] and "bounds" in \
        doc["error_convention"]
    with inside_empty_directory():
        code, out, err = call_cli(main, ["steady", "--tau", "inf", "--r", "0.9", "--tol",
                                         "1e-3", "--nv-max", "700", "--json", "--no-plot"])
    doc = json.loads(out.strip().splitlines()[-1])
    assert code == 1 and not doc["converged"] and "not met" in doc["message"]
    # the bound holds: the default grid's kurtosis against the target's converged one
    default = run_kinetic(["steady", "--tau", "inf", "--r", "0.9", "--json", "--no-plot",
                           "--out", "d.h5"])
    fine = run_kinetic(["steady", "--tau", "inf", "--r", "0.9", "--tol", "1e-3", "--json",
                        "--no-plot", "--out", "f.h5"])
    measured = abs(default["kurtosis"] - fine["kurtosis"])
    assert measured + fine["kurtosis_error"] <= default["kurtosis_error"]


@pytest.mark.parametrize("body, named", [
    # a mode at or above nx/2 aliased silently (ring and free-cooling ring)
    ("[run]\nt_end = 1.0\n[initial]\nperturbation = {mode = 2, amplitude = 0.01}\n", "mode"),
    ("[physics]\ntau = \"inf\"\n[run]\ns_end = 1.0\n[initial]\n"
     "perturbation = {mode = 3, amplitude = 0.01}\n", "mode"),
    # found by the harness (an OverflowError): a record interval of 1e308 steps of dt
    ("[run]\nt_end = 1.0\n[output]\ninterval = 1e308\n", "interval"),
    ("[run]\nt_end = 1e308\n[output]\ninterval = 1e308\n", "t_end"),
    ("[run]\nt_end = 1e300\n", "t_end"),
])
def test_run_record_interval_is_bounded(body, named):
    with inside_empty_directory() as d:
        (d / "c.toml").write_text("[grid]\nnx = 4\nlength = 1.0\n" + body)
        code, out, err = call_cli(main, ["run", "c.toml"])
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and named in lines[0] and "valid" in lines[0], err
        assert sorted(os.listdir(d)) == ["c.toml"]
