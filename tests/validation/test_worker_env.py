"""A Dask worker imports numba before its nanny sets NUMBA_NUM_THREADS: the task runner brings
numba's configuration up to date first, so that a parallel kernel loaded from the cache does
not launch the stale thread count and the next compilation does not raise."""

import os
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent("""
    import os, sys
    import numba
    import numpy as np
    os.environ["NUMBA_NUM_THREADS"] = "1"          # set after numba's import, as a nanny does
    if sys.argv[1] == "runner":
        from validation.tasks import _numba_config_from_env
        _numba_config_from_env()

    @numba.njit(parallel=True, cache=True)
    def total(x):
        s = 0.0
        for i in numba.prange(x.size):
            s += x[i]
        return s

    total(np.ones(8))                              # from the cache on the second run

    @numba.njit
    def fresh(x):                                  # a compilation reads the environment
        return x + 1

    print(fresh(1), numba.get_num_threads())
""")


def _run(tmp_path, mode):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("NUMBA_NUM_THREADS", None)
    (tmp_path / "script.py").write_text(SCRIPT)
    return subprocess.run([sys.executable, str(tmp_path / "script.py"), mode], env=env,
                          capture_output=True, text=True, timeout=300)


def test_the_runner_reads_the_worker_environment_before_numba_launches_threads(tmp_path):
    _run(tmp_path, "runner")                       # fills the cache
    out = _run(tmp_path, "runner")
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["2", "1"]        # compiled, and one thread as asked


def test_without_it_the_cached_kernel_breaks_the_next_compilation(tmp_path):
    """The failure the runner prevents (it took nine walls runs of one quick report)."""
    if len(os.sched_getaffinity(0)) < 2:
        pytest.skip("one core: the stale thread count equals the environment's")
    _run(tmp_path, "plain")
    out = _run(tmp_path, "plain")
    assert out.returncode != 0 and "NUMBA_NUM_THREADS" in out.stderr
