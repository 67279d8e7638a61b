"""The entry points' contract, checked by property-based tests (hypothesis).

Every call either succeeds with finite, documented outputs, or fails with exit status 2 (CLI)
or the package's parameter error (API), with one line of message. A failing call writes
nothing; no call leaves a temporary file behind; a traceback, a NaN or inf where none is
documented, or a hang past ``CALL_BOUND_S`` fails the test.

The strategies draw numbers across the whole double range (0, -0, the subnormals, +-tiny,
+-huge, NaN, inf), the edges of the valid ranges (1e-30 and 1e30 for the dimensional
parameters, r near 0 and 1), wrong types, junk strings and byte strings. Valid draws are kept
cheap (small grids, short runs) so that the default profile (50 examples per entry point) stays
within the test budget; ``pytest --hypothesis-profile=long`` runs thousands.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import signal
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

from hypothesis import event, settings
from hypothesis import strategies as st
from hypothesis.errors import InvalidArgument

#: the longest a single call may take before it counts as a hang
CALL_BOUND_S = 120.0

EDGE_FLOATS = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1e-308, 1e-31, 1e-30,
               1e30, 1e31, 1e308, -1e308, 1.7976931348623157e308, math.inf, -math.inf,
               math.nan, -1.0, 1e-12, 1e12]


def examples(fraction: float) -> int:
    """A share of the loaded profile's examples (an explicit ``max_examples`` in a
    ``@settings`` would override ``--hypothesis-profile=long``)."""
    return max(10, round(settings.default.max_examples * fraction))


def any_float() -> st.SearchStrategy[float]:
    """Any double: the edges above, or anything hypothesis draws (subnormals included)."""
    return st.one_of(st.sampled_from(EDGE_FLOATS),
                     st.floats(allow_nan=True, allow_infinity=True, allow_subnormal=True))


def bad_text() -> st.SearchStrategy[str]:
    """Text that is no valid number: edges, junk, empty, any string."""
    return st.one_of(any_float().map(repr),
                     st.sampled_from(["inf", "-inf", "nan", "1e", "", "0x10", "1,2", "--",
                                      "1e400", "-1e400", "abc"]),
                     st.text(max_size=6))


def number_text(valid: st.SearchStrategy) -> st.SearchStrategy[str]:
    """Command-line text for a number: ``valid`` values (85 %), else bad text (so that a call
    with ten options still reaches its valid path often)."""
    return weighted(valid.map(repr), bad_text(), 0.15)


def weighted(usual: st.SearchStrategy, rare: st.SearchStrategy, p_rare: float
             ) -> st.SearchStrategy:
    """``rare`` with probability about ``p_rare``, else ``usual`` (one_of is not weighted)."""
    k = max(1, round(1 / p_rare))
    return st.sampled_from([False] * (k - 1) + [True]).flatmap(
        lambda pick_rare: rare if pick_rare else usual)


def option(name: str, values: st.SearchStrategy[str]) -> st.SearchStrategy[list[str]]:
    """No option (60 %), else ``--name value`` or ``--name=value`` (argparse
    reads a separate "-5e-324" as an option)."""
    present = st.one_of(values.map(lambda v: [name, v]), values.map(lambda v: [f"{name}={v}"]))
    return weighted(st.just([]), present, 0.4)


def toml_value() -> st.SearchStrategy:
    """A value of any TOML type (and the wrong ones for every key)."""
    text = st.text(alphabet=st.characters(exclude_categories=["Cs"]), max_size=8)
    return st.one_of(any_float().filter(math.isfinite), st.integers(-10**20, 10**20),
                     text, st.booleans(), st.lists(st.integers(0, 3), max_size=3))


def toml_literal(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)   # no surrogate-pair escapes
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("nan" if math.isnan(value) else
                                                         ("inf" if value > 0 else "-inf"))
    if isinstance(value, list):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    return str(value)


class HangError(Exception):
    """A call ran past CALL_BOUND_S."""


@contextlib.contextmanager
def time_bound(seconds: float = CALL_BOUND_S) -> Iterator[None]:
    def on_alarm(signum, frame):
        raise HangError(f"the call ran past {seconds:g} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


@contextlib.contextmanager
def inside_empty_directory() -> Iterator[Path]:
    """A fresh directory as the working directory (the CLIs write relative paths there)."""
    here = os.getcwd()
    with tempfile.TemporaryDirectory() as d:
        os.chdir(d)
        try:
            yield Path(d)
        finally:
            os.chdir(here)


def call_cli(main: Callable[[list[str]], int], argv: list[str]) -> tuple[int, str, str]:
    """Run a CLI's ``main`` in-process: (exit status, stdout, stderr). SystemExit counts as its
    code; any other exception propagates (a traceback breaks the contract)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), time_bound():
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return int(code or 0), out.getvalue(), err.getvalue()


def error_lines(stderr: str, prog: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith(f"{prog}: error:")]


#: JSON strings that stand for documented non-finite values
DOCUMENTED_STRINGS = {"inf", "-inf"}


def non_finite_fields(value, path: str = "") -> list[str]:
    """Where a JSON document holds a NaN or inf number (json.loads gives them as floats)."""
    if isinstance(value, float) and not math.isfinite(value):
        return [path or "<root>"]
    if isinstance(value, dict):
        return [p for k, v in value.items() for p in non_finite_fields(v, f"{path}.{k}")]
    if isinstance(value, list):
        return [p for i, v in enumerate(value) for p in non_finite_fields(v, f"{path}[{i}]")]
    return []


def check_cli_contract(code: int, stdout: str, stderr: str, prog: str, workdir: Path,
                       before: set[str], json_out: bool = True) -> dict | None:
    """The contract of one CLI call (see the module docstring). Returns the JSON summary of
    a call that produced one."""
    with contextlib.suppress(InvalidArgument):          # outside a hypothesis test
        event(f"exit status {code}")
    assert "Traceback" not in stderr, stderr
    leftovers = [p for p in os.listdir(workdir) if p.endswith((".tmp", ".probe"))]
    assert not leftovers, f"temporary files left behind: {leftovers}"
    if code == 2:
        lines = error_lines(stderr, prog)
        assert len(lines) == 1, f"exit 2 needs one error line, got: {stderr!r}"
        assert set(os.listdir(workdir)) == before, \
            f"a refused call wrote {set(os.listdir(workdir)) - before}"
        return None
    assert code in (0, 1, 3), f"exit status {code}: {stderr!r}"
    if code == 3:
        assert len(error_lines(stderr, prog)) == 1, stderr
        return None
    if not json_out:
        return None
    doc = json.loads(stdout)
    bad = non_finite_fields(doc)
    assert not bad, f"non-finite numbers in the JSON at {bad}"
    if code == 1 or doc.get("converged") is False:
        assert code == 1, "converged false must exit with status 1"
        assert doc.get("message"), "converged false must come with a message"
    for key, val in doc.items():
        assert not (isinstance(val, str) and _non_finite_text(val)) or \
            val in DOCUMENTED_STRINGS, f"undocumented non-finite value {key} = {val!r}"
    return doc


def _non_finite_text(text: str) -> bool:
    """A string that stands for a non-finite number ("nan", "Infinity", ...)."""
    try:
        return not math.isfinite(float(text))
    except ValueError:
        return False
