"""Error against run time for hinged 3-D rods (issue 11 "error against run time beyond the
grafted microtubule"; docs/model3d.md section 6).

The hinged (twist-free) rods of benchmarks/hinged_chain_3d.py as a scene builds them
(spin drag zeta_r = 4 pi eta r^2 about every axis), N = 10, stepped by the default
constraint-manifold step (compiled) at dt = tau_c/10 from exact hinged draws (no burn-in):

* the microtubule (L = 10 um, L/lp = 0.0019; acceptance ~0.9);
* the actin rod (L = 0.6 lp; acceptance ~0.6).

For each run length, ``--realizations`` independent realizations (``--workers``
processes): <R^2> and the midpoint's <(y^2 + z^2)/2> against the exact hinged chain
(theory.chain3d.hinged_chain_statistics, ``--oracle-samples`` weighted draws, its SE
included), bias +- SE in per cent (SE from the scatter of the realization means), and the
wall seconds of the row (all realizations, ``--workers`` cores). Prints a table and
writes JSON.

    python benchmarks/hinged_accuracy_3d.py [--realizations 16] [--workers 2]
        [--steps 250,1000,4000,16000,64000] [--json out.json]
"""
import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hinged_chain_3d import RODS, SCENE, write_json  # noqa: E402

from polyfem.rod3d.brownian import BrownianRod3D  # noqa: E402
from polyfem.rod3d.equilibrium import hinged_chain  # noqa: E402
from polyfem.rod3d.rod import RodState  # noqa: E402
from polyfem.scene import parse_scene  # noqa: E402
from polyfem.scene.builders3d import build_rod3d  # noqa: E402
from polyfem.theory import chain3d  # noqa: E402

ELEMENTS = 10
DT_OVER_TAU_C = 0.1


def _case(name):
    pt = parse_scene(SCENE.format(kind="hinged", n=ELEMENTS, **RODS[name])).points[0]
    rod = build_rod3d(pt)
    kT, zeta = pt.physics["kT"], pt.physics["drag_coefficient"]
    tau_c = zeta * rod.length ** 4 / (min(rod.bending_stiffnesses) * np.pi ** 4)
    return pt, rod, kT, zeta, tau_c


def _realization(args):
    """One realization: (mean R^2, mean midpoint (y^2 + z^2)/2, acceptance, CPU s)."""
    name, steps, seed = args
    pt, rod, kT, zeta, tau_c = _case(name)
    rng = np.random.default_rng(seed)
    x, q, _ = hinged_chain(rod, kT, 1, rng)
    bd = BrownianRod3D(rod, kT, DT_OVER_TAU_C * tau_c, seed=rng, translational_drag=zeta,
                       rotational_drag_per_length=pt.physics["rotational_drag"])
    mid = ELEMENTS // 2
    t0 = time.process_time()
    _, obs = bd.run(RodState(x[0], q[0]), steps,
                    observe=lambda s: (float(np.sum((s.positions[-1] - s.positions[0]) ** 2)),
                                       0.5 * float(s.positions[mid, 1] ** 2
                                                   + s.positions[mid, 2] ** 2)))
    return (float(obs[:, 0].mean()), float(obs[:, 1].mean()), bd.stats.acceptance_rate,
            time.process_time() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realizations", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--steps", default="250,1000,4000,16000,64000")
    ap.add_argument("--oracle-samples", type=int, default=1_000_000)
    ap.add_argument("--json", default="benchmarks/results/hinged_accuracy_3d.json")
    a = ap.parse_args()
    lengths = [int(s) for s in a.steps.split(",")]
    rows = []
    with ProcessPoolExecutor(a.workers) as pool:
        list(pool.map(_realization, [("microtubule", 5, [0, w]) for w in range(a.workers)]))
        for name in ("microtubule", "actin"):
            _, rod, kT, _, tau_c = _case(name)
            t0 = time.perf_counter()
            ref = chain3d.hinged_chain_statistics(ELEMENTS, rod.length, kT, rod.stiffness[0],
                                                  samples=a.oracle_samples, rng=[7, len(name)])
            oracle_s = time.perf_counter() - t0
            for steps in lengths:
                t0 = time.perf_counter()
                res = np.array(list(pool.map(
                    _realization, [(name, steps, [11, steps, i])
                                   for i in range(a.realizations)])))
                wall = time.perf_counter() - t0
                row = {"rod": name, "N": ELEMENTS, "dt_over_tau_c": DT_OVER_TAU_C,
                       "steps": steps, "duration_tau_c": steps * DT_OVER_TAU_C,
                       "realizations": a.realizations, "wall_s": wall,
                       "cpu_s": float(res[:, 3].sum()), "acceptance": float(res[:, 2].mean()),
                       "oracle_samples": a.oracle_samples, "oracle_s": oracle_s}
                for col, key, label in ((0, "mean_square", "R2"), (1, "y_mid_mean_square", "mid")):
                    value = res[:, col].mean()
                    se = res[:, col].std(ddof=1) / math.sqrt(res.shape[0])
                    exact, exact_se = ref[key]
                    row[label + "_bias"] = value / exact - 1
                    row[label + "_se"] = math.hypot(se, exact_se * value / exact) / exact
                rows.append(row)
                print(f"{name:>12} {steps:>6} steps ({steps * DT_OVER_TAU_C:g} tau_c) x "
                      f"{a.realizations}: acc {row['acceptance']:.3f}  <R^2> "
                      f"{100 * row['R2_bias']:+.3f} +- {100 * row['R2_se']:.3f} %  mid "
                      f"{100 * row['mid_bias']:+.2f} +- {100 * row['mid_se']:.2f} %  "
                      f"wall {wall:.1f} s", flush=True)
    write_json(a.json, {"rows": rows})


if __name__ == "__main__":
    main()
