"""Compiled Metropolis-adjusted implicit step: the exact Boltzmann distribution at any dt.

One step of length h from the state x (docs/model.md section 6, docs/THEORY.md section 10):

1. *Proposal* (backward Euler with the discrete fluctuation-dissipation noise).
   Draw eta ~ N(0, Sigma(x)), Sigma(x) = kT h [2 C(x) + h K_m(x)], as eta = L_x z from
   the Cholesky factor L_x of Sigma(x) (which the step needs anyway for the densities;
   :func:`factor_impulse`) and n standard normals z. K_m = sum_e l0 B_e^T D_e B_e is
   the material (constitutive) stiffness, B_e the strain gradients and D_e the section
   tangent at x: the covariance is that of the drag noise sqrt(2 kT h) S z (S S^T = C)
   plus the stress noise sqrt(kT) h sum_e sqrt(l0) B_e^T L_e z_e (L_e L_e^T = D_e),
   drawn from one factor. Solve

       Phi_x(y) := C(x) (y - x) + h [f(y) - F] = eta

   for y (Newton along the element strains, :func:`polyfem.kernels.stepper._solve_step`).
   For a linear model (f = K q, K = K_m) this chain is reversible for N(0, kT K^-1) at
   every h: its mean map (C + hK)^-1 C and Sigma make A Sigma_eq symmetric and
   Sigma = Sigma_eq - A Sigma_eq A^T. Every linear mode, resolved (lambda h << 1) or not
   (lambda h >> 1: it is redrawn from its conditional equilibrium each step), then has
   its exact variance; nothing is frozen.
2. *Metropolis-Hastings.* The map eta -> y has Jacobian J_x(y) = C(x) + h K(y) (K the
   full consistent tangent), so the proposal density is
   N(Phi_x(y); Sigma(x)) |det J_x(y)|, and y is accepted with probability min(1, a),

       log a = -[U(y) - U(x)]/kT + log N(Phi_y(x); Sigma(y)) - log N(Phi_x(y); Sigma(x))
               + log det J_y(x) - log det J_x(y),

   U = E - F.q. This makes exp(-U/kT) (Lebesgue measure on the free DOFs x, y, psi of
   the planar chain, i.e. the flexible, stiff-spring Boltzmann distribution of the
   discretised model) exactly stationary whatever h and whatever modes the step
   resolves (Metropolis-adjusted implicit schemes: Bou-Rabee, Donev & Vanden-Eijnden,
   Multiscale Model. Simul. 12, 781 (2014)). A rejected step leaves x unchanged (that
   step still counts as time). A Newton failure, an indefinite Jacobian at y or a
   residual above ``residual_tol`` (in the Sigma(x)^-1 norm) is a rejection.
3. Optionally (``reversibility_check``) the reverse solve from y with eta' = Phi_y(x)
   must return x; this guards the uniqueness of the implicit root where C + hK can be
   indefinite (compressed filaments at large h).

Anisotropic friction: the translational friction of node i is built about its section
director t_i = (cos psi_i, sin psi_i), so the mobility block of node i depends on psi_i
only and has no psi coupling: div M = 0 exactly and no kT div M drift exists.

Counters per realization (indices in :data:`COUNTER_NAMES`).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .banded import cholesky_block3 as cholesky
from .banded import cholesky_forward_block3, identity_rows, symmetric_matvec
from .banded import cholesky_solve_block3 as cholesky_solve
from .element import beam_force, beam_force_tangent_cs, element_strain_gradients, mean_rotation_trig
from .stepper import _anisotropic_drag, _curvilinear_update, _solve_step

COUNTER_NAMES = ("steps", "newton_iterations", "newton_failures", "rejections",
                 "indefinite_jacobians", "safeguarded_solves", "failed_step_index",
                 "reversibility_failures", "residual_failures")
N_COUNTERS = len(COUNTER_NAMES)
C_STEPS, C_NEWTON, C_NEWTON_FAIL, C_REJECT, C_INDEF, C_SAFE, C_FAILED, C_REVERSE, C_RESID = range(9)
STATUS_OK = 0
STATUS_FAILED = 1
#: proposal coordinates of the chain step: polar chords (True) or section-frame chord
#: components a, b (False; the Reissner strains, in which a linear law is quadratic)
POLAR = False


# log det of a banded factor as one log of the product of its pivots, kept inside the
# double range by exact rescaling with powers of two: with every node's product of three
# pivots d in [LD_NODE_MIN, LD_NODE_MAX], the running product stays in [2^-300, 2^300]
# before and within [2^-900, 2^900] after each factor, so no step under- or overflows;
# a factor with any node outside that range takes one log per pivot instead
LD_NODE_MIN = 2.0 ** -600
LD_NODE_MAX = 2.0 ** 600
_LD_LOW = 2.0 ** -300
_LD_HIGH = 2.0 ** 300
_LD_SCALE = 2.0 ** 600
_LD_ISCALE = 2.0 ** -600
_LD_LN_SCALE = 600.0 * math.log(2.0)


@njit(cache=True, nogil=True, inline="always")
def log_det_step(p, k, d):
    """One node's factor d of the product p = P 2^(600 k): returns (p d rescaled, k).
    Branch-free (the batched kernel calls it in lane loops); the rescalings are exact."""
    p = p * d
    lo = p < _LD_LOW
    hi = p > _LD_HIGH
    p = p * (_LD_SCALE if lo else 1.0)
    p = p * (_LD_ISCALE if hi else 1.0)
    k = k + ((1.0 if hi else 0.0) - (1.0 if lo else 0.0))
    return p, k


@njit(cache=True, nogil=True, inline="always")
def log_det_node_wild(d):
    """True where a node's product of pivots d is outside [LD_NODE_MIN, LD_NODE_MAX] or
    not a number: then the product form is not safe and the factor takes one log per pivot."""
    return not ((d >= LD_NODE_MIN) & (d <= LD_NODE_MAX))


@njit(cache=True, nogil=True, inline="always")
def log_det_finish(p, k):
    """log det A = -2 log(P) of the rescaled product P = p 2^(600 k) of reciprocal pivots."""
    return -2.0 * (math.log(p) + k * _LD_LN_SCALE)


@njit(cache=True, nogil=True)
def log_det_per_node(band):
    """log det A from the factor of :func:`cholesky_block3`: one log per reciprocal
    diagonal, any positive double (the fallback of :func:`_log_det_factor`)."""
    s = 0.0
    for j in range(band.shape[1]):
        s -= 2.0 * math.log(band[0, j])
    return s


@njit(cache=True, nogil=True)
def _log_det_factor(band):
    """log det A from the factor of :func:`cholesky_block3` (diagonal holds 1/L_ii): one
    log of the product of all reciprocal diagonals, node by node (:func:`log_det_step`),
    or one log per pivot where a node's product is out of range."""
    p = 1.0
    k = 0.0
    wild = False
    for i in range(band.shape[1] // 3):
        j = 3 * i
        d = band[0, j] * band[0, j + 1] * band[0, j + 2]
        wild = wild | log_det_node_wild(d)
        p, k = log_det_step(p, k, d)
    if wild:
        return log_det_per_node(band)
    return log_det_finish(p, k)


@njit(cache=True, nogil=True)
def material_band(q, l0, params, response, measure, out, work, grad, stiff):
    """K_m = sum_e l0 B_e^T D_e B_e (pN/um, ...) in lower band storage (6, n)."""
    n = q.shape[0]
    for k in range(out.shape[0]):
        for j in range(n):
            out[k, j] = 0.0
    for e in range(l0.shape[0]):
        element_strain_gradients(q, e, l0[e], params[e], response, measure, grad, stiff, work)
        i0 = 3 * e
        for a in range(6):
            for b in range(a + 1):
                v = 0.0
                for i in range(3):
                    gi = grad[i, a]
                    for j in range(3):
                        v += gi * stiff[i, j] * grad[j, b]
                out[a - b, i0 + b] += l0[e] * v


@njit(cache=True, nogil=True)
def _noise_covariance(cb, kmb, kT, h, free, out):
    """Sigma = kT h (2 C + h K_m), fixed DOFs as identity, factored in place.
    Returns (ok, log det Sigma)."""
    for k in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[k, j] = kT * h * (2.0 * cb[k, j] + h * kmb[k, j])
    identity_rows(out, free)
    if not cholesky(out):
        return False, 0.0
    return True, _log_det_factor(out)


@njit(cache=True, nogil=True)
def _jacobian(cb, kb, h, free, out):
    """J = C + h K (fixed DOFs identity) factored in place; (ok, log det J)."""
    for k in range(out.shape[0]):
        for j in range(out.shape[1]):
            out[k, j] = cb[k, j] + h * kb[k, j]
    identity_rows(out, free)
    if not cholesky(out):
        return False, 0.0
    return True, _log_det_factor(out)


@njit(cache=True, nogil=True)
def _quadratic(factor, v, tmp):
    """v^T A^-1 v = |L^-1 v|^2 with the factor L of A (forward substitution only)."""
    for i in range(v.shape[0]):
        tmp[i] = v[i]
    cholesky_forward_block3(factor, tmp)
    s = 0.0
    for i in range(v.shape[0]):
        s += tmp[i] * tmp[i]
    return s


@njit(cache=True, nogil=True)
def _residual(cb, y, x, fy, fext, h, free, out, tmp):
    """out = C (y - x) + h (f(y) - F) on the free DOFs (0 on fixed ones)."""
    n = y.shape[0]
    for i in range(n):
        tmp[i] = y[i] - x[i] if free[i] else 0.0
    symmetric_matvec(cb, tmp, out)
    for i in range(n):
        out[i] = out[i] + h * (fy[i] - fext[i]) if free[i] else 0.0


@njit(cache=True, nogil=True)
def _potential(e, q, fext, free):
    u = e
    for i in range(q.shape[0]):
        if free[i]:
            u -= fext[i] * q[i]
    return u


@njit(cache=True, nogil=True)
def strain_increment(y, x, l0, cy, sy, cx, sx, out):
    """The increment dq with ``_curvilinear_update(y, dq, 1) == x``: the linear map
    A(y)^-1 applied to the change of the chain coordinates (r_0, psi, a, b) from y to x
    (a, b the chord components in the section frame, cy, sy / cx, sx the cos/sin of the
    elements' mean rotations at y / x). Exact inverse: the chain is rebuilt from node 0."""
    n = y.shape[0]
    for i in range(0, n, 3):
        out[i + 2] = x[i + 2] - y[i + 2]
    out[0] = x[0] - y[0]
    out[1] = x[1] - y[1]
    for e in range(l0.shape[0]):
        i0 = 3 * e
        inv = 1.0 / l0[e]
        dxy = y[i0 + 3] - y[i0]
        dyy = y[i0 + 4] - y[i0 + 1]
        dxx = x[i0 + 3] - x[i0]
        dyx = x[i0 + 4] - x[i0 + 1]
        c = cy[e]
        s = sy[e]
        ay = (dxy * c + dyy * s) * inv
        by = (-dxy * s + dyy * c) * inv
        ax = (dxx * cx[e] + dyx * sx[e]) * inv
        bx = (-dxx * sx[e] + dyx * cx[e]) * inv
        dpb = 0.5 * (out[i0 + 2] + out[i0 + 5])
        u = (ax - ay - by * dpb) * l0[e]
        v = (bx - by + ay * dpb) * l0[e]
        out[i0 + 3] = out[i0] + u * c - v * s
        out[i0 + 4] = out[i0 + 1] + u * s + v * c


@njit(cache=True, nogil=True)
def anchor_weights(l0, out):
    """out (n_nodes,) = a_i = l_i / L, the nodal lengths over the length: the weights of
    the free chain's anchor point, its friction-weighted centroid (docs/model.md 10.1)."""
    nn = l0.shape[0] + 1
    for i in range(nn):
        out[i] = 0.0
    total = 0.0
    for e in range(nn - 1):
        out[e] += 0.5 * l0[e]
        out[e + 1] += 0.5 * l0[e]
        total += l0[e]
    for i in range(nn):
        out[i] /= total


@njit(cache=True, nogil=True)
def free_ends(free):
    """True where no DOF is held (free ends: the chain is placed by its centroid)."""
    for i in range(free.shape[0]):
        if not free[i]:
            return False
    return True


@njit(cache=True, nogil=True)
def translate_to_anchor(v, a, p, s, sign):
    """Translate the positions of v (n,) so that sum_i a_i v_i = sum_i a_i (p_i + sign s_i)
    (``a`` the anchor weights): the chain's anchor point moves by the anchor's increment.
    The step places the proposal (v = y rebuilt from node 0, p = x, s = dq, sign = 1) and
    its reverse increment (v = the increment y -> x built from node 0, p = x, s = y,
    sign = -1)."""
    for k in range(2):
        t = 0.0
        for i in range(a.shape[0]):
            t += a[i] * (p[3 * i + k] + sign * s[3 * i + k])
        for i in range(a.shape[0]):
            t -= a[i] * v[3 * i + k]
        for i in range(a.shape[0]):
            v[3 * i + k] += t


@njit(cache=True, nogil=True)
def polar_update(x, dq, l0, out):
    """out = the increment dq taken along the polar chain coordinates: node 0's position
    and every section rotation psi linearly, every chord's angle phi_e and length
    rho_e l0 by their linearised increments, the chain rebuilt from node 0
    (r_{e+1} = r_e + rho_e l0 (cos phi_e, sin phi_e)). Returns sum_e log(rho_e(out)),
    the log of the Jacobian factor prod rho_e of q -> (r_0, psi, phi, rho)."""
    n = x.shape[0]
    for i in range(0, n, 3):
        out[i + 2] = x[i + 2] + dq[i + 2]
    out[0] = x[0] + dq[0]
    out[1] = x[1] + dq[1]
    logj = 0.0
    for e in range(l0.shape[0]):
        i0 = 3 * e
        dx = x[i0 + 3] - x[i0]
        dy = x[i0 + 4] - x[i0 + 1]
        ddx = dq[i0 + 3] - dq[i0]
        ddy = dq[i0 + 4] - dq[i0 + 1]
        r2 = dx * dx + dy * dy
        r = math.sqrt(r2)
        dphi = (dx * ddy - dy * ddx) / r2
        drho = (dx * ddx + dy * ddy) / r
        rn = r + drho
        if not (rn > 0.0):
            return -np.inf
        c = dx / r
        s = dy / r
        cd = math.cos(dphi)
        sd = math.sin(dphi)
        out[i0 + 3] = out[i0] + rn * (c * cd - s * sd)
        out[i0 + 4] = out[i0 + 1] + rn * (s * cd + c * sd)
        logj += math.log(rn / l0[e])
    return logj


@njit(cache=True, nogil=True)
def _polar_log_jacobian(x, l0):
    s = 0.0
    for e in range(l0.shape[0]):
        i0 = 3 * e
        dx = x[i0 + 3] - x[i0]
        dy = x[i0 + 4] - x[i0 + 1]
        s += math.log(math.sqrt(dx * dx + dy * dy) / l0[e])
    return s


@njit(cache=True, nogil=True)
def polar_increment(y, x, out):
    """The increment dq with ``polar_update(y, dq) == x`` (exact inverse)."""
    n = y.shape[0]
    for i in range(0, n, 3):
        out[i + 2] = x[i + 2] - y[i + 2]
    out[0] = x[0] - y[0]
    out[1] = x[1] - y[1]
    for e in range(n // 3 - 1):
        i0 = 3 * e
        dxy = y[i0 + 3] - y[i0]
        dyy = y[i0 + 4] - y[i0 + 1]
        dxx = x[i0 + 3] - x[i0]
        dyx = x[i0 + 4] - x[i0 + 1]
        ry = math.sqrt(dxy * dxy + dyy * dyy)
        rx = math.sqrt(dxx * dxx + dyx * dyx)
        # angle of chord x relative to chord y, in (-pi, pi]
        dphi = math.atan2(dxy * dyx - dyy * dxx, dxy * dxx + dyy * dyx)
        drho = rx - ry
        c = dxy / ry
        s = dyy / ry
        out[i0 + 3] = out[i0] + drho * c - ry * dphi * s
        out[i0 + 4] = out[i0 + 1] + drho * s + ry * dphi * c


@njit(cache=True, nogil=True)
def _band_matvec(cb, kb, h, v, out, tmp):
    """out = (C + h K) v for two lower bands."""
    symmetric_matvec(cb, v, out)
    symmetric_matvec(kb, v, tmp)
    for i in range(v.shape[0]):
        out[i] += h * tmp[i]


@njit(cache=True, nogil=True)
def _scratch(n, nel, cband):
    """The work arrays both Metropolis loops use (allocated once per realization call):
    element work tuple, two material bands, the two noise-covariance factors, a Jacobian
    factor, the drag at x and y, the anisotropic factors at x and y, seven n-vectors, the
    element gradient/tangent scratch, the channel mask and four nel trig vectors."""
    work = (np.zeros(12), np.zeros(3), np.zeros(3), np.zeros((3, 3)), np.zeros((3, 6)),
            np.zeros(6), np.zeros(4), np.zeros((4, 4)))
    return (work, np.zeros((6, n)), np.zeros((6, n)), np.zeros((6, n)), np.zeros((6, n)),
            np.zeros((6, n)), cband.copy(), cband.copy(), np.zeros((n // 3, 3)),
            np.zeros((n // 3, 3)), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n),
            np.zeros(n), np.zeros(n), np.zeros(n), np.zeros((3, 6)), np.zeros((3, 3)),
            np.ones(3), np.zeros(nel), np.zeros(nel), np.zeros(nel), np.zeros(nel))


@njit(cache=True, nogil=True)
def _take_state(x, fx, cx_trig, sx_trig, sig_x, c_x, k_x, nodefac_x,
                y, fy, cy_trig, sy_trig, sig_y, c_y, k_y, nodefac_y):
    """Make the accepted proposal y the current state: DOFs, force, element trig, the
    noise-covariance factor, the drag band, a stiffness band and the anisotropic factors."""
    x[:] = y
    fx[:] = fy
    cx_trig[:] = cy_trig
    sx_trig[:] = sy_trig
    sig_x[:, :] = sig_y
    c_x[:, :] = c_y
    k_x[:, :] = k_y
    nodefac_x[:, :] = nodefac_y


@njit(cache=True, nogil=True)
def factor_impulse(sig, z, free, eta):
    """eta = L z on the free DOFs, 0 on the fixed ones, with L the Cholesky factor of
    Sigma(x) = kT h [2 C(x) + h K_m(x)] in :func:`cholesky_block3` storage (the diagonal
    holds 1/L_ii; fixed rows and columns those of the identity), so eta ~ N(0, Sigma(x))
    from n standard normals z. Returns eta^T Sigma(x)^-1 eta = sum of z_i^2 over the
    free DOFs (the forward proposal's quadratic form, without a solve).

    Row i of the block-tridiagonal factor has entries back to the first DOF of the
    previous node, k <= 3 + i mod 3 (the rest of the band is exactly zero)."""
    w = sig.shape[0] - 1
    n = sig.shape[1]
    quad = 0.0
    for i in range(n):
        if not free[i]:
            eta[i] = 0.0
            continue
        s = z[i] / sig[0, i]
        kmax = 3 + i % 3
        if kmax > i:
            kmax = i
        if kmax > w:
            kmax = w
        for k in range(1, kmax + 1):
            s += sig[k, i - k] * z[i - k]
        eta[i] = s
        quad += z[i] * z[i]
    return quad


@njit(cache=True, nogil=True)
def _record(x, record_dofs, out):
    for j in range(record_dofs.shape[0]):
        out[j] = x[record_dofs[j]]


@njit(cache=True, nogil=True)
def _run_one(b, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso, free, l0,
             params, response, measure, pos_tol, rot_tol, pos_limit, max_full, max_safe,
             residual_tol, reversibility_check, record_every, record_dofs, records, status):
    """Advance realization b by ``noise.shape[1]`` Metropolis-adjusted steps of length dt.

    Arrays: q, fq (B, n) in/out (fq = f(q) on return); counters (B, N_COUNTERS) int64;
    noise (B, steps, n + 1) standard normals (the proposal's, multiplied by the factor
    of Sigma(x) | the acceptance variate); records (B, steps // record_every,
    len(record_dofs)) out; status (B,) out. cband (6, n) drag band C (sband, efac: its
    noise factors, used by the theta kernels and not read here);
    aniso (nel, 2) [zeta_par, zeta_perp] per element (then cband/sband hold the rest and
    the translational drag is built about the nodal directors) or shape (0, 2).
    """
    n = q.shape[1]
    nsteps = noise.shape[1]
    nel = l0.shape[0]
    anisotropic = aniso.shape[0] > 0
    (work, km, _km_unused, sig_x, sig_y, jac, cx, cy, nodefac_x, nodefac_y, eta, xi, y, fy, phi,
     tmp, tmp2, grad, stiff, channels, cpb, spb, cn, sn) = _scratch(n, nel, cband)
    ws = np.zeros((7, n))
    kscratch = np.zeros((6, n))
    hscratch = np.zeros((6, n))
    ky = np.zeros((6, n))
    kx = np.zeros((6, n))
    fdummy = np.zeros(n)
    xr = np.zeros(n)
    ctmp = np.zeros(nel)
    stmp = np.zeros(nel)
    no_offset = np.zeros((0, 5))  # the theta step's stress offsets: none here
    cr = np.zeros(nel)
    sr = np.zeros(nel)
    h = dt
    status[b] = STATUS_OK
    x = q[b]
    fx = fq[b]
    # cache of the current state: f, U, K, C, Sigma factor, log det J_rev
    mean_rotation_trig(x, cpb, spb)
    ex = beam_force_tangent_cs(x, cpb, spb, l0, params, response, measure, fx, kx, work)
    ux = _potential(ex, x, fext, free)
    if anisotropic:
        _anisotropic_drag(x, l0, aniso, cband, cx, nodefac_x)
    material_band(x, l0, params, response, measure, km, work, grad, stiff)
    ok_s, ldsx = _noise_covariance(cx, km, kT, h, free, sig_x)
    if not ok_s:
        # Sigma(x) not positive definite (an indefinite section tangent): no proposal
        status[b] = STATUS_FAILED
        return
    ok_j, ldjx = _jacobian(cx, kx, h, free, jac)
    rec = 0
    for k in range(nsteps):
        # ---- proposal noise eta ~ N(0, Sigma(x)) from the factor of Sigma(x)
        factor_impulse(sig_x, noise[b, k], free, eta)
        z_accept = noise[b, k, n]
        accept = False
        # ---- implicit solve C(x)(y - x) + h (f(y) - F) = eta
        solved, its, safe = _solve_step(x, fx, eta, h, 1.0, fext, cx, free, l0, params,
                                        response, measure, pos_tol, rot_tol, pos_limit,
                                        max_full, max_safe, False, y, fdummy, ws, kscratch,
                                        hscratch, work, cpb, spb, cn, sn, ctmp, stmp,
                                        no_offset, False)
        counters[b, C_NEWTON] += its
        if safe:
            counters[b, C_SAFE] += 1
        if not solved:
            counters[b, C_NEWTON_FAIL] += 1
        else:
            # polish the root to the noise scale: |Sigma^-1/2 (Phi_x(y) - eta)| <= tol
            good = False
            for polish in range(4):
                ey = beam_force_tangent_cs(y, cn, sn, l0, params, response, measure, fy, ky, work)
                _residual(cx, y, x, fy, fext, h, free, phi, tmp)
                for i in range(n):
                    tmp2[i] = phi[i] - eta[i]
                res = math.sqrt(max(_quadratic(sig_x, tmp2, tmp), 0.0))
                if res <= residual_tol:
                    good = True
                    break
                if polish == 3 or not math.isfinite(res):
                    break
                if not _jacobian(cx, ky, h, free, jac)[0]:
                    break
                for i in range(n):
                    tmp2[i] = -tmp2[i]
                cholesky_solve(jac, tmp2)
                for i in range(n):
                    if free[i]:
                        y[i] += tmp2[i]
                mean_rotation_trig(y, cn, sn)
                counters[b, C_NEWTON] += 1
            if not good:
                counters[b, C_RESID] += 1
            else:
                ok_jy, ldjy = _jacobian(cx, ky, h, free, jac)
                if not ok_jy:
                    counters[b, C_INDEF] += 1
                else:
                    uy = _potential(ey, y, fext, free)
                    # forward density: Phi_x(y) under Sigma(x)
                    qf = _quadratic(sig_x, phi, tmp)
                    # reverse: C(y), Sigma(y), Phi_y(x), J_y(x) = C(y) + h K(x)
                    if anisotropic:
                        _anisotropic_drag(y, l0, aniso, cband, cy, nodefac_y)
                    else:
                        for kk in range(6):
                            for j in range(n):
                                cy[kk, j] = cx[kk, j]
                    material_band(y, l0, params, response, measure, km, work, grad, stiff)
                    ok_sy, ldsy = _noise_covariance(cy, km, kT, h, free, sig_y)
                    _residual(cy, x, y, fx, fext, h, free, xi, tmp)
                    qr = _quadratic(sig_y, xi, tmp)
                    if anisotropic:
                        ok_jr, ldjr = _jacobian(cy, kx, h, free, hscratch)
                    else:
                        ok_jr, ldjr = True, ldjx
                    log_a = (-(uy - ux) / kT - 0.5 * qr - 0.5 * ldsy + 0.5 * qf + 0.5 * ldsx
                             + ldjr - ldjy)
                    if ok_sy and ok_jr and math.isfinite(log_a):
                        # u = Phi(z) < a  <=>  log u < log a
                        u = 0.5 * math.erfc(-z_accept / math.sqrt(2.0))
                        accept = u > 0.0 and math.log(u) < log_a
                    if accept and reversibility_check:
                        okr, itr, safer = _solve_step(y, fy, xi, h, 1.0, fext, cy, free, l0,
                                                      params, response, measure, pos_tol,
                                                      rot_tol, pos_limit, max_full, max_safe,
                                                      False, xr, fdummy, ws, kscratch,
                                                      hscratch, work, cn, sn, cr, sr, ctmp,
                                                      stmp, no_offset, False)
                        counters[b, C_NEWTON] += itr
                        back = okr
                        if okr:
                            for i in range(n):
                                if free[i]:
                                    tol = rot_tol if (i % 3) == 2 else pos_tol
                                    if not (abs(xr[i] - x[i]) <= 1e3 * tol):
                                        back = False
                        if not back:
                            accept = False
                            counters[b, C_REVERSE] += 1
                    if accept:
                        _take_state(x, fx, cpb, spb, sig_x, cx, kx, nodefac_x,
                                    y, fy, cn, sn, sig_y, cy, ky, nodefac_y)
                        ux = uy
                        ldsx = ldsy
                        ldjx = ldjy
        if not accept:
            counters[b, C_REJECT] += 1
        counters[b, C_STEPS] += 1
        if record_every > 0 and (k + 1) % record_every == 0:
            _record(x, record_dofs, records[b, rec])
            rec += 1


@njit(cache=True, nogil=True)
def chain_state_factors(x, fx, l0, params, response, measure, fext, free, aniso, cband, c_out,
                        nodefac, km, sig, jac, work, grad, stiff, kT, h):
    """Everything the chain step needs of a state x: f(x) into fx, the drag C(x) into
    c_out with anisotropic friction (rebuilt about the directors; isotropic: c_out must
    hold the constant band already, as :func:`_scratch` gives it), K_m(x) into km, the
    factors of Sigma(x) and J(x) = C(x) + h K_m(x) into sig and jac. Returns (U(x),
    Sigma factorisable, log det Sigma, J factorisable, log det J); a failed factor's log
    det is 0."""
    u = _potential(beam_force(x, l0, params, response, measure, fx, work), x, fext, free)
    if aniso.shape[0] > 0:
        _anisotropic_drag(x, l0, aniso, cband, c_out, nodefac)
    material_band(x, l0, params, response, measure, km, work, grad, stiff)
    ok_s, lds = _noise_covariance(c_out, km, kT, h, free, sig)
    ok_j, ldj = _jacobian(c_out, km, h, free, jac)
    return u, ok_s, lds, ok_j, ldj


@njit(cache=True, nogil=True)
def chain_increment_draw(sig_x, z, free, eta, fext, fx, h, jac_x, dq):
    """dq = J(x)^-1 [h (F - f(x)) + eta] on the free DOFs (0 on the held ones), with
    eta = L_x z (:func:`factor_impulse`). Returns eta^T Sigma(x)^-1 eta."""
    qf = factor_impulse(sig_x, z, free, eta)
    n = dq.shape[0]
    for i in range(n):
        dq[i] = h * (fext[i] - fx[i]) + eta[i] if free[i] else 0.0
    cholesky_solve(jac_x, dq)
    for i in range(n):
        if not free[i]:
            dq[i] = 0.0
    return qf


@njit(cache=True, nogil=True)
def reverse_quadratic(cy, km_y, back, fy, fext, h, free, sig_y, phi, tmp):
    """eta'^T Sigma(y)^-1 eta' of the reverse noise eta' = J(y) dq' + h (f(y) - F) of the
    reverse increment dq' = ``back`` (held entries zeroed in place; eta' into phi)."""
    n = back.shape[0]
    for i in range(n):
        if not free[i]:
            back[i] = 0.0
    symmetric_matvec(cy, back, phi)
    symmetric_matvec(km_y, back, tmp)
    for i in range(n):
        phi[i] = phi[i] + h * tmp[i] + h * (fy[i] - fext[i]) if free[i] else 0.0
    return _quadratic(sig_y, phi, tmp)


@njit(cache=True, nogil=True)
def _run_one_strain(b, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso, free,
                    l0, params, response, measure, record_every, record_dofs, records, status):
    """Metropolis-adjusted steps with the chain-coordinate proposal (no Newton solve).

    The linear backward-Euler increment dq = J(x)^-1 [h (F - f(x)) + eta],
    J = C + h K_m, eta ~ N(0, Sigma(x)), is taken along the chain coordinates
    (r_0, psi, a, b) (``_curvilinear_update``) instead of the Cartesian DOFs. In those
    coordinates a linear material's energy is exactly quadratic and the Jacobian of
    q -> (r_0, psi, a, b) is constant, so the proposal density of y is
    N(J(x) dq - h (F - f(x)); Sigma(x)) |det J(x)| (up to that constant), and the
    reverse increment is dq' = :func:`strain_increment` (y -> x). For a linear model
    with a constant friction metric this is exact (accept rate 1); the rest is
    corrected by Metropolis-Hastings (module docstring). Valid when the fixed DOFs all
    belong to node 0 (free, grafted), which the caller checks. With free ends r_0 is
    replaced by the anchor point sum_i a_i r_i, the friction-weighted centroid
    (:func:`anchor_weights`, :func:`translate_to_anchor`): the same
    constant Jacobian, fewer rejections (docs/model.md 10.1).
    """
    n = q.shape[1]
    nsteps = noise.shape[1]
    nel = l0.shape[0]
    (work, km_x, km_y, sig_x, sig_y, jac_x, cx, cy, nodefac_x, nodefac_y, eta, xi, y, fy, phi,
     tmp, tmp2, grad, stiff, channels, cpb, spb, cn, sn) = _scratch(n, nel, cband)
    jac_y = np.zeros((6, n))
    dq = np.zeros(n)
    h = dt
    # free ends: the chain is placed by its friction-weighted centroid (docs/model.md 10.1)
    anchored = free_ends(free)
    anchor = np.zeros(nel + 1)
    anchor_weights(l0, anchor)
    status[b] = STATUS_OK
    x = q[b]
    fx = fq[b]
    mean_rotation_trig(x, cpb, spb)
    ux, ok_s, ldsx, ok_j, ldjx = chain_state_factors(x, fx, l0, params, response, measure,
                                                     fext, free, aniso, cband, cx, nodefac_x,
                                                     km_x, sig_x, jac_x, work, grad, stiff,
                                                     kT, h)
    if not ok_s:
        # Sigma(x) not positive definite (an indefinite section tangent): no proposal
        status[b] = STATUS_FAILED
        return
    logj_x = _polar_log_jacobian(x, l0) if POLAR else 0.0
    rec = 0
    for k in range(nsteps):
        qf = chain_increment_draw(sig_x, noise[b, k], free, eta, fext, fx, h, jac_x, dq)
        if POLAR:
            logj_y = polar_update(x, dq, l0, y)
            mean_rotation_trig(y, cn, sn)
        else:
            _curvilinear_update(x, dq, 1.0, l0, free, y, cpb, spb, cn, sn)
            logj_y = 0.0
        if anchored:
            translate_to_anchor(y, anchor, x, dq, 1.0)
        counters[b, C_NEWTON] += 1
        accept = False
        uy, ok_sy, ldsy, ok_jy, ldjy = chain_state_factors(y, fy, l0, params, response,
                                                           measure, fext, free, aniso, cband,
                                                           cy, nodefac_y, km_y, sig_y, jac_y,
                                                           work, grad, stiff, kT, h)
        if ok_sy and ok_jy and math.isfinite(uy):
            # reverse increment and its residual Phi' = J(y) dq' + h (f(y) - F)
            if POLAR:
                polar_increment(y, x, tmp2)
            else:
                strain_increment(y, x, l0, cn, sn, cpb, spb, tmp2)
            if anchored:
                translate_to_anchor(tmp2, anchor, x, y, -1.0)
            qr = reverse_quadratic(cy, km_y, tmp2, fy, fext, h, free, sig_y, phi, tmp)
            log_a = (-(uy - ux) / kT - 0.5 * qr - 0.5 * ldsy + ldjy
                     + 0.5 * qf + 0.5 * ldsx - ldjx + 2.0 * (logj_y - logj_x))
            if math.isfinite(log_a):
                u = 0.5 * math.erfc(-noise[b, k, n] / math.sqrt(2.0))
                accept = u > 0.0 and math.log(u) < log_a
        else:
            counters[b, C_INDEF] += 1
        if accept:
            _take_state(x, fx, cpb, spb, sig_x, cx, km_x, nodefac_x,
                        y, fy, cn, sn, sig_y, cy, km_y, nodefac_y)
            jac_x[:, :] = jac_y
            ux = uy
            ldsx = ldsy
            ldjx = ldjy
            logj_x = logj_y
        else:
            counters[b, C_REJECT] += 1
        counters[b, C_STEPS] += 1
        if record_every > 0 and (k + 1) % record_every == 0:
            _record(x, record_dofs, records[b, rec])
            rec += 1


@njit(cache=True, nogil=True)
def run_block(q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso, free, l0,
              params, response, measure, pos_tol, rot_tol, pos_limit, max_full, max_safe,
              residual_tol, reversibility_check, strain_proposal, record_every, record_dofs, records,
              status):
    """Advance B realizations one after the other (arguments: :func:`_run_one`;
    ``strain_proposal``: use :func:`_run_one_strain`)."""
    for b in range(q.shape[0]):
        if strain_proposal:
            _run_one_strain(b, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso,
                            free, l0, params, response, measure, record_every, record_dofs,
                            records, status)
            continue
        _run_one(b, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso, free, l0,
                 params, response, measure, pos_tol, rot_tol, pos_limit, max_full, max_safe,
                 residual_tol, reversibility_check, record_every, record_dofs, records, status)
    return 0


@njit(cache=True, nogil=True, parallel=True)
def run_block_parallel(q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso, free,
                       l0, params, response, measure, pos_tol, rot_tol, pos_limit, max_full,
                       max_safe, residual_tol, reversibility_check, strain_proposal, record_every,
                       record_dofs, records, status):
    """As :func:`run_block`, realizations spread over threads (bitwise the same numbers)."""
    for b in prange(q.shape[0]):
        if strain_proposal:
            _run_one_strain(b, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso,
                            free, l0, params, response, measure, record_every, record_dofs,
                            records, status)
            continue
        _run_one(b, q, fq, counters, noise, dt, kT, fext, cband, sband, efac, aniso, free, l0,
                 params, response, measure, pos_tol, rot_tol, pos_limit, max_full, max_safe,
                 residual_tol, reversibility_check, record_every, record_dofs, records, status)
    return 0
