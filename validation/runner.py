"""The sweep: specs from the cases, run on Dask, results stored one file per run.

A run's key is the hash of its spec and of the code that runs it; a finished run is read back
from ``DIR/runs/KEY.json`` instead of being run again, so a killed sweep resumes where it
stopped. A failing run is stored as a failure for the report (and retried next time); it does
not sink the others. A run whose worker dies is submitted again once, then stored as failed:
no run is ever dropped silently.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from .tasks import TASK_VERSION, run_task

#: a run whose worker is lost is submitted again this many times, then stored as failed
RETRIES = 1
#: the environment of local workers that share the machine (see :func:`run_all`)
SHARED_WORKER_ENV = {"NUMBA_NUM_THREADS": "1"}


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """Hash of the source of ``kinetic``, ``particles`` and the task code (with the studies the
    tasks call): a version number
    does not change with every edit of a kernel, this does."""
    import kinetic
    import particles

    here = Path(__file__).parent
    files = [here / name for name in ("tasks.py", "hcs_tasks.py", "walls_tasks.py",
                                      "dims_tasks.py",
                                      "hcs_growth.py", "hcs_fluctuations.py",
                                      "bench_baseline.py", "bench_kinetic.py",
                                      "bench_particles.py", "bench_phase_space.py")]
    for package in (kinetic, particles):
        root = Path(package.__file__).parent
        files += sorted(root.rglob("*.py"))
    return source_fingerprint(files)


def source_fingerprint(files: list[Path]) -> str:
    """Hash of the names and bytes of ``files``, in the order given."""
    digest = hashlib.sha1()
    for path in files:
        digest.update(path.name.encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


def spec_key(spec: dict) -> str:
    """Hash of the spec, the task version, the package versions and the code fingerprint (a
    stored run is reused only for the same code)."""
    from kinetic import __version__ as kv
    from particles import __version__ as pv

    data = {"spec": spec, "task_version": TASK_VERSION, "kinetic": kv, "particles": pv,
            "code": code_fingerprint()}
    return hashlib.sha1(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def _write_json(path: Path, data: dict) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    with os.fdopen(fd, "w") as f:
        json.dump(data, f)
    os.replace(tmp, path)


def run_all(specs: list[dict], out: Path, scheduler: str | None = None,
            log=print) -> dict[str, dict]:
    """Run every spec not already stored; return {key: stored record}."""
    runs = out / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    results: dict[str, dict] = {}
    todo = []
    for spec in specs:
        key = spec_key(spec)
        path = runs / f"{key}.json"
        if path.exists():
            rec = json.loads(path.read_text())
            if rec.get("ok"):
                results[key] = rec
                continue
        if key not in {spec_key(s) for s in todo}:
            todo.append(spec)
    log(f"validation: {len(results)} runs stored, {len(todo)} to run")
    if not todo:
        return results
    from dask.distributed import Client, LocalCluster, as_completed

    cluster = None
    workers = min(2, os.cpu_count() or 1)

    def local_cluster(n_workers: int, env: dict | None = None):
        return LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                            dashboard_address=":0", env=env or {})

    if scheduler:
        client = Client(scheduler, timeout="30s")
    else:
        # workers that share the cores run numba's parallel loops on one thread each (two
        # threads per worker on two cores stall each other: the phase-space runs took 3x
        # longer); the exclusive runs get a worker of their own with every thread
        cluster = local_cluster(workers, SHARED_WORKER_ENV if workers > 1 else None)
        client = Client(cluster)
    t0 = time.perf_counter()
    # longest first keeps both workers busy to the end; runs marked "exclusive" (the timed
    # benchmarks) go after all others, one at a time, so nothing else shares the machine
    todo.sort(key=lambda s: -s.get("cost", 1.0))
    shared = [s for s in todo if not s.get("exclusive")]
    batches = [shared] + [[s] for s in todo if s.get("exclusive")]
    done = 0
    try:
        for b, batch in enumerate(batches):
            if b == 1 and cluster is not None and workers > 1:
                client.close()
                cluster.close()
                cluster = local_cluster(1)
                client = Client(cluster)
            futures = {client.submit(run_task, s, pure=False, key=f"run-{spec_key(s)}"): (s, 0)
                       for s in batch}
            pending = as_completed(list(futures))
            for fut in pending:
                spec, attempt = futures.pop(fut)
                try:
                    rec = fut.result()
                except Exception as exc:  # noqa: BLE001 - the worker died (or was lost)
                    if attempt < RETRIES:
                        log(f"  a worker was lost running {spec['kind']} "
                            f"({type(exc).__name__}: {exc}); running it again")
                        again = client.submit(run_task, spec, pure=False,
                                              key=f"run-{spec_key(spec)}-{attempt + 1}")
                        futures[again] = (spec, attempt + 1)
                        pending.add(again)
                        continue
                    rec = {"spec": spec, "ok": False,
                           "error": f"worker lost {attempt + 1} times: "
                                    f"{type(exc).__name__}: {exc}"}
                done += 1
                key = spec_key(spec)
                _write_json(runs / f"{key}.json", rec)
                results[key] = rec
                status = "ok" if rec["ok"] else f"FAILED ({rec['error']})"
                log(f"  [{done}/{len(todo)}] {spec['kind']} {status} "
                    f"({time.perf_counter() - t0:.0f} s)")
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return results


def stderr_log(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)
