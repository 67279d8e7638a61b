"""Numba kernels: pure functions on arrays, one copy of each.

Every kernel acts on a batch of independent velocity rows ``P[row, k]`` (one row per x cell in
the phase-space solver, a single row in the homogeneous solver).
"""
