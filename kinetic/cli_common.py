"""Helpers shared by the ``kinetic`` command-line modules."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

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


def state_outputs(out: str, plot: bool) -> tuple[Path, Path]:
    """The HDF5 file and its PNG beside it, both checked writable before any work (the PNG
    only when it is drawn)."""
    from .io.hdf5 import check_writable

    path = check_writable(out)
    png = path.with_suffix(".png")
    if plot:
        check_writable(png)
    return path, png


def recording_warnings(solve, *args, **kwargs):
    """``solve(*args, **kwargs)`` and the messages of the warnings it raised."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = solve(*args, **kwargs)
    return result, [w.message for w in caught]
