"""Cost of a Brownian-dynamics step (issue 3 "Speed", issue 6 "Throughput").

For the grafted isotropic microtubule (L = 10 um) and chi = 6 (L = 5 um), N = 20,
dt = tau_1/1000: microseconds per realization-step (force, tangent, banded solve,
noise, ~2-3 Newton iterations) for one realization, for a batch of 8 in one kernel
call, and for the batch on numba threads; realization-steps per second; the wall
time per tau_1 of simulated time; the paper's 45 minutes per realization of
30 tau_c (Abaqus, Xeon X5680) as a ratio. Also the scaling with N. Medians of
repeats, one run; the machine is noisy, so compare ratios from the same run.

    python benchmarks/bench_step.py [--json out.json] [--steps 4000]
"""
import argparse
import json
import sys
import time
import warnings

import numpy as np

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag, default_drag, slender_body_drag
from polyfem.dynamics.integrator import MetropolisAdjusted, ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.material import make_material
from polyfem.units import KBT_PAPER

PAPER_SECONDS_PER_30_TAU = 45 * 60.0


def model_for(chi, length, elements, threads=False, kick=None, integrator="theta"):
    mat = (make_material("isotropic", E=1.3e9) if chi is None
           else make_material("transversely-isotropic", E1=1.3e9, chi=chi))
    fil = Filament(length, elements, mat, boundary="grafted")
    zeta = slender_body_drag(1e-3, length, fil.section.diameter)
    tau = theory.longest_relaxation_time("grafted", length, fil.bending_stiffness, zeta,
                                         shear_stiffness=fil.shear_stiffness)
    dt = tau / 1000
    if kick is not None:
        # step whose thermal displacement sqrt(2 kT dt/(zeta l0)) is `kick` element lengths
        l0 = length / elements
        dt = (kick * l0) ** 2 * zeta * l0 / (2 * KBT_PAPER)
    if integrator == "metropolis":
        m = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), KBT_PAPER,
                             MetropolisAdjusted(), threads=threads)
    else:
        m = BrownianFilament(fil, default_drag(fil, KBT_PAPER, dt, coefficient=zeta),
                             KBT_PAPER, ThetaMethod(), threads=threads)
    return m, dt, tau


def time_per_step(model, dt, batch, steps, repeats=5):
    rs = [model.new_realization(np.random.SeedSequence([7, i]), initial="equilibrium")
          for i in range(batch)]
    model.advance(rs, 50, dt)  # compile + settle
    ts, its = [], []
    for _ in range(repeats):
        c0 = sum(r.statistics.newton_iterations for r in rs)
        t = time.perf_counter()
        model.advance(rs, steps, dt)
        ts.append((time.perf_counter() - t) / (steps * batch))
        its.append((sum(r.statistics.newton_iterations for r in rs) - c0) / (steps * batch))
    return float(np.median(ts)), float(np.median(its))


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    ap.add_argument("--steps", type=int, default=4000)
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    rows = []
    print(f"{'case':>26} {'integrator':>10} {'batch':>6} {'threads':>7} {'us/step':>8} "
          f"{'solves/step':>11} {'steps/s':>9} {'s per tau':>9} {'vs paper':>9}")
    for chi, length in [(None, 10.0), (6, 5.0)]:
        for integ, batch, threads in [("theta", 1, False), ("theta", 8, False),
                                      ("theta", 8, True), ("metropolis", 1, False),
                                      ("metropolis", 8, True)]:
            model, dt, tau = model_for(chi, length, 20, threads=threads, integrator=integ)
            t, it = time_per_step(model, dt, batch, args.steps)
            per_tau = t * (tau / dt)  # wall seconds per tau of one realization
            ratio = (PAPER_SECONDS_PER_30_TAU / 30.0) / per_tau
            name = f"{'iso' if chi is None else 'chi=6'} L={length:g} N=20"
            rows.append({"case": name, "integrator": integ, "batch": batch, "threads": threads,
                         "us_per_step": t * 1e6,
                         "newton_per_step": it, "steps_per_second": 1 / t,
                         "wall_seconds_per_tau": per_tau, "speedup_vs_paper": ratio,
                         "dt": dt, "tau": tau})
            print(f"{name:>26} {integ:>10} {batch:>6} {str(threads):>7} {t * 1e6:>8.2f} {it:>11.2f} "
                  f"{1 / t:>9.0f} {per_tau:>9.4f} {ratio:>9.0f}")
    print("\nscaling with N (iso L = 10 um, one realization, dt giving a thermal kick of"
          " 5 % of an element per step):")
    for n in [20, 80, 320, 1280]:
        for integ in ("theta", "metropolis"):
            model, dt, tau = model_for(None, 10.0, n, kick=0.05, integrator=integ)
            t, it = time_per_step(model, dt, 1, max(200, args.steps * 20 // n), repeats=3)
            rows.append({"case": f"iso L=10 N={n}", "integrator": integ, "batch": 1,
                         "threads": False, "us_per_step": t * 1e6, "newton_per_step": it,
                         "us_per_element_step": t * 1e6 / n})
            print(f"  N = {n:>5} {integ:>10}: {t * 1e6:9.1f} us/step, {t * 1e6 / n:6.2f} us per "
                  f"element-step, {it:.2f} solves/step")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    sys.exit(main())
