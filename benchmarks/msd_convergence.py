"""End-to-end MSD of a free flexible filament against the time step.

The theta step with the Fixman force (run.fixman_correction) and the physical Rayleigh
rotational drag, free filament (microtubule section, E chosen for L/lp), from exact
equilibrium draws; the MSD of the end-to-end vector (um^2) at lags 0.02, 0.1 and 0.5 tau_1
for dt = tau_1/100 ... tau_1/1600, SE from 16 blocks per realization. Prints a table and
writes JSON (benchmarks/results/msd_convergence.json).

    python benchmarks/msd_convergence.py [--ratio 4] [--elements 10] [--duration 1000]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.material import make_material
from polyfem.section import HollowCircle

KT = 4.045e-3  # pN um
ZETA = 2e-3    # pN s/um^2
LENGTH = 10.0  # um
LAGS = (0.02, 0.1, 0.5)  # tau_1


def msd_point(ratio, elements, per_tau, duration, realizations=4, fixman=True, seed=31):
    section = HollowCircle()
    mat = make_material("isotropic", E=(LENGTH / ratio) * KT / section.second_moment, nu=0.3)
    fil = Filament(LENGTH, elements, mat, section=section, boundary="free")
    tau1 = ZETA * LENGTH ** 4 / (fil.bending_stiffness * 4.730041 ** 4)
    model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT,
                             ThetaMethod(fixman_correction=fixman))
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(seed).spawn(realizations)]
    every = max(1, per_tau // 50)
    steps = int(duration * per_tau) // every * every
    t0 = time.perf_counter()
    n = elements
    rec = model.advance(rs, steps, tau1 / per_tau, record_every=every,
                        record_dofs=[0, 1, 3 * n, 3 * n + 1])
    wall = time.perf_counter() - t0
    ex, ey = rec[:, :, 2] - rec[:, :, 0], rec[:, :, 3] - rec[:, :, 1]
    row = {"L_over_lp": ratio, "elements": n, "dt_over_tau1": 1.0 / per_tau,
           "fixman": fixman, "duration_tau1": duration, "wall_s": wall}
    for lag in LAGS:
        k = int(round(lag * per_tau / every))
        d = (ex[:, k:] - ex[:, :-k]) ** 2 + (ey[:, k:] - ey[:, :-k]) ** 2
        m = d.shape[1] // 16 * 16
        blocks = d[:, :m].reshape(realizations, 16, -1).mean(axis=2).ravel()
        row[f"msd_{lag}"] = float(blocks.mean())
        row[f"msd_{lag}_se"] = float(blocks.std(ddof=1) / np.sqrt(blocks.size))
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ratio", type=float, default=4.0, help="L/lp")
    ap.add_argument("--elements", type=int, default=10)
    ap.add_argument("--duration", type=float, default=1000.0, help="tau_1 per realization")
    ap.add_argument("--no-fixman", action="store_true", help="the plain theta step")
    a = ap.parse_args(argv)
    rows = []
    print(f"{'dt/tau1':>8} " + " ".join(f"{'MSD(' + str(g) + ' tau1)':>22}" for g in LAGS)
          + f" {'wall s':>7}")
    for per in (100, 200, 400, 800, 1600):
        r = msd_point(a.ratio, a.elements, per, a.duration, fixman=not a.no_fixman)
        rows.append(r)
        print(f"{1 / per:8.1e} " + " ".join(
            f"{r[f'msd_{g}']:>12.5g} +- {r[f'msd_{g}_se']:<7.2g}" for g in LAGS)
            + f" {r['wall_s']:7.1f}", flush=True)
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    (out / "msd_convergence.json").write_text(json.dumps(rows, indent=1))
    print(json.dumps({"points": len(rows)}))


if __name__ == "__main__":
    main()
