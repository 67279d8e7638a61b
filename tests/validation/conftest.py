"""The quick report, built once per test session by the installed package from a directory
outside the checkout (what a user gets after ``pip install 'granular-fpb[report]'``)."""

import json
import os
import subprocess
import sys

import pytest


@pytest.fixture(scope="session")
def report(tmp_path_factory):
    work = tmp_path_factory.mktemp("elsewhere")
    out = work / "quick-report"
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)          # only the installed copy may be importable
    proc = subprocess.run([sys.executable, "-m", "validation", "--quick", "--out", str(out)],
                          cwd=work, env=env, capture_output=True, text=True, timeout=1800)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text())
    return out, summary
