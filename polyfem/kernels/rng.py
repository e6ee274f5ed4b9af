"""Compiled random numbers: the bulk draw of the thermal noise from numpy generators,
and a tiny splitmix64 normal generator for Brownian-bridge refinement.

:func:`fill_standard_normals` draws from a realization's own numpy ``Generator``
inside compiled code: numba implements ``Generator.standard_normal`` with numpy's
ziggurat on the generator's own bit generator, so it writes *bitwise* the numbers of
``generator.standard_normal(out=out)`` and leaves the generator in the same state
(tests/test_seeding.py), at about a third of numpy's cost per normal.

The main thermal noise comes from numpy ``Generator`` streams (one per
realization, spawned from the run's ``SeedSequence``) and is passed to the
kernels as arrays. Only when a step is rejected and split do the kernels need
extra normals (the Brownian-bridge midpoints); those come from this
generator, whose 64-bit state is stored per realization and saved with it, so
rejections are reproducible whatever the batching or executor.

splitmix64: Steele, Lea & Flood (2014), "Fast splittable pseudorandom number
generators"; normals by Box-Muller. numpy twin: :func:`splitmix64_normals_py`.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, uint64

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True, nogil=True)
def fill_standard_normals(generator, out):
    """Fill the C-contiguous 2-D array ``out`` in memory order with standard normals from
    the numpy ``generator`` (as ``generator.standard_normal(out=out)``)."""
    for i in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[i, j] = generator.standard_normal()


@njit(cache=True, nogil=True)
def _next(state):
    """Advance the state (array of one uint64) and return the next 64-bit output."""
    z = state[0] + uint64(0x9E3779B97F4A7C15)
    state[0] = z
    z = (z ^ (z >> uint64(30))) * uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> uint64(27))) * uint64(0x94D049BB133111EB)
    return z ^ (z >> uint64(31))


@njit(cache=True, nogil=True)
def _uniform(state):
    """Uniform in (0, 1): 53 random bits, never exactly 0."""
    return ((_next(state) >> uint64(11)) + 0.5) * (1.0 / 9007199254740992.0)


@njit(cache=True, nogil=True)
def fill_normals(state, out):
    """Fill ``out`` with standard normals (Box-Muller, pairs)."""
    n = out.shape[0]
    i = 0
    while i < n:
        u1 = _uniform(state)
        u2 = _uniform(state)
        r = math.sqrt(-2.0 * math.log(u1))
        out[i] = r * math.cos(2.0 * math.pi * u2)
        if i + 1 < n:
            out[i + 1] = r * math.sin(2.0 * math.pi * u2)
        i += 2


def splitmix64_normals_py(seed: int, n: int) -> np.ndarray:
    """Pure-Python twin of :func:`fill_normals` starting from state ``seed``."""
    mask = (1 << 64) - 1
    state = seed & mask

    def nxt():
        nonlocal state
        state = (state + 0x9E3779B97F4A7C15) & mask
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        return z ^ (z >> 31)

    out = np.empty(n)
    i = 0
    while i < n:
        u1 = ((nxt() >> 11) + 0.5) / 9007199254740992.0
        u2 = ((nxt() >> 11) + 0.5) / 9007199254740992.0
        r = math.sqrt(-2.0 * math.log(u1))
        out[i] = r * math.cos(2.0 * math.pi * u2)
        if i + 1 < n:
            out[i + 1] = r * math.sin(2.0 * math.pi * u2)
        i += 2
    return out
