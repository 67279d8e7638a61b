"""The quick validation report: every row present, rows compare what they claim, verdicts
computed, resumable, failures reported without sinking the sweep."""

import json

import pytest

from particles import __version__ as particles_version
from validation.__main__ import build
from validation.checks import GROUPS
from validation.runner import code_fingerprint, run_all, source_fingerprint

EXPECTED = {
    "paper_d2": 3, "paper_pv": 2, "paper_boxes": 4, "paper_energy_balance": 4,
    "paper_thermo_limit": 4, "paper_dsmc_2d": 2, "kinetic_vs_dsmc": 22,
    "kinetic_vs_spatial_dsmc": 4, "md_vs_kinetic": 10, "kinetic_cooling": 43,
    "performance": 6,
}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    summary = build(out, quick=True, log=lambda m: None)
    return out, summary


def test_every_row_is_there_and_well_formed(report):
    out, s = report
    assert json.loads((out / "summary.json").read_text()) == json.loads(json.dumps(s))
    assert (out / "index.html").exists()
    groups = {}
    for r in s["rows"]:
        groups[r["group"]] = groups.get(r["group"], 0) + 1
        assert r["verdict"] in ("pass", "fail", "info"), r       # no errored check or run
        for key in ("name", "quantity", "reference", "reference_source", "measured",
                    "tolerance", "comparison"):
            assert key in r
        if r["verdict"] in ("pass", "fail") and r["uncertainty"] is not None:
            # the verdict is the stated comparison of the numbers
            assert r["tolerance"] is not None and r["measured"] is not None
    assert groups == EXPECTED
    assert s["code"] == code_fingerprint() and s["machine"]["particles"] == particles_version
    assert {g.name for g in GROUPS} == set(EXPECTED)
    assert s["failed_runs"] == []
    for fig in ("d2.png", "pv.png", "boxes.png", "kinetic_dsmc_pv.png", "density_wave.png",
                "maxwell_cooling.png", "hcs_kurtosis.png"):
        assert (out / "figures" / fig).exists()


def test_rows_compare_what_they_claim(report):
    _, s = report
    for r in s["rows"]:
        if r["group"] == "kinetic_vs_dsmc":
            assert r["reference_source"] == "kinetic steady state"
            assert "DSMC" in r["quantity"] and "kinetic vs DSMC" in r["comparison"]
            assert (abs(r["measured"] - r["reference"]) <= r["tolerance"]) == \
                (r["verdict"] == "pass")
        if r["group"] == "md_vs_kinetic":
            assert "MD" in r["comparison"] or "MD" in r["name"]
            assert r["reference_source"].startswith(("kinetic", "1D DSMC"))
        if r["group"] == "kinetic_vs_spatial_dsmc":
            assert "DSMC" in r["comparison"]
        if r["group"].startswith("paper_") and r["group"] != "paper_dsmc_2d":
            assert "MD" in r["comparison"] or "walls" in r["comparison"]
    kd = [r for r in s["rows"] if r["group"] == "kinetic_vs_dsmc"]
    # where the Boltzmann equation is exact the kinetic solver must agree with DSMC
    assert all(r["verdict"] == "pass" for r in kd)
    # free cooling: exact Maxwell results and DSMC of the cooling state; every row states
    # its rule and is recomputable from its numbers
    cool = [r for r in s["rows"] if r["group"] == "kinetic_cooling"]
    assert all(r["verdict"] == "pass" for r in cool), [r for r in cool if r["verdict"] != "pass"]
    for r in cool:
        m, ref, tol = r["measured"], r["reference"], r["tolerance"]
        expect = {"within": abs(m - ref) <= tol, "below": m <= tol, "above": m >= tol,
                  "below or warned": m <= tol or not r["comparison"].startswith("0 warnings")}
        assert expect[r["rule"]] == (r["verdict"] == "pass"), r


def test_stored_runs_are_reused(report):
    out, _ = report
    messages = []
    build(out, quick=True, log=messages.append)
    assert any("0 to run" in m for m in messages), messages


def test_a_failing_run_is_reported_not_fatal(tmp_path):
    specs = [{"kind": "kinetic_steady", "r": 0.7, "tau": 10.0, "kernel": "hard-rods"},
             {"kind": "kinetic_steady", "r": 1.7, "tau": 10.0, "kernel": "hard-rods"}]
    res = run_all(specs, tmp_path, log=lambda m: None)
    oks = sorted(rec["ok"] for rec in res.values())
    assert oks == [False, True]
    bad = next(rec for rec in res.values() if not rec["ok"])
    assert "ParameterError" in bad["error"]


def test_performance_verdicts_follow_the_targets(tmp_path):
    """The performance rows judge the measured rates against the stated targets (1e7
    collisions/s at N = 200, growth no faster than log N, 5e7 DSMC steps/s, 3e8 pair
    updates/s) and name the CPU they ran on."""
    from validation.checks import Performance
    from validation.runner import spec_key

    def result(ring200_ns, ring20000_ns, dsmc_1d):
        return {
            "machine": {"cpu": "Test CPU (model 1)"},
            "kinetic_collision": [{"nv": 256, "pair_updates_per_s": 4e8}],
            "kinetic_steady": {"newton_wall_s": 0.01, "timestep_wall_s": 0.4},
            "ring": [{"N": n, "case": "event engine", "ns_per_collision": ns,
                      "collisions_per_s": 1e9 / ns}
                     for n, ns in ((200, ring200_ns), (2000, 80.0), (20000, ring20000_ns))],
            "dsmc": [{"mode": "1d", "N": 2000, "particle_steps_per_s": dsmc_1d},
                     {"mode": "homogeneous", "N": 2000, "particle_steps_per_s": 1e8}]}

    group = Performance({}, "quick")
    key = spec_key(group.spec())
    verdicts = {}
    for label, res in (("fast", result(62.0, 106.0, 7.5e7)),
                       ("slow", result(135.0, 300.0, 4.3e7))):
        rows, _ = group.rows({key: {"ok": True, "result": res}}, tmp_path)
        verdicts[label] = {r["name"]: r["verdict"] for r in rows}
        assert all("Test CPU (model 1)" in r["comparison"] for r in rows
                   if "one core" in r["comparison"])
    assert set(verdicts["fast"].values()) == {"pass"}
    slow = verdicts["slow"]
    # 135 ns: 7.4e6/s; 300/135 = 2.2 > 1.1 x log(20000)/log(200) = 2.06; 4.3e7 < 5e7
    assert slow["ring MD N=200 (event engine)"] == "fail"
    assert slow["ring MD per-collision cost N=20000 / N=200"] == "fail"
    assert slow["DSMC 1D N=2000"] == "fail"
    assert slow["DSMC mean field N=2000"] == "pass"


def test_stored_runs_are_keyed_by_the_code(tmp_path):
    """Editing a kernel changes the fingerprint, so a stored run of old code is not reused."""
    a, b = tmp_path / "kernel.py", tmp_path / "other.py"
    a.write_text("x = 1\n")
    b.write_text("y = 2\n")
    before = source_fingerprint([a, b])
    assert source_fingerprint([a, b]) == before
    a.write_text("x = 2\n")
    assert source_fingerprint([a, b]) != before
    # moving bytes between files is a different code too
    a.write_text("x = 1\ny")
    b.write_text(" = 2\n")
    assert source_fingerprint([a, b]) != before
