"""The anchor of the free 3-D chain proposal: node 0 against the friction-weighted centroid
(docs/model3d.md section 3, "Anchor"), and the node-turn bound pi/2 against 0.9 pi.

Free actin-like rods as a scene builds them (benchmarks/rotation_resolution_3d.py:
solid circle r = 3.5 nm, lp = 17 um, water, kBT = 4.1e-3 pN um, the physical spin drag
zeta_r = 4 pi eta r^2 about every axis; `filament.dimension = 3`, the defaults of
docs/scenes.md), L/lp = 0.24 (L = 4 um, as examples/ex07), 0.6 and 2, N = 10 and 30,
dt = tau_1/100 and tau_1/1000 of the scene. The chain proposal runs ``--steps`` steps
from one exact equilibrium draw (seed 0) with
  * anchor node 0, turns <= pi/2 (the step before 2026-12-25),
  * anchor node 0, turns <= 0.9 pi,
  * anchor centroid, turns <= 0.9 pi (the default now).
All three are exact (any anchor and any bound below pi); only the acceptance differs.
Prints a table and writes JSON (--json). One run; acceptances from ``--steps`` steps.

    python benchmarks/chain_anchor_3d.py [--steps 2000] [--json out.json]
"""
import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from rotation_resolution_3d import point  # noqa: E402

from polyfem.rod3d.brownian import BrownianRod3D  # noqa: E402
from polyfem.rod3d.equilibrium import sample_states  # noqa: E402
from polyfem.rod3d.rod import RodState  # noqa: E402
from polyfem.scene.builders3d import build_rod3d  # noqa: E402

VARIANTS = (("node0", 0.5 * math.pi), ("node0", 0.9 * math.pi), ("centroid", 0.9 * math.pi))
CASES = [(length, n, per_tau) for length in (4.0, 10.2, 34.0) for n in (10, 30)
         for per_tau in (100, 1000)]


def run_case(length, n, per_tau, anchor, max_turn, steps):
    pt = point(n, "free", f"tau/{per_tau}", length)
    rod = build_rod3d(pt)
    ph = pt.physics
    x, q = sample_states(rod, ph["kT"], 1, np.random.default_rng(0))
    model = BrownianRod3D(rod, ph["kT"], pt.seconds["run.dt"],
                          translational_drag=ph["drag_coefficient"],
                          rotational_drag_per_length=ph["rotational_drag"], seed=1,
                          proposal="chain", chain_anchor=anchor, max_turn=max_turn)
    t0 = time.perf_counter()
    model.run(RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0])), steps)
    wall = time.perf_counter() - t0
    st = model.stats
    return {"L_um": length, "L_over_lp": length / ph["persistence_length"], "N": n,
            "dt_over_tau1": 1.0 / per_tau, "dt_s": model.h, "anchor": anchor,
            "max_turn_over_pi": max_turn / math.pi, "steps": st.steps,
            "acceptance": st.acceptance_rate, "turn_rejections": st.chart_rejections / st.steps,
            "us_per_step": 1e6 * wall / st.steps}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--json", default="benchmarks/results/chain_anchor_3d.json")
    a = ap.parse_args(argv)
    run_case(4.0, 4, 100, "centroid", 0.9 * math.pi, 5)     # compile before timing
    rows = [run_case(length, n, k, anchor, turn, a.steps)
            for length, n, k in CASES for anchor, turn in VARIANTS]
    print(f"{'L/lp':>5} {'N':>3} {'dt/tau1':>8} {'anchor':>9} {'turn/pi':>7} {'accept':>7} "
          f"{'>turn':>6} {'us/step':>8}")
    for r in rows:
        print(f"{r['L_over_lp']:>5.2f} {r['N']:>3} {r['dt_over_tau1']:>8g} {r['anchor']:>9} "
              f"{r['max_turn_over_pi']:>7.2f} {r['acceptance']:>7.3f} "
              f"{r['turn_rejections']:>6.3f} {r['us_per_step']:>8.1f}")
    os.makedirs(os.path.dirname(a.json) or ".", exist_ok=True)
    with open(a.json, "w") as fh:
        json.dump({"steps": a.steps, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
