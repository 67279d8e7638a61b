"""Validation and benchmarks: the only package that may import both kinetic and particles."""
