"""Numba kernels of the particle codes (pure functions on arrays).

Random numbers inside kernels come from numba's generator, seeded at the start of every chunk
from the run's numpy Generator, so runs are reproducible by seed and resumable bit for bit.
"""
