"""Test-wide settings: the hypothesis profiles of the contract tests (tests/contract.py).

``default``: 50 examples per entry point (the test budget); ``long``: 2000, selected with
``pytest --hypothesis-profile=long``."""

from hypothesis import settings

settings.register_profile("default", max_examples=50, deadline=None)
settings.register_profile("long", max_examples=2000, deadline=None)
settings.load_profile("default")
