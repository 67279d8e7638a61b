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


def test_usage_lines_are_literal_ascii_and_accepted():
    """Each example's usage line is a literal block (``::``, so the docs keep its ASCII double
    dashes) and every option it shows is one its parser accepts (``--help`` lists it)."""
    import re

    for path in sorted(EXAMPLES.glob("plot_*.py")):
        doc = path.read_text().split('"""')[1]
        usage = [line.strip() for line in doc.splitlines()
                 if line.strip().startswith("python docs/examples/")]
        assert len(usage) == 1, path.name
        assert "::\n\n    python docs/examples/" in doc, f"{path.name}: not a literal block"
        assert usage[0].isascii() and "–" not in usage[0], path.name
        flags = re.findall(r"(--[a-z][a-z0-9-]*)", usage[0])
        if "argparse" not in path.read_text():
            assert not flags, path.name               # no parser: no options to show
            continue
        proc = subprocess.run([sys.executable, str(path), "--help"], capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr[-1000:]
        for flag in flags:
            assert flag in proc.stdout, (path.name, flag)
