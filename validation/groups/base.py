"""What every report group shares: the row (its verdict computed from its rule), the group's
interface, per-spec seeds and the figures' saving."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..rules import verdict  # noqa: E402
from ..runner import spec_key  # noqa: E402


def _clean(x):
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


def row(group: str, name: str, quantity: str, reference, source: str, measured,
        uncertainty, tolerance, rule: str, comparison: str, *, kind: str = "check",
        tolerance_parts: dict | None = None, inputs: dict | None = None) -> dict:
    """One row of the report. The verdict is computed from ``rule`` and the numbers
    (:mod:`validation.rules`), so it can be recomputed from the row alone: ``kind`` "check"
    (pass / fail: a check of the code) or "claim" (reproduced / not reproduced: a value the
    paper published). ``tolerance_parts`` says what the tolerance is made of (k sigma,
    allowances, each with its number); ``inputs`` holds what else the rule or a reader needs."""
    measured, reference, tolerance = _clean(measured), _clean(reference), _clean(tolerance)
    inputs = _clean(inputs or {})
    return {"group": group, "name": name, "quantity": quantity, "reference": reference,
            "reference_source": source, "measured": measured,
            "uncertainty": _clean(uncertainty), "tolerance": tolerance, "rule": rule,
            "kind": kind, "tolerance_parts": _clean(tolerance_parts or {}), "inputs": inputs,
            "verdict": verdict(rule, measured, reference, tolerance, kind, inputs),
            "comparison": comparison}


class Group:
    name = ""
    title = ""

    def __init__(self, case: dict, mode: str):
        self.case = case
        self.mode = mode

    def size(self, section: dict) -> dict:
        return section[self.mode]

    def specs(self) -> list[dict]:
        raise NotImplementedError

    def rows(self, res: dict, figdir: Path) -> tuple[list[dict], list[str]]:
        raise NotImplementedError

    @staticmethod
    def get(res: dict, spec: dict):
        rec = res.get(spec_key(spec))
        if rec is None or not rec.get("ok"):
            return None
        return rec["result"]

    def missing(self, res: dict, specs: list[dict]) -> dict | None:
        """The first of ``specs`` without a result (None when every one ran)."""
        return next((s for s in specs if self.get(res, s) is None), None)

    @staticmethod
    def collapsed(res: dict, spec: dict) -> bool:
        """The run was stopped by the collapse guard (a result of the physics or the step)."""
        rec = res.get(spec_key(spec))
        return rec is not None and not rec.get("ok") and \
            str(rec.get("error", "")).startswith("CollapseError")

    def bound_row(self, r: dict, sigma: float, sigmas: float, decide_sigmas: float) -> dict:
        """A ``below`` row whose measured value is the bound |e| + ``sigmas`` sigma of a
        statistical error e: the row carries sigma as its uncertainty. In quick mode, when
        the statistics cannot decide the rule (a code with e = 0 would not pass: the bound at
        |e| = ``decide_sigmas`` sigma, (sigmas + decide_sigmas) sigma, exceeds the target),
        the row becomes info and says why; the full report decides it."""
        r["uncertainty"] = sigma
        r["inputs"].update(bound_sigmas=sigmas, decide_sigmas=decide_sigmas)
        if r["rule"] != "below" or r["reference"] is None or sigma is None:
            return r
        floor = (sigmas + decide_sigmas) * sigma
        r["inputs"]["decision_floor"] = floor
        if self.mode == "quick" and floor > r["reference"]:
            r.update(rule="info", verdict="info", tolerance=None,
                     comparison=r["comparison"] + f" [quick mode: not decided: at the quick "
                     f"runs' sigma = {sigma:.3g} the bound of an exact code would be about "
                     f"({sigmas:g} + {decide_sigmas:g}) sigma = {floor:.3g}, above the target "
                     f"{r['reference']:g}; the full report decides this row]")
            r["inputs"]["quick_undecided"] = True
        return r

    def failed_row(self, name: str, quantity: str, spec: dict, res: dict) -> dict:
        rec = res.get(spec_key(spec), {})
        out = row(self.name, name, quantity, None, "", None, None, None, "within",
                  f"run failed: {rec.get('error', 'missing')}")
        out["verdict"] = "error"
        return out


def seeded(spec: dict) -> dict:
    """The spec with a seed of its own, derived from its content (every run has its own
    seed; the same spec keeps its seed from one report to the next)."""
    import hashlib
    import json

    if "seed" in spec:
        return spec
    digest = hashlib.sha1(json.dumps(spec, sort_keys=True).encode()).hexdigest()
    return dict(spec, seed=int(digest[:8], 16))


def _save(fig, figdir: Path, name: str) -> str:
    from matplotlib.ticker import NullFormatter

    # log axes: label the decades only (minor labels such as 2 x 10^-2, 3 x 10^-2 overlap)
    for ax in fig.axes:
        for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
            if scale == "log":
                axis.set_minor_formatter(NullFormatter())
    path = figdir / name
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return name
