"""The rules of the report's verdicts: each row of ``summary.json`` names one, with the numbers
it needs, so that its verdict can be recomputed from the row alone.

    within            |measured - reference| <= tolerance
    above             measured - reference >= tolerance     (exceeds it by at least tolerance)
    below             reference - measured >= tolerance     (falls short of it by at least it)
    within_or_warned  within, or the run reported the excess (inputs["warnings"] > 0)
    info              no verdict: a number with no reference to test it against

The verdict's class depends on what the row checks: ``pass`` / ``fail`` for checks of the
code (against an exact result, an independent method, a conservation law), ``reproduced`` /
``not reproduced`` for the paper's published values, ``info`` for numbers with no reference,
``error`` when a run or a check failed to produce the number.
"""

from __future__ import annotations

import math

RULES = {
    "within": lambda m, ref, tol, inputs: abs(m - ref) <= tol,
    "above": lambda m, ref, tol, inputs: m - ref >= tol,
    "below": lambda m, ref, tol, inputs: ref - m >= tol,
    "within_or_warned": lambda m, ref, tol, inputs: abs(m - ref) <= tol
    or inputs.get("warnings", 0) > 0,
}

VERDICTS = {"check": ("pass", "fail"), "claim": ("reproduced", "not reproduced")}


def verdict(rule: str, measured, reference, tolerance, kind: str = "check",
            inputs: dict | None = None) -> str:
    """The verdict of a row from its rule and numbers (module docstring)."""
    if rule == "info":
        return "info"
    if rule not in RULES:
        raise ValueError(f"unknown rule {rule!r}; valid: {', '.join(RULES)}, info")
    numbers = (measured, reference, tolerance)
    if any(x is None or (isinstance(x, float) and not math.isfinite(x)) for x in numbers):
        return "error"
    ok = RULES[rule](float(measured), float(reference), float(tolerance), inputs or {})
    good, bad = VERDICTS[kind]
    return good if ok else bad
