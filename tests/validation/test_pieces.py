"""A report in pieces: merged in the report's group order with the counts recomputed, refused
(one line, exit status 2) when the pieces were built by different code or in different modes,
or hold the same group twice; the provenance names the commit that built it."""

import json
import subprocess
import sys
from pathlib import Path

from validation.__main__ import main, runtime_text
from validation.checks import GROUPS
from validation.pieces import report_fingerprint, source_commit

ORDER = [g.name for g in GROUPS]


def docs_results():
    """docs/_ext/results.py as a module (skipped where the tree has no docs/_ext)."""
    import importlib.util

    import pytest

    path = Path(__file__).resolve().parents[2] / "docs" / "_ext" / "results.py"
    if not path.exists():
        pytest.skip("docs/_ext is not in this tree")
    spec = importlib.util.spec_from_file_location("results_under_test", path)
    results = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(results)
    return results


def piece(path: Path, groups: list[str], verdicts: list[str], code="abc",
          fingerprint="abc-1", mode="quick", figure=True) -> Path:
    (path / "figures").mkdir(parents=True)
    (path / "runs").mkdir()
    rows = [{"group": g, "name": f"{g} row {i}", "verdict": v, "quantity": "q",
             "reference": 1.0, "reference_source": "", "measured": 1.0, "uncertainty": 0.1,
             "rule": "within", "tolerance": 0.2, "comparison": ""}
            for g in groups for i, v in enumerate(verdicts)]
    figs = {g: [f"{g}.png"] if figure else [] for g in groups}
    for g in groups:
        if figure:
            (path / "figures" / f"{g}.png").write_bytes(b"png")
        (path / "runs" / f"{g}-run.json").write_text('{"ok": true}')
    summary = {"mode": mode, "code": code, "report_fingerprint": fingerprint,
               "machine": {"cpu": "Test CPU", "cpus": 2}, "groups": groups,
               "runtime_s": 10.0, "runs": len(groups), "failed_runs": [], "rows": rows,
               "counts": {v: len(groups) * verdicts.count(v) for v in set(verdicts)},
               "figures": figs, "built": "2026-12-22T00:00:00+00:00",
               "commit": {"id": "1234567", "dirty": False},
               "group_costs": {g: {"runs": 1, "run_s": 5.0, "longest_run_s": 5.0}
                               for g in groups}}
    (path / "summary.json").write_text(json.dumps(summary))
    return path


def test_pieces_merge_in_the_report_order(tmp_path):
    a = piece(tmp_path / "a", ["walls", "paper_d2"], ["pass", "info"])
    b = piece(tmp_path / "b", ["kinetic_cooling"], ["fail"])
    assert main(["merge", str(a), str(b), "--out", str(tmp_path / "m")]) == 0
    s = json.loads((tmp_path / "m" / "summary.json").read_text())
    assert s["groups"] == sorted(["walls", "paper_d2", "kinetic_cooling"], key=ORDER.index)
    assert [r["group"] for r in s["rows"]] == [g for g in s["groups"] for _ in range(
        1 if g == "kinetic_cooling" else 2)]
    assert s["counts"]["pass"] == 2 and s["counts"]["info"] == 2 and s["counts"]["fail"] == 1
    assert s["runs"] == 3 and s["runtime_s"] == 20.0 and len(s["pieces"]) == 2
    assert set(s["group_costs"]) == set(s["groups"])
    for g in s["groups"]:
        assert (tmp_path / "m" / "figures" / f"{g}.png").exists()
        assert (tmp_path / "m" / "runs" / f"{g}-run.json").exists()
    assert "<h2>" in (tmp_path / "m" / "index.html").read_text()


def test_pieces_of_different_code_or_modes_are_refused(tmp_path, capsys):
    a = piece(tmp_path / "a", ["walls"], ["pass"])
    for i, (kw, what) in enumerate(((dict(code="other"), "code"),
                                   (dict(fingerprint="abc-2"), "report_fingerprint"),
                                   (dict(mode="full"), "mode"))):
        b = piece(tmp_path / f"b{i}", ["paper_d2"], ["pass"], **kw)
        out = tmp_path / f"m{i}"
        assert main(["merge", str(a), str(b), "--out", str(out)]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and what in err, err
        assert not (out / "summary.json").exists()
    twice = piece(tmp_path / "c", ["walls"], ["fail"])
    assert main(["merge", str(a), str(twice), "--out", str(tmp_path / "m")]) == 2
    assert "group walls is in both" in capsys.readouterr().err
    assert main(["merge", str(a), str(tmp_path / "nothing"), "--out",
                 str(tmp_path / "m")]) == 2
    assert "no summary.json" in capsys.readouterr().err


def test_the_report_names_the_commit_and_fingerprints_that_built_it(tmp_path):
    fp = report_fingerprint()
    code, rows = fp.split("-")
    assert len(code) == 16 and len(rows) == 8
    # a directory that is not the top of a git checkout has no commit
    assert source_commit(tmp_path) is None
    repo = tmp_path / "repo"
    (repo / "validation").mkdir(parents=True)
    (repo / "validation" / "x.py").write_text("x = 1\n")
    git = ["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@t"]
    subprocess.run([*git, "init", "-q"], check=True)
    subprocess.run([*git, "add", "."], check=True)
    subprocess.run([*git, "commit", "-qm", "x"], check=True)
    c = source_commit(repo)
    assert c is not None and len(c["id"]) >= 7 and c["dirty"] is False
    (repo / "validation" / "x.py").write_text("x = 2\n")
    assert source_commit(repo)["dirty"] is True


def test_help_quotes_the_measured_runtimes(tmp_path):
    data = {"quick": {"runs": 220, "runtime_s": 350.0, "run_s": 700.0, "cores": 2,
                      "cpu": "Test CPU", "commit": "1234567", "pieces": 1}}
    (tmp_path / "runtimes.json").write_text(json.dumps(data))
    text = runtime_text(tmp_path / "runtimes.json")
    assert "quick: 220 runs, 6 min on 2 cores (Test CPU), commit 1234567" in text
    assert "full: not measured yet" in text
    out = subprocess.run([sys.executable, "-m", "validation", "--help"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0 and "Measured runtimes" in out.stdout


def test_store_records_the_commit_that_built_the_report(tmp_path):
    """``docs/_ext/results.py store`` takes the commit from the summary (the checkout it runs
    in may be another), and writes the runtimes --help quotes, with the runs read back."""
    results = docs_results()
    rep = piece(tmp_path / "rep", ["walls"], ["pass"])
    runtimes = tmp_path / "runtimes.json"
    results.store(rep, tmp_path / "data", runtimes)
    stored = json.loads((tmp_path / "data" / "summary.json").read_text())
    assert stored["provenance"]["commit"] == "1234567"
    data = json.loads(runtimes.read_text())
    assert data["quick"]["commit"] == "1234567" and data["quick"]["runs"] == 1
    assert "quick: 1 runs" in runtime_text(runtimes)
    s = json.loads((rep / "summary.json").read_text())
    s.update(runs_reused=1, commit={"id": "7654321", "dirty": True})
    (rep / "summary.json").write_text(json.dumps(s))
    results.store(rep, tmp_path / "data", runtimes)
    assert json.loads((tmp_path / "data" / "summary.json").read_text())["provenance"][
        "commit"] == "7654321 (with uncommitted changes)"
    # runs read back: recorded, with how many (the wall time covers only the others)
    data = json.loads(runtimes.read_text())["quick"]
    assert data["commit"] == "7654321 (with uncommitted changes)" and data["runs_reused"] == 1
    # every run read back (rows rebuilt): no wall time, the worker hours and where the
    # builds' wall times are
    text = runtime_text(runtimes)
    assert "rebuilt from 1 runs read back" in text and " min" not in text.split("quick:")[1]
    s.update(runs=4)
    (rep / "summary.json").write_text(json.dumps(s))
    results.store(rep, tmp_path / "data", runtimes)
    assert "1 runs read back from an earlier build" in runtime_text(runtimes)


def test_pieces_kept_in_the_docs_merge_and_say_what_is_missing(tmp_path):
    """``results.py piece`` keeps pieces per mode and fingerprint; a piece of a group already
    kept replaces the old one; the page lists the stored and the missing groups; the kept
    pieces merge into a report."""
    results = docs_results()
    dest = tmp_path / "pieces"
    a = piece(tmp_path / "a", ["walls", "paper_d2"], ["pass"], mode="full")
    b = piece(tmp_path / "b", ["kinetic_cooling"], ["fail"], mode="full")
    other = piece(tmp_path / "o", ["walls"], ["pass"], mode="full", fingerprint="abc-9")
    for p in (a, b, other):
        results.store_piece(p, dest)
    again = piece(tmp_path / "a2", ["walls"], ["info"], mode="full")
    kept = results.store_piece(again, dest)
    stored = results.stored_pieces(dest)
    assert set(stored) == {"abc-1", "abc-9"}
    assert sorted(stored["abc-1"]["groups"]) == ["kinetic_cooling", "walls"]  # paper_d2 went
    assert (kept / "figures" / "walls.png").exists()
    quick = {"mode": "quick", "report_fingerprint": "abc-1",
             "groups": ["walls", "kinetic_cooling", "paper_d2"]}
    text = "\n".join(results.pieces_status(quick, dest))
    assert "2 of 3 groups stored" in text and "not yet built: paper_d2" in text
    assert "the code of this report" in text and "other code" in text
    assert results.pieces_status({**quick, "mode": "full"}, dest) == []
    assert main(["merge", *stored["abc-1"]["dirs"], "--out", str(tmp_path / "m")]) == 0
    merged = json.loads((tmp_path / "m" / "summary.json").read_text())
    assert merged["counts"]["fail"] == 1 and merged["counts"]["info"] == 1
    assert "not built for this code" in results.pieces_status(quick, tmp_path / "none")[0]
    # an earlier code's complete full report: named as such, with its runs and verdicts, and
    # this code's full report said to be missing
    done = tmp_path / "done"
    for i, g in enumerate(quick["groups"]):
        results.store_piece(piece(tmp_path / f"d{i}", [g], ["pass"], mode="full",
                                  fingerprint="old-2"), done)
    text = "\n".join(results.pieces_status(quick, done))
    assert "Full report of this code**: not built" in text
    assert "Full report of earlier code" in text and "all 3 groups stored" in text
    assert "pass 3" in text and "merge and store" not in text
