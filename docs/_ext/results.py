"""The validation and benchmark pages, rendered from a stored report.

``python docs/_ext/results.py store REPORT_DIR`` copies a report's ``summary.json`` and its
figures into ``docs/_data/report/``, records the commit that built it (from the summary, not
the checkout ``store`` runs in) and writes its runtimes to ``validation/runtimes.json`` (what
``python -m validation --help`` quotes);
``python docs/_ext/results.py piece REPORT_DIR`` keeps a piece of a report (built with
``python -m validation --only``) in ``docs/_data/pieces/MODE-FINGERPRINT/``, so that pieces
built on different days or machines can be merged (``python -m validation merge``) and stored;
the validation page says which groups of the full report are stored for which code;
``docs/conf.py`` calls :func:`write` before each build, which renders ``validation.md`` (every
group's rows and figures) and ``benchmarks.md`` (the performance group's rows) from that copy.
No number on either page is typed by hand: a rerun of the report and ``store`` regenerate
both."""

from __future__ import annotations

import datetime
import html
import json
import re
import shutil
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parent.parent / "_data" / "report"
PIECES = Path(__file__).resolve().parent.parent / "_data" / "pieces"
RUNTIMES = Path(__file__).resolve().parents[2] / "validation" / "runtimes.json"


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return str(x)
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def _cell(x) -> str:
    """A markdown table cell: pipes escaped, no line breaks."""
    return _fmt(x).replace("|", "\\|").replace("\n", " ")


def figures_of(report: Path) -> dict[str, list[str]]:
    """The figures of each group: from the summary when it lists them, else from the
    report's index.html (its sections follow the groups, in order)."""
    summary = json.loads((report / "summary.json").read_text())
    if "figures" in summary:
        return summary["figures"]
    page = (report / "index.html").read_text()
    sections = re.split(r"<h2>", page)[1:]
    out = {}
    for group, text in zip(summary["groups"], sections, strict=False):
        out[group] = re.findall(r"<img src='figures/([^']+)'", text)
    return out


def store(report: str | Path, dest: Path = DATA, runtimes: Path = RUNTIMES) -> Path:
    """Copy a built report (its summary, figures and provenance) to ``dest``."""
    report = Path(report)
    summary = json.loads((report / "summary.json").read_text())
    summary["figures"] = figures_of(report)
    if dest.exists():
        shutil.rmtree(dest)
    (dest / "figures").mkdir(parents=True)
    for files in summary["figures"].values():
        for f in files:
            shutil.copy2(report / "figures" / f, dest / "figures" / f)
    summary["provenance"] = {"commit": commit_text(summary.get("commit")),
                             "stored": datetime.date.today().isoformat()}
    (dest / "summary.json").write_text(json.dumps(summary, indent=1))
    record_runtimes(summary, runtimes)
    return dest


def store_piece(report: str | Path, dest: Path = PIECES) -> Path:
    """Keep a piece of a report (its summary and figures) in ``dest/MODE-FINGERPRINT/GROUPS``,
    where the pieces of one code and mode gather for a later merge. A stored piece with one
    of its groups, of the same code and mode, is replaced (merge refuses a group twice)."""
    report = Path(report)
    summary = json.loads((report / "summary.json").read_text())
    summary["figures"] = figures_of(report)
    home = dest / f"{summary['mode']}-{summary['report_fingerprint']}"
    for old in (home.glob("*/summary.json") if home.is_dir() else []):
        if set(json.loads(old.read_text())["groups"]) & set(summary["groups"]):
            shutil.rmtree(old.parent)
    target = home / "+".join(summary["groups"])
    (target / "figures").mkdir(parents=True)
    for files in summary["figures"].values():
        for f in files:
            shutil.copy2(report / "figures" / f, target / "figures" / f)
    (target / "summary.json").write_text(json.dumps(summary, indent=1))
    return target


def stored_pieces(dest: Path = PIECES, mode: str = "full") -> dict[str, dict]:
    """Per report fingerprint, the stored pieces of ``mode``: {"groups": [...], "runs",
    "runtime_s", "commits": [...], "dirs": [...]}."""
    out: dict[str, dict] = {}
    for path in sorted(dest.glob(f"{mode}-*/*/summary.json")) if dest.is_dir() else []:
        s = json.loads(path.read_text())
        e = out.setdefault(s["report_fingerprint"], {"groups": [], "runs": 0, "runtime_s": 0.0,
                                                      "run_s": 0.0, "counts": {},
                                                      "commits": [], "dirs": []})
        e["groups"] += s["groups"]
        e["runs"] += s["runs"]
        e["runtime_s"] += s["runtime_s"]
        e["run_s"] += sum(c["run_s"] for c in s.get("group_costs", {}).values())
        for verdict, n in s.get("counts", {}).items():
            e["counts"][verdict] = e["counts"].get(verdict, 0) + n
        e["dirs"].append(str(path.parent))
        c = commit_text(s.get("commit"))
        if c not in e["commits"]:
            e["commits"].append(c)
    return out


def pieces_status(summary: dict, dest: Path = PIECES) -> list[str]:
    """The validation page's line on the full report's stored pieces, when the page shows a
    quick report: which groups are stored, for which code, and which are missing."""
    if summary["mode"] == "full":
        return []
    stored = stored_pieces(dest)
    if not stored:
        return ["- **Full report**: not built for this code (no stored piece).", ""]
    lines = []
    if summary.get("report_fingerprint") not in stored:
        lines.append("- **Full report of this code**: not built (no stored piece).")
    for fp, e in stored.items():
        missing = [g for g in summary["groups"] if g not in e["groups"]]
        same = fp == summary.get("report_fingerprint")
        if not same and not missing:
            # an earlier code's complete full report (the page showed it until this report)
            counts = ", ".join(f"{k} {v}" for k, v in e["counts"].items() if v)
            lines.append(
                f"- **Full report of earlier code**, report fingerprint `{fp}` (commit "
                f"{', '.join(e['commits'])}): all {len(e['groups'])} groups stored in "
                f"`docs/_data/pieces/` ({e['runs']} runs, {e['run_s'] / 3600:.1f} worker "
                f"hours; {counts}). Its rows are of that code, not of this report's; "
                "Studies, The report's history, says what changed since.")
            continue
        lines.append(
            f"- **Full report in pieces**, report fingerprint `{fp}` ("
            + ("the code of this report" if same else "other code than this report's")
            + f"; commit {', '.join(e['commits'])}): {len(e['groups'])} of "
            f"{len(summary['groups'])} groups stored ({e['runs']} runs, "
            f"{e['runtime_s'] / 60:.0f} min): {', '.join(e['groups'])}; "
            + (f"not yet built: {', '.join(missing)}." if missing else
               "every group built: merge and store them."))
    return lines + [""]


def commit_text(commit: dict | None) -> str:
    """The commit a summary names (``validation.pieces.source_commit``)."""
    if not commit:
        return "unknown"
    return commit["id"] + (" (with uncommitted changes)" if commit.get("dirty") else "")


def record_runtimes(summary: dict, path: Path = RUNTIMES) -> None:
    """Write the report's measured runtime (per mode) into ``path``. The worker seconds are
    every run's own (stored with the run); a report that read runs back from an earlier build
    (a piece resumed on another day, say) records how many, since its wall time covers only
    the runs made in it."""
    reused = summary.get("runs_reused", 0)
    if reused:
        print(f"results: {reused} of the report's {summary['runs']} runs were read back from "
              f"an earlier build: the wall time in {path} covers the other runs, the worker "
              "seconds all of them", file=sys.stderr)
    data = json.loads(path.read_text()) if path.exists() else {}
    costs = summary.get("group_costs", {})
    data[summary["mode"]] = {
        "runs": summary["runs"], "runtime_s": round(summary["runtime_s"], 1),
        "run_s": round(sum(c["run_s"] for c in costs.values()), 1),
        "cores": summary["machine"].get("cpus"), "cpu": summary["machine"].get("cpu"),
        "commit": commit_text(summary.get("commit")),
        "pieces": len(summary.get("pieces", [None])), "runs_reused": reused,
        "groups": {g: round(c["run_s"], 1) for g, c in costs.items()}}
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")


def _header(summary: dict) -> list[str]:
    m, p = summary["machine"], summary.get("provenance", {})
    counts = ", ".join(f"{_verdict(k)} {v}" for k, v in summary["counts"].items() if v)
    reused = summary.get("runs_reused", 0)
    return [f"- **Mode**: {summary['mode']} (`python -m validation"
            f"{' --quick' if summary['mode'] == 'quick' else ''}`), {summary['runs']} runs, "
            f"{summary['runtime_s']:.0f} s" + (f" ({reused} runs read back from an earlier "
                                                "build)" if reused else "") + ".",
            f"- **Code**: commit `{p.get('commit', 'unknown')}`, code fingerprint "
            f"`{summary['code']}` (the runs' cache key: the code that made them), report "
            f"fingerprint `{summary.get('report_fingerprint', 'unknown')}` (that code and the "
            "code and cases that turn runs into rows).",
            f"- **Machine**: {m.get('cpu')}, {m.get('cpus')} cores, Python {m.get('python')}, "
            f"numpy {m.get('numpy')}, numba {m.get('numba')}.",
            f"- **Verdicts**: {counts}.", *_pieces(summary), ""]


def _pieces(summary: dict) -> list[str]:
    pieces = summary.get("pieces", [])
    if len(pieces) < 2:
        return []
    head = (f"- **Built in {len(pieces)} pieces** (merged by `python -m validation merge`, "
            "which refuses pieces of different code)")
    commits = {commit_text(pc.get("commit")) for pc in pieces}
    machines = {(pc.get("machine", {}).get("cpus"), pc.get("machine", {}).get("cpu"))
                for pc in pieces}
    if len(commits) == 1 and len(machines) == 1:
        # one line, so that the verdicts and the known failures stay on the first screen
        (cpus, cpu), = machines
        built = sorted(str(pc.get("built") or "unknown")[:10] for pc in pieces)
        when = built[0] if built[0] == built[-1] else f"{built[0]} to {built[-1]}"
        return [head + f": one per group of {', '.join(g for pc in pieces for g in pc['groups'])}"
                f"; commit {commits.pop()}, {cpus} cores of {cpu}, built {when} (each "
                "group's runs and times: Studies, The report's history)."]
    out = [head + ":"]
    for pc in pieces:
        m = pc.get("machine", {})
        out.append(f"  - {', '.join(pc['groups'])}: {pc['runs']} runs, "
                   f"{pc['runtime_s']:.0f} s on {m.get('cpus')} cores of {m.get('cpu')}, "
                   f"built {pc.get('built') or 'unknown'}, commit "
                   f"{commit_text(pc.get('commit'))}")
    return out


BAD = ("fail", "not reproduced", "error")


def _verdict(v: str) -> str:
    """A verdict as a coloured badge (docs/_static/report.css); fails also in capitals, with
    a mark, so that they stand out without colour."""
    text = f"✗ {v.upper()}" if v in BAD else v
    return f'<span class="verdict verdict-{v.replace(" ", "-")}">{html.escape(text)}</span>'


def known_failures(summary: dict) -> list[str]:
    """The box at the top of the page: every row that fails or does not reproduce the paper,
    with its note (the case file's) and a link to its group."""
    bad = [r for r in summary["rows"] if r["verdict"] in BAD]
    if not bad:
        return ["```{admonition} Known failures", ":class: tip", "",
                "No row fails and every published value is reproduced.", "```", ""]
    out = ["```{admonition} Known failures", ":class: warning", "",
           f"{len(bad)} rows fail or do not reproduce the paper. What is known about each:", ""]
    for r in bad:
        note = r.get("note") or "no note stored (a failure that is not yet explained)"
        out.append(f"- {_verdict(r['verdict'])} **{r['name']}** "
                   f"({{ref}}`{r['group']} <{_label(r['group'])}>`): {note}")
    return out + ["```", ""]


def _label(group: str) -> str:
    return "report-" + group.replace("_", "-")


def _figure(group: str, title: str, name: str, prefix: str = "") -> list[str]:
    stem = name.rsplit(".", 1)[0].replace("_", " ")
    return [f"```{{figure}} {prefix}_data/report/figures/{name}", f":alt: {stem}", "",
            f"{title}: {stem} (`{name}`).", "```", ""]


def _table(rows: list[dict]) -> list[str]:
    out = ["| check | measured | uncertainty | reference | rule | tolerance | verdict |",
           "|---|---:|---:|---:|---|---:|---|"]
    notes = []
    for r in rows:
        name = _cell(r["name"])
        if r.get("note"):
            notes.append((r["name"], r["verdict"], r["note"]))
            name += f" [{len(notes)}]"
        out.append(f"| {name} | {_cell(r['measured'])} | "
                   f"{_cell(r['uncertainty'])} | {_cell(r['reference'])} | "
                   f"{_cell(r.get('rule'))} | {_cell(r['tolerance'])} | "
                   f"{_verdict(r['verdict'])} |")
    out.append("")
    for i, (name, verdict, note) in enumerate(notes, start=1):
        out += [f"[{i}] *{name}* ({verdict}): {note}", ""]
    return out


def validation_page(summary: dict, figures: dict[str, list[str]]) -> str:
    lines = ["# Validation", "",
             "The last stored run of the validation report, rendered from its `summary.json` "
             "by `docs/_ext/results.py` (nothing here is typed by hand). Each row states its "
             "rule and tolerance, fixed in `validation/cases/` before the run; the verdict is "
             "recomputed from the row by the test suite. How to run the report, and what "
             "each group checks: [the validation report](guide/validation.md).", ""]
    lines += _header(summary)
    lines += pieces_status(summary)
    lines += known_failures(summary)
    lines += ["**Reading a row.** `within`: \\|measured - reference\\| <= tolerance; `above`: "
              "measured - reference >= tolerance; `below`: reference - measured >= tolerance "
              "(a timing's tolerance is minus its noise margin, so it fails only when it "
              "misses its target by more than the margin); `info`: no verdict. A bound row's "
              "measured value is \\|e\\| + k sigma, its uncertainty sigma. On a group's "
              "page, a row marked [n] has a note below its table.", ""]
    by_group = _by_group(summary)
    titles = summary.get("titles", {})
    costs = summary.get("group_costs", {})
    lines += ["## The groups", "",
              "Each group's rows and figures are on a page of their own.", "",
              "| group | what it checks | rows | verdicts | worker seconds |",
              "|---|---|---:|---|---:|"]
    for group in summary["groups"]:
        rows = by_group.get(group, [])
        counts = {}
        for r in rows:
            counts[r["verdict"]] = counts.get(r["verdict"], 0) + 1
        verdicts = ", ".join(f"{_verdict(v)} {n}" for v, n in sorted(counts.items()))
        cost = costs.get(group, {}).get("run_s")
        lines.append(f"| [`{group}`](report/{group}.md) | {_cell(titles.get(group, ''))} | "
                     f"{len(rows)} | {verdicts} | {'' if cost is None else f'{cost:.0f}'} |")
    lines += ["", "```{toctree}", ":hidden:", "",
              *(f"report/{g}" for g in summary["groups"]), "```", ""]
    return "\n".join(lines) + "\n"


def _by_group(summary: dict) -> dict[str, list[dict]]:
    by_group: dict[str, list[dict]] = {}
    for r in summary["rows"]:
        by_group.setdefault(r["group"], []).append(r)
    return by_group


def group_page(summary: dict, group: str, figures: dict[str, list[str]]) -> str:
    """One group's page: its rows (with their notes) and its figures."""
    titles = summary.get("titles", {})
    rows = _by_group(summary).get(group, [])
    lines = [f"({_label(group)})=", f"# `{group}`", ""]
    if titles.get(group):
        lines += [f"*{titles[group]}*", ""]
    p = summary.get("provenance", {})
    lines += [f"From the stored {summary['mode']} report of commit `{p.get('commit', 'unknown')}` "
              "([Validation](../validation.md) has its provenance and the rules).", ""]
    cost = summary.get("group_costs", {}).get(group)
    if cost:
        lines += [f"{cost['runs']} runs, {cost['run_s']:.0f} worker seconds (the longest run "
                  f"{cost['longest_run_s']:.0f} s).", ""]
    lines += _table(rows)
    for f in figures.get(group, []):
        lines += _figure(group, titles.get(group, group), f, prefix="../")
    return "\n".join(lines) + "\n"


def benchmarks_page(summary: dict) -> str:
    rows = [r for r in summary["rows"] if r["group"] == "performance"]
    lines = ["# Benchmarks", "",
             "The performance group of the last stored report, rendered from its "
             "`summary.json` (ratios measured in the same run, medians; targets from "
             "`validation/cases/performance.toml`). The comparisons behind each row are in "
             "its comparison column; the studies that set the defaults are under "
             "[studies](studies/index.md).", ""]
    lines += _header(summary)
    lines += ["| benchmark | measured | target | rule | verdict | comparison |",
              "|---|---:|---:|---|---|---|"]
    for r in rows:
        lines.append(f"| {_cell(r['name'])} | {_cell(r['measured'])} | "
                     f"{_cell(r['reference'])} | {_cell(r.get('rule'))} | "
                     f"{_verdict(r['verdict'])} | {_cell(r['comparison'])}"
                     + (f" **Note:** {_cell(r['note'])}" if r.get("note") else "") + " |")
    return "\n".join(lines) + "\n"


def write(docs: Path, data: Path = DATA) -> None:
    """Render validation.md, benchmarks.md and report/<group>.md into ``docs`` from the
    stored report (group pages of groups the report no longer has are removed)."""
    summary = json.loads((data / "summary.json").read_text())
    figures = summary.get("figures", {})
    pages = {"validation.md": validation_page(summary, figures),
             "benchmarks.md": benchmarks_page(summary)}
    pages.update({f"report/{g}.md": group_page(summary, g, figures)
                  for g in summary["groups"]})
    (Path(docs) / "report").mkdir(exist_ok=True)
    for stale in (Path(docs) / "report").glob("*.md"):
        if f"report/{stale.name}" not in pages:
            stale.unlink()
    for name, text in pages.items():
        path = Path(docs) / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] not in ("store", "piece"):
        sys.exit("usage: python docs/_ext/results.py store|piece REPORT_DIR")
    print((store if sys.argv[1] == "store" else store_piece)(sys.argv[2]))
