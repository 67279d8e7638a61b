"""A report built in pieces: its provenance (the commit and fingerprints that made it), the
cost of each group, and the merge of pieces run on different machines or days.

Every ``summary.json`` names two fingerprints:

- ``code``: the code that makes the runs (``kinetic``, ``particles``, the task modules), the
  runs' cache key (:func:`validation.runner.code_fingerprint`);
- ``report_fingerprint``: that code and the code that turns runs into rows (the groups, the
  rules, the case files). Two pieces merge only when both fingerprints and the mode agree.

``commit`` is the git commit of the source tree the package was imported from (with
``dirty`` when its tracked sources differ from that commit), or ``None`` when the package is
not a git checkout; ``docs/_ext/results.py store`` records it, not the checkout it runs in.
"""

from __future__ import annotations

import datetime
import functools
import json
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from .runner import code_fingerprint, source_fingerprint

HERE = Path(__file__).resolve().parent


class PieceError(ValueError):
    """Pieces that cannot be merged (one line: which and why)."""


@functools.lru_cache(maxsize=1)
def report_fingerprint() -> str:
    """Hash of the run code's fingerprint and of every file that turns runs into rows: the
    ``validation`` modules, its groups and its case files (not the report's assembly and
    files, ``__main__`` and this module, which change no row)."""
    files = [f for f in sorted(HERE.glob("*.py")) if f.name not in ("__main__.py", "pieces.py")]
    files += sorted((HERE / "groups").glob("*.py")) + sorted((HERE / "cases").glob("*.toml"))
    return f"{code_fingerprint()}-{source_fingerprint(files)[:8]}"


def source_commit(root: Path | None = None) -> dict | None:
    """The commit of the git checkout that holds this package: {"id", "dirty"} (dirty when
    the tracked files of kinetic/, particles/ or validation/ differ from it), or None when
    the package is not in a git checkout (an installed copy)."""
    root = Path(root) if root is not None else HERE.parent

    def git(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True,
                              text=True, timeout=30)

    try:
        top = git("rev-parse", "--show-toplevel")
        if top.returncode != 0 or Path(top.stdout.strip()).resolve() != root.resolve():
            return None
        head = git("rev-parse", "--short=7", "HEAD")
        if head.returncode != 0:
            return None
        status = git("status", "--porcelain", "--untracked-files=no", "--",
                     "kinetic", "particles", "validation")
    except (OSError, subprocess.SubprocessError):
        return None
    return {"id": head.stdout.strip(), "dirty": bool(status.stdout.strip())}


def group_costs(groups, results: dict, spec_key) -> dict[str, dict]:
    """Per group: its runs, their summed run time (worker seconds, whether run now or read
    back from the store: what the group costs to compute) and the longest run."""
    out = {}
    for g in groups:
        keys = {spec_key(s) for s in g.specs()}
        walls = [float(results[k].get("result", {}).get("wall_s", results[k].get("wall_s", 0.0))
                       or 0.0) for k in keys if k in results]
        out[g.name] = {"runs": len(keys), "run_s": sum(walls),
                       "longest_run_s": max(walls, default=0.0)}
    return out


def piece_stamp(summary: dict) -> dict:
    """What one piece records of itself in a merged summary."""
    return {"groups": list(summary["groups"]), "machine": summary["machine"],
            "runtime_s": summary["runtime_s"], "runs": summary["runs"],
            "built": summary.get("built"), "commit": summary.get("commit")}


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        f.write(text)
    os.replace(tmp, path)


def merge(pieces: list[Path], out: Path, order: list[str]) -> dict:
    """Merge the summaries of ``pieces`` (report directories) into ``out``: the rows in the
    report's group ``order``, the figures and stored runs copied, the counts recomputed.
    Raises :class:`PieceError` when the pieces' mode or fingerprints differ, a group is in
    two pieces, or a piece has no summary. Nothing is written before every check passes."""
    summaries = []
    for p in pieces:
        path = Path(p) / "summary.json"
        if not path.is_file():
            raise PieceError(f"{p}: no summary.json (not a built report)")
        try:
            summaries.append(json.loads(path.read_text()))
        except json.JSONDecodeError as exc:
            raise PieceError(f"{path}: not valid JSON ({exc.msg})") from exc
    first = summaries[0]
    for p, s in zip(pieces, summaries, strict=True):
        for key in ("mode", "code", "report_fingerprint"):
            if s.get(key) != first.get(key):
                raise PieceError(f"{p}: {key} {s.get(key)!r} differs from {pieces[0]}'s "
                                 f"{first.get(key)!r}; pieces of one report must be built by "
                                 "the same code in the same mode")
    seen: dict[str, Path] = {}
    for p, s in zip(pieces, summaries, strict=True):
        for g in s["groups"]:
            if g in seen:
                raise PieceError(f"group {g} is in both {seen[g]} and {p}")
            seen[g] = p
    groups = sorted(seen, key=lambda g: order.index(g) if g in order else len(order))
    by_group = {g: [] for g in groups}
    figures, costs, failed, titles = {}, {}, [], {}
    for s in summaries:
        for r in s["rows"]:
            by_group[r["group"]].append(r)
        figures.update(s.get("figures", {}))
        titles.update(s.get("titles", {}))
        costs.update(s.get("group_costs", {}))
        failed += s.get("failed_runs", [])
    rows = [r for g in groups for r in by_group[g]]
    commits = [s.get("commit") for s in summaries]
    merged = dict(first)
    merged.update(
        groups=groups, rows=rows, figures={g: figures.get(g, []) for g in groups},
        titles={g: titles[g] for g in groups if g in titles},
        group_costs={g: costs[g] for g in groups if g in costs}, failed_runs=failed,
        runs=sum(s["runs"] for s in summaries),
        runs_reused=sum(s.get("runs_reused", 0) for s in summaries),
        runtime_s=sum(s["runtime_s"] for s in summaries),
        commit=commits[0] if all(c == commits[0] for c in commits) else None,
        pieces=[piece_stamp(s) for s in summaries],
        built=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        counts=count_verdicts(rows))
    out.mkdir(parents=True, exist_ok=True)
    (out / "figures").mkdir(exist_ok=True)
    (out / "runs").mkdir(exist_ok=True)
    for p, s in zip(pieces, summaries, strict=True):
        for files in s.get("figures", {}).values():
            for f in files:
                src = Path(p) / "figures" / f
                if src.is_file() and src.resolve() != (out / "figures" / f).resolve():
                    shutil.copy2(src, out / "figures" / f)
        runs = Path(p) / "runs"
        if runs.is_dir() and runs.resolve() != (out / "runs").resolve():
            for rec in runs.glob("*.json"):
                if not (out / "runs" / rec.name).exists():
                    shutil.copy2(rec, out / "runs" / rec.name)
    _write_atomic(out / "summary.json", json.dumps(merged, indent=1))
    return merged


VERDICT_NAMES = ("pass", "fail", "reproduced", "not reproduced", "error", "info")


def count_verdicts(rows: list[dict]) -> dict[str, int]:
    return {v: sum(r["verdict"] == v for r in rows) for v in VERDICT_NAMES}
