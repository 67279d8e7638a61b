"""The quick validation report (built by the installed package, see conftest.py): every row
present with its rule, every verdict recomputable from its row, the code checks passing,
resumable, failures reported without sinking the sweep or going silent."""

import json
import tomllib
from pathlib import Path

import validation
from particles import __version__ as particles_version
from validation.__main__ import build
from validation.checks import GROUPS
from validation.runner import code_fingerprint, run_all, source_fingerprint

EXPECTED = {
    "paper_d2": 3, "paper_pv": 2, "paper_boxes": 4, "paper_energy_balance": 4,
    "paper_thermo_limit": 5, "paper_dsmc_2d": 2, "kinetic_vs_dsmc": 22,
    "kinetic_vs_spatial_dsmc": 4, "md_vs_kinetic": 16, "kinetic_cooling": 76,
    "linear_modes": 13, "performance": 17, "fluctuations": 24, "md_bath_step": 77,
    "hcs_instability": 58, "walls": 23, "velocity_dimensions": 40,
}
#: groups that check the code (exact results, independent methods, conservation): every row
#: must pass. The others hold the paper's values (reproduced or not), physics without a
#: prediction yet, and the machine's speed; their verdicts must follow their rules.
#: (md_bath_step checks the MD's bath splitting to 0.2 % in T and 0.01 in d2: its full runs
#: resolve that, one short quick run per step does not, so its quick verdicts are not required
#: to pass, only to follow their rules)
CODE_CHECKS = ("kinetic_vs_dsmc", "kinetic_cooling", "kinetic_vs_spatial_dsmc",
               "paper_energy_balance", "linear_modes", "hcs_instability", "walls",
               "velocity_dimensions")


def recompute(r: dict) -> str:
    """A verdict from the row alone (an implementation of the README's rules independent of
    validation.rules)."""
    if r["rule"] == "info":
        return "info"
    m, ref, tol = r["measured"], r["reference"], r["tolerance"]
    if m is None or ref is None or tol is None:
        return "error"
    ok = {"within": abs(m - ref) <= tol, "above": m - ref >= tol, "below": ref - m >= tol,
          "within_or_warned": abs(m - ref) <= tol or r["inputs"].get("warnings", 0) > 0
          }[r["rule"]]
    if r["kind"] == "claim":
        return "reproduced" if ok else "not reproduced"
    return "pass" if ok else "fail"


def test_every_verdict_is_recomputable_from_its_row(report):
    out, s = report
    assert (out / "index.html").exists()
    groups = {}
    for r in s["rows"]:
        groups[r["group"]] = groups.get(r["group"], 0) + 1
        for key in ("name", "quantity", "reference", "reference_source", "measured",
                    "uncertainty", "tolerance", "rule", "kind", "tolerance_parts", "inputs",
                    "verdict", "comparison"):
            assert key in r, (key, r["name"])
        assert r["verdict"] != "error", r
        assert recompute(r) == r["verdict"], r
        parts = r["tolerance_parts"]
        if "sigmas" in parts and parts.get("uncertainty") is not None and \
                r["tolerance"] is not None:
            # the tolerance is its k-sigma part and the allowances it names, no more
            named = parts["sigmas"] * parts["uncertainty"] + sum(
                v for k, v in parts.items() if k not in ("sigmas", "uncertainty"))
            assert abs(r["tolerance"] - named) <= 1e-9 * max(1.0, abs(named)), r
        if r["group"].startswith("paper_") and r["group"] != "paper_energy_balance":
            assert r["kind"] == "claim" or r["name"].startswith("walls: E independent"), r
    assert groups == EXPECTED
    assert s["code"] == code_fingerprint() and s["machine"]["particles"] == particles_version
    assert {g.name for g in GROUPS} == set(EXPECTED)
    assert s["failed_runs"] == []
    for fig in ("d2.png", "pv.png", "boxes.png", "kinetic_dsmc_pv.png", "density_wave.png",
                "maxwell_cooling.png", "hcs_kurtosis.png", "md_vs_kinetic.png",
                "linear_dsmc.png", "stability_map.png", "structure_factor.png",
                "boltzmann_grad.png", "md_bath_step.png", "hcs_dispersion.png",
                "hcs_clusters.png", "hcs_structure.png", "walls_limit.png",
                "walls_pasini_cordero.png", "walls_profiles.png", "walls_pv.png",
                "velocity_dimensions_f.png"):
        assert (out / "figures" / fig).exists()


def test_code_checks_pass_and_rows_compare_what_they_claim(report):
    _, s = report
    for r in s["rows"]:
        # a wall-time row is a benchmark: its verdict follows the machine it runs on, as the
        # performance group's do (not a code check a test can require)
        if r["group"] in CODE_CHECKS and r["rule"] != "info" and "wall time" not in r["name"]:
            assert r["verdict"] == "pass", r
        if r["group"] == "kinetic_vs_dsmc":
            assert r["reference_source"] == "kinetic steady state"
            assert "DSMC" in r["quantity"] and "kinetic vs DSMC" in r["comparison"]
        if r["group"] == "md_vs_kinetic":
            assert r["name"].startswith(("MD vs 1D DSMC", "MD vs kinetic"))
            if r["rule"] != "info":
                parts = r["tolerance_parts"]
                assert "dsmc_window_half_spread" in parts or "dsmc_departure" in parts
        if r["group"] == "kinetic_vs_spatial_dsmc":
            assert "DSMC" in r["comparison"]
        if r["group"] == "walls" and "DSMC" in r["comparison"] and r["rule"] != "info":
            # kinetic against DSMC: the DSMC's statistics and the kinetic grid error, no more
            assert set(r["tolerance_parts"]) == {"sigmas", "uncertainty",
                                                 "kinetic_grid_error"}, r
        if r["group"] == "hcs_instability":
            # MD is info (not molecularly chaotic); the exact k -> 0 rows hold to 1e-6 zeta*
            assert r["rule"] == "info" or not r["name"].startswith("ring MD"), r
            if r["name"].endswith(("density eigenvalue", "momentum eigenvalue")):
                assert r["tolerance"] == 1e-6
    # the paper's d2 at r = 0.6 is robustly not reproduced (0.70 against 0.59), and the row
    # shows the evidence: the fit-range dependence and the delta scan
    d2 = next(r for r in s["rows"] if r["name"] == "d2 tau=100 r=0.6")
    assert d2["verdict"] == "not reproduced"
    assert len(d2["inputs"]["d2_by_delta"]) == 3 and "local_slope_in_fit_range" in d2["inputs"]
    # the package that built the report is the installed one, not this checkout's sources
    # (unless the project is installed in editable mode, as during development)
    installed = Path(s["installed_at"])
    checkout = Path(__file__).resolve().parents[2]
    editable = Path(validation.__file__).resolve().parent == installed
    # (a virtual environment inside the checkout, as CI makes, is still an installation)
    assert editable or installed.resolve() != (checkout / "validation").resolve()


def test_fails_explain_themselves_and_statistical_rows_carry_their_uncertainty(report):
    """A row that fails (or does not reproduce the paper) carries the note its case file
    stores; a row decided by statistics (k sigma in its tolerance, a bound |e| + k sigma, a
    timing's spread) states its uncertainty; every note names a row that exists."""
    _, s = report
    names = {r["name"] for r in s["rows"]}
    for r in s["rows"]:
        if r["verdict"] in ("fail", "not reproduced"):
            assert r.get("note"), r
        parts, inputs = r["tolerance_parts"], r["inputs"]
        statistical = ("sigmas" in parts or "spread_sigmas" in parts
                       or "bound_sigmas" in inputs)
        if r["rule"] != "info" and statistical:
            assert r["uncertainty"] is not None, r
        if inputs.get("quick_undecided"):
            assert r["rule"] == "info" and "not decided" in r["comparison"], r
    # a note may name a full-mode row (one of the stored full report's or its pieces')
    docs_data = Path(__file__).resolve().parents[2] / "docs" / "_data"      # the checkout's
    for summary in [docs_data / "report" / "summary.json",
                    *docs_data.glob("pieces/full-*/*/summary.json")]:
        if summary.exists():
            names |= {r["name"] for r in json.loads(summary.read_text())["rows"]}
    for path in (Path(validation.__file__).parent / "cases").glob("*.toml"):
        for name in tomllib.loads(path.read_text()).get("notes", {}):
            assert name in names, (path.name, name)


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


def test_a_lost_worker_is_retried_then_reported(tmp_path):
    """A run whose worker process dies is submitted again, then stored as failed: it is
    never dropped."""
    specs = [{"kind": "exit", "code": 3},
             {"kind": "kinetic_steady", "r": 0.7, "tau": 10.0, "kernel": "hard-rods"}]
    messages = []
    res = run_all(specs, tmp_path, log=messages.append)
    assert len(res) == 2
    lost = next(rec for rec in res.values() if rec["spec"]["kind"] == "exit")
    assert not lost["ok"] and "worker lost" in lost["error"]
    assert any("running it again" in m for m in messages)


def test_performance_verdicts_are_ratios_to_the_baseline(tmp_path):
    """The same code on a machine twice as slow (baseline and code both halved) keeps its
    verdicts; a code slower than its targets, on the same machine, fails."""
    from validation.checks import Performance
    from validation.runner import spec_key

    case = tomllib.loads((Path(validation.__file__).parent / "cases" / "performance.toml")
                         .read_text())

    def result(speed, ring200_ns=62.0, ring20000_ns=106.0, dsmc_1d=9e7):
        return {
            "machine": {"cpu": "Test CPU (model 1)"},
            "baseline": {"stream_updates_per_s": 3.6e9 * speed,
                         "chain_steps_per_s": 5.6e8 * speed},
            "kinetic_collision": [{"nv": 256, "pair_updates_per_s": 6e8 * speed}],
            "kinetic_steady": {"newton_wall_s": 0.01 / speed, "timestep_wall_s": 0.8 / speed,
                               "speedup": 80.0, "max_rel_difference": 1e-9},
            "kinetic_modes": {"nv": 256, "n_k": 64, "wall_s": 3.0 / speed},
            "ring": [{"N": n, "case": "event engine", "ns_per_collision": ns / speed,
                      "collisions_per_s": 1e9 * speed / ns}
                     for n, ns in ((200, ring200_ns), (2000, 80.0), (20000, ring20000_ns))],
            "dsmc": [{"mode": "1d", "N": 2000, "particle_steps_per_s": dsmc_1d * speed},
                     {"mode": "homogeneous", "N": 2000, "particle_steps_per_s": 1.4e8 * speed}]}

    group = Performance(case, "quick")
    key = spec_key(group.spec())
    verdicts = {}
    for label, res in (("fast", result(1.0)), ("slow machine", result(0.5)),
                       ("slow code", result(1.0, ring200_ns=200.0, ring20000_ns=600.0,
                                            dsmc_1d=2.5e7))):
        rows, _ = group.rows({key: {"ok": True, "result": res}}, tmp_path)
        verdicts[label] = {r["name"]: r["verdict"] for r in rows if r["rule"] != "info"}
        assert all("Test CPU (model 1)" in r["comparison"] for r in rows
                   if "one core" in r["comparison"])
    assert set(verdicts["fast"].values()) == {"pass"}
    assert verdicts["slow machine"] == verdicts["fast"]
    slow = verdicts["slow code"]
    # each misses its target by more than the margin of 2 run-to-run spreads (performance.toml):
    # 200 ns: 5e6/s = 0.0089 per chain step < 0.018 (1 - 2 x 0.15); 600/200 = 3.0 >
    # 1.1 ln(2e4)/ln(200) (1 + 2 x 0.081); 2.5e7 / 3.6e9 = 0.0069 < 0.014 (1 - 2 x 0.155)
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
