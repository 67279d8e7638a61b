"""The examples in docs/examples run and write their figure (at small sizes here; their
defaults take about half a minute)."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"

if not EXAMPLES.is_dir():      # an installed package without the checkout's docs
    pytest.skip("docs/examples is not in this tree", allow_module_level=True)


def test_hcs_instability_example_runs(tmp_path):
    out = tmp_path / "hcs.png"
    proc = subprocess.run([sys.executable, str(EXAMPLES / "plot_hcs_instability.py"),
                           "--length", "100", "--nx", "32", "--s-end", "27",
                           "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert out.exists() and out.stat().st_size > 10000
    assert "k_c = 0.27" in proc.stdout and "grows at" in proc.stdout
