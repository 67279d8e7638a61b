"""The validation and benchmark pages, rendered from a stored report.

``python docs/_ext/results.py store REPORT_DIR`` copies a report's ``summary.json`` and its
figures into ``docs/_data/report/`` and records the commit it was built from;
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
import subprocess
import sys
from pathlib import Path

DATA = Path(__file__).resolve().parent.parent / "_data" / "report"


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


def store(report: str | Path, dest: Path = DATA) -> Path:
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
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True, cwd=dest).stdout.strip()
    summary["provenance"] = {"commit": commit or "unknown",
                             "stored": datetime.date.today().isoformat()}
    (dest / "summary.json").write_text(json.dumps(summary, indent=1))
    return dest


def _header(summary: dict) -> list[str]:
    m, p = summary["machine"], summary.get("provenance", {})
    counts = ", ".join(f"{v} {k}" for k, v in summary["counts"].items())
    return [f"- **Mode**: {summary['mode']} (`python -m validation"
            f"{' --quick' if summary['mode'] == 'quick' else ''}`), {summary['runs']} runs, "
            f"{summary['runtime_s']:.0f} s.",
            f"- **Code**: commit `{p.get('commit', 'unknown')}`, report fingerprint "
            f"`{summary['code']}` (the runs' cache key: the code that made them).",
            f"- **Machine**: {m.get('cpu')}, {m.get('cpus')} cores, Python {m.get('python')}, "
            f"numpy {m.get('numpy')}, numba {m.get('numba')}.",
            f"- **Verdicts**: {counts}.", ""]


def _table(rows: list[dict]) -> list[str]:
    out = ["| check | measured | uncertainty | reference | rule | tolerance | verdict |",
           "|---|---:|---:|---:|---|---:|---|"]
    for r in rows:
        out.append(f"| {_cell(r['name'])} | {_cell(r['measured'])} | "
                   f"{_cell(r['uncertainty'])} | {_cell(r['reference'])} | "
                   f"{_cell(r.get('rule'))} | {_cell(r['tolerance'])} | "
                   f"**{_cell(r['verdict'])}** |")
    return out + [""]


def validation_page(summary: dict, figures: dict[str, list[str]]) -> str:
    lines = ["# Validation", "",
             "The last stored run of the validation report, rendered from its `summary.json` "
             "by `docs/_ext/results.py` (nothing here is typed by hand). Each row states its "
             "rule and tolerance, fixed in `validation/cases/` before the run; the verdict is "
             "recomputed from the row by the test suite. How to run the report, and what "
             "each group checks: [the validation report](guide/validation.md).", ""]
    lines += _header(summary)
    by_group: dict[str, list[dict]] = {}
    for r in summary["rows"]:
        by_group.setdefault(r["group"], []).append(r)
    for group in summary["groups"]:
        rows = by_group.get(group, [])
        lines += [f"## `{group}`", ""]
        lines += _table(rows)
        for f in figures.get(group, []):
            lines += [f"![{html.escape(f)}](_data/report/figures/{f})", ""]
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
                     f"**{_cell(r['verdict'])}** | {_cell(r['comparison'])} |")
    return "\n".join(lines) + "\n"


def write(docs: Path, data: Path = DATA) -> None:
    """Render validation.md and benchmarks.md into ``docs`` from the stored report."""
    summary = json.loads((data / "summary.json").read_text())
    figures = summary.get("figures", {})
    for name, text in (("validation.md", validation_page(summary, figures)),
                       ("benchmarks.md", benchmarks_page(summary))):
        path = Path(docs) / name
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


if __name__ == "__main__":
    if len(sys.argv) != 3 or sys.argv[1] != "store":
        sys.exit("usage: python docs/_ext/results.py store REPORT_DIR")
    print(store(sys.argv[2]))
