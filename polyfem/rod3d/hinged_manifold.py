"""The hinged 3-D rod as a level set in chain coordinates: the constraint-manifold step.

Hinged, twist free (``hinged-twist-free``): node 0 a ball joint at o, node N held on
the x axis through o. In the free chain coordinates of :mod:`chain_coordinates`
z = (R_0 ... R_N, g_0 ... g_{N-1}) (node 0 at o; spatial spins theta_i, R_i ->
exp(theta_i) R_i; material chords g_e -> g_e + dg_e) the hinged states are the level set

    M = {z : c(z) = 0},   c(z) = (y_N - y_o, z_N - z_o),   x_N = o + sum_e l0 R_r,e g_e.

The ambient space is a Lie group (SO(3)^n x R^3N) with Haar x Lebesgue measure, which is,
up to a constant, the node measure (d^3x dHaar(R) per node; :mod:`chain_coordinates`).

*Metric.* On increments dz = (theta, dg) take the constant metric <a, b>_B = a^T B^-1 b,
B = blockdiag(b_i I_3 per node rotation, beta I_3 per chord). B commutes with the right
Jacobian of every exponential increment, D(u) = blockdiag(dexp(theta_i), I), and
D(-u) = D(u)^T; these two facts make the step below exact.

*Target on M.* By the coarea formula delta(c) dz = dsigma_B / sqrt(det G_B),
G_B = dc B dc^T (2 x 2; dc = dc/dz, :meth:`HingedManifold.tip_gradient`), sigma_B the
surface measure of the metric B: the hinged equilibrium on M is exp(-U/kBT) G_B^(-1/2)
dsigma_B.

*Step* (Zappa, Holmes-Cerfon & Goodman, Commun. Pure Appl. Math. 71, 2609 (2018), on a
group in the metric B; docs/model3d.md section 3.4). From x:

1. v = T(x)^-1 dq, dq the chain proposals' linear backward-Euler increment on the hinged
   free DOFs (zero y_N, z_N), so dc_x v = 0: v is tangent to M at x;
2. y = x (+) (v + B dc_x^T a), a in R^2 from a Newton-Broyden iteration from a = 0 with
   the slope dc_x B dc_x^T until |c| < tol (:meth:`HingedManifold.project`);
3. the reverse increment is exactly w = -(v + B dc_x^T a) (x = y (+) w); its tangent
   part at y, v' = w - B dc_y^T G_B(y)^-1 dc_y w, must project back to x (else reject: the
   reverse check: positions and rotations) and lie inside the chart: every node turn of
   v, v' and the full increment is at most ``max_turn`` (0.9 pi; below pi exp is one-to-one
   on a node's increment, so a reverse projection that returns to x used exactly w);
4. log a = [the chain log ratio with the reverse node increment T(y) v'] -
   ln det G_B(y) + ln det G_B(x).

Derivation of 4. With U_x a B-orthonormal basis of ker dc_x and v = U_x s, the
density of s is p(dq) |det A U_x| (A = T restricted to the hinged free rows). Bordering
the square free-chain map T' = [A; dc] (|det T'| constant) with [U_x, B dc_x^T], whose
B-Gram matrix is blockdiag(I, G_B), gives |det A U_x| = |det T'| sqrt(det B) /
sqrt(det G_B(x)). The map s -> y has ds = U_x^T B^-1 D(u)^-1 U_y dt (dt B-orthonormal
coordinates of T_y M); the reverse map has U_y^T B^-1 D(-u)^-1 U_x, the transpose, so the
two Jacobians are equal and cancel. What is left of target(y) p(x|y) / (target(x) p(y|x))
is the chain ratio times sqrt(det G_B(x) / det G_B(y)) (the densities of s) times the same
factor again (the targets): exp(4).

*Choice of B.* beta = 1, b_i = 1 is the Euclidean metric of the increments. The
correction B dc^T a then also stretches the chords, which are stiff; beta << 1 corrects
the tip by turning the nodes, which is nearly a rigid rotation (benchmarks/
hinged_manifold_3d.py measures the acceptance for both).

Units: um, rad.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from .chain_coordinates import MAX_TURN, ChainGeometry, apply_chain_increment, chain_geometry
from .rotations import hat_batch

__all__ = ["HingedManifold", "ManifoldPoint", "MAX_TURN", "describe"]

#: |c| at which the projection has converged, per max(L, 1 um)
PROJECTION_TOLERANCE = 1e-13
#: max |x' - x| of the reverse check, per max(L, 1 um)
RETURN_TOLERANCE = 1e-9


def describe(chord_weight: float = 0.0) -> str:
    """The projection's numerical choices at the defaults of :class:`HingedManifold`, in
    words (for the run record; the turn bound is :data:`MAX_TURN`)."""
    normal = "the node rotations" if chord_weight == 0 else f"B, chord weight {chord_weight:g}"
    return (f"onto the hinged states along {normal}, Newton-Broyden to "
            f"{PROJECTION_TOLERANCE:.0e} max(L, 1 um), reverse check to "
            f"{RETURN_TOLERANCE:.0e} max(L, 1 um)").replace("e-0", "e-")


class ManifoldPoint:
    """A hinged state with what the step needs of it: positions (n, 3), quaternions (n, 4),
    its :class:`ChainGeometry`, dc (2, 6 n - 3), G_B (2, 2) and ln det G_B."""

    __slots__ = ("positions", "quaternions", "geometry", "dc", "gram", "logdet_gram")


class HingedManifold:
    """The level set of the module docstring for elements of lengths ``element_lengths``
    (N,), node 0 at ``origin``, metric weights ``rotation_weights`` (n,) (b_i) and
    ``chord_weight`` (beta)."""

    def __init__(self, element_lengths, origin, rotation_weights=None,
                 chord_weight: float = 0.0, tolerance: Optional[float] = None,
                 max_iterations: int = 50, compiled: bool = True,
                 max_turn: float = MAX_TURN):
        self.l0 = np.asarray(element_lengths, float)
        self.n_el = self.l0.size
        n = self.n_el + 1
        self.origin = np.asarray(origin, float)
        b = np.ones(n) if rotation_weights is None else np.asarray(rotation_weights, float)
        if b.shape != (n,) or np.any(b <= 0) or not chord_weight >= 0:
            raise ValueError("rotation_weights must be n positive numbers and chord_weight >= 0")
        self.b = np.concatenate([np.repeat(b, 3), np.full(3 * self.n_el, float(chord_weight))])
        length = float(self.l0.sum())
        #: |c| at which the projection has converged (um)
        self.tolerance = (PROJECTION_TOLERANCE * max(length, 1.0) if tolerance is None
                          else float(tolerance))
        #: max |x' - x| of the reverse check (um)
        self.return_tolerance = RETURN_TOLERANCE * max(length, 1.0)
        self.max_iterations = int(max_iterations)
        self.compiled = bool(compiled)
        if not 0.0 < max_turn < np.pi:
            raise ValueError("max_turn must lie in (0, pi)")
        #: the largest node turn |theta_i| of a tangent increment and of a full increment
        #: (rad); below pi, so that exp is one-to-one on every node's increment
        self.max_turn = float(max_turn)

    # -- one state ---------------------------------------------------------------------------
    def tip_gradient(self, geometry: ChainGeometry) -> np.ndarray:
        """dc/dz (2, 6 n - 3): rows y_N, z_N; columns theta_0 ... theta_N, dg_0 ...
        dg_{N-1}. From x_N - o = sum_e (omega_r,e x d_e + l0 R_r,e dg_e),
        omega_r,e = (I - M_e) theta_e + M_e theta_{e+1} (:mod:`chain_coordinates`)."""
        n_el = self.n_el
        dh = hat_batch(geometry.chords)                       # (N, 3, 3)
        eye = np.eye(3)
        m = geometry.spin_maps
        dth = np.zeros((n_el + 1, 3, 3))
        dth[:-1] -= dh @ (eye - m)
        dth[1:] -= dh @ m
        dg = self.l0[:, None, None] * geometry.triads         # (N, 3, 3)
        out = np.empty((2, 6 * n_el + 3))
        out[:, : 3 * n_el + 3] = dth[:, 1:, :].transpose(1, 0, 2).reshape(2, -1)
        out[:, 3 * n_el + 3:] = dg[:, 1:, :].transpose(1, 0, 2).reshape(2, -1)
        return out

    def point(self, positions, quaternions) -> ManifoldPoint:
        """The :class:`ManifoldPoint` of a hinged state (positions um, unit quaternions);
        LinAlgError where G_B is singular (no normal direction moves the tip)."""
        p = ManifoldPoint()
        p.positions = np.asarray(positions, float)
        p.quaternions = np.asarray(quaternions, float)
        p.geometry = self.geometry(p.positions, p.quaternions)
        p.dc = self.tip_gradient(p.geometry)
        p.gram = (p.dc * self.b) @ p.dc.T
        sign, p.logdet_gram = np.linalg.slogdet(p.gram)
        if sign <= 0:
            raise np.linalg.LinAlgError("G_B = dc B dc^T is singular: no normal direction "
                                        "moves the tip off the axis")
        return p

    def geometry(self, positions, quaternions) -> ChainGeometry:
        """The :class:`ChainGeometry` of a state: compiled
        (:func:`polyfem.rod3d.stepper.chain_state`) unless ``compiled`` is False (then
        :func:`polyfem.rod3d.chain_coordinates.chain_geometry`)."""
        if not self.compiled:
            return chain_geometry(positions, quaternions, self.l0)
        from .stepper import chain_state

        n_el = self.n_el
        triads, spin = np.empty((n_el, 3, 3)), np.empty((n_el, 3, 3))
        chords, mchords = np.empty((n_el, 3)), np.empty((n_el, 3))
        chain_state(np.ascontiguousarray(positions), np.ascontiguousarray(quaternions),
                    self.l0, triads, chords, mchords, spin)
        return ChainGeometry(triads, chords, mchords, spin, self.l0)

    def constraint(self, positions) -> np.ndarray:
        """c = (y_N - y_o, z_N - z_o), um."""
        return positions[-1, 1:] - self.origin[1:]

    # -- moves -------------------------------------------------------------------------------
    def apply(self, p: ManifoldPoint, increment):
        """x (+) increment: (positions, quaternions); compiled
        (:func:`polyfem.rod3d.stepper.apply_chain_increment`) unless ``compiled`` is False
        (then :func:`polyfem.rod3d.chain_coordinates.apply_chain_increment`)."""
        n = self.n_el + 1
        inc = np.asarray(increment, float)
        theta, dg = inc[: 3 * n].reshape(n, 3), inc[3 * n:].reshape(-1, 3)
        if not self.compiled:
            return apply_chain_increment(p.positions, p.quaternions, p.geometry, np.zeros(3),
                                         theta, dg)
        from .stepper import apply_chain_increment as compiled_apply

        xy = np.empty((n, 3))
        qy = np.empty((n, 4))
        compiled_apply(p.positions[0], p.quaternions, p.geometry.material_chords, self.l0,
                       np.ascontiguousarray(theta), np.ascontiguousarray(dg), xy, qy)
        return xy, qy

    def normal_part(self, p: ManifoldPoint, increment) -> np.ndarray:
        """a of the split increment = tangent + B dc^T a (dc tangent = 0), (2,)."""
        return np.linalg.solve(p.gram, p.dc @ increment)

    def project(self, p: ManifoldPoint, tangent):
        """Solve c(x (+) (tangent + B dc_x^T a)) = 0 for a: Newton-Broyden from a = 0 with
        the slope dc_x B dc_x^T (its exact value at a = 0), updated by Broyden's rank-one
        rule (deterministic, so the reverse move repeats it exactly). Returns (a,
        positions, quaternions), or None if |c| does not fall below the tolerance (or the
        slope becomes singular).
        Compiled (:func:`polyfem.rod3d.stepper.project_to_hinged`) unless ``compiled`` is
        False."""
        normal = self.b[:, None] * p.dc.T                    # (m, 2)
        if self.compiled:
            from .stepper import project_to_hinged

            n = self.n_el + 1
            t = np.asarray(tangent, float)
            a = np.empty(2)
            xy = np.empty((n, 3))
            qy = np.empty((n, 4))
            ok = project_to_hinged(p.positions[0], p.quaternions, p.geometry.material_chords,
                                   self.l0, np.ascontiguousarray(t[: 3 * n].reshape(n, 3)),
                                   np.ascontiguousarray(t[3 * n:].reshape(-1, 3)),
                                   np.ascontiguousarray(normal), p.gram, self.origin[1:],
                                   self.tolerance, self.max_iterations, a, xy, qy)
            return (a, xy, qy) if ok else None
        a = np.zeros(2)
        slope = p.gram.copy()
        x, q = self.apply(p, tangent)
        c = self.constraint(x)
        for _ in range(self.max_iterations):
            if not np.all(np.isfinite(c)):
                return None
            if np.abs(c).max() < self.tolerance:
                return a, x, q
            det = slope[0, 0] * slope[1, 1] - slope[0, 1] * slope[1, 0]
            if det == 0.0 or not np.isfinite(det):
                return None     # a singular slope: no projection (the caller rejects)
            da = -np.array([slope[1, 1] * c[0] - slope[0, 1] * c[1],
                            -slope[1, 0] * c[0] + slope[0, 0] * c[1]]) / det
            if not float(da @ da) > 0.0:
                return None
            a = a + da
            x, q = self.apply(p, tangent + normal @ a)
            c_new = self.constraint(x)
            slope += np.outer(c_new - c - slope @ da, da) / float(da @ da)
            c = c_new
        return None

    def normal(self, p: ManifoldPoint, a) -> np.ndarray:
        """B dc^T a, (m,)."""
        return self.b * (p.dc.T @ a)

    # -- the step's deterministic part ------------------------------------------------------
    def propose(self, p: ManifoldPoint, node_increment):
        """Steps 1-2 of the module docstring for a node increment dq (n, 6) with zero
        rows on the held DOFs: (v, a, positions, quaternions), or the string "chart"
        (a node of v, or of the full increment v + B dc^T a, turns by more than
        ``max_turn``) or "projection" (no convergence)."""
        n = self.n_el + 1
        _, theta, dg = p.geometry.to_chain(node_increment)
        if np.max(np.linalg.norm(theta, axis=1)) > self.max_turn:
            return "chart"
        v = np.concatenate([theta.reshape(-1), dg.reshape(-1)])
        out = self.project(p, v)
        if out is None:
            return "projection"
        full = (v + self.normal(p, out[0]))[: 3 * n].reshape(n, 3)
        if np.max(np.linalg.norm(full, axis=1)) > self.max_turn:
            return "chart"
        return (v,) + out

    def reverse(self, px: ManifoldPoint, py: ManifoldPoint, v, a):
        """Step 3: the tangent part v' at y of the reverse increment -(v + B dc_x^T a), and
        the node increment T(y) v' (n, 6) that the reverse proposal would have drawn;
        or the string "chart" (a node of v' turns by more than ``max_turn``) or "reverse"
        (its projection does not return to x: positions to ``return_tolerance``, rotations
        to 1e-9 in the quaternions up to sign; with every node's full increment below pi
        this makes the reverse increment exactly -(v + B dc_x^T a))."""
        n = self.n_el + 1
        w = -(v + self.normal(px, a))
        back = w - self.normal(py, self.normal_part(py, w))
        theta = back[: 3 * n].reshape(n, 3)
        if np.max(np.linalg.norm(theta, axis=1)) > self.max_turn:
            return "chart"
        out = self.project(py, back)
        if out is None or np.max(np.abs(out[1] - px.positions)) > self.return_tolerance:
            return "reverse"
        q = px.quaternions
        if np.max(np.minimum(np.abs(out[2] - q).max(axis=1),
                             np.abs(out[2] + q).max(axis=1))) > RETURN_TOLERANCE:
            return "reverse"
        return back, py.geometry.to_nodes(np.zeros(3), theta, back[3 * n:].reshape(-1, 3))
