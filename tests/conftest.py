"""Test-wide settings: the hypothesis profiles of the contract tests (tests/contract.py).

``default``: 50 examples per entry point, derandomized (the same examples on every run, so a
test run and CI are reproducible); ``long``: 2000 random examples, the search for new failures,
selected with ``pytest --hypothesis-profile=long``."""

from hypothesis import settings

settings.register_profile("default", max_examples=50, deadline=None, derandomize=True,
                          database=None)
settings.register_profile("long", max_examples=2000, deadline=None)
settings.load_profile("default")
