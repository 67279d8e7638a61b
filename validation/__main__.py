"""Build the validation report.

    python -m validation [--quick] [--out DIR] [--scheduler ADDRESS]

Runs the cases of validation/cases/*.toml on Dask (a local cluster of 2 workers by default, or
the scheduler at ADDRESS), reusing stored runs in DIR/runs/, and writes DIR/summary.json (a row
per check: name, quantity, reference, measured value and uncertainty, tolerance fixed in the case
files, verdict computed from the data) and DIR/index.html with the figures. ``--quick`` uses the
short run lengths (about a minute on 2 cores); the full mode needs about 3 core-hours
(estimated from the per-run costs, see the README).
"""

from __future__ import annotations

import argparse
import html
import json
import sys
import time
import tomllib
from pathlib import Path

from .checks import GROUPS
from .machine import machine_info
from .runner import code_fingerprint, run_all, stderr_log

CASES = Path(__file__).parent / "cases"
CASE_OF = {"paper_d2": "paper", "paper_pv": "paper", "paper_boxes": "paper",
           "paper_energy_balance": "paper", "paper_thermo_limit": "paper",
           "paper_dsmc_2d": "paper", "kinetic_vs_dsmc": "kinetic_dsmc",
           "kinetic_vs_spatial_dsmc": "spatial", "md_vs_kinetic": "spatial",
           "kinetic_cooling": "cooling",
           "performance": None}


def build(out: Path, quick: bool, scheduler: str | None = None, log=stderr_log,
          only: list[str] | None = None) -> dict:
    mode = "quick" if quick else "full"
    t0 = time.perf_counter()
    cases = {p.stem: tomllib.loads(p.read_text()) for p in sorted(CASES.glob("*.toml"))}
    groups = [g(cases.get(CASE_OF[g.name], {}) if CASE_OF[g.name] else {}, mode)
              for g in GROUPS if only is None or g.name in only]
    specs = [s for g in groups for s in g.specs()]
    results = run_all(specs, out, scheduler, log=log)
    figdir = out / "figures"
    figdir.mkdir(parents=True, exist_ok=True)
    rows, sections = [], []
    for g in groups:
        try:
            r, figs = g.rows(results, figdir)
        except Exception as exc:  # noqa: BLE001 - a broken check is a row, not a crash
            r, figs = [{"group": g.name, "name": g.title, "quantity": "", "reference": None,
                        "reference_source": "", "measured": None, "uncertainty": None,
                        "tolerance": None, "verdict": "error",
                        "comparison": f"check failed: {type(exc).__name__}: {exc}"}], []
        rows += r
        sections.append((g, r, figs))
    failed_runs = [rec.get("error") for rec in results.values() if not rec.get("ok")]
    summary = {"mode": mode, "machine": machine_info(), "code": code_fingerprint(),
               "groups": [g.name for g in groups],
               "runtime_s": time.perf_counter() - t0, "runs": len(results),
               "failed_runs": failed_runs, "rows": rows,
               "counts": {v: sum(r["verdict"] == v for r in rows)
                          for v in ("pass", "fail", "error", "info")}}
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    (out / "index.html").write_text(_html(summary, sections))
    return summary


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.4g}"
    return html.escape(str(x))


def _html(summary: dict, sections) -> str:
    parts = ["<!doctype html><meta charset='utf-8'><title>granular-fpb validation</title>",
             "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
             "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;"
             "padding:3px 6px}.pass{background:#dfd}.fail{background:#fdd}"
             ".error{background:#fd9}.info{background:#eef}</style>",
             f"<h1>granular-fpb validation ({summary['mode']})</h1>",
             f"<p>{summary['counts']} &mdash; {summary['runs']} runs, "
             f"{summary['runtime_s']:.0f} s</p>",
             f"<p>{html.escape(json.dumps(summary['machine']))}; code {summary['code']}</p>"]
    head = ("<tr><th>check</th><th>quantity</th><th>reference</th><th>source</th>"
            "<th>measured</th><th>uncertainty</th><th>tolerance</th><th>verdict</th>"
            "<th>comparison</th></tr>")
    for g, rows, figs in sections:
        parts.append(f"<h2>{html.escape(g.title)}</h2><table>{head}")
        for r in rows:
            parts.append(f"<tr class='{r['verdict']}'><td>{_fmt(r['name'])}</td>"
                         f"<td>{_fmt(r['quantity'])}</td><td>{_fmt(r['reference'])}</td>"
                         f"<td>{_fmt(r['reference_source'])}</td><td>{_fmt(r['measured'])}"
                         f"</td><td>{_fmt(r['uncertainty'])}</td><td>{_fmt(r['tolerance'])}"
                         f"</td><td>{r['verdict']}</td><td>{_fmt(r['comparison'])}</td></tr>")
        parts.append("</table>")
        for f in figs:
            parts.append(f"<img src='figures/{html.escape(f)}' style='max-width:520px'>")
    return "\n".join(parts)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m validation", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short runs (minutes)")
    ap.add_argument("--out", default="validation/out", help="output directory")
    ap.add_argument("--scheduler", default=None, help="address of a Dask scheduler")
    ap.add_argument("--only", default=None,
                    help="comma-separated check groups (default: all): " +
                    ", ".join(g.name for g in GROUPS))
    a = ap.parse_args(argv)
    only = None
    if a.only:
        only = [x.strip() for x in a.only.split(",") if x.strip()]
        unknown = sorted(set(only) - {g.name for g in GROUPS})
        if unknown:
            print(f"validation: error: unknown group(s) {', '.join(unknown)}; valid: "
                  + ", ".join(g.name for g in GROUPS), file=sys.stderr)
            return 2
    out = Path(a.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"validation: error: cannot create {out}: {exc.strerror}", file=sys.stderr)
        return 2
    s = build(out, a.quick, a.scheduler, only=only)
    print(f"validation: {s['counts']} in {s['runtime_s']:.0f} s; wrote {out / 'index.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
