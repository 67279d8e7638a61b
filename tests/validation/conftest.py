"""The quick report, built once per test session by the installed package from a directory
outside the checkout (what a user gets after ``pip install 'granular-fpb[report]'``).

The build starts as soon as collection has finished (when a collected test needs it) and runs
beside the other tests, which use one core; the ``report`` fixture waits for it."""

import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

_BUILD: dict = {}


def _start() -> None:
    if _BUILD:
        return
    work = Path(tempfile.mkdtemp(prefix="granular-fpb-report-"))
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)          # only the installed copy may be importable
    log = open(work / "build.log", "w")  # noqa: SIM115 - closed in _finish
    proc = subprocess.Popen([sys.executable, "-m", "validation", "--quick", "--out",
                             str(work / "quick-report")], cwd=work, env=env, stdout=log,
                            stderr=subprocess.STDOUT, text=True)
    _BUILD.update(work=work, proc=proc, log=log)


def pytest_collection_finish(session):
    if any("report" in getattr(item, "fixturenames", ()) for item in session.items):
        _start()


def pytest_sessionfinish(session, exitstatus):
    if not _BUILD:
        return
    proc = _BUILD["proc"]
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    _BUILD["log"].close()
    shutil.rmtree(_BUILD["work"], ignore_errors=True)


@pytest.fixture(scope="session")
def report():
    _start()                             # (if collection did not start it)
    proc, work = _BUILD["proc"], _BUILD["work"]
    try:
        code = proc.wait(timeout=1800)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    _BUILD["log"].flush()
    assert code == 0, (work / "build.log").read_text()[-3000:]
    out = work / "quick-report"
    summary = json.loads((out / "summary.json").read_text())
    return out, summary
