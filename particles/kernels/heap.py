"""Indexed binary min-heap over event keys (one key per neighbour pair): O(log N) updates."""

from numba import njit


@njit(cache=True)
def _swap(heap, pos, a, b):
    ia = heap[a]
    ib = heap[b]
    heap[a] = ib
    heap[b] = ia
    pos[ib] = a
    pos[ia] = b


@njit(cache=True)
def sift_down(keys, heap, pos, i, n):
    while True:
        left = 2 * i + 1
        if left >= n:
            return
        m = left
        if left + 1 < n and keys[heap[left + 1]] < keys[heap[left]]:
            m = left + 1
        if keys[heap[m]] < keys[heap[i]]:
            _swap(heap, pos, i, m)
            i = m
        else:
            return


@njit(cache=True)
def sift_up(keys, heap, pos, i):
    while i > 0:
        parent = (i - 1) // 2
        if keys[heap[i]] < keys[heap[parent]]:
            _swap(heap, pos, i, parent)
            i = parent
        else:
            return


@njit(cache=True)
def heap_build(keys, heap, pos):
    n = keys.shape[0]
    for i in range(n):
        heap[i] = i
        pos[i] = i
    for i in range(n // 2 - 1, -1, -1):
        sift_down(keys, heap, pos, i, n)


@njit(cache=True)
def heap_update(keys, heap, pos, item, new_key):
    old = keys[item]
    keys[item] = new_key
    if new_key < old:
        sift_up(keys, heap, pos, pos[item])
    else:
        sift_down(keys, heap, pos, pos[item], keys.shape[0])
