"""Prototype (not part of the package): the section rotations of a grafted 3-D rod drawn
from their conditional equilibrium given the centerline, and a Metropolis-adjusted step built
on it (docs/model3d.md section 3.2, "What would fix it").

Coordinates in which the shear strain is linear: per element the two transverse
components s of the material chord direction g = R_r^T c/|c| and the twist phi of the
midpoint triad R_r about the chord, relative to the frame carried from the element's first
node by the minimal rotation
node rotations follow by the midpoint relation
q_{e+1} = q_r q_e^* q_r from the clamped q_0. The Haar Jacobian of this map is
prod_e 8 cos^2(t_e/2) / sqrt(1 - |s_e|^2), t_e the angle of q_e^* q_r. The draw: s from the
exact Gaussian of the shear energy, phi from the Laplace approximation of the exact energy
at its mode in phi (finite-difference Newton). The step: a backward-Euler Gaussian move of
the centerline in spherical chord coordinates (delta rho and a rotation in the tangent plane
per chord
friction T^T C T, stiffness and force of K_mat with the rotations condensed, at
the rotations' conditional mode), then the rotations redrawn; the Metropolis ratio carries
both proposal densities and the chord Jacobian (rho'/rho)^2.

Three measurements (free actin section as a scene builds it, grafted, L = 10.2 um = 0.6 lp):
  * the rotation draw alone at fixed positions of exact equilibrium states: the spread of
    the log importance weight -U/kBT - log q and the acceptance of an independence sampler
  * the whole step from one exact state: acceptance against dt.

    python benchmarks/fast_rotations_3d.py [--steps 40] [--json out.json]

Dense linear algebra and finite differences: ~1 s per step at N = 10 (a measurement, not
a simulator).
"""
import argparse
import json
import math
import time

import numpy as np
from rotation_resolution_3d import point

from polyfem.rod3d.equilibrium import sample_states
from polyfem.rod3d.rod import RodState, band_to_dense
from polyfem.rod3d.rotations import exp_quaternion, rotation_matrix
from polyfem.rod3d.rotations import quaternion_conjugate as qc
from polyfem.rod3d.rotations import quaternion_multiply as qm
from polyfem.scene.builders3d import build_rod3d

E1 = np.array([1.0, 0.0, 0.0])


def rot_apply(w, u):
    """rotate vectors u (m,3) by rotation vectors w (m,3)."""
    q = exp_quaternion(w)
    R = rotation_matrix(q)
    return np.einsum('mij,mj->mi', R, u)


def qmin(a, b):
    """unit quaternion of the minimal rotation taking unit a to unit b."""
    q = np.concatenate([[1.0 + a @ b], np.cross(a, b)])
    return q / np.linalg.norm(q)


def rot(q, v):
    return rotation_matrix(q) @ v


class RotationDraw:
    def __init__(self, rod, kT):
        self.rod, self.kT = rod, kT
        st = rod.stiffness[0]
        l0 = rod.element_lengths[0]
        self.l0 = l0
        self.k_shear = st[1:3] * l0        # kGA l0 per component
        self.var_phi = kT * l0 / (4.0 * st[3])

    def var_s(self, rho):
        return self.kT / (self.k_shear[None, :] * (rho[:, None] / self.l0) ** 2)

    def build(self, X, q0, s, phi):
        n_el = X.shape[0] - 1
        Q = np.empty((n_el + 1, 4))
        Q[0] = q0
        logjac = 0.0
        for e in range(n_el):
            c = X[e + 1] - X[e]
            ch = c / np.linalg.norm(c)
            t = rot(Q[e], E1)
            F = qm(qmin(t, ch), Q[e])
            g = np.array([math.sqrt(1.0 - s[e] @ s[e]), s[e, 0], s[e, 1]])
            b = qmin(g, E1)
            qr = qm(qm(exp_quaternion(phi[e] * ch), F), b)
            A = qm(qc(Q[e]), qr)
            Q[e + 1] = qm(qm(qr, qc(Q[e])), qr)
            Q[e + 1] /= np.linalg.norm(Q[e + 1])
            half = 2.0 * math.acos(min(1.0, abs(A[0])))     # rotation angle of A
            logjac += math.log(8.0 * math.cos(0.5 * half) ** 2) - 0.5 * math.log(1.0 - s[e] @ s[e])
        return Q, logjac

    def invert(self, X, Q):
        n_el = X.shape[0] - 1
        s = np.empty((n_el, 2))
        phi = np.empty(n_el)
        logjac = 0.0
        Q = Q.copy()
        for e in range(n_el):
            if Q[e] @ Q[e + 1] < 0:
                Q[e + 1] = -Q[e + 1]
            qr = Q[e] + Q[e + 1]
            qr /= np.linalg.norm(qr)
            c = X[e + 1] - X[e]
            ch = c / np.linalg.norm(c)
            g = rotation_matrix(qr).T @ ch
            s[e] = g[1:]
            t = rot(Q[e], E1)
            F = qm(qmin(t, ch), Q[e])
            b = qmin(g, E1)
            w = qm(qm(qr, qc(b)), qc(F))       # = exp(phi ch)
            if w[0] < 0:
                w = -w
            phi[e] = 2.0 * math.atan2(w[1:] @ ch, w[0])
            A = qm(qc(Q[e]), qr)
            half = 2.0 * math.acos(min(1.0, abs(A[0])))
            logjac += math.log(8.0 * math.cos(0.5 * half) ** 2) - 0.5 * math.log(1.0 - s[e] @ s[e])
        return s, phi, logjac

    def logq(self, X, s, phi, logjac):
        rho = np.linalg.norm(X[1:] - X[:-1], axis=1)
        vs = self.var_s(rho)
        lq = (-0.5 * np.sum(s ** 2 / vs) - 0.5 * np.sum(np.log(vs))
              - 0.5 * np.sum(phi ** 2) / self.var_phi - 0.5 * phi.size * math.log(self.var_phi))
        return lq - logjac

    def laplace(self, X, q0):
        """No mode: s from the shear energy, phi from the torsion alone (var kBT l0/(4 GJ))."""
        return None

    def draw(self, X, q0, rng, mode=None):
        rho = np.linalg.norm(X[1:] - X[:-1], axis=1)
        s = rng.standard_normal((rho.size, 2)) * np.sqrt(self.var_s(rho))
        phi = rng.standard_normal(rho.size) * math.sqrt(self.var_phi)
        Q, lj = self.build(X, q0, s, phi)
        return Q, self.logq(X, s, phi, lj)


class RotationDrawLaplace(RotationDraw):
    """phi from the Laplace (Gaussian) approximation at the conditional mode in phi (s = 0),
    by Newton with finite-difference derivatives of the exact energy; s as before."""

    def energy_phi(self, X, q0, phi):
        Q, _ = self.build(X, q0, np.zeros((phi.size, 2)), phi)
        return self.rod.energy(RodState(X, np.ascontiguousarray(Q))) / self.kT

    def laplace(self, X, q0, eps=1e-4, iters=8):
        n = X.shape[0] - 1
        phi = np.zeros(n)
        for it in range(iters):
            g = np.empty(n)
            H = np.empty((n, n))
            e0 = self.energy_phi(X, q0, phi)
            ep = np.empty(n)
            em = np.empty(n)
            for i in range(n):
                d = np.zeros(n)
                d[i] = eps
                ep[i] = self.energy_phi(X, q0, phi + d)
                em[i] = self.energy_phi(X, q0, phi - d)
            g = (ep - em) / (2 * eps)
            for i in range(n):
                H[i, i] = (ep[i] - 2 * e0 + em[i]) / eps ** 2
                for j in range(i):
                    d = np.zeros(n)
                    d[i] = eps
                    d[j] = eps
                    epp = self.energy_phi(X, q0, phi + d)
                    H[i, j] = H[j, i] = (epp - ep[i] - ep[j] + e0) / eps ** 2
            step = np.linalg.solve(H, g)
            phi = phi - step
            if np.max(np.abs(step)) < 1e-9:
                break
        return phi, H

    def logq(self, X, s, phi, logjac, mode=None):
        rho = np.linalg.norm(X[1:] - X[:-1], axis=1)
        vs = self.var_s(rho)
        m, H = mode
        d = phi - m
        L = np.linalg.cholesky(H)
        return (-0.5 * np.sum(s ** 2 / vs) - 0.5 * np.sum(np.log(vs))
                - 0.5 * d @ H @ d + np.sum(np.log(np.diag(L)))) - logjac

    def draw(self, X, q0, rng, mode=None):
        mode = mode or self.laplace(X, q0)
        rho = np.linalg.norm(X[1:] - X[:-1], axis=1)
        s = rng.standard_normal((rho.size, 2)) * np.sqrt(self.var_s(rho))
        L = np.linalg.cholesky(mode[1])
        phi = mode[0] + np.linalg.solve(L.T, rng.standard_normal(rho.size))
        Q, lj = self.build(X, q0, s, phi)
        return Q, self.logq(X, s, phi, lj, mode)

    def logq_of(self, X, Q, mode=None):
        s, phi, lj = self.invert(X, Q)
        mode = mode or self.laplace(X, Q[0])
        return self.logq(X, s, phi, lj, mode)


class RotationDrawJoint(RotationDraw):
    """s and phi together from the Laplace approximation of the exact energy at its joint
    mode (finite-difference Newton in all 3 N coordinates: O(N^2) energies a step)."""

    def energy(self, X, q0, v):
        n = X.shape[0] - 1
        Q, _ = self.build(X, q0, v[:2 * n].reshape(n, 2), v[2 * n:])
        return self.rod.energy(RodState(X, np.ascontiguousarray(Q))) / self.kT

    def laplace(self, X, q0, iters=6):
        n = X.shape[0] - 1
        m = 3 * n
        eps = np.concatenate([np.full(2 * n, 1e-5), np.full(n, 1e-4)])
        eye = np.eye(m)
        v = np.zeros(m)
        for _ in range(iters):
            e0 = self.energy(X, q0, v)
            ep = np.array([self.energy(X, q0, v + eps[i] * eye[i]) for i in range(m)])
            em = np.array([self.energy(X, q0, v - eps[i] * eye[i]) for i in range(m)])
            g = (ep - em) / (2 * eps)
            H = np.empty((m, m))
            for i in range(m):
                H[i, i] = (ep[i] - 2 * e0 + em[i]) / eps[i] ** 2
                for j in range(i):
                    d = eps[i] * eye[i] + eps[j] * eye[j]
                    H[i, j] = H[j, i] = ((self.energy(X, q0, v + d) - ep[i] - ep[j] + e0)
                                         / (eps[i] * eps[j]))
            step = np.linalg.solve(H, g)
            v = v - step
            if np.max(np.abs(step / eps)) < 1e-3:
                break
        return v, H

    def draw(self, X, q0, rng, mode=None):
        n = X.shape[0] - 1
        v0, H = mode or self.laplace(X, q0)
        L = np.linalg.cholesky(H)
        v = v0 + np.linalg.solve(L.T, rng.standard_normal(v0.size))
        Q, lj = self.build(X, q0, v[:2 * n].reshape(n, 2), v[2 * n:])
        d = v - v0
        return Q, -0.5 * d @ H @ d + np.sum(np.log(np.diag(L))) - lj


def basis(u):
    a = np.where(np.abs(u[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
    p1 = np.cross(u, a)
    p1 /= np.linalg.norm(p1, axis=1, keepdims=True)
    p2 = np.cross(u, p1)
    return p1, p2


class Step:
    def __init__(self, rod, kT, h, zt, seed=0):
        self.rod, self.kT, self.h = rod, kT, h
        n = rod.n_nodes
        self.n = n
        self.ne = n - 1
        w = rod.node_lengths()
        self.ct = np.repeat(zt * w[1:], 3)
        self.t = np.array([6 * i + a for i in range(1, n) for a in range(3)])
        self.r = np.array([6 * i + 3 + a for i in range(1, n) for a in range(3)])
        self.rng = np.random.default_rng(seed)
        self.rd = RotationDrawLaplace(rod, kT)
        self.steps = self.accepted = self.chart = 0
        self.parts = []

    def tmap(self, X):
        c = X[1:] - X[:-1]
        rho = np.linalg.norm(c, axis=1)
        u = c / rho[:, None]
        p1, p2 = basis(u)
        ne = self.ne
        cols = [u, rho[:, None] * np.cross(p1, u), rho[:, None] * np.cross(p2, u)]
        T = np.zeros((3 * ne, 3 * ne))      # node i (1..N) displacement = sum_{e < i} dc_e
        for e in range(ne):
            Be = np.stack(cols, axis=-1)[e]   # (3, 3)
            for i in range(e, ne):            # node i+1 gets element e's dc
                T[3 * i:3 * i + 3, 3 * e:3 * e + 3] = Be
        return T, rho, u, p1, p2

    def gaussian(self, X, Q):
        e, f, ks, km = self.rod.force_and_tangents(RodState(X, Q))
        km = band_to_dense(km, 11, 0, symmetric=True)
        t, r = self.t, self.r
        krr_inv_krt = np.linalg.solve(km[np.ix_(r, r)], km[np.ix_(r, t)])
        kc = km[np.ix_(t, t)] - km[np.ix_(t, r)] @ krr_inv_krt
        fc = f[t] - krr_inv_krt.T @ f[r]
        T, rho, u, p1, p2 = self.tmap(X)
        C = T.T @ np.diag(self.ct) @ T
        K = T.T @ kc @ T
        K = 0.5 * (K + K.T)
        G = T.T @ fc
        return dict(e=e, J=C + self.h * K, S=self.kT * self.h * (2 * C + self.h * K), G=G,
                    rho=rho, u=u, p1=p1, p2=p2)

    def qstar(self, X, q0, mode):
        Qs, _ = self.rd.build(X, q0, np.zeros((self.ne, 2)), mode[0])
        return np.ascontiguousarray(Qs)

    @staticmethod
    def logN(r, S):
        L = np.linalg.cholesky(S)
        y = np.linalg.solve(L, r)
        return -0.5 * y @ y - np.sum(np.log(np.diag(L)))

    def step(self, X, Q, cache):
        self.steps += 1
        kT, h = self.kT, self.h
        if cache is None:
            mode = self.rd.laplace(X, Q[0])
            cache = (self.gaussian(X, self.qstar(X, Q[0], mode)), mode)
        g1, mode = cache
        eta = np.linalg.cholesky(g1["S"]) @ self.rng.standard_normal(g1["S"].shape[0])
        z = np.linalg.solve(g1["J"], -h * g1["G"] + eta).reshape(-1, 3)
        rho, u = g1["rho"], g1["u"]
        drho = z[:, 0]
        om = z[:, 1:2] * g1["p1"] + z[:, 2:3] * g1["p2"]
        if np.any(np.linalg.norm(om, axis=1) >= 0.5 * math.pi) or np.any(rho + drho <= 0):
            self.chart += 1
            return X, Q, cache
        u2 = rot_apply(om, u)
        rho2 = rho + drho
        X2 = np.vstack([X[:1], X[0] + np.cumsum(rho2[:, None] * u2, axis=0)])
        mode2 = self.rd.laplace(X2, Q[0])
        Q2, lq_fwd = self.rd.draw(X2, Q[0], self.rng, mode2)
        Q2 = np.ascontiguousarray(Q2)
        lq_rev = self.rd.logq_of(X, Q, mode)
        g2 = self.gaussian(X2, self.qstar(X2, Q[0], mode2))
        zr = np.stack([-drho, -(om * g2["p1"]).sum(1), -(om * g2["p2"]).sum(1)], axis=1).reshape(-1)
        eta_r = g2["J"] @ zr + h * g2["G"]
        e_new = self.rod.energy(RodState(X2, Q2))
        e_old = self.rod.energy(RodState(X, Q))
        parts = (-(e_new - e_old) / kT, self.logN(eta_r, g2["S"]) - self.logN(eta, g1["S"]),
                 np.linalg.slogdet(g2["J"])[1] - np.linalg.slogdet(g1["J"])[1],
                 2 * np.sum(np.log(rho2 / rho)), lq_rev - lq_fwd)
        log_a = sum(parts)
        self.parts.append(parts)
        if log_a >= 0 or self.rng.random() < math.exp(log_a):
            self.accepted += 1
            return X2, Q2, (g2, mode2)
        return X, Q, cache


def rod_and_point(n, dt="tau/1000"):
    """The grafted actin rod of :mod:`rotation_resolution_3d` (the same scene) and its point."""
    pt = point(n, kind="grafted", dt=dt)
    return build_rod3d(pt), pt


def rotation_rows(ns=(10, 30), states=2, draws=200, draw_class=None):
    draw_class = draw_class or RotationDrawLaplace
    rows = []
    for n in ns:
        rod, pt = rod_and_point(n)
        kT = pt.physics["kT"]
        x, q = sample_states(rod, kT, states, np.random.default_rng(0))
        rd = draw_class(rod, kT)
        rng = np.random.default_rng(5)
        for k in range(states):
            X, Q = np.ascontiguousarray(x[k]), np.ascontiguousarray(q[k])
            mode = rd.laplace(X, Q[0])
            lw = []
            for _ in range(draws):
                q2, lq = rd.draw(X, Q[0], rng, mode)
                lw.append(-rod.energy(RodState(X, np.ascontiguousarray(q2))) / kT - lq)
            lw = np.array(lw)
            acc = float(np.mean(np.minimum(1.0, np.exp(lw[1:] - lw[:-1]))))
            rows.append({"N": n, "state": k, "draw": draw_class.__name__,
                         "log_w_sd": float(lw.std()),
                         "independence_acceptance": acc})
    return rows


def step_rows(steps, dts=("tau/1e9", "tau/1e7", "tau/1e5", "tau/1000")):
    rows = []
    for dt in dts:
        rod, pt = rod_and_point(10, dt)
        ph = pt.physics
        x, q = sample_states(rod, ph["kT"], 1, np.random.default_rng(0))
        X, Q = np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0])
        st = Step(rod, ph["kT"], pt.seconds["run.dt"], ph["drag_coefficient"], seed=1)
        cache = None
        t0 = time.perf_counter()
        for _ in range(steps):
            X, Q, cache = st.step(X, Q, cache)
        p = np.array(st.parts)
        rows.append({"dt": dt, "dt_s": st.h, "steps": steps,
                     "acceptance": st.accepted / st.steps,
                     "log_a_sd": float(p.sum(1).std()),
                     "s_per_step": (time.perf_counter() - t0) / steps})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--joint-ns", default="10,30",
                    help="N of the joint (s, phi) Laplace draw (N = 30: ~8 min)")
    args = ap.parse_args(argv)
    rot = rotation_rows((10,), draw_class=RotationDraw) + rotation_rows()
    joint_ns = tuple(int(v) for v in args.joint_ns.split(",") if v)
    rot += rotation_rows(joint_ns, draw_class=RotationDrawJoint) if joint_ns else []
    print(f"{'draw':>20} {'N':>3} {'state':>5} {'sd log w':>9} {'independence acceptance':>24}")
    for r in rot:
        print(f"{r['draw']:>20} {r['N']:>3} {r['state']:>5} {r['log_w_sd']:>9.3f} "
              f"{r['independence_acceptance']:>24.3f}")
    step = step_rows(args.steps)
    print(f"\n{'dt':>9} {'dt, s':>9} {'acceptance':>10} {'sd log a':>9}   (N = 10, {args.steps} steps)")
    for r in step:
        print(f"{r['dt']:>9} {r['dt_s']:>9.2g} {r['acceptance']:>10.3f} {r['log_a_sd']:>9.3f}")
    out = {"benchmark": "fast_rotations_3d", "rotation_draw": rot, "step": step}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
