"""numpy's PCG64 stream and its ziggurat normals, inlined in compiled code.

numba's ``Generator.standard_normal`` (what :func:`polyfem.kernels.rng.fill_standard_normals`
calls) reaches the bit generator through a function pointer for every number. Here the
PCG64 state is taken out of the numpy generator, advanced in compiled code, and put back,
so a bulk draw gives *bitwise* the numbers of ``generator.standard_normal(out=out)`` and
leaves the generator in the same state (tests/test_pcg64.py), without the call per number.

PCG64 (O'Neill 2014, "PCG: a family of simple fast space-efficient statistically good
algorithms for random number generation", the XSL-RR 128/64 member as numpy implements
it): the 128-bit LCG state <- state * MULTIPLIER + increment (mod 2^128), then the output
rotr64(hi ^ lo, hi >> 58) of the new state. 128-bit products by one widening multiply in LLVM IR.

Normals: numpy's ziggurat for doubles (Marsaglia & Tsang 2000, "The ziggurat method for
generating random variables", 256 layers, numpy's variant that takes the layer, the sign
and 52 bits from one 64-bit output), with numba's copies of numpy's tables.
"""
from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types, uint64
from numba.extending import intrinsic

try:  # numba's copies of numpy's ziggurat tables (a private module: checked, not assumed)
    from numba.np.random._constants import fi_double, ki_double, wi_double, ziggurat_nor_inv_r, ziggurat_nor_r
    AVAILABLE = len(wi_double) == len(ki_double) == len(fi_double) == 256
except ImportError:  # pragma: no cover - another numba layout: the draw goes through numba's generator
    AVAILABLE = False
    fi_double = wi_double = [1.0] * 256
    ki_double = [0] * 256
    ziggurat_nor_inv_r = ziggurat_nor_r = 1.0

_MULT_HI = np.uint64(0x2360ED051FC65DA4)
_MULT_LO = np.uint64(0x4385DF649FCCF645)
_M32 = np.uint64(0xFFFFFFFF)
_WI = np.asarray(wi_double, dtype=np.float64)
_KI = np.asarray(ki_double, dtype=np.uint64)
_FI = np.asarray(fi_double, dtype=np.float64)
_NOR_R = float(ziggurat_nor_r)
_NOR_INV_R = float(ziggurat_nor_inv_r)


def is_pcg64(generator) -> bool:
    """True if ``generator`` is a numpy Generator on a PCG64 bit generator (and the
    ziggurat tables were found)."""
    return AVAILABLE and type(generator.bit_generator) is np.random.PCG64


def take_state(generator) -> np.ndarray:
    """The PCG64 state of ``generator`` as uint64 (state_hi, state_lo, inc_hi, inc_lo)."""
    st = generator.bit_generator.state["state"]
    s, inc = int(st["state"]), int(st["inc"])
    m = (1 << 64) - 1
    return np.array([s >> 64, s & m, inc >> 64, inc & m], dtype=np.uint64)


def put_state(generator, words: np.ndarray) -> None:
    """Set the PCG64 state of ``generator`` from :func:`take_state`'s layout (the cached
    32-bit half, which normals do not use, is kept)."""
    full = generator.bit_generator.state
    hi, lo, ihi, ilo = (int(w) for w in words)
    full["state"] = {"state": (hi << 64) | lo, "inc": (ihi << 64) | ilo}
    generator.bit_generator.state = full


@intrinsic
def _mulhi(typingctx, a, b):
    """High 64 bits of the 128-bit product a b (uint64): one widening multiply in LLVM IR
    (numba has no 128-bit integer type)."""
    sig = types.uint64(types.uint64, types.uint64)

    def codegen(context, builder, signature, args):
        i128 = ir.IntType(128)
        p = builder.mul(builder.zext(args[0], i128), builder.zext(args[1], i128))
        return builder.trunc(builder.lshr(p, ir.Constant(i128, 64)), ir.IntType(64))

    return sig, codegen


@njit(cache=True, nogil=True)
def mulhi_reference(a, b):
    """The same high half from 32-bit halves (checks :func:`_mulhi`)."""
    a0 = a & _M32
    a1 = a >> uint64(32)
    b0 = b & _M32
    b1 = b >> uint64(32)
    p00 = a0 * b0
    p01 = a0 * b1
    p10 = a1 * b0
    mid = (p00 >> uint64(32)) + (p01 & _M32) + (p10 & _M32)
    return a1 * b1 + (p01 >> uint64(32)) + (p10 >> uint64(32)) + (mid >> uint64(32))


@njit(cache=True, nogil=True)
def mulhi(a, b):
    """:func:`_mulhi` callable from Python (tests)."""
    return _mulhi(a, b)


@njit(cache=True, nogil=True, inline="always")
def _step(hi, lo, ihi, ilo):
    """The PCG64 state after (hi, lo): (hi', lo') = (hi, lo) MULTIPLIER + (ihi, ilo)."""
    nlo = lo * _MULT_LO
    nhi = _mulhi(lo, _MULT_LO) + lo * _MULT_HI + hi * _MULT_LO
    nlo2 = nlo + ilo
    carry = uint64(1) if nlo2 < nlo else uint64(0)
    return nhi + ihi + carry, nlo2


@njit(cache=True, nogil=True, inline="always")
def _output(hi, lo):
    """XSL-RR: rotr64(hi ^ lo, hi >> 58)."""
    x = hi ^ lo
    rot = hi >> uint64(58)
    return (x >> rot) | (x << ((uint64(64) - rot) & uint64(63)))


@njit(cache=True, nogil=True)
def next_uint64(st):
    """Advance the PCG64 state st (uint64 array: state_hi, state_lo, inc_hi, inc_lo) and
    return its next 64-bit output (numpy's ``random_raw``)."""
    st[0], st[1] = _step(st[0], st[1], st[2], st[3])
    return _output(st[0], st[1])


@njit(cache=True, nogil=True)
def fill_from_state(st, out):
    """Fill the C-contiguous 2-D array out in memory order with standard normals from the
    PCG64 state st (advanced in place), as numpy's ``random_standard_normal``: the fast
    path inline with the state in registers, the rare wedge and tail draws below."""
    hi = st[0]
    lo = st[1]
    ihi = st[2]
    ilo = st[3]
    flat = out.reshape(out.size)
    for k in range(flat.size):
        while True:
            hi, lo = _step(hi, lo, ihi, ilo)
            r = _output(hi, lo)
            idx = np.int64(r & uint64(0xFF))
            r = r >> uint64(8)
            rabs = (r >> uint64(1)) & uint64(0x000FFFFFFFFFFFFF)
            x = np.float64(np.int64(rabs)) * _WI[idx]  # rabs < 2^52: the signed conversion is exact
            if r & uint64(1):
                x = -x
            if rabs < _KI[idx]:
                flat[k] = x
                break
            if idx == 0:
                done = False
                while not done:
                    hi, lo = _step(hi, lo, ihi, ilo)
                    u1 = np.float64(np.int64(_output(hi, lo) >> uint64(11))) * (1.0 / 9007199254740992.0)
                    hi, lo = _step(hi, lo, ihi, ilo)
                    u2 = np.float64(np.int64(_output(hi, lo) >> uint64(11))) * (1.0 / 9007199254740992.0)
                    xx = -_NOR_INV_R * np.log1p(-u1)
                    yy = -np.log1p(-u2)
                    if yy + yy > xx * xx:
                        flat[k] = -(_NOR_R + xx) if (rabs >> uint64(8)) & uint64(1) else _NOR_R + xx
                        done = True
                break
            hi, lo = _step(hi, lo, ihi, ilo)
            u = np.float64(np.int64(_output(hi, lo) >> uint64(11))) * (1.0 / 9007199254740992.0)
            if ((_FI[idx - 1] - _FI[idx]) * u + _FI[idx]) < np.exp(-0.5 * x * x):
                flat[k] = x
                break
    st[0] = hi
    st[1] = lo


def fill_standard_normals_pcg64(generator, out: np.ndarray) -> None:
    """``generator.standard_normal(out=out)`` for a PCG64 generator, bitwise, in compiled
    code; the generator's state advances as numpy's would."""
    st = take_state(generator)
    fill_from_state(st, out)
    put_state(generator, st)
