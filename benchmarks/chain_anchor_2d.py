"""The anchor of the 2-D Metropolis chain step for free filaments: node 0 against the
friction-weighted centroid (docs/model.md section 10.1, "Anchor").

Free filaments of benchmarks/regime_map.py (microtubule section, E set by L/lp, L = 10 um,
Rayleigh rotational drag, water), L/lp in {0.6, 2, 4, 10}, N in {10, 20, 40}, dt in
{tau_1/10, tau_1/100, tau_1/1000}. Both anchors run through the plain-numpy twin of the
step (polyfem.kernels.metropolis_reference.chain_step, the same noise rows, ``--steps``
steps from one exact equilibrium draw, seed 3); the compiled kernel, which now uses the
centroid, is run beside it on its own draws as a cross-check. Both anchors are exact (a
fixed anchor keeps the constant Jacobian); only the acceptance differs.
Prints a table and writes JSON (--json). One run.

    python benchmarks/chain_anchor_2d.py [--steps 600] [--json out.json]
"""
import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from regime_map import KT, ZETA, filament, relaxation_time  # noqa: E402

from polyfem.beam import band_to_dense  # noqa: E402
from polyfem.dynamics.drag import Drag  # noqa: E402
from polyfem.dynamics.integrator import MetropolisAdjusted  # noqa: E402
from polyfem.dynamics.model import BrownianFilament  # noqa: E402
from polyfem.kernels.metropolis_reference import chain_step  # noqa: E402

CASES = [(ratio, n, k) for ratio in (0.6, 2.0, 4.0, 10.0) for n in (10, 20, 40)
         for k in (10, 100, 1000)]


def run_case(ratio, n, per_tau, steps):
    fil = filament(ratio, n)
    model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT, MetropolisAdjusted())
    dt = relaxation_time(fil, "free") / per_tau
    r = model.new_realization(3, initial="equilibrium")
    noise = np.random.default_rng(5).standard_normal((steps, model.noise_width))
    c = band_to_dense(model.drag_band)
    row = {"L_over_lp": ratio, "N": n, "dt_over_tau1": 1.0 / per_tau, "steps": steps}
    for label, centroid in (("node0", False), ("centroid", True)):
        x = r.q.copy()
        accepted = 0
        t0 = time.perf_counter()
        for k in range(steps):
            x, ok, _ = chain_step(fil, c, model.loads, KT, dt, x, noise[k], centroid=centroid)
            accepted += ok
        row[f"acceptance_{label}"] = accepted / steps
        row[f"twin_ms_per_step_{label}"] = 1e3 * (time.perf_counter() - t0) / steps
    compiled = model.new_realization(3, initial="equilibrium")
    model.advance([compiled], steps, dt)
    row["acceptance_compiled"] = compiled.statistics.acceptance_rate
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=600)
    ap.add_argument("--json", default="benchmarks/results/chain_anchor_2d.json")
    a = ap.parse_args(argv)
    rows = [run_case(ratio, n, k, a.steps) for ratio, n, k in CASES]
    print(f"{'L/lp':>5} {'N':>3} {'dt/tau1':>8} {'node 0':>7} {'centroid':>8} {'compiled':>8}")
    for r in rows:
        print(f"{r['L_over_lp']:>5g} {r['N']:>3} {r['dt_over_tau1']:>8g} "
              f"{r['acceptance_node0']:>7.3f} {r['acceptance_centroid']:>8.3f} "
              f"{r['acceptance_compiled']:>8.3f}")
    os.makedirs(os.path.dirname(a.json) or ".", exist_ok=True)
    with open(a.json, "w") as fh:
        json.dump({"steps": a.steps, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
