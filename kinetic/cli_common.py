"""Helpers shared by the ``kinetic`` command-line modules."""

from __future__ import annotations

import math
import sys

import numpy as np


def clean(d: dict) -> dict:
    """A summary made JSON-safe: numpy scalars as Python ones, nan as null, inf as a string."""
    out = {}
    for k, v in d.items():
        if isinstance(v, (np.floating, np.integer, np.bool_)):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            v = None if math.isnan(v) else ("inf" if v > 0 else "-inf")
        if isinstance(v, dict):
            v = clean(v)
        out[k] = v
    return out


def report_warnings(messages: list) -> None:
    """Each warning as one line on stderr."""
    for m in messages:
        print(f"kinetic: warning: {m}", file=sys.stderr)
