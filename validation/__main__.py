"""Build the validation report.

    python -m validation [--quick] [--out DIR] [--scheduler ADDRESS] [--only GROUPS]
    python -m validation merge PIECE_DIR [PIECE_DIR ...] --out DIR

Runs the cases of validation/cases/*.toml (installed with the package) on Dask (a local
cluster of 2 workers by default, or the scheduler at ADDRESS), reusing stored runs in DIR/runs/
(DIR: ./validation-report by default), and writes DIR/summary.json (a row per check: name,
quantity, reference, measured value and uncertainty, rule, tolerance fixed in the case files,
verdict computed from the data by the rule) and DIR/index.html with the figures. ``--quick``
uses the short run lengths.

A report can be built in pieces (``--only`` groups, on different machines or days, each into
its own DIR) and merged: ``merge`` refuses pieces whose mode or code fingerprints differ.
"""

from __future__ import annotations

import argparse
import asyncio
import concurrent.futures
import datetime
import html
import json
import sys
import time
import tomllib
from pathlib import Path

from .checks import GROUPS
from .machine import machine_info
from .pieces import (
    PieceError,
    count_verdicts,
    group_costs,
    merge,
    piece_stamp,
    report_fingerprint,
    source_commit,
)
from .runner import code_fingerprint, run_all, spec_key, stderr_log

CASES = Path(__file__).parent / "cases"
CASE_OF = {"paper_d2": "paper", "paper_pv": "paper", "paper_boxes": "paper",
           "paper_energy_balance": "paper", "paper_thermo_limit": "paper",
           "paper_dsmc_2d": "paper", "kinetic_vs_dsmc": "kinetic_dsmc",
           "kinetic_vs_spatial_dsmc": "spatial", "md_vs_kinetic": "spatial",
           "kinetic_cooling": "cooling", "linear_modes": "linear",
           "fluctuations": "fluctuations", "md_bath_step": "md_bath",
           "hcs_instability": "hcs", "walls": "walls",
           "velocity_dimensions": "velocity", "performance": "performance"}


def build(out: Path, quick: bool, scheduler: str | None = None, log=stderr_log,
          only: list[str] | None = None) -> dict:
    mode = "quick" if quick else "full"
    t0 = time.perf_counter()
    commit = source_commit()        # the code the runs start from (not a later checkout)
    cases = {p.stem: tomllib.loads(p.read_text()) for p in sorted(CASES.glob("*.toml"))}
    groups = [g(cases.get(CASE_OF[g.name], {}) if CASE_OF[g.name] else {}, mode)
              for g in GROUPS if only is None or g.name in only]
    specs = [s for g in groups for s in g.specs()]
    keys = {spec_key(s) for s in specs}
    reused = sum(_stored_ok(out / "runs" / f"{k}.json") for k in keys)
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
    notes = {g.name: g.case.get("notes", {}) for g in groups}
    for r in rows:
        note = notes.get(r["group"], {}).get(r["name"])
        if note:
            r["note"] = note
    summary = {"mode": mode, "machine": machine_info(), "code": code_fingerprint(),
               "report_fingerprint": report_fingerprint(), "commit": commit,
               "built": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
               "installed_at": str(Path(__file__).resolve().parent),
               "groups": [g.name for g in groups],
               "runtime_s": time.perf_counter() - t0, "runs": len(results),
               "runs_reused": reused,
               "group_costs": group_costs(groups, results, spec_key),
               "failed_runs": failed_runs, "rows": rows,
               "figures": {g.name: list(figs) for g, _r, figs in sections},
               "titles": {g.name: g.title for g in groups},
               "counts": count_verdicts(rows)}
    summary["pieces"] = [piece_stamp(summary)]
    _write_report(out, summary)
    return summary


def _stored_ok(path: Path) -> bool:
    """A finished run is stored at ``path`` (it will be read back, not run)."""
    try:
        return bool(json.loads(path.read_text()).get("ok"))
    except (OSError, json.JSONDecodeError):
        return False


def _write_report(out: Path, summary: dict) -> None:
    """summary.json and index.html, each written whole (a temporary file renamed)."""
    by_group: dict[str, list[dict]] = {g: [] for g in summary["groups"]}
    for r in summary["rows"]:
        by_group.setdefault(r["group"], []).append(r)
    titles = {g.name: g.title for g in GROUPS}
    sections = [(titles.get(g, g), by_group[g], summary["figures"].get(g, []))
                for g in summary["groups"]]
    for name, text in (("summary.json", json.dumps(summary, indent=1)),
                       ("index.html", _html(summary, sections))):
        tmp = out / f".{name}.tmp"
        tmp.write_text(text)
        tmp.replace(out / name)


def _commit_text(commit: dict | None) -> str:
    if not commit:
        return "unknown (not built from a git checkout)"
    return commit["id"] + (" with uncommitted changes" if commit.get("dirty") else "")


def _fmt(x) -> str:
    if x is None:
        return ""
    if isinstance(x, float):
        return f"{x:.4g}"
    return html.escape(str(x))


RULE_TEXT = {
    "within": "|measured - reference| <= tolerance",
    "above": "measured - reference >= tolerance",
    "below": "reference - measured >= tolerance",
    "within_or_warned": "within, or the run warned",
    "info": "no verdict",
}


def _html(summary: dict, sections) -> str:
    counts = summary["counts"]
    machine = summary["machine"]
    parts = ["<!doctype html><meta charset='utf-8'>",
             "<title>granular-fpb validation report</title>",
             "<style>body{font-family:sans-serif;max-width:1150px;margin:auto;padding:0 1em}"
             "table{border-collapse:collapse;font-size:13px;margin:0.5em 0}"
             "td,th{border:1px solid #ccc;padding:3px 6px;vertical-align:top}"
             "th{background:#f3f3f3}.pass,.reproduced{background:#dfd}"
             ".fail,.not-reproduced{background:#fdd}.error{background:#fd9}"
             ".info{background:#eef}dl{display:grid;grid-template-columns:max-content auto;"
             "gap:2px 12px;font-size:13px}dt{font-weight:bold}"
             "figure{display:inline-block;margin:6px;max-width:100%}img{max-width:100%}</style>",
             f"<h1>granular-fpb validation report ({html.escape(summary['mode'])} mode)</h1>",
             "<table><tr>" + "".join(f"<th>{html.escape(k)}</th>" for k in counts) +
             "</tr><tr>" + "".join(f"<td class='{k.replace(' ', '-')}'>{v}</td>"
                                   for k, v in counts.items()) + "</tr></table>",
             f"<p>{summary['runs']} runs in {summary['runtime_s']:.0f} s"
             + (f"; <b>{len(summary['failed_runs'])} runs failed</b>"
                if summary["failed_runs"] else "") + ".</p>",
             "<dl>" + "".join(f"<dt>{html.escape(str(k))}</dt><dd>{html.escape(str(v))}</dd>"
                              for k, v in machine.items()) +
             f"<dt>code</dt><dd>{html.escape(summary['code'])}</dd>"
             f"<dt>report fingerprint</dt><dd>"
             f"{html.escape(str(summary.get('report_fingerprint')))}</dd>"
             f"<dt>commit</dt><dd>{html.escape(_commit_text(summary.get('commit')))}</dd>"
             f"<dt>package</dt><dd>{html.escape(summary.get('installed_at', ''))}</dd></dl>",
             "<p>Verdicts: <i>pass / fail</i> for checks of the code (exact results, "
             "independent methods, conservation laws), <i>reproduced / not reproduced</i> for "
             "the paper's published values, <i>info</i> for numbers without a reference. "
             "Rules: " + "; ".join(f"<b>{k}</b>: {html.escape(v)}"
                                   for k, v in RULE_TEXT.items()) +
             ". Every tolerance is fixed in validation/cases before the run.</p>"]
    head = ("<tr><th>check</th><th>quantity</th><th>reference</th><th>source</th>"
            "<th>measured</th><th>uncertainty</th><th>rule</th><th>tolerance</th>"
            "<th>verdict</th><th>comparison</th></tr>")
    costs = summary.get("group_costs", {})
    for title, rows, figs in sections:
        group = rows[0]["group"] if rows else ""
        cost = costs.get(group)
        parts.append(f"<h2>{html.escape(title)}</h2>" + (
            f"<p>{cost['runs']} runs, {cost['run_s']:.0f} worker seconds (longest "
            f"{cost['longest_run_s']:.0f} s)</p>" if cost else "") + f"<table>{head}")
        for r in rows:
            cls = r["verdict"].replace(" ", "-")
            parts.append(f"<tr class='{cls}'><td>{_fmt(r['name'])}</td>"
                         f"<td>{_fmt(r['quantity'])}</td><td>{_fmt(r['reference'])}</td>"
                         f"<td>{_fmt(r['reference_source'])}</td><td>{_fmt(r['measured'])}"
                         f"</td><td>{_fmt(r['uncertainty'])}</td><td>{_fmt(r.get('rule'))}</td>"
                         f"<td>{_fmt(r['tolerance'])}</td><td>{r['verdict']}</td>"
                         f"<td>{_fmt(r['comparison'])}"
                         + (f"<br><b>Note:</b> {_fmt(r['note'])}" if r.get("note") else "")
                         + "</td></tr>")
        parts.append("</table>")
        for f in figs:
            parts.append(f"<figure><img src='figures/{html.escape(f)}' "
                         f"alt='{html.escape(f)}'></figure>")
    return "\n".join(parts)


RUNTIMES = Path(__file__).parent / "runtimes.json"


def runtime_text(path: Path = RUNTIMES) -> str:
    """The measured runtimes of the stored reports (validation/runtimes.json, written by
    ``docs/_ext/results.py store``), one line per mode."""
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        data = {}
    lines = []
    for mode in ("quick", "full"):
        m = data.get(mode)
        if not m:
            lines.append(f"  {mode}: not measured yet")
            continue
        part = " (in pieces)" if m.get("pieces", 1) > 1 else ""
        where = f"on {m['cores']} cores ({m['cpu']}), commit {m['commit']}"
        reused = m.get("runs_reused", 0)
        if reused >= 0.9 * m["runs"]:
            # rows rebuilt from stored runs: the build's wall time is not the runs' cost
            lines.append(f"  {mode}: {m['runs']} runs{part} {where}: {m['run_s'] / 3600:.1f} "
                         f"worker hours (its rows rebuilt from {reused} runs read back from "
                         "earlier builds, whose wall times are in "
                         "docs/studies/report_history.md)")
            continue
        if reused:
            part += f" ({reused} runs read back from an earlier build, not in it)"
        lines.append(f"  {mode}: {m['runs']} runs, {m['runtime_s'] / 60:.0f} min{part} {where}; "
                     f"{m['run_s'] / 3600:.1f} worker hours")
    return "Measured runtimes of the stored reports:\n" + "\n".join(lines) + "\n"


#: seconds to wait for a Dask scheduler before calling it unreachable
SCHEDULER_TIMEOUT = 5.0


def scheduler_problem(address: str, timeout: float = SCHEDULER_TIMEOUT) -> str:
    """Why the scheduler at ``address`` cannot be used ("" if it answers within
    ``timeout`` seconds)."""
    try:
        from distributed.comm import connect
    except ImportError:
        return "the report runs its sweeps on Dask; install granular-fpb[report]"

    async def probe() -> None:
        comm = await connect(address, timeout=timeout)
        await comm.close()

    # a bare connection, not a Client: a Client that failed to connect can deadlock in its
    # finaliser when the garbage collector runs it later in the same process
    try:   # in a thread of its own, so that a caller's running event loop does not matter
        with concurrent.futures.ThreadPoolExecutor(1) as pool:
            pool.submit(asyncio.run, probe()).result()
    except Exception as exc:  # noqa: BLE001 - any failure to connect is one line
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return f"unreachable within {timeout:g} s ({type(exc).__name__}: {text[:160]})"
    return ""


class _OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line on stderr and exit status 2 (the package's CLI contract)."""

    def error(self, message: str) -> None:
        print(f"validation: error: {message}", file=sys.stderr)
        raise SystemExit(2)


def merge_main(argv: list[str]) -> int:
    """``python -m validation merge PIECE_DIR ... --out DIR``."""
    ap = _OneLineParser(prog="python -m validation merge",
                        description="Merge report pieces (built with --only) into one report; "
                        "refused when their mode or code fingerprints differ.")
    ap.add_argument("pieces", nargs="+", help="report directories, each with summary.json")
    ap.add_argument("--out", required=True, help="the merged report's directory")
    a = ap.parse_args(argv)
    out = Path(a.out)
    try:
        s = merge([Path(p) for p in a.pieces], out, [g.name for g in GROUPS])
    except PieceError as exc:
        print(f"validation merge: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"validation merge: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    _write_report(out, s)
    print(f"validation merge: {len(a.pieces)} pieces, {s['counts']}; wrote "
          f"{out / 'index.html'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["merge"]:
        return merge_main(argv[1:])
    ap = _OneLineParser(prog="python -m validation", description=__doc__ + "\n" +
                        runtime_text(),
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="short runs (minutes)")
    ap.add_argument("--out", default="validation-report",
                    help="output directory (default ./validation-report)")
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
    if a.scheduler is not None:
        why = scheduler_problem(a.scheduler)
        if why:
            print(f"validation: error: scheduler {a.scheduler!r}: {why}", file=sys.stderr)
            return 2
    out = Path(a.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"validation: error: cannot create {out}: {exc.strerror}", file=sys.stderr)
        return 2
    try:
        import dask.distributed  # noqa: F401
    except ImportError:
        print("validation: error: the report runs its sweeps on Dask; install it with "
              "pip install 'granular-fpb[report]'", file=sys.stderr)
        return 2
    s = build(out, a.quick, a.scheduler, only=only)
    print(f"validation: {s['counts']} in {s['runtime_s']:.0f} s; wrote {out / 'index.html'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
