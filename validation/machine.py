"""The machine a benchmark ran on: timings mean little without it (the same code has run up
to 2x apart on two CPU models of this workplace, and on one host from hour to hour)."""

from __future__ import annotations

import os
import platform


def cpu_model() -> str:
    """The CPU's model name with its family, model and stepping numbers (a virtual machine
    may name only the make), from /proc/cpuinfo on Linux, else what platform reports."""
    fields: dict[str, str] = {}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if not line.strip():
                    break                          # the first CPU is enough
                key, _, value = line.partition(":")
                fields[key.strip()] = value.strip()
    except OSError:
        pass
    if "model name" not in fields:
        return platform.processor() or platform.machine() or "unknown"
    ids = [f"{k} {fields[k]}" for k in ("cpu family", "model", "stepping") if k in fields]
    return fields["model name"] + (f" ({', '.join(ids)})" if ids else "")


def machine_info() -> dict:
    """CPU model, logical CPUs, Python, numpy, numba and package versions."""
    import numba
    import numpy as np

    from kinetic import __version__ as kinetic_version
    from particles import __version__ as particles_version

    return {"cpu": cpu_model(), "cpus": os.cpu_count(), "python": platform.python_version(),
            "numpy": np.__version__, "numba": numba.__version__, "kinetic": kinetic_version,
            "particles": particles_version}
