"""Batched Metropolis chain step: realizations as the innermost (SIMD) array axis.

The same step as :func:`polyfem.kernels.metropolis._run_one_strain` (the
Metropolis-adjusted backward-Euler proposal along the chain coordinates, no Newton
solve; docs/model.md section 10.1), for a batch of up to ``LANES`` realizations at
once. Every state array is flat with the lane innermost and a compile-time lane stride
(DOF vectors (n, W), bands node-major (n, 6, W), element records (nel, NF, W); see the
layout note below), and every loop -- the impulse, the block-Cholesky factorisations
and solves, the chain update, the element loop with the force, energy and material band
K_m, the reverse increment -- runs over the lanes innermost, so LLVM vectorises across
realizations (checked with the loop-vectorize remarks: width 4 on AVX-512 hardware,
LLVM's preferred 256-bit width; docs/benchmarks.md).

Each lane performs the IEEE operations of the single-realization kernel in the same
order (fastmath off, no contraction into FMAs), so a lane gives *bitwise* the numbers
of ``_run_one_strain`` for the same noise rows (tests/test_metropolis_batched.py).
Terms that the single kernel multiplies by an exact zero (the off-diagonal entries of
the linear law's section tangent, the zero entries of the curvature gradient, the empty
diagonals of the drag and noise bands) are left out; they could only change the sign
of an exact zero.

Work done once per step instead of twice (exactly):

* the strain gradients B_e(y), the force, the energy and K_m(y) come from one element
  loop (the single kernel recomputes B_e in ``beam_force`` and ``material_band``);
* h K_m(y) is formed once for both Sigma(y) and J(y), and both are built, factored and
  their log dets summed node by node right behind the element loop (one pass over the
  bands instead of four); the factors at y become those at x on acceptance (as in the
  single kernel);
* log det Sigma and log det J take one log each of the product of their pivots
  (metropolis._log_det_factor: exact rescaling by powers of two), not one per node;
* when every lane accepts, the proposal and state buffers are swapped, not copied.

Scope: isotropic friction, Reissner strains with the built-in linear law (MODE_FAST),
fixed DOFs on node 0 (free and grafted ends; the caller's ``strain_proposal``).
Anything else (anisotropic friction, the chord measure, a custom law, the Cartesian
Newton proposal) is passed on unchanged to :func:`polyfem.kernels.metropolis.run_block`.
cos and sin of the mean section rotations are polynomials (polyfem.kernels.trig, as in
every 2-D kernel) evaluated in lane loops; the two logs of the log dets, and erfc and the
log of the acceptance test, stay libm calls per lane.
"""
from __future__ import annotations

import math
import threading

import numpy as np
from numba import get_num_threads, njit, prange

from . import metropolis
from .element import MODE_FAST
from .metropolis import (
    C_INDEF,
    C_NEWTON,
    C_REJECT,
    C_STEPS,
    N_COUNTERS,
    STATUS_FAILED,
    STATUS_OK,
    anchor_weights,
    free_ends,
    log_det_finish,
    log_det_node_wild,
    log_det_step,
)
from .trig import REDUCE_LIMIT, cos_sin_reduced

#: realizations per SIMD batch: the stride of the lane axis (a compile-time constant, so
#: that every offset within a lane loop is a constant and LLVM can prove the lanes
#: independent); a batch may use fewer lanes
LANES = 8
#: the stride of the wide variant: this module compiled a second time (:func:`_wide`) for
#: batches of at least WIDE_FROM realizations. Twice the lanes give each block-Cholesky
#: node step (a latency-bound chain of square roots and divisions) twice the independent
#: chains to overlap (docs/benchmarks.md)
WIDE_LANES = 16
WIDE_FROM = 12
#: ... for chains of at most this many elements: beyond, the doubled working set of the
#: lane-strided bands leaves the caches and the wide stride is slower (measured in
#: docs/benchmarks.md, "Two lane strides")
WIDE_MAX_ELEMENTS = 200
#: the lane stride of this compilation (LANES, or WIDE_LANES in the wide variant)
W = int(globals().get("_LANE_STRIDE", LANES))
U = np.uint64  # lane loops index with unsigned integers: no negative-index wraparound,
#                which would hide the affine addresses from the vectoriser

# Layouts (flat float64 arrays, lane innermost):
#   DOF vector v (n, W):             v[d W + ln]
#   lower band ab[r, c] (6, n, W):   node-major, column c, row r at (6 c + r) W + ln
#   element record (nel, NF, W):     field f of element e at (NF e + f) W + ln
NF = 15
E_CC, E_SC, E_CI, E_SI, E_HB, E_HA, E_C, E_S, E_FZ0, E_FZ1, E_FZ2, E_M, E_EN, E_ANG, E_PN = (
    np.uint64(f * W) for f in range(NF))
# E_CC, E_SC: cos, sin of the mean section rotation as kept by the chain update;
# E_C, E_S: as recomputed from the state (the two differ in the last bit);
# E_CI, E_SI, E_HB, E_HA: c/l0, s/l0, b/2, a/2, the strain-gradient data of B_e;
# E_FZ*, E_M, E_EN: the element force in reduced coordinates and its energy (scratch);
# E_ANG, E_PN: the mean rotation from the state and as updated by the chain update

_opts = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_opts, inline="always")
def _cholesky_lane(ab, o, p, ln, i):
    """Node i's step of :func:`polyfem.kernels.banded.cholesky_block3` for lane ln (node
    i's columns at o, the previous node's at p; nodes 0 .. i - 1 factored already), in
    place; returns False where a pivot is not positive (the factor is then garbage)."""
    s00 = ab[o + ln]
    s10 = ab[o + U(W) + ln]
    s20 = ab[o + U(2 * W) + ln]
    s11 = ab[o + U(6 * W) + ln]
    s21 = ab[o + U(7 * W) + ln]
    s22 = ab[o + U(12 * W) + ln]
    if i > 0:
        # previous diagonal factor (reciprocal diagonal) and the coupling block
        i00 = ab[p + ln]
        p10 = ab[p + U(W) + ln]
        p20 = ab[p + U(2 * W) + ln]
        i11 = ab[p + U(6 * W) + ln]
        p21 = ab[p + U(7 * W) + ln]
        i22 = ab[p + U(12 * W) + ln]
        m00 = ab[p + U(3 * W) + ln] * i00
        m01 = (ab[p + U(8 * W) + ln] - m00 * p10) * i11
        m02 = (ab[p + U(13 * W) + ln] - m00 * p20 - m01 * p21) * i22
        m10 = ab[p + U(4 * W) + ln] * i00
        m11 = (ab[p + U(9 * W) + ln] - m10 * p10) * i11
        m12 = (ab[p + U(14 * W) + ln] - m10 * p20 - m11 * p21) * i22
        m20 = ab[p + U(5 * W) + ln] * i00
        m21 = (ab[p + U(10 * W) + ln] - m20 * p10) * i11
        m22 = (ab[p + U(15 * W) + ln] - m20 * p20 - m21 * p21) * i22
        ab[p + U(3 * W) + ln] = m00
        ab[p + U(8 * W) + ln] = m01
        ab[p + U(13 * W) + ln] = m02
        ab[p + U(4 * W) + ln] = m10
        ab[p + U(9 * W) + ln] = m11
        ab[p + U(14 * W) + ln] = m12
        ab[p + U(5 * W) + ln] = m20
        ab[p + U(10 * W) + ln] = m21
        ab[p + U(15 * W) + ln] = m22
        s00 -= m00 * m00 + m01 * m01 + m02 * m02
        s10 -= m10 * m00 + m11 * m01 + m12 * m02
        s20 -= m20 * m00 + m21 * m01 + m22 * m02
        s11 -= m10 * m10 + m11 * m11 + m12 * m12
        s21 -= m20 * m10 + m21 * m11 + m22 * m12
        s22 -= m20 * m20 + m21 * m21 + m22 * m22
    r00 = 1.0 / math.sqrt(s00)
    l10 = s10 * r00
    l20 = s20 * r00
    t1 = s11 - l10 * l10
    r11 = 1.0 / math.sqrt(t1)
    l21 = (s21 - l20 * l10) * r11
    t2 = s22 - l20 * l20 - l21 * l21
    r22 = 1.0 / math.sqrt(t2)
    ab[o + ln] = r00
    ab[o + U(W) + ln] = l10
    ab[o + U(2 * W) + ln] = l20
    ab[o + U(6 * W) + ln] = r11
    ab[o + U(7 * W) + ln] = l21
    ab[o + U(12 * W) + ln] = r22
    return (s00 > 0.0) & (t1 > 0.0) & (t2 > 0.0) & (t2 < np.inf)


@njit(**_opts)
def _cholesky_nodes(sig, jac, i, ok_s, ok_j, nl):
    """Node i's step of both factorisations, lane by lane, in one lane loop: each node's
    step is a chain of dependent operations (three square roots and divisions in a row),
    and the two independent chains interleave. ok_s, ok_j (W,) cleared where a pivot is
    not positive."""
    o = U(18 * W * i)
    # the previous node (used only for i > 0; unconditional, so that every offset in the
    # lane loop is o plus a constant and the lanes provably independent)
    p = o - U(18 * W)
    for ln in range(U(nl)):
        ok_s[ln] = ok_s[ln] & _cholesky_lane(sig, o, p, ln, i)
        ok_j[ln] = ok_j[ln] & _cholesky_lane(jac, o, p, ln, i)


@njit(**_opts)
def _block3_forward(ab, x, n, nl):
    """:func:`polyfem.kernels.banded.cholesky_forward_block3` lane by lane, x in place."""
    m = n // 3
    for i in range(m):
        o = U(18 * W * i)
        p = o - U(18 * W)  # used only for i > 0 (see _block3_cholesky)
        xo = U(3 * W * i)
        xp = xo - U(3 * W)
        for ln in range(U(nl)):
            b0 = x[xo + ln]
            b1 = x[xo + U(W) + ln]
            b2 = x[xo + U(2 * W) + ln]
            if i > 0:
                y0p = x[xp + ln]
                y1p = x[xp + U(W) + ln]
                y2p = x[xp + U(2 * W) + ln]
                b0 -= (ab[p + U(3 * W) + ln] * y0p + ab[p + U(8 * W) + ln] * y1p
                       + ab[p + U(13 * W) + ln] * y2p)
                b1 -= (ab[p + U(4 * W) + ln] * y0p + ab[p + U(9 * W) + ln] * y1p
                       + ab[p + U(14 * W) + ln] * y2p)
                b2 -= (ab[p + U(5 * W) + ln] * y0p + ab[p + U(10 * W) + ln] * y1p
                       + ab[p + U(15 * W) + ln] * y2p)
            y0 = b0 * ab[o + ln]
            y1 = (b1 - ab[o + U(W) + ln] * y0) * ab[o + U(6 * W) + ln]
            y2 = ((b2 - ab[o + U(2 * W) + ln] * y0 - ab[o + U(7 * W) + ln] * y1)
                  * ab[o + U(12 * W) + ln])
            x[xo + ln] = y0
            x[xo + U(W) + ln] = y1
            x[xo + U(2 * W) + ln] = y2


@njit(**_opts)
def _block3_solve(ab, x, n, nl):
    """:func:`polyfem.kernels.banded.cholesky_solve_block3` lane by lane, x in place."""
    m = n // 3
    _block3_forward(ab, x, n, nl)
    for i in range(m - 1, -1, -1):
        o = U(18 * W * i)
        xo = U(3 * W * i)
        xn = xo + U(3 * W)
        for ln in range(U(nl)):
            c0 = x[xo + ln]
            c1 = x[xo + U(W) + ln]
            c2 = x[xo + U(2 * W) + ln]
            if i < m - 1:
                x0n = x[xn + ln]
                x1n = x[xn + U(W) + ln]
                x2n = x[xn + U(2 * W) + ln]
                c0 -= (ab[o + U(3 * W) + ln] * x0n + ab[o + U(4 * W) + ln] * x1n
                       + ab[o + U(5 * W) + ln] * x2n)
                c1 -= (ab[o + U(8 * W) + ln] * x0n + ab[o + U(9 * W) + ln] * x1n
                       + ab[o + U(10 * W) + ln] * x2n)
                c2 -= (ab[o + U(13 * W) + ln] * x0n + ab[o + U(14 * W) + ln] * x1n
                       + ab[o + U(15 * W) + ln] * x2n)
            x2 = c2 * ab[o + U(12 * W) + ln]
            x1 = (c1 - ab[o + U(7 * W) + ln] * x2) * ab[o + U(6 * W) + ln]
            x0 = (c0 - ab[o + U(W) + ln] * x1 - ab[o + U(2 * W) + ln] * x2) * ab[o + ln]
            x[xo + ln] = x0
            x[xo + U(W) + ln] = x1
            x[xo + U(2 * W) + ln] = x2


@njit(**_opts)
def _quadratic(factor, v, tmp, n, nl, out):
    """out[ln] = v^T A^-1 v = |L^-1 v|^2 per lane (as metropolis._quadratic)."""
    for i in range(U(n * W)):
        tmp[i] = v[i]
    _block3_forward(factor, tmp, n, nl)
    for ln in range(nl):
        out[ln] = 0.0
    for i in range(n):
        o = U(W * i)
        for ln in range(U(nl)):
            out[ln] += tmp[o + ln] * tmp[o + ln]


@njit(**_opts)
def _symmetric_matvec_shared(ab, x, y, nl):
    """y = A x for one symmetric lower band A (6, n) shared by all lanes
    (banded.symmetric_matvec, same order of operations)."""
    n = ab.shape[1]
    for i in range(n):
        d = ab[0, i]
        o = U(W * i)
        for ln in range(U(nl)):
            y[o + ln] = d * x[o + ln]
    for k in range(1, 6):
        for j in range(n - k):
            v = ab[k, j]
            if v == 0.0:
                continue  # y + 0 x == y for finite x: the drag band is mostly empty
            o = U(W * j)
            ok = U(W * (j + k))
            for ln in range(U(nl)):
                y[ok + ln] += v * x[o + ln]
                y[o + ln] += v * x[ok + ln]


@njit(**_opts)
def _symmetric_matvec(ab, x, y, n, nl):
    """y = A x per lane for per-lane symmetric bands (banded.symmetric_matvec)."""
    for i in range(n):
        o = U(W * i)
        b = U(6 * W * i)
        for ln in range(U(nl)):
            y[o + ln] = ab[b + ln] * x[o + ln]
    for k in range(1, 6):
        for j in range(n - k):
            b = U(W * (6 * j + k))
            o = U(W * j)
            ok = U(W * (j + k))
            for ln in range(U(nl)):
                v = ab[b + ln]
                y[ok + ln] += v * x[o + ln]
                y[o + ln] += v * x[ok + ln]


@njit(**_opts)
def _factor_node(cb, c2, km, h, kth, free, i, n, nl, sig, jac, ok_s, ok_j, ldw):
    """Node i's columns of Sigma = kT h (2 C + h K_m) and J = C + h K_m (h K_m formed once
    for both; rows and columns of fixed DOFs those of the identity, as
    banded.identity_rows), their block-Cholesky step and log-det terms
    (metropolis._noise_covariance, metropolis._jacobian), once K_m's node-i columns are
    complete: the factorisations stream behind the element loop."""
    for c in range(3 * i, 3 * i + 3):
        for k in range(6):
            o = U(W * (6 * c + k))
            if free[c] and (c + k >= n or free[c + k]):
                cbv = cb[k, c]
                cc = c2[k, c]
                for ln in range(U(nl)):
                    v = h * km[o + ln]
                    sig[o + ln] = kth * (cc + v)
                    jac[o + ln] = cbv + v
            else:
                d = 1.0 if k == 0 else 0.0
                for ln in range(U(nl)):
                    sig[o + ln] = d
                    jac[o + ln] = d
    _cholesky_nodes(sig, jac, i, ok_s, ok_j, nl)
    # the node's product of reciprocal diagonals into the rescaled products of
    # metropolis._log_det_factor: ldw holds p, k and the out-of-range flag for Sigma, then J
    o = U(18 * W * i)
    for ln in range(U(nl)):
        d = sig[o + ln] * sig[o + U(6 * W) + ln] * sig[o + U(12 * W) + ln]
        if log_det_node_wild(d):
            ldw[U(2 * W) + ln] = 1.0
        ldw[ln], ldw[U(W) + ln] = log_det_step(ldw[ln], ldw[U(W) + ln], d)
    for ln in range(U(nl)):
        d = jac[o + ln] * jac[o + U(6 * W) + ln] * jac[o + U(12 * W) + ln]
        if log_det_node_wild(d):
            ldw[U(5 * W) + ln] = 1.0
        ldw[U(3 * W) + ln], ldw[U(4 * W) + ln] = log_det_step(ldw[U(3 * W) + ln],
                                                              ldw[U(4 * W) + ln], d)


@njit(**_opts)
def _log_dets(sig, jac, ldw, n, nl, lds, ldj):
    """log det Sigma and log det J of every lane from the products in ldw (as
    metropolis._log_det_factor: one log, or one per pivot where a node is out of range)."""
    for ln in range(U(nl)):
        lds[ln] = log_det_finish(ldw[ln], ldw[U(W) + ln])
        ldj[ln] = log_det_finish(ldw[U(3 * W) + ln], ldw[U(4 * W) + ln])
    for ln in range(nl):
        if ldw[2 * W + ln] != 0.0:
            lds[ln] = _log_det_per_node(sig, n, ln)
        if ldw[5 * W + ln] != 0.0:
            ldj[ln] = _log_det_per_node(jac, n, ln)


@njit(**_opts)
def _log_det_per_node(band, n, ln):
    """Lane ln's metropolis.log_det_per_node (one log per reciprocal diagonal)."""
    s = 0.0
    for i in range(n // 3):
        o = 18 * W * i + ln
        s -= 2.0 * math.log(band[o])
        s -= 2.0 * math.log(band[o + 6 * W])
        s -= 2.0 * math.log(band[o + 12 * W])
    return s


@njit(**_opts)
def _trig(er, src, dst_c, dst_s, nel, nl):
    """cos, sin of the element field src into the fields dst_c, dst_s, as trig.cos_sin:
    the reduced polynomial in a lane loop that vectorises, then libm for any lane beyond
    trig.REDUCE_LIMIT (bitwise the single kernel's numbers)."""
    for e in range(nel):
        o = U(NF * W * e)
        for ln in range(U(nl)):
            er[o + dst_c + ln], er[o + dst_s + ln] = cos_sin_reduced(er[o + src + ln])
        for ln in range(U(nl)):
            if not abs(er[o + src + ln]) <= REDUCE_LIMIT:
                a = er[o + src + ln]
                er[o + dst_c + ln] = math.cos(a)
                er[o + dst_s + ln] = math.sin(a)


@njit(**_opts)
def _mean_rotation(x, er, nel, nl):
    """The mean section rotation of every element into E_ANG (element.mean_rotation_trig)."""
    for e in range(nel):
        o = U(NF * W * e)
        xo = U(3 * W * e)
        for ln in range(U(nl)):
            er[o + E_ANG + ln] = 0.5 * (x[xo + U(2 * W) + ln] + x[xo + U(5 * W) + ln])


@njit(**_opts)
def _elements(y, er, l0, inv_l0, params, cb, c2, h, kth, free, n, nl, f, km, energy, sig,
              jac, ok_s, ok_j, ldw, lds, ldj):
    """Force f, elastic energy (per lane), the material band K_m and the strain-gradient
    data (E_CI, E_SI, E_HB, E_HA) of the Reissner chain with the linear law, from y and
    the cos, sin in E_C, E_S (element.beam_force, MODE_FAST, and metropolis.material_band:
    with B_e's rows da = (-c/l0, -s/l0, b/2, c/l0, s/l0, b/2),
    db = (s/l0, -c/l0, -a/2, -s/l0, c/l0, -a/2), dkappa = (0, 0, -1/l0, 0, 0, 1/l0),
    K_m += l0 [EA da da^T + kGA db db^T + EI dk dk^T]); node by node behind the assembly,
    Sigma and J factored, their log dets into lds, ldj and success flags into ok_s, ok_j
    (:func:`_factor_node`). Split into lane loops that each touch few arrays, so that the
    vectoriser's alias checks stay few."""
    nel = l0.shape[0]
    for e in range(nel):
        o = U(NF * W * e)
        xo = U(3 * W * e)
        le = l0[e]
        inv = inv_l0[e]
        ea = params[e, 0]
        ga = params[e, 1]
        ei = params[e, 2]
        for ln in range(U(nl)):
            c = er[o + E_C + ln]
            s = er[o + E_S + ln]
            dx = y[xo + U(3 * W) + ln] - y[xo + ln]
            dy = y[xo + U(4 * W) + ln] - y[xo + U(W) + ln]
            a = (dx * c + dy * s) * inv
            b = (-dx * s + dy * c) * inv
            kap = (y[xo + U(5 * W) + ln] - y[xo + U(2 * W) + ln]) * inv
            pa = ea * (a - 1.0)
            pb = ga * b
            er[o + E_FZ0 + ln] = pa * c - pb * s
            er[o + E_FZ1 + ln] = pa * s + pb * c
            er[o + E_FZ2 + ln] = le * (pa * b - pb * a)
            er[o + E_M + ln] = ei * kap
            er[o + E_EN + ln] = 0.5 * le * (ea * (a - 1.0) ** 2 + ga * b * b + ei * kap * kap)
            er[o + E_CI + ln] = c * inv
            er[o + E_SI + ln] = s * inv
            er[o + E_HB + ln] = 0.5 * b
            er[o + E_HA + ln] = 0.5 * a
    for ln in range(nl):
        energy[ln] = 0.0
        ok_s[ln] = True
        ok_j[ln] = True
    for a in range(2):
        for ln in range(nl):
            ldw[W * (3 * a) + ln] = 1.0
            ldw[W * (3 * a + 1) + ln] = 0.0
            ldw[W * (3 * a + 2) + ln] = 0.0
    for e in range(nel):
        o = U(NF * W * e)
        for ln in range(U(nl)):
            energy[ln] += er[o + E_EN + ln]
    for i in range(U(3 * W)):
        f[i] = 0.0
    for i in range(U(18 * W)):
        km[i] = 0.0
    for e in range(nel):
        # node e + 1 gets its first contributions now, from element e
        xn = U(3 * W * (e + 1))
        for i in range(U(3 * W)):
            f[xn + i] = 0.0
        bn = U(18 * W * (e + 1))
        for i in range(U(18 * W)):
            km[bn + i] = 0.0
        o = U(NF * W * e)
        xo = U(3 * W * e)
        for ln in range(U(nl)):
            fz0 = er[o + E_FZ0 + ln]
            fz1 = er[o + E_FZ1 + ln]
            fz2 = er[o + E_FZ2 + ln]
            m = er[o + E_M + ln]
            f[xo + ln] -= fz0
            f[xo + U(W) + ln] -= fz1
            f[xo + U(2 * W) + ln] += 0.5 * fz2 - m
            f[xo + U(3 * W) + ln] += fz0
            f[xo + U(4 * W) + ln] += fz1
            f[xo + U(5 * W) + ln] += 0.5 * fz2 + m
        bo = U(18 * W * e)  # column 3 e of the band
        le = l0[e]
        inv = inv_l0[e]
        ea = params[e, 0]
        ga = params[e, 1]
        ei = params[e, 2]
        for ln in range(U(nl)):
            ci = er[o + E_CI + ln]
            si = er[o + E_SI + ln]
            hb = er[o + E_HB + ln]
            ha = er[o + E_HA + ln]
            # (grad_i[a] D_ii) for the rows da (a*), db (b*) and dkappa (k*)
            a0 = -ci * ea
            a1 = -si * ea
            a2 = hb * ea
            a3 = ci * ea
            a4 = si * ea
            b0 = si * ga
            b1 = -ci * ga
            b2 = -ha * ga
            b3 = -si * ga
            b4 = ci * ga
            k2 = -inv * ei
            k5 = inv * ei
            # band[a - b, i0 + b] += l0 v_ab (a >= b) at ((i0 + b) 6 + a - b) W
            km[bo + ln] += le * (a0 * -ci + b0 * si)
            km[bo + U(W) + ln] += le * (a1 * -ci + b1 * si)
            km[bo + U(2 * W) + ln] += le * (a2 * -ci + b2 * si)
            km[bo + U(3 * W) + ln] += le * (a3 * -ci + b3 * si)
            km[bo + U(4 * W) + ln] += le * (a4 * -ci + b4 * si)
            km[bo + U(5 * W) + ln] += le * (a2 * -ci + b2 * si)
            km[bo + U(6 * W) + ln] += le * (a1 * -si + b1 * -ci)
            km[bo + U(7 * W) + ln] += le * (a2 * -si + b2 * -ci)
            km[bo + U(8 * W) + ln] += le * (a3 * -si + b3 * -ci)
            km[bo + U(9 * W) + ln] += le * (a4 * -si + b4 * -ci)
            km[bo + U(10 * W) + ln] += le * (a2 * -si + b2 * -ci)
            km[bo + U(12 * W) + ln] += le * (a2 * hb + b2 * -ha + k2 * -inv)
            km[bo + U(13 * W) + ln] += le * (a3 * hb + b3 * -ha)
            km[bo + U(14 * W) + ln] += le * (a4 * hb + b4 * -ha)
            km[bo + U(15 * W) + ln] += le * (a2 * hb + b2 * -ha + k5 * -inv)
            km[bo + U(18 * W) + ln] += le * (a3 * ci + b3 * -si)
            km[bo + U(19 * W) + ln] += le * (a4 * ci + b4 * -si)
            km[bo + U(20 * W) + ln] += le * (a2 * ci + b2 * -si)
            km[bo + U(24 * W) + ln] += le * (a4 * si + b4 * ci)
            km[bo + U(25 * W) + ln] += le * (a2 * si + b2 * ci)
            km[bo + U(30 * W) + ln] += le * (a2 * hb + b2 * -ha + k5 * inv)
        # node e is complete (elements e - 1 and e): its step of both factorisations
        _factor_node(cb, c2, km, h, kth, free, e, n, nl, sig, jac, ok_s, ok_j, ldw)
    _factor_node(cb, c2, km, h, kth, free, nel, n, nl, sig, jac, ok_s, ok_j, ldw)
    _log_dets(sig, jac, ldw, n, nl, lds, ldj)


@njit(**_opts)
def _factor_impulse(z, sig, free, n, nl, eta, quad):
    """eta = L_x z per lane, L_x the factor of Sigma(x) in the node-major band layout
    (diagonal reciprocal), 0 on fixed DOFs, and quad[ln] = the sum of z_i^2 over the free
    DOFs = eta^T Sigma(x)^-1 eta (:func:`polyfem.kernels.metropolis.factor_impulse`, the
    same operations in the same order). z: the lanes' noise rows (n + 1, W)."""
    for ln in range(U(nl)):
        quad[ln] = 0.0
    for i in range(n):
        o = U(W * i)
        if not free[i]:
            for ln in range(U(nl)):
                eta[o + ln] = 0.0
            continue
        dg = U(6 * W * i)
        for ln in range(U(nl)):
            eta[o + ln] = z[o + ln] / sig[dg + ln]
        kmax = 3 + i % 3
        if kmax > i:
            kmax = i
        for k in range(1, kmax + 1):
            ob = U(W * (6 * (i - k) + k))
            oz = U(W * (i - k))
            for ln in range(U(nl)):
                eta[o + ln] += sig[ob + ln] * z[oz + ln]
        for ln in range(U(nl)):
            quad[ln] += z[o + ln] * z[o + ln]


@njit(**_opts)
def _chain_update(x, dq, l0, inv_l0, free, ex, n, nl, y, ey):
    """y = x + dq along the chain coordinates (stepper._curvilinear_update, alpha = 1),
    with the kept cos, sin at x in ex (E_CC, E_SC); writes those of y into ey."""
    nel = l0.shape[0]
    for i in range(0, n, 3):
        o = U(W * (i + 2))
        for ln in range(U(nl)):
            y[o + ln] = x[o + ln] + dq[o + ln]
    for ln in range(U(nl)):
        y[ln] = x[ln] + dq[ln]
        y[U(W) + ln] = x[U(W) + ln] + dq[U(W) + ln]
    for e in range(nel):
        o = U(NF * W * e)
        xo = U(3 * W * e)
        for ln in range(U(nl)):
            ey[o + E_PN + ln] = (0.5 * (x[xo + U(2 * W) + ln] + x[xo + U(5 * W) + ln])
                                 + 0.5 * (dq[xo + U(2 * W) + ln] + dq[xo + U(5 * W) + ln]))
    _trig(ey, E_PN, E_CC, E_SC, nel, nl)
    for e in range(nel):
        o = U(NF * W * e)
        xo = U(3 * W * e)
        inv = inv_l0[e]
        le = l0[e]
        for ln in range(U(nl)):
            dx = x[xo + U(3 * W) + ln] - x[xo + ln]
            dy = x[xo + U(4 * W) + ln] - x[xo + U(W) + ln]
            ddx = dq[xo + U(3 * W) + ln] - dq[xo + ln]
            ddy = dq[xo + U(4 * W) + ln] - dq[xo + U(W) + ln]
            dpb = 0.5 * (dq[xo + U(2 * W) + ln] + dq[xo + U(5 * W) + ln])
            c = ex[o + E_CC + ln]
            s = ex[o + E_SC + ln]
            a = (dx * c + dy * s) * inv
            b = (-dx * s + dy * c) * inv
            an = a + ((ddx * c + ddy * s) * inv + b * dpb)
            bn = b + ((-ddx * s + ddy * c) * inv - a * dpb)
            cn = ey[o + E_CC + ln]
            sn = ey[o + E_SC + ln]
            y[xo + U(3 * W) + ln] = y[xo + ln] + le * (an * cn - bn * sn)
            y[xo + U(4 * W) + ln] = y[xo + U(W) + ln] + le * (an * sn + bn * cn)
    for i in range(n):
        if not free[i]:
            o = U(W * i)
            for ln in range(U(nl)):
                y[o + ln] = x[o + ln] + dq[o + ln]


@njit(**_opts)
def _chain_increment(y, x, l0, inv_l0, ey, ex, n, nl, out):
    """metropolis.strain_increment lane by lane: the dq with chain_update(y, dq) == x
    (ey, ex: the kept cos, sin at y and x)."""
    for i in range(0, n, 3):
        o = U(W * (i + 2))
        for ln in range(U(nl)):
            out[o + ln] = x[o + ln] - y[o + ln]
    for ln in range(U(nl)):
        out[ln] = x[ln] - y[ln]
        out[U(W) + ln] = x[U(W) + ln] - y[U(W) + ln]
    for e in range(l0.shape[0]):
        o = U(NF * W * e)
        xo = U(3 * W * e)
        inv = inv_l0[e]
        le = l0[e]
        for ln in range(U(nl)):
            dxy = y[xo + U(3 * W) + ln] - y[xo + ln]
            dyy = y[xo + U(4 * W) + ln] - y[xo + U(W) + ln]
            dxx = x[xo + U(3 * W) + ln] - x[xo + ln]
            dyx = x[xo + U(4 * W) + ln] - x[xo + U(W) + ln]
            c = ey[o + E_CC + ln]
            s = ey[o + E_SC + ln]
            cx = ex[o + E_CC + ln]
            sx = ex[o + E_SC + ln]
            ay = (dxy * c + dyy * s) * inv
            by = (-dxy * s + dyy * c) * inv
            ax = (dxx * cx + dyx * sx) * inv
            bx = (-dxx * sx + dyx * cx) * inv
            dpb = 0.5 * (out[xo + U(2 * W) + ln] + out[xo + U(5 * W) + ln])
            u = (ax - ay - by * dpb) * le
            v = (bx - by + ay * dpb) * le
            out[xo + U(3 * W) + ln] = out[xo + ln] + u * c - v * s
            out[xo + U(4 * W) + ln] = out[xo + U(W) + ln] + u * s + v * c


@njit(**_opts)
def _translate_to_anchor(v, a, p, s, sign, nl):
    """metropolis.translate_to_anchor lane by lane: sum_i a_i v_i = sum_i a_i (p_i +
    sign s_i)."""
    t = np.zeros(W)
    for k in range(2):
        for ln in range(U(nl)):
            t[ln] = 0.0
        for i in range(a.shape[0]):
            o = U(W * (3 * i + k))
            ai = a[i]
            for ln in range(U(nl)):
                t[ln] += ai * (p[o + ln] + sign * s[o + ln])
        for i in range(a.shape[0]):
            o = U(W * (3 * i + k))
            ai = a[i]
            for ln in range(U(nl)):
                t[ln] -= ai * v[o + ln]
        for i in range(a.shape[0]):
            o = U(W * (3 * i + k))
            for ln in range(U(nl)):
                v[o + ln] += t[ln]


@njit(**_opts)
def _load_dofs(free, fext):
    """The free DOFs with a nonzero dead load (the only terms of F.q that
    :func:`_potential` needs)."""
    n = free.shape[0]
    nload = 0
    for i in range(n):
        if free[i] and fext[i] != 0.0:
            nload += 1
    out = np.empty(nload, np.int64)
    nload = 0
    for i in range(n):
        if free[i] and fext[i] != 0.0:
            out[nload] = i
            nload += 1
    return out


@njit(**_opts)
def _potential(energy, q, load_dofs, fext, nl, out):
    """U = E - F.q per lane (metropolis._potential; only the free DOFs with a load)."""
    for ln in range(nl):
        out[ln] = energy[ln]
    for j in range(load_dofs.shape[0]):
        d = load_dofs[j]
        f = fext[d]
        o = U(W * d)
        for ln in range(U(nl)):
            out[ln] -= f * q[o + ln]


@njit(**_opts)
def _blend(dst, src, mask):
    """dst[..., ln] = src[..., ln] where mask[ln] (flat arrays with the lane stride W)."""
    for i in range(dst.shape[0] // W):
        o = U(W * i)
        for ln in range(U(W)):
            if mask[ln]:
                dst[o + ln] = src[o + ln]


@njit(**_opts)
def _store_lanes(b0, nl, x, fx, cnt, q, fq, counters):
    """Lanes 0 .. nl - 1 of the state x and force fx back into rows b0 .. of q, fq (B, n),
    their counters cnt (W, N_COUNTERS) added to counters."""
    n = q.shape[1]
    for ln in range(nl):
        for i in range(n):
            q[b0 + ln, i] = x[W * i + ln]
            fq[b0 + ln, i] = fx[W * i + ln]
        for c in range(N_COUNTERS):
            counters[b0 + ln, c] += cnt[ln, c]


@njit(**_opts)
def _run_lanes(b0, nl, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, free, l0, params,
               record_every, record_dofs, records, status):
    """Advance realizations b0 .. b0 + nl - 1 (nl <= W) together (arguments:
    metropolis._run_one_strain)."""
    n = q.shape[1]
    nel = l0.shape[0]
    nsteps = noise.shape[1]
    width = noise.shape[2]
    h = dt
    kth = kT * h
    # per-element constants, computed as the single kernel computes them every step
    inv_l0 = np.empty(nel)
    for e in range(nel):
        inv_l0[e] = 1.0 / l0[e]
    c2 = 2.0 * cband
    # free ends: the chain's anchor is its friction-weighted centroid (metropolis)
    anchored = free_ends(free)
    anchor = np.zeros(nel + 1)
    anchor_weights(l0, anchor)
    load_dofs = _load_dofs(free, fext)
    # state at x (kept) and proposal y; swapped as a whole when every lane accepts
    x = np.zeros(n * W)
    fx = np.zeros(n * W)
    ex = np.zeros(nel * NF * W)
    sig_x = np.zeros(6 * n * W)
    jac_x = np.zeros(6 * n * W)
    y = np.zeros(n * W)
    fy = np.zeros(n * W)
    ey = np.zeros(nel * NF * W)
    sig_y = np.zeros(6 * n * W)
    jac_y = np.zeros(6 * n * W)
    km = np.zeros(6 * n * W)
    z = np.zeros(width * W)
    eta = np.zeros(n * W)
    dq = np.zeros(n * W)
    back = np.zeros(n * W)
    phi = np.zeros(n * W)
    tmp = np.zeros(n * W)
    en = np.zeros(W)
    ux = np.zeros(W)
    uy = np.zeros(W)
    ldw = np.zeros(6 * W)
    ldsx = np.zeros(W)
    ldjx = np.zeros(W)
    ldsy = np.zeros(W)
    ldjy = np.zeros(W)
    qr = np.zeros(W)
    qf = np.zeros(W)
    ok_s = np.zeros(W, np.bool_)
    ok_j = np.zeros(W, np.bool_)
    accept = np.zeros(W, np.bool_)
    cnt = np.zeros((W, N_COUNTERS), np.int64)
    for ln in range(nl):
        status[b0 + ln] = STATUS_OK
        for i in range(n):
            x[W * i + ln] = q[b0 + ln, i]
    # the current state: trig (the kept one is the state's own at the start), f, U, B, factors
    _mean_rotation(x, ex, nel, nl)
    _trig(ex, E_ANG, E_C, E_S, nel, nl)
    _trig(ex, E_ANG, E_CC, E_SC, nel, nl)
    _elements(x, ex, l0, inv_l0, params, cband, c2, h, kth, free, n, nl, fx, km, en, sig_x,
              jac_x, ok_s, ok_j, ldw, ldsx, ldjx)
    _potential(en, x, load_dofs, fext, nl, ux)
    failed = False
    for ln in range(nl):
        if not ok_s[ln]:
            # Sigma(x) not positive definite: no proposal (metropolis._run_one_strain)
            status[b0 + ln] = STATUS_FAILED
            failed = True
    if failed:
        return
    rec = 0
    sqrt2 = math.sqrt(2.0)
    for step in range(nsteps):
        for ln in range(nl):
            for j in range(width):
                z[W * j + ln] = noise[b0 + ln, step, j]
        _factor_impulse(z, sig_x, free, n, nl, eta, qf)
        for i in range(n):
            o = U(W * i)
            if free[i]:
                fe = fext[i]
                for ln in range(U(nl)):
                    dq[o + ln] = h * (fe - fx[o + ln]) + eta[o + ln]
            else:
                for ln in range(U(nl)):
                    dq[o + ln] = 0.0
        _block3_solve(jac_x, dq, n, nl)
        for i in range(n):
            if not free[i]:
                o = U(W * i)
                for ln in range(U(nl)):
                    dq[o + ln] = 0.0
        _chain_update(x, dq, l0, inv_l0, free, ex, n, nl, y, ey)
        if anchored:
            _translate_to_anchor(y, anchor, x, dq, 1.0, nl)
        # force, energy, K_m, B_e at y, with the trig of y's own mean rotations
        _mean_rotation(y, ey, nel, nl)
        _trig(ey, E_ANG, E_C, E_S, nel, nl)
        _elements(y, ey, l0, inv_l0, params, cband, c2, h, kth, free, n, nl, fy, km, en, sig_y,
                  jac_y, ok_s, ok_j, ldw, ldsy, ldjy)
        _potential(en, y, load_dofs, fext, nl, uy)
        # reverse increment and its residual Phi' = J(y) dq' + h (f(y) - F)
        _chain_increment(y, x, l0, inv_l0, ey, ex, n, nl, back)
        if anchored:
            _translate_to_anchor(back, anchor, x, y, -1.0, nl)
        for i in range(n):
            if not free[i]:
                o = U(W * i)
                for ln in range(U(nl)):
                    back[o + ln] = 0.0
        _symmetric_matvec_shared(cband, back, phi, nl)
        _symmetric_matvec(km, back, tmp, n, nl)
        for i in range(n):
            o = U(W * i)
            if free[i]:
                fe = fext[i]
                for ln in range(U(nl)):
                    phi[o + ln] = phi[o + ln] + h * tmp[o + ln] + h * (fy[o + ln] - fe)
            else:
                for ln in range(U(nl)):
                    phi[o + ln] = 0.0
        _quadratic(sig_y, phi, tmp, n, nl, qr)
        n_acc = 0
        for ln in range(nl):
            acc = False
            if ok_s[ln] and ok_j[ln] and math.isfinite(uy[ln]):
                log_a = (-(uy[ln] - ux[ln]) / kT - 0.5 * qr[ln] - 0.5 * ldsy[ln] + ldjy[ln]
                         + 0.5 * qf[ln] + 0.5 * ldsx[ln] - ldjx[ln] + 2.0 * (0.0 - 0.0))
                if math.isfinite(log_a):
                    u = 0.5 * math.erfc(-noise[b0 + ln, step, n] / sqrt2)
                    acc = u > 0.0 and math.log(u) < log_a
            else:
                cnt[ln, C_INDEF] += 1
            accept[ln] = acc
            cnt[ln, C_NEWTON] += 1
            cnt[ln, C_STEPS] += 1
            if acc:
                n_acc += 1
                ux[ln] = uy[ln]
                ldsx[ln] = ldsy[ln]
                ldjx[ln] = ldjy[ln]
            else:
                cnt[ln, C_REJECT] += 1
        if n_acc == nl:
            x, y = y, x
            fx, fy = fy, fx
            ex, ey = ey, ex
            sig_x, sig_y = sig_y, sig_x
            jac_x, jac_y = jac_y, jac_x
        elif n_acc > 0:
            _blend(x, y, accept)
            _blend(fx, fy, accept)
            _blend(ex, ey, accept)
            _blend(sig_x, sig_y, accept)
            _blend(jac_x, jac_y, accept)
        if record_every > 0 and (step + 1) % record_every == 0:
            for ln in range(nl):
                for j in range(record_dofs.shape[0]):
                    records[b0 + ln, rec, j] = x[W * record_dofs[j] + ln]
            rec += 1
    _store_lanes(b0, nl, x, fx, cnt, q, fq, counters)


@njit(**_opts)
def _run_serial(lanes, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, free, l0, params,
                record_every, record_dofs, records, status):
    nb = q.shape[0]
    for b0 in range(0, nb, lanes):
        _run_lanes(b0, min(lanes, nb - b0), q, fq, counters, noise, dt, kT, fext, cband, sband,
                   efac, free, l0, params, record_every, record_dofs, records, status)
    return 0


@njit(cache=True, nogil=True, error_model="numpy", parallel=True)
def _run_parallel(per, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, free, l0,
                  params, record_every, record_dofs, records, status):
    nb = q.shape[0]
    nbatch = -(-nb // per)
    for ib in prange(nbatch):
        b0 = ib * per
        _run_lanes(b0, min(per, nb - b0), q, fq, counters, noise, dt, kT, fext, cband, sband,
                   efac, free, l0, params, record_every, record_dofs, records, status)
    return 0


#: a single realization of a chain longer than this runs the single kernel: with one lane
#: in use, the lane stride would multiply the memory traffic by LANES (measured: 0.9x the
#: single kernel at N = 2000, 1.4-1.7x faster at N <= 200; benchmarks/bench_batched.py)
SINGLE_LANE_MAX_ELEMENTS = 1000


_WIDE = []
_WIDE_LOCK = threading.Lock()   # threads of one process load the wide variant once


def _wide():
    """This module compiled at the lane stride WIDE_LANES (loaded on first use, under its
    own name and in its own cache sub-directory), or None where it cannot be cached apart
    from this one (no fingerprinted cache directory: numba's in-tree cache names its files
    after the source file, and the two compilations would collide)."""
    if W != LANES:
        return None
    with _WIDE_LOCK:
        return _load_wide()


def _load_wide():
    if not _WIDE:
        import importlib.util
        import sys

        from ._cache import fingerprinted_cache

        name = __name__ + "_wide"
        module = sys.modules.get(name)
        if module is None:
            with fingerprinted_cache(f"lanes{WIDE_LANES}") as path:
                if path is None:
                    _WIDE.append(None)
                    return None
                spec = importlib.util.spec_from_file_location(name, __file__)
                module = importlib.util.module_from_spec(spec)
                module._LANE_STRIDE = WIDE_LANES
                sys.modules[name] = module
                spec.loader.exec_module(module)
        _WIDE.append(module)
    return _WIDE[0]


def _stride_for(lanes: int, elements: int):
    """The wide compilation (:func:`_wide`) for batches of ``lanes`` lanes of a chain of
    ``elements`` elements, or None for this one."""
    if W == LANES and lanes >= WIDE_FROM and elements <= WIDE_MAX_ELEMENTS:
        wide = _wide()
        if wide is not None:
            return wide
    return None


def batchable(aniso, measure, strain_proposal, batch=LANES, elements=0) -> bool:
    """Whether :func:`run_block_batched` runs the batched kernel (else it falls back)."""
    if batch == 1 and elements > SINGLE_LANE_MAX_ELEMENTS:
        return False
    return bool(strain_proposal) and aniso.shape[0] == 0 and int(measure) == MODE_FAST


def _lanes(lanes):
    lanes = int(lanes)
    if not 1 <= lanes <= WIDE_LANES:
        raise ValueError(f"lanes must be an integer in [1, {WIDE_LANES}]; got {lanes}")
    return lanes


def run_block_batched(q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso, free, l0,
                      params, response, measure, pos_tol, rot_tol, pos_limit, max_full, max_safe,
                      residual_tol, reversibility_check, strain_proposal, record_every,
                      record_dofs, records, status, lanes=None):
    """:func:`polyfem.kernels.metropolis.run_block` (same arguments, same numbers) with the
    chain-coordinate step run ``lanes`` (<= WIDE_LANES; None: LANES, or WIDE_LANES in the
    wide compilation for batches of WIDE_FROM or more) realizations at a time in SIMD
    lanes; falls back to ``run_block`` where :func:`batchable` is false."""
    if not batchable(aniso, measure, strain_proposal, q.shape[0], l0.shape[0]):
        return metropolis.run_block(q, fq, counters, noise, dt, kT, fext, cband, sband, efac,
                                    aniso, free, l0, params, response, measure, pos_tol, rot_tol,
                                    pos_limit, max_full, max_safe, residual_tol,
                                    reversibility_check, strain_proposal, record_every,
                                    record_dofs, records, status)
    lanes = _lanes(lanes if lanes is not None else
                   (WIDE_LANES if q.shape[0] >= WIDE_FROM else LANES))
    module = _stride_for(lanes, l0.shape[0])
    if module is None and lanes > W:
        lanes = W
    run = module._run_serial if module is not None else _run_serial
    return run(lanes, q, fq, counters, noise, dt, kT, fext, cband, sband, efac,
               free, l0, params, record_every, record_dofs, records, status)


def run_block_batched_parallel(q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso,
                               free, l0, params, response, measure, pos_tol, rot_tol, pos_limit,
                               max_full, max_safe, residual_tol, reversibility_check,
                               strain_proposal, record_every, record_dofs, records, status,
                               lanes=None):
    """As :func:`run_block_batched`, the SIMD batches spread over numba threads
    (:func:`polyfem.kernels.metropolis.run_block_parallel` where it falls back)."""
    if not batchable(aniso, measure, strain_proposal, q.shape[0], l0.shape[0]):
        return metropolis.run_block_parallel(q, fq, counters, noise, dt, kT, fext, cband, sband,
                                             efac, aniso, free, l0, params, response, measure,
                                             pos_tol, rot_tol, pos_limit, max_full, max_safe,
                                             residual_tol, reversibility_check, strain_proposal,
                                             record_every, record_dofs, records, status)
    # as many SIMD batches as threads when the batch is small, at most `lanes` lanes each,
    # but not fewer than 4 (a vector of doubles) unless `lanes` says so
    per = min(_lanes(lanes if lanes is not None else WIDE_LANES),
              max(4, -(-q.shape[0] // get_num_threads())))
    if lanes is None and per < WIDE_FROM:
        per = min(per, LANES)
    module = _stride_for(per, l0.shape[0])
    if module is None and per > W:
        per = W
    run = module._run_parallel if module is not None else _run_parallel
    return run(per, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, free,
               l0, params, record_every, record_dofs, records, status)
