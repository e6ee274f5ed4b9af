"""Compiled geometrically exact beam element: energy, internal force, tangent.

numba twin of :mod:`polyfem.forms.reference` (same equations, see its
docstring and docs/model.md); tests tie the two together. Everything here is
private to :mod:`polyfem.kernels`: contiguous float64 arrays in, preallocated
outputs written in place.

Global DOF layout ``3*node + comp`` (x, y, psi). The tangent is written in
LAPACK lower band storage with half-bandwidth 5: ``band[i - j, j] = K[i, j]``
for ``0 <= i - j <= 5``.

The constitutive law enters as a compiled ``response(strain, params, stress,
tangent) -> W`` and a per-element parameter table (see polyfem.material;
the built-in linear law is polyfem.builtin_law, below both);
the strain measure and law kind as an integer mode (MODE_FAST, MODE_CHORD, MODE_CUSTOM_LAW).

Implementation note: the element works in the reduced coordinates
z = (dx, dy, psibar, dpsi), on which its energy depends alone; with
p = (a, b) the chord components in the section frame, the force is
f_z = l0 [P_a da/dz + P_b db/dz + M dkappa/dz] and the tangent
K_z = l0 [sum_pq Dt_pq dp/dz dq/dz^T + P_a d2a/dz2 + P_b d2b/dz2], with
P = dW/dp through the strain measure and Dt the second derivative of W in
(a, b, kappa). K_e = T^T K_z T is scattered directly into the band.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..builtin_law import linear_response as _linear_response_py
from .trig import cos_sin

BANDWIDTH = 5  # half-bandwidth of the interleaved 3-DOF chain


@njit(cache=True, nogil=True)
def reissner_measure(a, b, g):
    """Geometrically exact (Reissner) strains eps = a - 1, gamma = b.

    Writes g[0] = eps, g[1] = gamma, g[2:4] = d eps/d(a,b), g[4:6] = d gamma/d(a,b),
    g[6:9] = d2 eps/(aa, ab, bb), g[9:12] = d2 gamma/(aa, ab, bb).
    """
    g[0] = a - 1.0
    g[1] = b
    g[2] = 1.0
    g[3] = 0.0
    g[4] = 0.0
    g[5] = 1.0
    for k in range(6, 12):
        g[k] = 0.0


@njit(cache=True, nogil=True)
def chord_measure(a, b, g):
    """Chord-frame strains eps = |p| - 1, gamma = atan2(b, a) (same layout of g)."""
    rho2 = a * a + b * b
    rho = math.sqrt(rho2)
    r3 = rho2 * rho
    r4 = rho2 * rho2
    g[0] = rho - 1.0
    g[1] = math.atan2(b, a)
    g[2] = a / rho
    g[3] = b / rho
    g[4] = -b / rho2
    g[5] = a / rho2
    g[6] = b * b / r3
    g[7] = -a * b / r3
    g[8] = a * a / r3
    g[9] = 2.0 * a * b / r4
    g[10] = (b * b - a * a) / r4
    g[11] = -2.0 * a * b / r4


#: kernel mode codes: MODE_FAST (0) = Reissner strains with the built-in linear
#: law, written out inline (the common case, fully optimisable; its cost per
#: element is in docs/benchmarks.md section 1); bit MODE_CHORD = chord-frame strains; bit MODE_CUSTOM_LAW
#: = the law's compiled response (a first-class function of fixed signature, so
#: the kernels stay cacheable across processes). The mode is a run-time integer,
#: but the fast path is a separate straight-line branch, so the general path's
#: indirect calls do not slow it down.
MODE_FAST = 0
MODE_CHORD = 1
MODE_CUSTOM_LAW = 2
MEASURE_CODES = {"reissner": 0, "chord": MODE_CHORD}


def make_work():
    """Scratch arrays of the element routine (allocate once, reuse every call):
    (g[12], strain[3], stress[3], tangent[3,3], unused[3,6], unused[6], fz[4], kz[4,4])."""
    return (np.zeros(12), np.zeros(3), np.zeros(3), np.zeros((3, 3)), np.zeros((3, 6)),
            np.zeros(6), np.zeros(4), np.zeros((4, 4)))


#: the built-in linear law compiled for inlining here (the same Python function,
#: polyfem.builtin_law.linear_response, as the first-class cfunc
#: polyfem.material.linear_response)
_linear = njit(cache=True, nogil=True)(_linear_response_py)


@njit(cache=True, nogil=True)
def _element_fast(q, e, l0, params, want_tangent, fz, kz, strain, c, s, o0=0.0, o1=0.0,
                  o2=0.0):
    """:func:`_element` for Reissner strains with the built-in linear law (MODE_FAST),
    written out: N = EA (a - 1), V = kGA b, M = EI kappa, D = diag(EA, kGA, EI), less
    the stress offsets (o0, o1, o2) of :func:`add_stress_offset` (pN, pN, pN um; the
    energy gains -l0 o . strain).
    Small enough to be inlined into the assembly loops (a larger element
    function is called out of line, with its arguments copied, which is much
    slower: docs/benchmarks.md, "Design measurements")."""
    i0 = 3 * e
    dx = q[i0 + 3] - q[i0]
    dy = q[i0 + 4] - q[i0 + 1]
    inv = 1.0 / l0
    a = (dx * c + dy * s) * inv
    b = (-dx * s + dy * c) * inv
    # Reissner strains + linear law: N = EA (a - 1), V = kGA b, M = EI kappa
    ea = params[0]
    ga = params[1]
    ei = params[2]
    kap = (q[i0 + 5] - q[i0 + 2]) * inv
    pa = ea * (a - 1.0) - o0
    pb = ga * b - o1
    m = ei * kap - o2
    strain[0] = a - 1.0
    strain[1] = b
    strain[2] = kap
    fz[0] = pa * c - pb * s
    fz[1] = pa * s + pb * c
    fz[2] = l0 * (pa * b - pb * a)
    fz[3] = m
    if want_tangent:
        k = inv
        a2 = l0 * b
        b2 = -l0 * a
        kz[0, 0] = k * (ea * c * c + ga * s * s)
        kz[0, 1] = k * (ea - ga) * c * s
        kz[1, 1] = k * (ea * s * s + ga * c * c)
        kz[0, 2] = k * (ea * c * a2 - ga * s * b2) + (-pa * s - pb * c)
        kz[1, 2] = k * (ea * s * a2 + ga * c * b2) + (pa * c - pb * s)
        kz[2, 2] = k * (ea * a2 * a2 + ga * b2 * b2) - l0 * (pa * a + pb * b)
        kz[0, 3] = 0.0
        kz[1, 3] = 0.0
        kz[2, 3] = 0.0
        kz[3, 3] = k * ei
        kz[1, 0] = kz[0, 1]
        kz[2, 0] = kz[0, 2]
        kz[2, 1] = kz[1, 2]
        kz[3, 0] = 0.0
        kz[3, 1] = 0.0
        kz[3, 2] = 0.0
    return l0 * (0.5 * (ea * (a - 1.0) ** 2 + ga * b * b + ei * kap * kap)
                 - (o0 * (a - 1.0) + o1 * b + o2 * kap))


@njit(cache=True, nogil=True)
def _element(q, e, l0, params, response, measure, want_tangent, fz, kz, work, c, s):
    """Energy of element e; its force and tangent in the reduced coordinates
    z = (dx, dy, psibar, dpsi) into fz (4,) and kz (4, 4).

    measure: the mode code (MODE_FAST, or bits MODE_CHORD / MODE_CUSTOM_LAW);
    response: the law's compiled response (called only with MODE_CUSTOM_LAW).

    c, s = cos and sin of the mean section rotation psibar (the caller may
    keep them from the last curvilinear update: trigonometry is a large part of
    the cost).
    The element DOFs map linearly onto z (dx = x_b - x_a, dy = y_b - y_a,
    psibar = (psi_a + psi_b)/2, dpsi = psi_b - psi_a); :func:`_scatter_force`
    and :func:`_scatter_tangent` expand to the 6 element DOFs. Working in z
    keeps the element at a few dozen flops (the 6 x 6 form is several times
    slower: docs/benchmarks.md, "Design measurements").
    work: the tuple of :func:`make_work`.
    """
    i0 = 3 * e
    dx = q[i0 + 3] - q[i0]
    dy = q[i0 + 4] - q[i0 + 1]
    inv = 1.0 / l0
    a = (dx * c + dy * s) * inv
    b = (-dx * s + dy * c) * inv

    g = work[0]
    if measure & MODE_CHORD:
        chord_measure(a, b, g)
    else:
        reissner_measure(a, b, g)
    strain = work[1]
    stress = work[2]
    tang = work[3]
    strain[0] = g[0]
    strain[1] = g[1]
    strain[2] = (q[i0 + 5] - q[i0 + 2]) * inv
    if measure & MODE_CUSTOM_LAW:
        w = response(strain, params, stress, tang)
    else:
        w = _linear(strain, params, stress, tang)

    # P = dW/d(a, b); gradients in z: da = (c, s, b*l0, 0)/l0, db = (-s, c, -a*l0, 0)/l0
    pa = stress[0] * g[2] + stress[1] * g[4]
    pb = stress[0] * g[3] + stress[1] * g[5]
    m = stress[2]
    fz[0] = pa * c - pb * s
    fz[1] = pa * s + pb * c
    fz[2] = l0 * (pa * b - pb * a)
    fz[3] = m

    if want_tangent:
        d00 = tang[0, 0]
        d01 = 0.5 * (tang[0, 1] + tang[1, 0])
        d11 = tang[1, 1]
        daa = (d00 * g[2] * g[2] + 2.0 * d01 * g[2] * g[4] + d11 * g[4] * g[4]
               + stress[0] * g[6] + stress[1] * g[9])
        dab = (d00 * g[2] * g[3] + d01 * (g[2] * g[5] + g[3] * g[4]) + d11 * g[4] * g[5]
               + stress[0] * g[7] + stress[1] * g[10])
        dbb = (d00 * g[3] * g[3] + 2.0 * d01 * g[3] * g[5] + d11 * g[5] * g[5]
               + stress[0] * g[8] + stress[1] * g[11])
        e02 = 0.5 * (tang[0, 2] + tang[2, 0])
        e12 = 0.5 * (tang[1, 2] + tang[2, 1])
        dak = e02 * g[2] + e12 * g[4]
        dbk = e02 * g[3] + e12 * g[5]
        dkk = tang[2, 2]
        # gradient vectors times l0: A = l0 da = (c, s, l0 b, 0), B = l0 db = (-s, c, -l0 a, 0),
        # Kv = l0 dkappa = (0, 0, 0, 1)
        a0, a1, a2 = c, s, l0 * b
        b0, b1, b2 = -s, c, -l0 * a
        # K_z = l0 [ Dt_pq grad p grad q^T + P_a d2a + P_b d2b ] with grad = vector / l0
        k = 1.0 / l0
        kz[0, 0] = k * (daa * a0 * a0 + 2.0 * dab * a0 * b0 + dbb * b0 * b0)
        kz[0, 1] = k * (daa * a0 * a1 + dab * (a0 * b1 + b0 * a1) + dbb * b0 * b1)
        kz[1, 1] = k * (daa * a1 * a1 + 2.0 * dab * a1 * b1 + dbb * b1 * b1)
        # second derivatives: d2a/(dx dpsibar) = -s/l0, d2a/(dy dpsibar) = c/l0, d2a/dpsibar2 = -a
        #                     d2b/(dx dpsibar) = -c/l0, d2b/(dy dpsibar) = -s/l0, d2b/dpsibar2 = -b
        kz[0, 2] = (k * (daa * a0 * a2 + dab * (a0 * b2 + b0 * a2) + dbb * b0 * b2)
                    + (-pa * s - pb * c))
        kz[1, 2] = (k * (daa * a1 * a2 + dab * (a1 * b2 + b1 * a2) + dbb * b1 * b2)
                    + (pa * c - pb * s))
        kz[2, 2] = (k * (daa * a2 * a2 + 2.0 * dab * a2 * b2 + dbb * b2 * b2)
                    - l0 * (pa * a + pb * b))
        kz[0, 3] = k * (dak * a0 + dbk * b0)
        kz[1, 3] = k * (dak * a1 + dbk * b1)
        kz[2, 3] = k * (dak * a2 + dbk * b2)
        kz[3, 3] = k * dkk
        kz[1, 0] = kz[0, 1]
        kz[2, 0] = kz[0, 2]
        kz[2, 1] = kz[1, 2]
        kz[3, 0] = kz[0, 3]
        kz[3, 1] = kz[1, 3]
        kz[3, 2] = kz[2, 3]
    return l0 * w


@njit(cache=True, nogil=True)
def _scatter_force(fz, i0, f):
    """Add the element force (in z) to the global force at element DOF offset i0."""
    f[i0] -= fz[0]
    f[i0 + 1] -= fz[1]
    f[i0 + 2] += 0.5 * fz[2] - fz[3]
    f[i0 + 3] += fz[0]
    f[i0 + 4] += fz[1]
    f[i0 + 5] += 0.5 * fz[2] + fz[3]


@njit(cache=True, nogil=True)
def _expand_tangent(kz, ke):
    """K_e = T^T K_z T for z = T q_e (dense 6 x 6, for the twin tests)."""
    t = np.zeros((4, 6))
    t[0, 0] = -1.0
    t[0, 3] = 1.0
    t[1, 1] = -1.0
    t[1, 4] = 1.0
    t[2, 2] = 0.5
    t[2, 5] = 0.5
    t[3, 2] = -1.0
    t[3, 5] = 1.0
    for i in range(6):
        for j in range(6):
            v = 0.0
            for k in range(4):
                for m in range(4):
                    v += t[k, i] * kz[k, m] * t[m, j]
            ke[i, j] = v


@njit(cache=True, nogil=True)
def _scatter_tangent(kz, i0, band):
    """Add K_e = T^T K_z T into lower band storage at element DOF offset i0.

    Columns of T: x_a = -e0, y_a = -e1, psi_a = e2/2 - e3, x_b = e0, y_b = e1,
    psi_b = e2/2 + e3 (e_k the unit vectors of z)."""
    # rotation rows of K_z combined: ra = K_z (e2/2 - e3), rb = K_z (e2/2 + e3)
    ra0 = 0.5 * kz[0, 2] - kz[0, 3]
    ra1 = 0.5 * kz[1, 2] - kz[1, 3]
    rb0 = 0.5 * kz[0, 2] + kz[0, 3]
    rb1 = 0.5 * kz[1, 2] + kz[1, 3]
    raa = 0.25 * kz[2, 2] - kz[2, 3] + kz[3, 3]
    rbb = 0.25 * kz[2, 2] + kz[2, 3] + kz[3, 3]
    rab = 0.25 * kz[2, 2] - kz[3, 3]
    k00 = kz[0, 0]
    k01 = kz[0, 1]
    k11 = kz[1, 1]
    # local order 0 xa, 1 ya, 2 pa, 3 xb, 4 yb, 5 pb; band[i - j, i0 + j] for i >= j
    band[0, i0] += k00
    band[1, i0] += k01
    band[2, i0] += -ra0
    band[3, i0] += -k00
    band[4, i0] += -k01
    band[5, i0] += -rb0
    band[0, i0 + 1] += k11
    band[1, i0 + 1] += -ra1
    band[2, i0 + 1] += -k01
    band[3, i0 + 1] += -k11
    band[4, i0 + 1] += -rb1
    band[0, i0 + 2] += raa
    band[1, i0 + 2] += ra0
    band[2, i0 + 2] += ra1
    band[3, i0 + 2] += rab
    band[0, i0 + 3] += k00
    band[1, i0 + 3] += k01
    band[2, i0 + 3] += rb0
    band[0, i0 + 4] += k11
    band[1, i0 + 4] += rb1
    band[0, i0 + 5] += rbb


@njit(cache=True, nogil=True)
def beam_energy(q, l0, params, response, measure, work):
    """Total elastic energy (pN um) of DOF vector q."""
    nel = l0.shape[0]
    fz = work[6]
    kz = work[7]
    strain = work[1]
    e = 0.0
    if measure == MODE_FAST:
        for el in range(nel):
            pbar = 0.5 * (q[3 * el + 2] + q[3 * el + 5])
            c, s = cos_sin(pbar)
            e += _element_fast(q, el, l0[el], params[el], False, fz, kz, strain, c, s)
        return e
    for el in range(nel):
        pbar = 0.5 * (q[3 * el + 2] + q[3 * el + 5])
        c, s = cos_sin(pbar)
        e += _element(q, el, l0[el], params[el], response, measure, False, fz, kz, work, c, s)
    return e


@njit(cache=True, nogil=True)
def beam_force(q, l0, params, response, measure, f, work):
    """Energy; internal force dE/dq (pN, pN um) written into f."""
    nel = l0.shape[0]
    fz = work[6]
    kz = work[7]
    for i in range(f.shape[0]):
        f[i] = 0.0
    e = 0.0
    strain = work[1]
    for el in range(nel):
        pbar = 0.5 * (q[3 * el + 2] + q[3 * el + 5])
        c, s = cos_sin(pbar)
        if measure == MODE_FAST:
            e += _element_fast(q, el, l0[el], params[el], False, fz, kz, strain, c, s)
        else:
            e += _element(q, el, l0[el], params[el], response, measure, False, fz, kz, work,
                          c, s)
        _scatter_force(fz, 3 * el, f)
    return e


@njit(cache=True, nogil=True)
def beam_force_tangent(q, l0, params, response, measure, f, band, work):
    """Energy; internal force into f; tangent d2E/dq2 into lower band storage."""
    nel = l0.shape[0]
    cpb = np.empty(nel)
    spb = np.empty(nel)
    mean_rotation_trig(q, cpb, spb)
    return beam_force_tangent_cs(q, cpb, spb, l0, params, response, measure, f, band, work)


@njit(cache=True, nogil=True)
def beam_force_tangent_offset(q, cpb, spb, l0, params, response, measure, offset, f, band,
                              work):
    """:func:`beam_force_tangent_cs` plus the stress offsets offset[:, :3] of
    :func:`add_stress_offset` (inline for MODE_FAST)."""
    if measure != MODE_FAST:
        e = beam_force_tangent_cs(q, cpb, spb, l0, params, response, measure, f, band, work)
        return e + add_stress_offset(q, cpb, spb, l0, measure, offset, f, band, work)
    nel = l0.shape[0]
    fz = work[6]
    kz = work[7]
    n = f.shape[0]
    for i in range(n):
        f[i] = 0.0
    for k in range(band.shape[0]):
        for j in range(n):
            band[k, j] = 0.0
    e = 0.0
    strain = work[1]
    for el in range(nel):
        e += _element_fast(q, el, l0[el], params[el], True, fz, kz, strain, cpb[el], spb[el],
                           offset[el, 0], offset[el, 1], offset[el, 2])
        _scatter_force(fz, 3 * el, f)
        _scatter_tangent(kz, 3 * el, band)
    return e


@njit(cache=True, nogil=True)
def beam_force_tangent_cs(q, cpb, spb, l0, params, response, measure, f, band, work):
    """:func:`beam_force_tangent` with cos/sin of every element's psibar given
    (cpb, spb: (nel,)), as kept by the stepper's curvilinear updates."""
    nel = l0.shape[0]
    fz = work[6]
    kz = work[7]
    n = f.shape[0]
    for i in range(n):
        f[i] = 0.0
    for k in range(band.shape[0]):
        for j in range(n):
            band[k, j] = 0.0
    e = 0.0
    strain = work[1]
    for el in range(nel):
        if measure == MODE_FAST:
            e += _element_fast(q, el, l0[el], params[el], True, fz, kz, strain, cpb[el], spb[el])
        else:
            e += _element(q, el, l0[el], params[el], response, measure, True, fz, kz, work,
                          cpb[el], spb[el])
        _scatter_force(fz, 3 * el, f)
        _scatter_tangent(kz, 3 * el, band)
    return e


@njit(cache=True, nogil=True)
def add_stress_offset(q, cpb, spb, l0, measure, offset, f, band, work):
    """Add the energy -sum_e l0 s_e . strain_e(q) of the per-element stress offsets
    s_e = offset[e] (pN, pN, pN um: axial, shear, bending) to the force f and the
    tangent band at q (cpb, spb: cos/sin of psibar); returns that energy (pN um).

    A constant stress offset is a shift of the rest strains, D^-1 s_e, for the linear
    law: the stepper's follower form of the discrete-FDT impulse (docs/model.md
    section 5), whose force stays along the element's strain gradients at the new
    state. Strains and their derivatives come from the element's strain measure."""
    nel = l0.shape[0]
    fz = work[6]
    kz = work[7]
    g = work[0]
    e = 0.0
    for el in range(nel):
        i0 = 3 * el
        le = l0[el]
        c = cpb[el]
        s = spb[el]
        inv = 1.0 / le
        a = ((q[i0 + 3] - q[i0]) * c + (q[i0 + 4] - q[i0 + 1]) * s) * inv
        b = (-(q[i0 + 3] - q[i0]) * s + (q[i0 + 4] - q[i0 + 1]) * c) * inv
        if measure & MODE_CHORD:
            chord_measure(a, b, g)
        else:
            reissner_measure(a, b, g)
        s0 = -offset[el, 0]
        s1 = -offset[el, 1]
        s2 = -offset[el, 2]
        kap = (q[i0 + 5] - q[i0 + 2]) * inv
        e += le * (s0 * g[0] + s1 * g[1] + s2 * kap)
        pa = s0 * g[2] + s1 * g[4]
        pb = s0 * g[3] + s1 * g[5]
        fz[0] = pa * c - pb * s
        fz[1] = pa * s + pb * c
        fz[2] = le * (pa * b - pb * a)
        fz[3] = s2
        # tangent: only the stress terms (the offset has no material stiffness)
        daa = s0 * g[6] + s1 * g[9]
        dab = s0 * g[7] + s1 * g[10]
        dbb = s0 * g[8] + s1 * g[11]
        a0, a1, a2 = c, s, le * b
        b0, b1, b2 = -s, c, -le * a
        kz[0, 0] = inv * (daa * a0 * a0 + 2.0 * dab * a0 * b0 + dbb * b0 * b0)
        kz[0, 1] = inv * (daa * a0 * a1 + dab * (a0 * b1 + b0 * a1) + dbb * b0 * b1)
        kz[1, 1] = inv * (daa * a1 * a1 + 2.0 * dab * a1 * b1 + dbb * b1 * b1)
        kz[0, 2] = (inv * (daa * a0 * a2 + dab * (a0 * b2 + b0 * a2) + dbb * b0 * b2)
                    + (-pa * s - pb * c))
        kz[1, 2] = (inv * (daa * a1 * a2 + dab * (a1 * b2 + b1 * a2) + dbb * b1 * b2)
                    + (pa * c - pb * s))
        kz[2, 2] = (inv * (daa * a2 * a2 + 2.0 * dab * a2 * b2 + dbb * b2 * b2)
                    - le * (pa * a + pb * b))
        kz[0, 3] = 0.0
        kz[1, 3] = 0.0
        kz[2, 3] = 0.0
        kz[3, 3] = 0.0
        kz[1, 0] = kz[0, 1]
        kz[2, 0] = kz[0, 2]
        kz[2, 1] = kz[1, 2]
        kz[3, 0] = 0.0
        kz[3, 1] = 0.0
        kz[3, 2] = 0.0
        _scatter_force(fz, i0, f)
        _scatter_tangent(kz, i0, band)
    return e


@njit(cache=True, nogil=True)
def stress_offset_energy(q, l0, measure, offset, work):
    """The energy -sum_e l0 s_e . strain_e(q) of :func:`add_stress_offset` alone."""
    g = work[0]
    e = 0.0
    for el in range(l0.shape[0]):
        i0 = 3 * el
        le = l0[el]
        pbar = 0.5 * (q[i0 + 2] + q[i0 + 5])
        c, s = cos_sin(pbar)
        inv = 1.0 / le
        a = ((q[i0 + 3] - q[i0]) * c + (q[i0 + 4] - q[i0 + 1]) * s) * inv
        b = (-(q[i0 + 3] - q[i0]) * s + (q[i0 + 4] - q[i0 + 1]) * c) * inv
        if measure & MODE_CHORD:
            chord_measure(a, b, g)
        else:
            reissner_measure(a, b, g)
        kap = (q[i0 + 5] - q[i0 + 2]) * inv
        e -= le * (offset[el, 0] * g[0] + offset[el, 1] * g[1] + offset[el, 2] * kap)
    return e


@njit(cache=True, nogil=True)
def mean_rotation_trig(q, cpb, spb):
    """cos and sin of every element's mean section rotation into cpb, spb."""
    nel = cpb.shape[0]
    for e in range(nel):
        pbar = 0.5 * (q[3 * e + 2] + q[3 * e + 5])
        cpb[e], spb[e] = cos_sin(pbar)


@njit(cache=True, nogil=True)
def element_strain_gradients(q, el, l0, params, response, measure, grad, stiff, work):
    """Strain gradients B = ds/dq_e (3, 6) into grad and the law's tangent D
    (3, 3) into stiff, at element el (used by the discrete-FDT noise)."""
    fz = work[6]
    kz = work[7]
    pb0 = 0.5 * (q[3 * el + 2] + q[3 * el + 5])
    g = work[0]
    tang = work[3]
    if measure == MODE_FAST:
        g[2] = 1.0
        g[3] = 0.0
        g[4] = 0.0
        g[5] = 1.0
        for i in range(3):
            for j in range(3):
                tang[i, j] = 0.0
        tang[0, 0] = params[0]
        tang[1, 1] = params[1]
        tang[2, 2] = params[2]
    else:
        c0, s0 = cos_sin(pb0)
        _element(q, el, l0, params, response, measure, False, fz, kz, work, c0, s0)
    i0 = 3 * el
    pbar = 0.5 * (q[i0 + 2] + q[i0 + 5])
    c, s = cos_sin(pbar)
    inv = 1.0 / l0
    a = ((q[i0 + 3] - q[i0]) * c + (q[i0 + 4] - q[i0 + 1]) * s) * inv
    b = (-(q[i0 + 3] - q[i0]) * s + (q[i0 + 4] - q[i0 + 1]) * c) * inv
    # d a/dq_e and d b/dq_e (rows), d kappa/dq_e
    da = (-c * inv, -s * inv, 0.5 * b, c * inv, s * inv, 0.5 * b)
    db = (s * inv, -c * inv, -0.5 * a, -s * inv, c * inv, -0.5 * a)
    dk = (0.0, 0.0, -inv, 0.0, 0.0, inv)
    for i in range(6):
        grad[0, i] = g[2] * da[i] + g[3] * db[i]
        grad[1, i] = g[4] * da[i] + g[5] * db[i]
        grad[2, i] = dk[i]
    for i in range(3):
        for j in range(3):
            stiff[i, j] = tang[i, j]


@njit(cache=True, nogil=True)
def element_strains(q, l0, params, response, measure, out, work):
    """Strains (eps, gamma, kappa) of every element into out (nel, 3)."""
    nel = l0.shape[0]
    fz = work[6]
    kz = work[7]
    strain = work[1]
    for el in range(nel):
        pbar = 0.5 * (q[3 * el + 2] + q[3 * el + 5])
        c, s = cos_sin(pbar)
        if measure == MODE_FAST:
            _element_fast(q, el, l0[el], params[el], False, fz, kz, strain, c, s)
        else:
            _element(q, el, l0[el], params[el], response, measure, False, fz, kz, work, c, s)
        out[el, 0] = strain[0]
        out[el, 1] = strain[1]
        out[el, 2] = strain[2]
