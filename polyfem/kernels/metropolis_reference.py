"""Plain-numpy twin of one Metropolis-adjusted chain-coordinate step
(:func:`polyfem.kernels.metropolis._run_one_strain`), for verifying the compiled kernel.

Dense linear algebra on the free DOFs only, written from the formulas of
docs/model.md section 10.1 and not from the kernel's code: the element strain gradients
of the Reissner chain, K_m = sum_e l0 B_e^T D_e B_e, J = C + h K_m,
Sigma = kT h (2 C + h K_m), the increment dq = J(x)^-1 [h (F - f(x)) + eta] taken along
the chain coordinates (r_0, psi, a, b), and the acceptance

    log a = -(U(y) - U(x))/kT + log N(Phi_y(x); Sigma(y)) + log det J(y)
            - log N(eta; Sigma(x)) - log det J(x).

Linear Reissner law only (D_e = diag(EA, k_s GA, EI)), isotropic friction, fixed DOFs on
node 0 (free and grafted ends). Units as the kernel: um, s, pN, pN um.
"""
from __future__ import annotations

import math

import numpy as np


def strain_gradients(q, l0):
    """B_e = d(a - 1, b, kappa)/dq_e (nel, 3, 6) of the Reissner chain: a, b the chord
    components in the frame of the mean section rotation psibar_e, kappa = dpsi/l0."""
    nel = l0.size
    out = np.zeros((nel, 3, 6))
    for e in range(nel):
        i0 = 3 * e
        pb = 0.5 * (q[i0 + 2] + q[i0 + 5])
        c, s = math.cos(pb), math.sin(pb)
        dx, dy = q[i0 + 3] - q[i0], q[i0 + 4] - q[i0 + 1]
        a = (dx * c + dy * s) / l0[e]
        b = (-dx * s + dy * c) / l0[e]
        t = np.array([c, s]) / l0[e]
        n = np.array([-s, c]) / l0[e]
        out[e, 0] = [-t[0], -t[1], 0.5 * b, t[0], t[1], 0.5 * b]
        out[e, 1] = [-n[0], -n[1], -0.5 * a, n[0], n[1], -0.5 * a]
        out[e, 2] = [0, 0, -1 / l0[e], 0, 0, 1 / l0[e]]
    return out


def material_stiffness(q, l0, params):
    """K_m (n, n) = sum_e l0 B_e^T diag(params_e) B_e (pN/um, pN, pN um)."""
    n = q.size
    km = np.zeros((n, n))
    for e, be in enumerate(strain_gradients(q, l0)):
        sl = slice(3 * e, 3 * e + 6)
        km[sl, sl] += l0[e] * be.T @ np.diag(params[e]) @ be
    return km


def anchor_weights(l0):
    """a_i = l_i / L (n_nodes,): the nodal lengths, the weights of the free chain's anchor
    point (its friction-weighted centroid, docs/model.md 10.1)."""
    a = np.zeros(l0.size + 1)
    a[:-1] += 0.5 * l0
    a[1:] += 0.5 * l0
    return a / l0.sum()


def chain_update(q, dq, l0, anchor=None):
    """q + dq along the chain coordinates: psi and r_0 linearly, every element's (a, b)
    by its linearised increment, the chain rebuilt from node 0 (docs/model.md 10.1); with
    weights ``anchor`` then translated so that sum a_i r_i moves by sum a_i dr_i."""
    out = q.copy()
    out[2::3] = q[2::3] + dq[2::3]
    out[:2] = q[:2] + dq[:2]
    for e in range(l0.size):
        i0 = 3 * e
        pb = 0.5 * (q[i0 + 2] + q[i0 + 5])
        dpb = 0.5 * (dq[i0 + 2] + dq[i0 + 5])
        c, s = math.cos(pb), math.sin(pb)
        d = q[i0 + 3:i0 + 5] - q[i0:i0 + 2]
        dd = dq[i0 + 3:i0 + 5] - dq[i0:i0 + 2]
        a = (d[0] * c + d[1] * s) / l0[e]
        b = (-d[0] * s + d[1] * c) / l0[e]
        an = a + (dd[0] * c + dd[1] * s) / l0[e] + b * dpb
        bn = b + (-dd[0] * s + dd[1] * c) / l0[e] - a * dpb
        cn, sn = math.cos(pb + dpb), math.sin(pb + dpb)
        out[i0 + 3] = out[i0] + l0[e] * (an * cn - bn * sn)
        out[i0 + 4] = out[i0 + 1] + l0[e] * (an * sn + bn * cn)
    if anchor is not None:
        for k in range(2):
            out[k::3] += anchor @ (q[k::3] + dq[k::3]) - anchor @ out[k::3]
    return out


def chain_increment(y, x, l0, anchor=None):
    """The dq with ``chain_update(y, dq, l0, anchor) == x`` (solved element by element for
    the chord-component increments, then mapped back to node increments)."""
    dq = np.zeros(y.size)
    dq[2::3] = x[2::3] - y[2::3]
    dq[:2] = x[:2] - y[:2]
    for e in range(l0.size):
        i0 = 3 * e
        pby = 0.5 * (y[i0 + 2] + y[i0 + 5])
        pbx = 0.5 * (x[i0 + 2] + x[i0 + 5])
        dpb = pbx - pby
        cy, sy = math.cos(pby), math.sin(pby)
        cx, sx = math.cos(pbx), math.sin(pbx)
        dyv = y[i0 + 3:i0 + 5] - y[i0:i0 + 2]
        dxv = x[i0 + 3:i0 + 5] - x[i0:i0 + 2]
        ay, by = (dyv[0] * cy + dyv[1] * sy) / l0[e], (-dyv[0] * sy + dyv[1] * cy) / l0[e]
        ax, bx = (dxv[0] * cx + dxv[1] * sx) / l0[e], (-dxv[0] * sx + dxv[1] * cx) / l0[e]
        # chord-frame increments (u, v) at y with a_x = a_y + u/l0 + b_y dpb, likewise b
        u = (ax - ay - by * dpb) * l0[e]
        v = (bx - by + ay * dpb) * l0[e]
        dq[i0 + 3] = dq[i0] + u * cy - v * sy
        dq[i0 + 4] = dq[i0 + 1] + u * sy + v * cy
    if anchor is not None:
        for k in range(2):
            dq[k::3] += anchor @ (x[k::3] - y[k::3]) - anchor @ dq[k::3]
    return dq


def _log_normal(cov, v):
    lc = np.linalg.cholesky(cov)
    w = np.linalg.solve(lc, v)
    return -0.5 * w @ w - np.log(np.diag(lc)).sum()


def _log_det(a):
    return 2.0 * np.log(np.diag(np.linalg.cholesky(a))).sum()


def chain_step(filament, drag_matrix, loads, kT, h, q, z, centroid=None):
    """One step from q (n,) with the noise row z (n + 1 standard normals: the proposal's,
    eta = L z on the free DOFs with L L^T = Sigma(x) their lower Cholesky factor | the
    acceptance variate). drag_matrix: the drag C (n, n) (with the element part). The
    drag noise sqrt(2 kT h) (S z + sum_e G_e z_e) plus the stress noise
    sqrt(kT) h sum_e sqrt(l0) B_e^T L_e z_e of the theta step has covariance Sigma(x):
    this step samples the same Gaussian from one factor. ``centroid``: anchor the chain at
    its friction-weighted centroid (True), at node 0 (False), or as the kernel does (None:
    the centroid for free ends). Returns (new state, accepted, log a)."""
    l0 = filament.element_lengths
    params = filament.params
    free = filament.free_mask
    n = q.size
    ix = np.ix_(free, free)

    def parts(state):
        km = material_stiffness(state, l0, params)
        f = filament.internal_force(state)
        u = filament.energy(state) - loads[free] @ state[free]
        return ((drag_matrix + h * km)[ix], kT * h * (2.0 * drag_matrix + h * km)[ix], f, u)

    # free ends: the chain is placed by its friction-weighted centroid
    if centroid is None:
        centroid = bool(np.all(free))
    anchor = anchor_weights(l0) if centroid else None
    jx, sx, fx, ux = parts(q)
    eta = np.zeros(n)
    eta[free] = np.linalg.cholesky(sx) @ z[:n][free]
    dq = np.zeros(n)
    dq[free] = np.linalg.solve(jx, (h * (loads - fx) + eta)[free])
    y = chain_update(q, dq, l0, anchor)
    jy, sy, fy, uy = parts(y)
    back = chain_increment(y, q, l0, anchor)
    phi = jy @ back[free] + h * (fy - loads)[free]
    log_a = (-(uy - ux) / kT + _log_normal(sy, phi) + _log_det(jy)
             - _log_normal(sx, eta[free]) - _log_det(jx))
    u = 0.5 * math.erfc(-z[n] / math.sqrt(2.0))
    accepted = bool(u > 0.0 and math.log(u) < log_a)
    return (y if accepted else q.copy()), accepted, log_a


def chain_coordinates(q, l0, anchor=None):
    """zeta = (x_0, y_0, psi_0..psi_N, a_0, b_0, ..) of a state q: node 0, the rotations and
    the chords in the frames of their mean rotations (divided by l0); with weights
    ``anchor`` the first entry is the anchor abscissa sum_i a_i x_i instead. Complex-safe."""
    psi = q[2::3]
    pb = 0.5 * (psi[:-1] + psi[1:])
    dx = np.diff(q[0::3])
    dy = np.diff(q[1::3])
    a = (dx * np.cos(pb) + dy * np.sin(pb)) / l0
    b = (-dx * np.sin(pb) + dy * np.cos(pb)) / l0
    first = q[:2] if anchor is None else np.array([anchor @ q[0::3], q[1]])
    return np.concatenate([first, psi, np.ravel(np.column_stack([a, b]))])


def chain_state(zeta, l0, anchor=None):
    """The state q of chain coordinates zeta (inverse of :func:`chain_coordinates`)."""
    nel = l0.size
    psi = zeta[2:nel + 3]
    ab = zeta[nel + 3:].reshape(nel, 2)
    pb = 0.5 * (psi[:-1] + psi[1:])
    dx = l0 * (ab[:, 0] * np.cos(pb) - ab[:, 1] * np.sin(pb))
    dy = l0 * (ab[:, 0] * np.sin(pb) + ab[:, 1] * np.cos(pb))
    q = np.zeros(3 * (nel + 1), dtype=zeta.dtype)
    q[0::3] = zeta[0] + np.concatenate([[0.0], np.cumsum(dx)])
    q[1::3] = zeta[1] + np.concatenate([[0.0], np.cumsum(dy)])
    q[2::3] = psi
    if anchor is not None:
        q[0::3] += zeta[0] - anchor @ q[0::3]
    return q


def chain_jacobian(zeta, l0, anchor=None):
    """T = dq/dzeta (n, n) by complex-step differentiation (exact to round-off)."""
    n = zeta.size
    t = np.zeros((n, n))
    for j in range(n):
        z = zeta.astype(complex)
        z[j] += 1e-30j
        t[:, j] = chain_state(z, l0, anchor).imag / 1e-30
    return t


def hinged_manifold_step(filament, drag_matrix, loads, kT, h, q, z, end_weight=1.0,
                         centroid=True):
    """One step of the hinged manifold kernel (:mod:`polyfem.kernels.hinged_manifold`,
    docs/model.md 10.5) from q with the noise row z, in dense chain coordinates: the chain
    proposal's increment, projected back to y_N = y_0 along B dc^T (B = w_i on the
    rotations), the reverse increment's tangent part, and

        log a = chain log ratio (reverse increment T_y v') + ln G_B(x) - ln G_B(y).

    ``centroid``: the chain's abscissa is placed by its friction-weighted centroid (else
    by node 0). Returns (new state, accepted, log a); (q, False, nan) where a projection
    fails or the reverse projection does not return to q."""
    l0 = filament.element_lengths
    anchor = anchor_weights(l0) if centroid else None
    params = filament.params
    free = filament.free_mask
    n = q.size
    nn = l0.size + 1
    ix = np.ix_(free, free)
    iy, iyn = 1, n - 2
    weights = np.zeros(n)
    weights[2:nn + 2] = 1.0
    weights[2] = weights[nn + 1] = end_weight

    def parts(state):
        km = material_stiffness(state, l0, params)
        f = filament.internal_force(state)
        u = filament.energy(state) - loads[free] @ state[free]
        return ((drag_matrix + h * km)[ix], kT * h * (2.0 * drag_matrix + h * km)[ix], f, u)

    def gradient(zeta):
        t = chain_jacobian(zeta, l0, anchor)
        return t, t[iyn] - t[iy]

    def projected(zeta, v, direction):
        alpha = 0.0
        for _ in range(30):
            zc = (zeta + v + alpha * direction).astype(complex)
            c0 = chain_state(zc.real, l0, anchor)
            c = c0[iyn] - c0[iy]
            if abs(c) <= 1e-12 * l0.sum():
                c0[iyn] = q[iyn]
                return c0
            zc += 1e-30j * direction
            qc = chain_state(zc, l0, anchor)
            alpha -= c / ((qc[iyn] - qc[iy]).imag / 1e-30)
        return None

    zx = chain_coordinates(q, l0, anchor)
    tx, dcx = gradient(zx)
    dirx = weights * dcx
    gx = dcx @ dirx
    jx, sx, fx, ux = parts(q)
    eta = np.zeros(n)
    eta[free] = np.linalg.cholesky(sx) @ z[:n][free]
    dq = np.zeros(n)
    dq[free] = np.linalg.solve(jx, (h * (loads - fx) + eta)[free])
    v = np.linalg.solve(tx, dq)
    y = projected(zx, v, dirx)
    if y is None:
        return q.copy(), False, math.nan
    zy = chain_coordinates(y, l0, anchor)
    ty, dcy = gradient(zy)
    diry = weights * dcy
    gy = dcy @ diry
    w = zx - zy
    vr = w - diry * (dcy @ w) / gy
    back = ty @ vr
    jy, sy, fy, uy = parts(y)
    phi = jy @ back[free] + h * (fy - loads)[free]
    log_a = (-(uy - ux) / kT + _log_normal(sy, phi) + _log_det(jy)
             - _log_normal(sx, eta[free]) - _log_det(jx) + math.log(gx) - math.log(gy))
    u = 0.5 * math.erfc(-z[n] / math.sqrt(2.0))
    accepted = bool(u > 0.0 and math.log(u) < log_a)
    if accepted:
        xr = projected(zy, vr, diry)
        if xr is None or not np.allclose(xr, q, rtol=0, atol=1e-8 * l0.mean()):
            return q.copy(), False, math.nan
    return (y if accepted else q.copy()), accepted, log_a
