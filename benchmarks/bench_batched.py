"""Cost of the Metropolis chain step, single-realization kernel against the SIMD-batched one
(issue 14, "Speed to the floor").

Grafted isotropic microtubule (L = 10 um) with the Metropolis-adjusted chain-coordinate
step (MetropolisAdjusted, Rayleigh rotational drag). Microseconds per realization-step of
the compiled kernels called directly with the noise drawn beforehand (so the noise draw,
which ``BrownianFilament.advance`` does per realization, ``NoiseLayout.draw``, is timed
apart; 'total' = after + draw):

* against the batch size (1, 4, 8, 16) at N = 20, dt = tau_1/1000, on one core (the serial
  kernels) and on two numba threads (the parallel kernels);
* against N (20, 200, 2000; --sizes adds e.g. 20000) for batches of 1 and 8 on one core
  (dt giving a thermal kick of 5 % of an element per step, as benchmarks/bench_step.py),
  also per element-step.

"before" is ``metropolis.run_block`` (``_run_one_strain`` per realization), "after" is
``metropolis_batched.run_block_batched``. Both get the same initial states and noise rows in
every repeat, and the script checks that they return bitwise the same states, forces and
counters. Medians of repeats, old and new interleaved, one run: the machine is noisy and
shared, so compare the ratios within one table.

    python benchmarks/bench_batched.py [--json benchmarks/results/bench_batched.json]
                                       [--repeats 5] [--work 16000]
"""
import argparse
import json
import os
import platform
import sys
import time
import warnings

import numba
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_step import model_for  # noqa: E402

from polyfem.kernels import metropolis, metropolis_batched  # noqa: E402

KERNELS = {
    (False, False): metropolis.run_block,
    (False, True): metropolis.run_block_parallel,
    (True, False): metropolis_batched.run_block_batched,
    (True, True): metropolis_batched.run_block_batched_parallel,
}


def setup(elements, batch, steps):
    kick = None if elements == 20 else 0.05
    model, dt, _ = model_for(None, 10.0, elements, kick=kick, integrator="metropolis")
    rs = [model.new_realization(np.random.SeedSequence([7, i]), initial="equilibrium")
          for i in range(batch)]
    q0 = np.stack([r.q for r in rs])
    model.noise_layout.draw(rs, 200)  # compile the draw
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
    records = np.zeros((b, 0, 0))
    status = np.zeros(b, np.int64)
    integ = model.integrator
    t = time.perf_counter()
    kernel(q, fq, counters, noise, dt, model.kT, model.loads, model.drag_band, model.noise_band,
           model.element_factors, model.anisotropy, model.free, fil.element_lengths, fil.params,
           fil.law.response, fil.measure_code, 1e-6, 1e-6, 1.0, integ.max_newton,
           integ.max_safeguarded, integ.residual_tolerance, False, True, 0,
           np.zeros(0, np.int64), records, status)
    return time.perf_counter() - t, (q, fq, counters)


def measure(elements, batch, threads, repeats, work):
    steps = max(10, int(work * 20 / elements) // batch)
    model, dt, q0, noise, draw = setup(elements, batch, steps)
    numba.set_num_threads(2 if threads else 1)
    times = {False: [], True: []}
    out = {}
    for name in (False, True):  # compile / warm up
        run(KERNELS[name, threads], model, dt, q0, noise[:, :2])
    for _ in range(repeats):
        for name in (False, True):
            t, out[name] = run(KERNELS[name, threads], model, dt, q0, noise)
            times[name].append(t / (steps * batch))
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    same = all(np.array_equal(a, b) for a, b in zip(out[False], out[True]))
    counters = out[True][2]
    acc = 1.0 - counters[:, metropolis.C_REJECT].sum() / counters[:, metropolis.C_STEPS].sum()
    before = float(np.median(times[False])) * 1e6
    after = float(np.median(times[True])) * 1e6
    return {"elements": elements, "batch": batch, "threads": 2 if threads else 1,
            "steps": steps, "repeats": repeats, "dt": dt, "acceptance": float(acc),
            "us_per_realization_step_before": before, "us_per_realization_step_after": after,
            "speedup": before / after, "us_per_element_step_after": after / elements,
            "us_per_element_step_before": before / elements,
            "noise_draw_us_per_realization_step": draw * 1e6, "bitwise_equal": bool(same)}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", default=os.path.join(os.path.dirname(os.path.abspath(__file__)),
                                                   "results", "bench_batched.json"))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--work", type=int, default=16000,
                    help="realization-steps per timed call at N = 20 (scaled by 20/N)")
    ap.add_argument("--sizes", default="200,2000",
                    help="element counts of the N rows (batches 1 and 8, one core)")
    ap.add_argument("--only-sizes", action="store_true",
                    help="skip the N = 20 batch/thread rows")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    if numba.config.NUMBA_NUM_THREADS < 2:
        sys.exit("needs NUMBA_NUM_THREADS >= 2 (the two-thread rows)")
    cases = [] if args.only_sizes else [(20, b, t) for t in (False, True) for b in (1, 4, 8, 16)]
    cases += [(int(n), b, False) for n in args.sizes.split(",") for b in (1, 8)]
    head = (f"{'N':>5} {'batch':>5} {'threads':>7} {'before us':>10} {'after us':>9} "
            f"{'speedup':>7} {'after us/el':>11} {'acc':>5} {'draw us':>7} {'total us':>8} {'bitwise':>7}")
    print("us per realization-step of the Metropolis chain step (kernel only; 'draw' = numpy "
          "noise draw per realization-step, NoiseLayout.draw; total = after + draw)")
    print(head)
    rows = []
    for n, b, t in cases:
        r = measure(n, b, t, args.repeats, args.work)
        rows.append(r)
        print(f"{n:>5} {b:>5} {r['threads']:>7} {r['us_per_realization_step_before']:>10.2f} "
              f"{r['us_per_realization_step_after']:>9.2f} {r['speedup']:>7.2f} "
              f"{r['us_per_element_step_after']:>11.3f} {r['acceptance']:>5.2f} "
              f"{r['noise_draw_us_per_realization_step']:>7.2f} "
              f"{r['us_per_realization_step_after'] + r['noise_draw_us_per_realization_step']:>8.2f} "
              f"{str(r['bitwise_equal']):>7}",
              flush=True)
    if args.json:
        os.makedirs(os.path.dirname(os.path.abspath(args.json)), exist_ok=True)
        meta = {"machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
                "numba": numba.__version__, "numpy": np.__version__,
                "lanes": metropolis_batched.LANES,
                "date": time.strftime("%Y-%m-%d %H:%M:%S")}
        with open(args.json, "w") as fh:
            json.dump({"meta": meta, "rows": rows}, fh, indent=1)
    if not all(r["bitwise_equal"] for r in rows):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
