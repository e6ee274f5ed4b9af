"""Where the hinged 3-D chain proposal's rejections come from (docs/model3d.md section 3.3).

The microtubule of benchmarks/hinged_chain_3d.py (the default tube, E = 1.3 GPa, L = 10 um,
N = 10, water, kBT = 4.1e-3 pN um, spin drag zeta_r = 4 pi eta r^2 about every axis),
each run 400 steps from one exact draw of its own ends (seed 1):

* A: the ends, free / grafted (chain proposal) and hinged (hinged-chain proposal), at
  dt = tau_c/10, /100, /1000, 1e-4 tau_c and 1e-5 tau_c (tau_c = zeta L^4/(EI pi^4));
* B: the grafted rod at tau_c/10 with zeta_r scaled by 1e-4 (its rotations still less
  resolved than with the spin drag);
* C: the hinged rod at tau_c/100 with the rotational friction of some nodes or some
  rotation components scaled by 1e4 (any positive friction leaves the equilibrium
  unchanged): which unresolved rotations the rejections follow;
* D: the hinged rod at tau_c/1000 and 1e-5 tau_c, node 0's or the interior nodes'
  rotational friction scaled by 1e4, with this chart and with a second exact chart whose
  rotation coordinates are the node rotations in node 0's frame (left increments;
  :class:`NodeFrameChart`, a probe kept here, not in the library): freezing the reference
  node helps only the chart whose reference it is.

Prints a table and writes JSON (--json). Acceptances of 400 steps have an SE of ~0.02.

    python benchmarks/hinged_rejections_3d.py [--steps 400] [--json out.json]
"""
import argparse
import sys
from pathlib import Path

import numpy as np

from polyfem.rod3d.brownian import BrownianRod3D
from polyfem.rod3d.equilibrium import hinged_chain, sample_states
from polyfem.rod3d.hinged_chart import HingedChart, HingedCoordinates, _chain_products
from polyfem.rod3d.rod import RodState
from polyfem.rod3d.rotations import (
    exp_quaternion,
    quaternion_conjugate,
    quaternion_multiply,
    rotation_matrix,
)
from polyfem.scene import parse_scene
from polyfem.scene.builders3d import build_rod3d

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hinged_chain_3d import RODS, SCENE, write_json  # noqa: E402

# rotational friction scaled by 1e4 on: (label, mask(node, dof) over the 6 DOFs per node)
MASKS = {
    "none": lambda node, dof, n: np.zeros(dof.shape, bool),
    "every rotation": lambda node, dof, n: dof >= 3,
    "node 0 rotations": lambda node, dof, n: (dof >= 3) & (node == 0),
    "node N rotations": lambda node, dof, n: (dof >= 3) & (node == n - 1),
    "both end nodes": lambda node, dof, n: (dof >= 3) & ((node == 0) | (node == n - 1)),
    "interior nodes": lambda node, dof, n: (dof >= 3) & (node > 0) & (node < n - 1),
    "spin about x": lambda node, dof, n: dof == 3,
    "turns about y, z": lambda node, dof, n: dof >= 4,
}


class NodeFrameChart(HingedChart):
    """The hinged chart with the node rotations P_i = R_0^T R_i (i = 1..N, in node 0's
    frame, left increments P_i -> exp(pi_i) P_i) in place of the relative rotations; the
    chords and the turn as in :class:`HingedChart`. P -> Lambda is Haar-preserving, so the
    target in w is the same exp(-U/kBT)/R^2; T by the chain rule from HingedChart.tangent."""

    def _relative(self, w):
        p = w.lam
        lam = np.empty_like(p)
        lam[0] = p[0]
        lam[1:] = quaternion_multiply(quaternion_conjugate(p[:-1]), p[1:])
        lam *= np.where(lam[:, 0] < 0, -1.0, 1.0)[:, None]
        return HingedCoordinates(np.ascontiguousarray(lam), w.g, w.alpha)

    def coordinates(self, positions, quaternions):
        w = super().coordinates(positions, quaternions)
        return HingedCoordinates(np.ascontiguousarray(_chain_products(w.lam)[1:]), w.g, w.alpha)

    def state(self, w):
        return super().state(self._relative(w))

    def end_to_end(self, w):
        return super().end_to_end(self._relative(w))

    def incremented(self, w, dw):
        dw = np.asarray(dw, float)
        n_el = w.g.shape[0]
        p = quaternion_multiply(exp_quaternion(dw[: 3 * n_el].reshape(-1, 3)), w.lam)
        p /= np.linalg.norm(p, axis=1, keepdims=True)
        return HingedCoordinates(np.ascontiguousarray(p),
                                 w.g + dw[3 * n_el: 6 * n_el].reshape(-1, 3), w.alpha + dw[-1])

    def tangent(self, w):
        wr = self._relative(w)
        t = super().tangent(wr)
        pm, lm = rotation_matrix(w.lam), rotation_matrix(wr.lam)
        out = t.copy()
        for i in range(1, self.n_el + 1):      # pi_i: dlambda_{i-1} = m, dlambda_i = -Lambda_i^T m
            m = pm[i - 1].T
            blk = t[:, 3 * (i - 1): 3 * i] @ m
            if i < self.n_el:
                blk = blk - t[:, 3 * i: 3 * i + 3] @ (lm[i].T @ m)
            out[:, 3 * (i - 1): 3 * i] = blk
        return out


def run_case(kind, dt_over_tau, steps, drag_factor=1.0, mask=None, seed=1, chart="relative"):
    pt = parse_scene(SCENE.format(kind=kind, n=10, **RODS["microtubule"])).points[0]
    rod = build_rod3d(pt)
    kT = pt.physics["kT"]
    zeta = pt.physics["drag_coefficient"]
    tau_c = zeta * rod.length ** 4 / (min(rod.bending_stiffnesses) * np.pi ** 4)
    rng = np.random.default_rng(seed)
    if kind == "hinged":
        x, q, _ = hinged_chain(rod, kT, 1, rng)
    else:
        x, q = sample_states(rod, kT, 1, rng)[:2]
    bd = BrownianRod3D(rod, kT, dt_over_tau * tau_c, seed=seed, translational_drag=zeta,
                       rotational_drag_per_length=drag_factor * pt.physics["rotational_drag"])
    if mask is not None:
        idx = np.arange(bd.friction.size)
        scaled = bd.friction.copy()
        scaled[MASKS[mask](idx // 6, idx % 6, rod.n_nodes)] *= 1e4
        bd.friction = scaled       # isotropic friction: the diagonal that every step reads
    if chart == "node-frame":   # the probe chart in place of the library's (set before any step)
        side = 1 if x[0][-1, 0] >= x[0][0, 0] else -1
        bd._chart = NodeFrameChart(rod.element_lengths, x[0][0], side)
    bd.run(RodState(x[0].copy(), q[0].copy()), steps)
    return {"ends": kind, "chart": chart if kind == "hinged" else "", "proposal": bd.proposal,
            "dt_over_tau_c": dt_over_tau,
            "drag_factor": drag_factor, "friction_x1e4_on": mask or "",
            "acceptance": bd.stats.acceptance_rate, "steps": bd.stats.steps}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--json", default="benchmarks/results/hinged_rejections_3d.json")
    a = ap.parse_args()
    rows = []
    for kind in ("free", "grafted", "hinged"):
        for k in (0.1, 0.01, 0.001, 1e-4, 1e-5):
            rows.append(run_case(kind, k, a.steps))
    rows.append(run_case("grafted", 0.1, a.steps, drag_factor=1e-4))
    for mask in MASKS:
        rows.append(run_case("hinged", 0.01, a.steps, mask=mask))
    for chart in ("relative", "node-frame"):
        for k in (1e-3, 1e-5):
            for mask in ("none", "node 0 rotations", "interior nodes"):
                rows.append(run_case("hinged", k, a.steps, mask=mask, chart=chart))
    print(f"{'ends':>8} {'proposal':>13} {'chart':>10} {'dt/tau_c':>8} {'zeta_r x':>8} "
          f"{'friction x1e4 on':>17} {'accept':>7}")
    for r in rows:
        print(f"{r['ends']:>8} {r['proposal']:>13} {r['chart']:>10} {r['dt_over_tau_c']:>8g} "
              f"{r['drag_factor']:>8g} {r['friction_x1e4_on']:>17} {r['acceptance']:>7.3f}")
    write_json(a.json, {"rows": rows, "steps": a.steps})


if __name__ == "__main__":
    main()
