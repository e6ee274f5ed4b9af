"""The shear-soft sampler bias (docs/reproduction.md section 4, docs/model.md section 5).

Grafted chi = 6, L = 5 um with the Abaqus shear emulation (f_p, k = 0.53): lp from
<y_tip^2> against the exact discrete chain for the default settings and for the
variants that separate the candidate causes -- the Newton tolerance, a fixed
rotational drag instead of "auto" (tau_r = 10 dt), and a softened axial
stiffness EA (axial modes resolved by the step). Same seeds in every variant
(root seed 104, the first n realizations), so differences between rows are paired.

    python benchmarks/shear_soft_diagnostics.py [--realizations 10] [--json out.json]
"""
import argparse
import dataclasses
import json
import sys
import time

import numpy as np

from polyfem import theory
from polyfem.ensemble import run_ensemble
from polyfem.scene import build_simulation, load_scene

SCENE = "examples/ex04_persistence_sweep.toml"
BASE = {"material.chi": 6, "filament.length": 5.0, "section.abaqus_shear_compensation": True,
        "section.shear_coefficient": 0.53, "run.integrator": "theta"}
#: (name, dt, Newton tolerance, EA factor, rotational drag or None for the scene's "auto")
VARIANTS = [
    ("default", "tau/2000", 1e-6, 1.0, None),
    ("Newton tolerance 1e-10", "tau/2000", 1e-10, 1.0, None),
    ("EA / 1e6", "tau/2000", 1e-6, 1e-6, None),
    ("default", "tau/16000", 1e-6, 1.0, None),
    ("rotational drag 10 pN s/um", "tau/16000", 1e-6, 1.0, 10.0),
    ("rotational drag 1000 pN s/um", "tau/16000", 1e-6, 1.0, 1000.0),
    ("EA / 1e6", "tau/16000", 1e-6, 1e-6, None),
    ("EA / 1e8", "tau/16000", 1e-6, 1e-8, None),
]


def measure(dt, tol, ea_factor, rotational, n, workers):
    over = dict(BASE, **{"run.dt": dt})
    if rotational is not None:
        over["fluid.rotational_drag"] = rotational
    sim = build_simulation(load_scene(SCENE, overrides=over).points[0])
    fil = sim.model.filament
    fil.params[:, 0] *= ea_factor
    sim.model.integrator = dataclasses.replace(sim.model.integrator, position_tolerance=tol,
                                               rotation_tolerance=tol)
    chain = theory.reissner_chain_tip_moments(fil.length, fil.elements, fil.bending_stiffness,
                                              sim.model.kT, fil.shear_stiffness,
                                              fil.axial_stiffness)
    t0 = time.perf_counter()
    res = run_ensemble(sim, n, np.random.SeedSequence(104), executor="processes",
                       workers=workers)
    wall = time.perf_counter() - t0
    y2 = np.array([np.mean(r["tip.y"] ** 2) for r in res.results])
    m, se = float(y2.mean()), float(y2.std(ddof=1) / np.sqrt(n))
    L = fil.length
    lp, lp_chain = L ** 3 / (3 * m), L ** 3 / (3 * chain.mean_square_y)
    return {"lp": lp, "lp_se": lp * se / m, "lp_chain": lp_chain,
            "z": (lp - lp_chain) / (lp * se / m),
            "axial_force_noise_ratio": sim.model.axial_force_noise_ratio(sim.schedule.dt),
            "wall_s": wall}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realizations", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    rows = []
    print(f"{'variant':>30} {'dt':>10} {'lp (um)':>14} {'chain':>7} {'z':>6} {'ratio':>6} {'wall s':>7}")
    for name, dt, tol, ea, rot in VARIANTS:
        r = measure(dt, tol, ea, rot, args.realizations, args.workers)
        r.update(variant=name, dt=dt, tolerance=tol, ea_factor=ea, rotational_drag=rot)
        rows.append(r)
        print(f"{name:>30} {dt:>10} {r['lp']:8.2f} ± {r['lp_se']:4.2f} {r['lp_chain']:7.2f} "
              f"{r['z']:+6.1f} {r['axial_force_noise_ratio']:6.1f} {r['wall_s']:7.1f}", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    sys.exit(main())
