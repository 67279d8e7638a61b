"""Tournament (winner) tree over event times: the minimum of N keys in O(1), an update in
O(log N) with early exit.

Layout: M = the smallest power of two >= N leaves; node q has children 2q and 2q+1, the root
is node 1 and leaf p is node M + p (padding leaves hold +inf). Each node stores the key and
the item of the smaller of its children (ties go left), so an update walks from its leaf
towards the root recomputing one node per level, without branches on the keys (a climb
of fixed length log2 M is cheaper than an early exit mispredicted at a random level); the
three keys a ring collision changes share one climb.
Compared with an indexed binary heap this needs no position map and touches one contiguous
pair of nodes per level.
"""

import numpy as np
from numba import njit


@njit(cache=True)
def tree_leaves(n):
    """M: the number of leaves of a tree for n items."""
    m = 1
    while m < n:
        m *= 2
    return m


@njit(cache=True)
def tree_build(keys, n, node_key, node_item):
    """Build the tree of keys[:n] (node arrays of length 2 M)."""
    m = node_key.shape[0] // 2
    for p in range(m):
        node_key[m + p] = keys[p] if p < n else np.inf
        node_item[m + p] = p
    for q in range(m - 1, 0, -1):
        a = 2 * q
        if node_key[a + 1] < node_key[a]:
            a += 1
        node_key[q] = node_key[a]
        node_item[q] = node_item[a]


@njit(inline="always")
def tree_set_range(node_key, node_item, lo, hi):
    """Restore the tree after the leaves of items lo..hi (consecutive) were written: one climb
    for the range (at most two nodes per level), instead of one climb per item. Once the
    range is one node, the climb carries its winner in registers and only loads siblings."""
    m = node_key.shape[0] // 2
    a = (m + lo) >> 1
    b = (m + hi) >> 1
    while a < b:
        for q in range(a, b + 1):
            c = 2 * q
            c += np.int64(node_key[c + 1] < node_key[c])
            node_key[q] = node_key[c]
            node_item[q] = node_item[c]
        a >>= 1
        b >>= 1
    c = 2 * a
    c += np.int64(node_key[c + 1] < node_key[c])
    key = node_key[c]
    item = node_item[c]
    q = a
    while q >= 1:
        node_key[q] = key
        node_item[q] = item
        s = q ^ 1
        sibling_key = node_key[s]
        sibling_item = node_item[s]
        # ties go left: a left sibling (q odd) wins ties, a right one (q even) does not.
        # Selected with arithmetic, not `x if c else y`: LLVM turns that into a jump (the
        # load of the sibling's item is conditional), mispredicted at about half the levels
        take = np.int64(sibling_key < key) | (np.int64(sibling_key == key) & (q & 1))
        item ^= (item ^ sibling_item) & -take
        key = min(key, sibling_key)        # equal keys: either is the key
        q >>= 1


@njit(inline="always")
def tree_set_neighbours(node_key, node_item, p, n, key_left, key_mid, key_right):
    """Give items p-1, p, p+1 (cyclic over n items) their new keys and restore the tree."""
    m = node_key.shape[0] // 2
    pm = p - 1 if p > 0 else n - 1
    pp = p + 1 if p + 1 < n else 0
    node_key[m + pm] = key_left
    node_key[m + p] = key_mid
    node_key[m + pp] = key_right
    if 0 < p < n - 1:
        tree_set_range(node_key, node_item, pm, pp)
    elif p == 0:
        tree_set_range(node_key, node_item, 0, pp)
        tree_set_range(node_key, node_item, pm, pm)
    else:
        tree_set_range(node_key, node_item, pm, p)
        tree_set_range(node_key, node_item, pp, pp)


@njit(cache=True)
def tree_set(node_key, node_item, p, key):
    """Give item p the key ``key`` and restore the tree."""
    node_key[node_key.shape[0] // 2 + p] = key
    tree_set_range(node_key, node_item, p, p)
