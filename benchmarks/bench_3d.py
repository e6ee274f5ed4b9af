"""Cost of the 3-D model against the 2-D one (issue 11 "Benchmarks").

Grafted microtubule (isotropic, E = 1.3 GPa, the tube section), L = 10 um, N = 20 and
200, dt = tau_1/1000 (tau_1 the 2-D model's longest relaxation time):

  * 3-D element kernel: energy + spatial force + spatial tangent + material stiffness,
    per element (compiled), and the numpy reference (energy, force, K_mat) per element;
  * 3-D Metropolis-adjusted step (chain proposal): microseconds per step and the
    acceptance rate (the exactness costs acceptance at this stiffness: see
    docs/model3d.md);
  * 2-D step as it is on this branch (the theta method of polyfem.dynamics, before the
    lead's rewrite): microseconds per step.

With ``--accuracy``: error against run time for the grafted 3-D microtubule (N = 20,
dt = tau_1/20): <y^2>, <z^2> and the tip twist <phi^2> against kBT x the static
compliance, with the batch-means SE and the wall time, for growing run lengths. With
``--regime``: the regime map of the chain proposal, acceptance over L/lp and dt/tau_1
(grafted tube, N = 20; lp varied through E; >turn: the fraction of steps rejected for
turning a node by more than the proposal's bound, 0.9 pi).

Medians of repeats, one run; the machine is shared, so compare ratios from one run.

    python benchmarks/bench_3d.py [--json out.json] [--steps 300] [--accuracy] [--regime]
"""
import argparse
import json
import sys
import time

import numpy as np

from polyfem.material import make_material
from polyfem.rod3d import reference
from polyfem.rod3d.brownian import BrownianRod3D, slender_body_drag
from polyfem.rod3d.rod import Rod3D
from polyfem.section import HollowCircle
from polyfem.units import KBT_PAPER


def median_time(fn, repeats=5):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts))


def kernel_cost(rod):
    s = rod.reference_state().incremented(
        np.random.default_rng(0).normal(size=rod.n_dofs) * 1e-3)
    rod.force_and_tangents(s)  # compile
    per_call = median_time(lambda: [rod.force_and_tangents(s) for _ in range(20)]) / 20
    n_ref = min(rod.elements, 20)
    x, q = s.positions[: n_ref + 1], s.quaternions[: n_ref + 1]
    ref = median_time(lambda: reference.assemble_reference(
        x, q, rod.element_lengths[:n_ref], rod.stiffness[:n_ref]), repeats=3)
    return per_call / rod.elements, ref / n_ref


def step_3d(length, elements, dt, steps):
    mat = make_material("isotropic", E=1.3e9)
    rod = Rod3D(length, elements, mat, HollowCircle(), boundary="grafted")
    bd = BrownianRod3D(rod, KBT_PAPER, dt, viscosity=1e-3, seed=1)
    s, _ = bd.run(rod.reference_state(), 20)
    bd.stats.steps = bd.stats.accepted = 0
    t = time.perf_counter()
    bd.run(s, steps)
    per = (time.perf_counter() - t) / steps
    return rod, per, bd.stats.acceptance_rate


def step_2d(length, elements, steps):
    sys.path.insert(0, "benchmarks")
    from bench_step import model_for, time_per_step

    model, dt, tau = model_for(None, length, elements)
    per, its = time_per_step(model, dt, 1, steps, repeats=3)
    return per, dt, tau


def accuracy_rows(run_lengths=(1000, 4000, 16000, 64000)):
    sys.path.insert(0, "examples")
    from ex08_grafted_microtubule_3d import run

    rows = []
    for steps in run_lengths:
        t = time.perf_counter()
        r = run(steps, seed=11)
        wall = time.perf_counter() - t
        row = {"steps": steps, "wall_s": wall, "acceptance": r["acceptance"]}
        for name in ("y2", "z2", "twist2"):
            row[name + "_rel_error"] = r[name] / r[name + "_theory"] - 1
            row[name + "_rel_se"] = r[name + "_se"] / r[name + "_theory"]
        rows.append(row)
    return rows


def regime_rows(l_over_lps=(1e-3, 1e-2, 1e-1, 1.0), dt_fractions=(1e-3, 1e-2, 1e-1, 1.0),
                steps=400):
    rows = []
    length = 10.0
    sec = HollowCircle()
    for llp in l_over_lps:
        e = KBT_PAPER * length / llp / sec.second_moment
        rod = Rod3D(length, 20, make_material("isotropic", E=e), sec, boundary="grafted")
        ei = rod.bending_stiffnesses[0]
        zeta = slender_body_drag(1e-3, length, sec.diameter)
        tau1 = zeta / (ei * (1.875 / length) ** 4)
        for frac in dt_fractions:
            bd = BrownianRod3D(rod, KBT_PAPER, frac * tau1, viscosity=1e-3, seed=2)
            bd.run(rod.reference_state(), steps)
            rows.append({"L_over_lp": llp, "dt_over_tau1": frac,
                         "acceptance": bd.stats.acceptance_rate,
                         "chart_rejections": bd.stats.chart_rejections / steps})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--accuracy", action="store_true")
    ap.add_argument("--regime", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    for n in (20, 200):
        per2, dt, tau = step_2d(10.0, n, max(args.steps, 200))
        rod, per3, acc = step_3d(10.0, n, dt, args.steps)
        k3, kref = kernel_cost(rod)
        rows.append({"N": n, "dt_s": dt, "tau1_s": tau, "us_per_step_2d": per2 * 1e6,
                     "us_per_step_3d": per3 * 1e6, "ratio_3d_2d": per3 / per2,
                     "acceptance_3d": acc, "us_per_element_kernel_3d": k3 * 1e6,
                     "us_per_element_reference_3d": kref * 1e6})
    print(f"{'N':>5} {'2-D us/step':>12} {'3-D us/step':>12} {'3-D/2-D':>8} "
          f"{'3-D accept':>10} {'3-D kernel us/el':>17} {'numpy ref us/el':>16}")
    for r in rows:
        print(f"{r['N']:>5} {r['us_per_step_2d']:>12.1f} {r['us_per_step_3d']:>12.1f} "
              f"{r['ratio_3d_2d']:>8.1f} {r['acceptance_3d']:>10.3f} "
              f"{r['us_per_element_kernel_3d']:>17.2f} {r['us_per_element_reference_3d']:>16.1f}")
    out = {"benchmark": "bench_3d", "rows": rows,
           "note": "2-D: theta method of this branch (before the Metropolis rewrite)"}
    if args.accuracy:
        out["accuracy"] = acc = accuracy_rows()
        print(f"\n{'steps':>7} {'wall s':>7} {'accept':>7} " + " ".join(
            f"{n + ' err/SE':>16}" for n in ("y2", "z2", "twist2")))
        for r in acc:
            print(f"{r['steps']:>7} {r['wall_s']:>7.1f} {r['acceptance']:>7.3f} " + " ".join(
                f"{r[n + '_rel_error']:>+8.3f}/{r[n + '_rel_se']:<7.3f}"
                for n in ("y2", "z2", "twist2")))
    if args.regime:
        out["regime"] = reg = regime_rows()
        print(f"\n{'L/lp':>7} {'dt/tau1':>8} {'accept':>7} {'>turn':>6}")
        for r in reg:
            print(f"{r['L_over_lp']:>7.0e} {r['dt_over_tau1']:>8.0e} {r['acceptance']:>7.3f} "
                  f"{r['chart_rejections']:>6.3f}")
    print(json.dumps(out))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
