"""The gallery's command-line arguments: none in a normal build (each example at its full
size), small sizes when ``GRANULAR_FPB_DOCS_EXAMPLES=small`` (the test suite's build, which
checks that every example runs and draws its figure; the published figures are the full
ones)."""

from __future__ import annotations

import os
from pathlib import Path

#: the small sizes of the examples that take arguments (the others are already small)
SMALL = {
    "plot_hcs_instability.py": ["--length", "100", "--nx", "32", "--s-end", "27"],
    "plot_structure_factor.py": ["--t-end", "400", "--md-t-end", "4000"],
    "plot_density_wave.py": ["--seeds", "2", "--n", "10000", "--t-end", "20"],
    "plot_phase_space.py": ["--nx", "64", "--nv", "64", "--t-end", "10"],
    "plot_cooling_3d.py": ["--n", "4000", "--t-end", "40"],
}


class ExampleArgs:
    """sphinx-gallery's ``reset_argv``: the arguments of one example."""

    def __repr__(self) -> str:          # a stable repr: Sphinx's environment cache compares it
        return "ExampleArgs"

    def __call__(self, gallery_conf: dict, script_vars: dict) -> list[str]:
        if os.environ.get("GRANULAR_FPB_DOCS_EXAMPLES") != "small":
            return []
        return list(SMALL.get(Path(script_vars["src_file"]).name, []))


reset_argv = ExampleArgs()
