"""Property-based contract of the report's CLI (``python -m validation``) for bad input:
unknown groups, unreachable or malformed schedulers, unknown options. Each is one line and
exit status 2 within seconds, and writes nothing (see tests/contract.py)."""

from __future__ import annotations

import os

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.contract import call_cli, check_cli_contract, examples, inside_empty_directory
from validation.__main__ import main

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow],
                max_examples=examples(0.4))

bad_argv = st.one_of(
    st.tuples(st.just("--only"), st.text(min_size=1, max_size=8).filter(
        lambda s: s.strip(",").strip() and not s.startswith("-"))).map(list),
    st.tuples(st.just("--scheduler"), st.sampled_from(
        # the unreachable address costs the 5 s timeout: its own test below
        ["garbage", "tcp://127.0.0.1:", "inproc://x", "::::"])).map(list),
    st.sampled_from([["--nonsense"], ["--quick", "extra"], ["--only"]]))


@settings(**SETTINGS)
@given(bad_argv)
def test_report_cli_refuses_bad_input(argv):
    with inside_empty_directory() as d:
        before = set(os.listdir(d))
        code, out, err = call_cli(main, ["--out", "rep", *argv])
        if code == 0:       # an --only that names real groups is not bad input
            return
        assert code == 2, (argv, err)
        check_cli_contract(code, out, err, "validation", d, before, json_out=False)


def test_unreachable_scheduler_is_one_line_within_seconds():
    import time

    with inside_empty_directory() as d:
        t0 = time.perf_counter()
        code, out, err = call_cli(main, ["--quick", "--scheduler", "tcp://127.0.0.1:1",
                                         "--out", "rep"])
        assert time.perf_counter() - t0 < 15
        assert code == 2 and len(err.strip().splitlines()) == 1 and "unreachable" in err
        assert os.listdir(d) == []                 # not even the output directory
