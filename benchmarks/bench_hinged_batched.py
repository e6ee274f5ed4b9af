"""Cost of the hinged planar Metropolis step on its constraint manifold, single-realization
kernel against the SIMD-batched one (issue 14, "Speed to the floor"; docs/model.md
section 10.5).

Hinged microtubule-section filaments of benchmarks/regime_map.py (L = 10 um, Rayleigh
rotational drag, water) from exact hinged draws, the compiled kernels called directly
with the noise drawn beforehand (``NoiseLayout.draw``, timed apart: 'total' = after +
draw). Microseconds per realization-step:

* against the batch size (1, 4, 8, 16) at L/lp = 0.002, N = 20, dt = tau_1/100 on one
  core (serial kernels) and two numba threads (parallel kernels);
* against N (20, 40, 200) and L/lp (0.002, 0.6) for a batch of 8 on one core, and
  N = 2000 at L/lp = 0.002.

"before" is ``hinged_manifold.run_block`` (one realization after the other), "after" is
``hinged_batched.run_block_batched``. Both get the same initial states and noise rows in
every repeat, and the script checks that they return bitwise the same states, forces and
counters. Medians of repeats, old and new interleaved, one run.

    python benchmarks/bench_hinged_batched.py [--json benchmarks/results/bench_hinged_batched.json]
                                              [--repeats 5] [--work 16000]
"""
import argparse
import json
import os
import platform
import sys
import time

import numba
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from regime_map import KT, ZETA, filament  # noqa: E402

from polyfem.dynamics.drag import Drag  # noqa: E402
from polyfem.dynamics.integrator import MetropolisAdjusted  # noqa: E402
from polyfem.dynamics.model import BrownianFilament  # noqa: E402
from polyfem.kernels import hinged_batched, hinged_manifold, metropolis  # noqa: E402

KERNELS = {
    (False, False): hinged_manifold.run_block,
    (False, True): hinged_manifold.run_block_parallel,
    (True, False): hinged_batched.run_block_batched,
    (True, True): hinged_batched.run_block_batched_parallel,
}


def setup(ratio, elements, batch, steps, per_tau=100):
    fil = filament(ratio, elements, boundary="hinged")
    model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT, MetropolisAdjusted())
    dt = ZETA * fil.length ** 4 / (fil.bending_stiffness * np.pi ** 4) / per_tau
    rs = [model.new_realization(np.random.SeedSequence([7, i]), initial="equilibrium")
          for i in range(batch)]
    q0 = np.stack([r.q for r in rs])
    model.noise_layout.draw(rs, 50)  # compile the draw
    t = time.perf_counter()
    noise = model.noise_layout.draw(rs, steps)
    draw = (time.perf_counter() - t) / (batch * steps)
    return model, dt, q0, noise, draw


def run(kernel, model, dt, q0, noise):
    fil = model.filament
    b = q0.shape[0]
    q = q0.copy()
    fq = np.zeros_like(q)
    counters = np.zeros((b, metropolis.N_COUNTERS), np.int64)
    status = np.zeros(b, np.int64)
    t = time.perf_counter()
    kernel(q, fq, counters, noise, dt, KT, model.loads, model.drag_band, model.anisotropy,
           model.free, fil.element_lengths, fil.params, fil.law.response, fil.measure_code,
           hinged_manifold.END_WEIGHT, model.hinged_anchor, 0, np.zeros(0, np.int64),
           np.zeros((b, 0, 0)), status)
    return time.perf_counter() - t, (q, fq, counters)


def measure(ratio, elements, batch, threads, repeats, work):
    steps = max(20, work // (batch * elements))
    model, dt, q0, noise, draw = setup(ratio, elements, batch, steps)
    t_old, t_new = [], []
    for _ in range(repeats):
        a, ra = run(KERNELS[(False, threads)], model, dt, q0, noise)
        b, rb = run(KERNELS[(True, threads)], model, dt, q0, noise)
        t_old.append(a)
        t_new.append(b)
    same = all(np.array_equal(x, y) for x, y in zip(ra, rb))
    per = batch * steps
    acc = 1.0 - rb[2][:, metropolis.C_REJECT].sum() / rb[2][:, metropolis.C_STEPS].sum()
    return {"L_over_lp": ratio, "N": elements, "batch": batch, "threads": 2 if threads else 1,
            "steps": steps, "us_before": 1e6 * float(np.median(t_old)) / per,
            "us_after": 1e6 * float(np.median(t_new)) / per, "us_draw": 1e6 * draw,
            "acceptance": float(acc), "bitwise_equal": bool(same)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default="benchmarks/results/bench_hinged_batched.json")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--work", type=int, default=16000, help="element-steps per timing")
    a = ap.parse_args()
    numba.set_num_threads(min(2, numba.config.NUMBA_NUM_THREADS))
    for threads in (False, True):       # compile every kernel first
        run(KERNELS[(False, threads)], *setup(0.002, 4, 2, 2)[:4])
        run(KERNELS[(True, threads)], *setup(0.002, 4, 2, 2)[:4])
    rows = []
    for threads in (False, True):
        for batch in (1, 4, 8, 16):
            rows.append(measure(0.002, 20, batch, threads, a.repeats, 10 * a.work))
    for ratio in (0.002, 0.6):
        for elements in (20, 40, 200):
            rows.append(measure(ratio, elements, 8, False, a.repeats, 10 * a.work))
    rows.append(measure(0.002, 2000, 8, False, a.repeats, 10 * a.work))
    print(f"{'L/lp':>6} {'N':>4} {'batch':>5} {'cores':>5} {'before us':>10} {'after us':>9} "
          f"{'x':>5} {'draw us':>8} {'total us':>9} {'accept':>7} bitwise")
    for r in rows:
        print(f"{r['L_over_lp']:>6g} {r['N']:>4} {r['batch']:>5} {r['threads']:>5} "
              f"{r['us_before']:>10.2f} {r['us_after']:>9.2f} "
              f"{r['us_before'] / r['us_after']:>5.2f} {r['us_draw']:>8.2f} "
              f"{r['us_after'] + r['us_draw']:>9.2f} {r['acceptance']:>7.3f} {r['bitwise_equal']}")
    out = {"benchmark": "bench_hinged_batched", "rows": rows, "machine": platform.processor()
           or platform.machine(), "cpus": os.cpu_count(), "numba": numba.__version__}
    if a.json:
        os.makedirs(os.path.dirname(a.json) or ".", exist_ok=True)
        with open(a.json, "w") as fh:
            json.dump(out, fh, indent=1)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
