"""The particle codes' random numbers, generated inside the kernels.

Generator: xoshiro256++ (Blackman and Vigna 2019; period 2^256 - 1), its 256-bit state seeded
from one 64-bit seed by splitmix64, as its authors recommend. A chunk of a simulation is
seeded from the run's numpy Generator, so runs stay reproducible by seed and resumable from
the Generator's state.

Deviates:
- ``uniform``: 53-bit doubles in [0, 1), (u64 >> 11) * 2^-53;
- ``standard_normal``: the Marsaglia-Tsang ziggurat with 256 layers (the layout numpy uses):
  the low 8 bits pick a layer, the next bit the sign and 52 bits the abscissa; 98.5 % of the
  draws need one u64 and no transcendental function, the rest are exact rejections (wedges)
  or Marsaglia's exact tail beyond R = 3.6541528853610088.

The state is a uint64 array of length 4 owned by the caller and updated in place; bulk draws
(``fill_*``) keep it in local variables for the loop. Exactness of
the normal law is tested against scipy (tests/particles/test_rng.py).
"""

import math

import numpy as np
from numba import njit, uint64

ZIGGURAT_R = 3.6541528853610088      # start of the tail
ZIGGURAT_V = 0.00492867323399        # area of each layer


def _ziggurat_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(k, w, f) of the 256-layer ziggurat for a 52-bit abscissa (Marsaglia and Tsang 2000):
    accept |x| = j w[i] at once if j < k[i]; f[i] = exp(-x_i^2 / 2) at the layer edges."""
    scale = 2.0 ** 52
    d = ZIGGURAT_R
    t = d
    k = np.zeros(256, dtype=np.int64)
    w = np.zeros(256)
    f = np.zeros(256)
    q = ZIGGURAT_V / math.exp(-0.5 * d * d)
    k[0] = int(d / q * scale)
    k[1] = 0
    w[0] = q / scale
    w[255] = d / scale
    f[0] = 1.0
    f[255] = math.exp(-0.5 * d * d)
    for i in range(254, 0, -1):
        d = math.sqrt(-2.0 * math.log(ZIGGURAT_V / d + math.exp(-0.5 * d * d)))
        k[i + 1] = int(d / t * scale)
        t = d
        f[i] = math.exp(-0.5 * d * d)
        w[i] = d / scale
    return k, w, f


ZIG_K, ZIG_W, ZIG_F = _ziggurat_tables()
_MASK52 = 0x000FFFFFFFFFFFFF


@njit(cache=True)
def seed_state(seed):
    """A xoshiro256++ state from a 64-bit seed (splitmix64 outputs; never all zero)."""
    state = np.empty(4, dtype=np.uint64)
    z = uint64(seed)
    for k in range(4):
        z = z + uint64(0x9E3779B97F4A7C15)
        y = z
        y = (y ^ (y >> uint64(30))) * uint64(0xBF58476D1CE4E5B9)
        y = (y ^ (y >> uint64(27))) * uint64(0x94D049BB133111EB)
        state[k] = y ^ (y >> uint64(31))
    return state


@njit(inline="always")
def _rotl(x, k):
    return (x << uint64(k)) | (x >> uint64(64 - k))


@njit(inline="always")
def xoshiro_step(s0, s1, s2, s3):
    """One xoshiro256++ step on a state held in four local variables (registers): returns
    (64 random bits, s0, s1, s2, s3). Loops that draw many numbers keep the state local and
    store it once at the end, because a store and reload through the state array on every
    draw would chain each draw to the last through memory."""
    result = _rotl(s0 + s3, 23) + s0
    t = s1 << uint64(17)
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = _rotl(s3, 45)
    return result, s0, s1, s2, s3


@njit(inline="always")
def _to_unit(bits):
    return (bits >> uint64(11)) * (1.0 / 9007199254740992.0)


@njit(inline="always")
def ziggurat_step(s0, s1, s2, s3):
    """A N(0, 1) deviate by the 256-layer ziggurat (exact: wedges and tail by rejection) on a
    local state: returns (x, s0, s1, s2, s3). The sign is applied without a branch (a random
    branch would be mispredicted half the time)."""
    x = 0.0
    while True:
        bits, s0, s1, s2, s3 = xoshiro_step(s0, s1, s2, s3)
        layer = np.int64(bits & uint64(0xFF))
        j = np.int64((bits >> uint64(9)) & uint64(_MASK52))
        sign = 1.0 - 2.0 * np.float64((bits >> uint64(8)) & uint64(1))
        x = sign * (j * ZIG_W[layer])
        if j < ZIG_K[layer]:
            break
        if layer == 0:
            # Marsaglia's tail: x = R + e1 / R accepted when 2 e2 > (e1 / R)^2
            b1, s0, s1, s2, s3 = xoshiro_step(s0, s1, s2, s3)
            b2, s0, s1, s2, s3 = xoshiro_step(s0, s1, s2, s3)
            xx = -math.log1p(-_to_unit(b1)) / ZIGGURAT_R
            yy = -math.log1p(-_to_unit(b2))
            if yy + yy > xx * xx:
                x = sign * (ZIGGURAT_R + xx)
                break
        else:
            b1, s0, s1, s2, s3 = xoshiro_step(s0, s1, s2, s3)
            if ((ZIG_F[layer - 1] - ZIG_F[layer]) * _to_unit(b1) + ZIG_F[layer]
                    < math.exp(-0.5 * x * x)):
                break
    return x, s0, s1, s2, s3


@njit(inline="always")
def next_u64(state):
    """The next 64 random bits (xoshiro256++), the state in its array."""
    result, state[0], state[1], state[2], state[3] = xoshiro_step(
        state[0], state[1], state[2], state[3])
    return result


@njit(inline="always")
def uniform(state):
    """A double uniform in [0, 1) with 53 random bits."""
    return _to_unit(next_u64(state))


@njit(inline="always")
def standard_normal(state):
    """A N(0, 1) deviate (:func:`ziggurat_step`), the state in its array."""
    x, state[0], state[1], state[2], state[3] = ziggurat_step(
        state[0], state[1], state[2], state[3])
    return x


@njit(cache=True)
def fill_uniform(state, out):
    """out[:] = uniform deviates, in the order :func:`uniform` would draw them."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for k in range(out.shape[0]):
        bits, s0, s1, s2, s3 = xoshiro_step(s0, s1, s2, s3)
        out[k] = _to_unit(bits)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3


@njit(cache=True)
def fill_standard_normal(state, out):
    """out[:] = standard normal deviates, in the order :func:`standard_normal` would draw
    them (3-4 ns each here, against 11 ns one at a time through the state array)."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for k in range(out.shape[0]):
        out[k], s0, s1, s2, s3 = ziggurat_step(s0, s1, s2, s3)
    state[0], state[1], state[2], state[3] = s0, s1, s2, s3
