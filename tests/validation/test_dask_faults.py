"""The report on a real Dask cluster (``dask scheduler`` and two ``dask worker`` processes on
localhost, the distributed package's own command-line tools), with faults:

- a worker killed with SIGKILL mid-run: the report completes on the other, and its rows equal
  those of the LocalCluster run of the same code (the session's quick report);
- the client killed (SIGKILL) mid-run and started again with the same ``--out``: the runs it
  stored are not run again, none is corrupt or half-written, and the rows are the same.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

GROUP = "kinetic_vs_dsmc"       # 33 short runs (0.1-4 s): several are in flight at any time
pytest.importorskip("distributed")


def _env() -> dict:
    # what a nanny sets in its worker before spawning it (distributed.nanny.pre-spawn-environ)
    # and what the report's local workers get: one thread for numba and the BLAS, so that the
    # sums run in the same order and the rows are bit-identical
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1")
    env.pop("PYTHONPATH", None)
    return env


def _wait(predicate, timeout: float, what: str, proc=None) -> None:
    t0 = time.monotonic()
    while not predicate():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"{what}: the process ended first ({proc.returncode})")
        if time.monotonic() - t0 > timeout:
            raise AssertionError(f"{what}: not within {timeout:g} s")
        time.sleep(0.2)


@pytest.fixture
def cluster(tmp_path):
    """A scheduler and two workers without nannies (a killed worker stays dead)."""
    sched_file = tmp_path / "scheduler.json"
    logs = tmp_path / "logs"
    logs.mkdir()
    procs = []

    def start(name: str, *args: str) -> subprocess.Popen:
        log = open(logs / f"{name}.log", "w")  # noqa: SIM115 - closed with the process
        p = subprocess.Popen([sys.executable, "-m", "dask", *args], env=_env(), stdout=log,
                             stderr=subprocess.STDOUT, cwd=tmp_path)
        procs.append((p, log))
        return p

    start("scheduler", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
          "--scheduler-file", str(sched_file))
    _wait(sched_file.exists, 60, "the scheduler file")
    workers = [start(f"worker{i}", "worker", "--scheduler-file", str(sched_file),
                     "--nthreads", "1", "--no-nanny", "--no-dashboard") for i in range(2)]
    address = json.loads(sched_file.read_text())["address"]
    from distributed import Client

    with Client(address, timeout="30s") as c:
        c.wait_for_workers(2, timeout=60)
    try:
        yield address, workers
    finally:
        for p, log in procs:
            if p.poll() is None:
                p.kill()
            p.wait()
            log.close()


def _client(address: str, out: Path, log: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "validation", "--quick", "--only", GROUP,
                             "--scheduler", address, "--out", str(out)], env=_env(),
                            stdout=open(log, "w"), stderr=subprocess.STDOUT,  # noqa: SIM115
                            cwd=out.parent)


def _stored(out: Path) -> dict[str, tuple[float, bytes]]:
    return {p.name: (p.stat().st_mtime_ns, p.read_bytes())
            for p in (out / "runs").glob("*.json")} if (out / "runs").is_dir() else {}


def _rows(summary: dict) -> list[tuple]:
    return [(r["name"], r["measured"], r["uncertainty"], r["tolerance"], r["verdict"])
            for r in summary["rows"] if r["group"] == GROUP]


def test_a_killed_worker_and_a_killed_client_lose_nothing(cluster, report, tmp_path):
    address, workers = cluster
    _, local = report
    expected = _rows(local)
    assert expected

    # 1. a worker killed mid-run: the report completes on the other
    out = tmp_path / "worker-killed"
    out.mkdir()
    client = _client(address, out, tmp_path / "client1.log")
    _wait(lambda: len(_stored(out)) >= 3, 300, "three stored runs", client)
    os.kill(workers[0].pid, signal.SIGKILL)
    assert client.wait(timeout=600) == 0, (tmp_path / "client1.log").read_text()[-3000:]
    assert workers[0].poll() is not None
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed_runs"] == []
    assert _rows(summary) == expected

    # 2. the client killed mid-run and started again with the same --out
    out = tmp_path / "client-killed"
    out.mkdir()
    client = _client(address, out, tmp_path / "client2.log")
    _wait(lambda: len(_stored(out)) >= 5, 300, "five stored runs", client)
    client.send_signal(signal.SIGKILL)
    client.wait()
    before = _stored(out)
    for name, (_mtime, data) in before.items():
        assert json.loads(data)["ok"], name                  # whole, and a success
    # a write cut short leaves at most a temporary (".KEY.json.XXXX"), which is never read
    assert all(not p.name.endswith(".json") for p in (out / "runs").glob(".*"))
    log = tmp_path / "client3.log"
    again = _client(address, out, log)
    assert again.wait(timeout=600) == 0, log.read_text()[-3000:]
    text = log.read_text()
    total = len(_stored(out))
    assert f"{len(before)} runs stored, {total - len(before)} to run" in text, text[:2000]
    after = _stored(out)
    for name, stamp in before.items():
        assert after[name] == stamp, name                    # not run again, not rewritten
    summary = json.loads((out / "summary.json").read_text())
    assert _rows(summary) == expected
