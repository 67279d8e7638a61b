"""The particle kernels' building blocks: the generator's laws, the tournament tree, and the
1D DSMC candidate windows, each against an independent computation."""

import math

import numpy as np
import pytest
from scipy import stats

from particles.kernels.dsmc import (
    CELL_REACH,
    dsmc_ring_chunk,
    ring_cell_ranges,
    ring_windows,
    sort_ring,
)
from particles.kernels.rng import ZIGGURAT_R, fill_standard_normal, fill_uniform, seed_state
from particles.kernels.tournament import tree_build, tree_leaves, tree_set, tree_set_neighbours


def test_splitmix_seeding_matches_reference_values():
    # splitmix64 from state 0: first output 0xE220A8397B1DCDAF (Vigna's reference code)
    assert int(seed_state(0)[0]) == 0xE220A8397B1DCDAF
    assert not np.array_equal(seed_state(1), seed_state(2))


def test_uniform_law():
    u = np.empty(2_000_000)
    fill_uniform(seed_state(3), u)
    assert u.min() >= 0.0 and u.max() < 1.0
    assert stats.kstest(u[:500_000], "uniform").pvalue > 1e-3
    # mean and variance within 5 standard errors
    n = u.size
    assert abs(u.mean() - 0.5) < 5 * math.sqrt(1 / 12 / n)
    assert abs(u.var() - 1 / 12) < 5 * math.sqrt(1 / 180 / n)


def test_standard_normal_law_including_the_tail():
    z = np.empty(4_000_000)
    fill_standard_normal(seed_state(4), z)
    n = z.size
    assert stats.kstest(z[:1_000_000], "norm").pvalue > 1e-3
    assert abs(z.mean()) < 5 / math.sqrt(n)
    assert abs(z.var() - 1) < 5 * math.sqrt(2 / n)
    assert abs(np.mean(z ** 4) - 3) < 5 * math.sqrt(96 / n)
    # the tail beyond the ziggurat's base layer (sampled by Marsaglia's method) and the
    # wedges: counts against the exact probabilities, 5 binomial standard errors
    for a in (1.0, 2.5, ZIGGURAT_R, 4.5):
        p = 2 * stats.norm.sf(a)
        k = np.count_nonzero(np.abs(z) > a)
        assert abs(k - n * p) < 5 * math.sqrt(n * p * (1 - p)) + 1, (a, k, n * p)


def test_generator_is_reproducible_and_stateful():
    a = np.empty(1000)
    b = np.empty(1000)
    s1, s2 = seed_state(9), seed_state(9)
    fill_standard_normal(s1, a)
    fill_standard_normal(s2, b)
    assert np.array_equal(a, b)
    fill_standard_normal(s1, b)
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("n", [1, 2, 3, 7, 200, 1000])
def test_tournament_tree_tracks_the_minimum(n):
    rng = np.random.default_rng(n)
    keys = rng.uniform(size=n)
    m = tree_leaves(n)
    assert m >= n and m & (m - 1) == 0
    node_key = np.empty(2 * m)
    node_item = np.empty(2 * m, dtype=np.int64)
    tree_build(keys, n, node_key, node_item)
    for step in range(3000):
        assert node_key[1] == keys.min() and node_item[1] == np.argmin(keys)
        p = int(rng.integers(n))
        if step % 2 or n < 3:
            keys[p] = rng.uniform() if step % 5 else np.inf
            tree_set(node_key, node_item, p, keys[p])
        else:                     # the three neighbours of a ring collision, with wrap
            new = rng.uniform(size=3)
            new[1] = np.inf
            for d, key in zip((-1, 0, 1), new, strict=True):
                keys[(p + d) % n] = key
            tree_set_neighbours(node_key, node_item, p, n, new[0], new[1], new[2])


def test_tournament_ties_go_to_the_lowest_item():
    keys = np.array([3.0, 1.0, 2.0, 1.0, 1.0])
    m = tree_leaves(5)
    nk, ni = np.empty(2 * m), np.empty(2 * m, dtype=np.int64)
    tree_build(keys, 5, nk, ni)
    assert ni[1] == 1
    tree_set(nk, ni, 1, 5.0)
    assert ni[1] == 3


@pytest.mark.parametrize("n, length, l", [(50, 10.0, 0.3), (500, 100.0, 2.0),
                                          (40, 10.0, 5.0), (3, 10.0, 1.0), (2, 1.0, 0.5)])
def test_ring_windows_equal_brute_force_minimum_image(n, length, l):
    rng = np.random.default_rng(n)
    x = rng.uniform(0, length, n)
    x[: n // 5] = rng.uniform(0, 0.1, n // 5)         # clusters, also across the seam
    x[n // 5: n // 3] = rng.uniform(length - 0.1, length, n // 3 - n // 5)
    v = np.arange(n, dtype=float)
    sort_ring(x, v, length)
    assert np.all(np.diff(x) >= 0) and x[0] >= 0 and x[-1] < length
    back = np.empty(n, dtype=np.int64)
    front = np.empty(n, dtype=np.int64)
    ring_windows(x, length, l, back, front)
    for k in range(n):
        d = np.abs(x - x[k])
        d = np.minimum(d, length - d)
        expected = set(np.flatnonzero(d < l)) - {k}
        got = {j % n for j in range(back[k], front[k] + 1)} - {k}
        if front[k] - back[k] >= n - 1:              # window covers the ring
            got = set(range(n)) - {k}
        assert got == expected, k


def _cell_ranges(x, length, l):
    n = len(x)
    n_cells = min(int(CELL_REACH * length / l), n)
    cell_of = np.empty(n, dtype=np.int64)
    first = np.empty(n_cells + 2 * CELL_REACH + 1, dtype=np.int64)
    ring_cell_ranges(x, length, n_cells, CELL_REACH, cell_of, np.empty(n + 1, dtype=np.int64),
                     first)
    return [(first[c], first[c + 2 * CELL_REACH + 1]) for c in cell_of]


@pytest.mark.parametrize("n, length, l", [(50, 10.0, 0.3), (500, 100.0, 2.0),
                                          (40, 10.0, 2.0), (400, 10.0, 0.05)])
def test_ring_cell_ranges_hold_every_candidate_once(n, length, l):
    """The extended index range of each particle holds k and all its candidates (minimum
    image distance < l), each exactly once, and the position at the extended index (x shifted
    by -L or +L across the seam) is the minimum image."""
    rng = np.random.default_rng(n)
    x = rng.uniform(0, length, n)
    x[: n // 4] = rng.uniform(length - 0.2, length + 0.2, n // 4) % length    # seam cluster
    v = np.zeros(n)
    sort_ring(x, v, length)
    for k, (low, high) in enumerate(_cell_ranges(x, length, l)):
        ext = np.arange(low, high)
        assert len(ext) <= n and k in ext
        pos = x[ext % n] + length * np.floor_divide(ext, n)
        inside = {int(e % n) for e, p in zip(ext, pos, strict=True) if abs(p - x[k]) < l}
        d = np.abs(x - x[k])
        d = np.minimum(d, length - d)
        assert inside == set(np.flatnonzero(d < l)), k


@pytest.mark.parametrize("direct, dt, sampler", [(True, 0.04, "cells"), (False, 0.04, "windows"),
                                                 (True, 0.1, "windows")])
def test_ring_dsmc_samplers_give_the_exact_attempt_law(direct, dt, sampler):
    """One step from a fixed state (no bath, Maxwell, so every attempt collides): the number
    of collisions is a sum of Bernoulli(p_k), p_k = N_l(k) q, with N_l from the windows after
    the move. Both samplers (cells and window-counting) must reproduce its mean. At dt = 0.1
    the cluster's cell range M exceeds 1 / q, so the step falls back to windows."""
    n, length, l = 200, 100.0, 0.5
    rng = np.random.default_rng(5)
    x0 = rng.uniform(0, length, n)
    x0[:30] = rng.uniform(length - 1.0, length + 1.0, 30) % length    # a cluster on the seam
    v0 = rng.normal(size=n)
    q = dt / (2 * 2 * l)
    xm, vm = (x0 + v0 * dt) % length, v0.copy()
    sort_ring(xm, vm, length)
    back = np.empty(n, dtype=np.int64)
    front = np.empty(n, dtype=np.int64)
    ring_windows(xm, length, l, back, front)
    p = np.minimum(front - back, n - 1) * q
    assert p.max() < 1
    counts = []
    for seed in range(3000):
        x, v = x0.copy(), v0.copy()
        stats = np.zeros(7)
        dsmc_ring_chunk(x, v, length, 1.0, 1.0, False, l, math.inf, 1.0, dt, 1, seed, 10,
                        np.zeros(10, dtype=np.int64), stats, direct)
        counts.append(stats[0])
    # which sampler ran: the cell sampler books its bound max_k M_k q, windows max_k p_k
    widest = max(high - low - 1 for low, high in _cell_ranges(xm, length, l))
    booked = widest * q if sampler == "cells" else p.max()
    assert stats[4] == pytest.approx(booked, rel=1e-12)
    mean, sd = np.mean(counts), math.sqrt((p * (1 - p)).sum() / len(counts))
    assert abs(mean - p.sum()) < 4 * sd, (mean, p.sum(), sd)


def test_bucket_sort_wraps_and_sorts_like_numpy():
    from particles.kernels.dsmc import _bucket_sort

    rng = np.random.default_rng(11)
    n, length = 5000, 7.0
    x = rng.uniform(-3.0, length + 3.0, n)          # far outside [0, L): wrapped first
    x[:100] = 1.5                                   # ties and a crowded bucket
    v = x * 10.0 + rng.normal(size=n)               # label each particle by its velocity
    pairs = sorted(zip(np.mod(x, length), v, strict=True), key=lambda p: (p[0], 0))
    _bucket_sort(x, v, length, np.empty(n), np.empty(n), np.empty(n + 1, dtype=np.int64))
    assert np.all(np.diff(x) >= 0) and x[0] >= 0 and x[-1] < length
    assert np.allclose(x, [p[0] for p in pairs], rtol=0, atol=0)
    # every particle keeps its own velocity: the (x, v) pairs are those before the sort (a
    # check of sorted(v) alone would pass for any permutation of the velocities)
    assert sorted(zip(x.tolist(), v.tolist(), strict=True)) == sorted(pairs)


def _reference_ring_step(x, v, length, l, dt, r, rng):
    """One step of the 1D process without a bath, written plainly: move, sort by position,
    then each particle in position order collides with candidate j (distance < l) with
    probability dt |g_kj| / (2 * 2 l), exclusively (Lambda = 1, hard rods). Returns the
    number of collisions."""
    x = (x + v * dt) % length
    order = np.argsort(x, kind="stable")
    x, v = x[order], v[order].copy()
    collisions = 0
    for k in range(len(x)):
        d = np.abs(x - x[k])
        d = np.minimum(d, length - d)
        cand = np.flatnonzero(d < l)
        cand = cand[cand != k]
        w = dt * np.abs(v[k] - v[cand]) / (2 * 2 * l)
        u = rng.uniform()
        if u < w.sum():
            j = cand[np.searchsorted(np.cumsum(w), u, side="right")]
            h = 0.5 * (1 + r) * (v[k] - v[j])
            v[k] -= h
            v[j] += h
            collisions += 1
    return collisions


def test_ring_dsmc_dense_cluster_uses_the_exact_weights():
    """A cluster of slow particles with one fast particle elsewhere: the global bound g_max
    makes N_l q > 1 in the cluster, while the process's own probability, dt sum_j |g_kj| /
    (2A), is small. The step must then not clip, and its mean collision count must equal
    that of the plain reference implementation of the process."""
    n, length, l, dt, r = 100, 50.0, 0.5, 0.1, 0.7
    rng = np.random.default_rng(8)
    x0 = rng.uniform(0, length, n)
    x0[:30] = rng.uniform(length - 0.5, length + 0.5, 30) % length     # on the seam
    v0 = rng.normal(0.0, 1.0, n)
    v0[:30] = rng.normal(0.0, 0.05, 30)
    v0[30] = 6.0
    kernel, reference = [], []
    for seed in range(2000):
        x, v = x0.copy(), v0.copy()
        stats = np.zeros(7)
        dsmc_ring_chunk(x, v, length, r, 1.0, True, l, math.inf, 1.0, dt, 1, seed, 10,
                        np.zeros(10, dtype=np.int64), stats)
        assert stats[3] == 0                       # nothing clipped
        kernel.append(stats[0])
        reference.append(_reference_ring_step(x0, v0, length, l, dt, r, rng))
    spread = v0.max() - v0.min()
    n_l_max = 30 - 1
    assert n_l_max * dt * spread / (4 * l) > 1      # the bound alone would have clipped
    sd = math.sqrt((np.var(kernel) + np.var(reference)) / len(kernel))
    assert abs(np.mean(kernel) - np.mean(reference)) < 4 * sd, (
        np.mean(kernel), np.mean(reference), sd)


def _reference_plane_step(x, v, length, l, dt, r, rng):
    """One 2D step without a bath, written plainly: move, then each particle in label order
    collides with candidate j (minimum image distance < l) with probability
    dt |g_ij| / (2 pi l^2), exclusively (Lambda = 1, hard disks). Returns the collisions."""
    x = (x + v * dt) % length
    v = v.copy()
    collisions = 0
    for i in range(len(x)):
        d = np.abs(x - x[i])
        d = np.minimum(d, length - d)
        cand = np.flatnonzero((d ** 2).sum(axis=1) < l * l)
        cand = cand[cand != i]
        w = dt * np.linalg.norm(v[i] - v[cand], axis=1) / (2 * math.pi * l * l)
        u = rng.uniform()
        if u < w.sum():
            j = cand[np.searchsorted(np.cumsum(w), u, side="right")]
            phi = rng.uniform(0, 2 * math.pi)
            g = np.linalg.norm(v[i] - v[j])
            c = 0.5 * (v[i] + v[j])
            e = np.array([math.cos(phi), math.sin(phi)])
            v[i], v[j] = c + 0.5 * r * g * e, c - 0.5 * r * g * e
            collisions += 1
    return collisions


def test_plane_dsmc_dense_cluster_uses_the_exact_weights():
    """2D version of the dense-cluster test: N_l q > 1 from the global g_max, a small true
    collision probability; no clipping, and the reference's mean collision count."""
    from particles.kernels.dsmc import dsmc_plane_chunk

    n, length, l, dt, r = 60, 10.0, 0.6, 0.05, 0.7
    rng = np.random.default_rng(9)
    x0 = rng.uniform(0, length, (n, 2))
    x0[:25] = rng.uniform(-0.4, 0.4, (25, 2)) % length              # a cluster on the corner
    v0 = rng.normal(0.0, 1.0, (n, 2))
    v0[:25] = rng.normal(0.0, 0.05, (25, 2))
    v0[30] = (8.0, 0.0)
    kernel, reference = [], []
    for seed in range(2000):
        x, v = x0.copy(), v0.copy()
        stats = np.zeros(7)
        dsmc_plane_chunk(x, v, length, r, 1.0, True, l, math.inf, 1.0, dt, 1, seed, 10,
                         np.zeros(10, dtype=np.int64), stats)
        assert stats[3] == 0
        kernel.append(stats[0])
        reference.append(_reference_plane_step(x0, v0, length, l, dt, r, rng))
    spread = np.hypot(*(v0.max(axis=0) - v0.min(axis=0)))
    assert 10 * dt * spread / (2 * math.pi * l * l) > 1      # the bound alone would clip
    sd = math.sqrt((np.var(kernel) + np.var(reference)) / len(kernel))
    assert abs(np.mean(kernel) - np.mean(reference)) < 4 * sd, (
        np.mean(kernel), np.mean(reference), sd)


def test_box_occupancy_is_numpys_histogram_of_x_mod_length():
    from particles.kernels.boxes import box_occupancy
    rng = np.random.default_rng(5)
    for L, nb in ((1.0, 1), (3.7, 7), (2000.0, 100), (1e-3, 1000)):
        x = rng.uniform(-50.0, 50.0, 4000) * L
        x[:40] = np.arange(40) * L / 10.0 - 2 * L        # on the box edges, either sign
        ref = np.bincount(np.minimum((np.mod(x, L) / L * nb).astype(np.int64), nb - 1),
                          minlength=nb)
        assert np.array_equal(box_occupancy(x, L, nb), ref)
