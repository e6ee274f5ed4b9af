"""Regime map: bias +- SE of the equilibrium of a free filament against the exact chain.

For L/lp, N and dt = tau_1 / k, three steps (the default theta method with its default
drag; the theta method with the Fixman force and the Rayleigh rotational drag,
run.fixman_correction; the Metropolis-adjusted step with the Rayleigh drag) are run
from exact equilibrium draws, and <R^2> and <kappa^2> are held against the exact discrete
chain (polyfem.theory.chain). Prints a table and writes JSON
(benchmarks/results/regime_map.json). Wall time per point is one core's.

    python benchmarks/regime_map.py [--budget SECONDS_PER_POINT] [--quick]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag, default_drag
from polyfem.dynamics.integrator import MetropolisAdjusted, ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.material import make_material
from polyfem.section import HollowCircle
from polyfem.statistics import mean

KT = 4.045e-3  # pN um
ZETA = 2e-3    # pN s/um^2
LENGTH = 10.0  # um


def filament(ratio, elements):
    """A microtubule-section filament whose E gives L/lp = ratio (lp = EI/kT)."""
    section = HollowCircle()
    mat = make_material("isotropic", E=(LENGTH / ratio) * KT / section.second_moment, nu=0.3)
    return Filament(LENGTH, elements, mat, section=section, boundary="free")


def run_point(ratio, elements, per_tau, integrator, budget, seed):
    fil = filament(ratio, elements)
    tau1 = ZETA * LENGTH ** 4 / (fil.bending_stiffness * 4.730041 ** 4)
    dt = tau1 / per_tau
    if integrator == "metropolis":
        model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT, MetropolisAdjusted())
    elif integrator == "fixman":
        model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT,
                                 ThetaMethod(fixman_correction=True))
    else:
        model = BrownianFilament(fil, default_drag(fil, KT, dt, coefficient=ZETA), KT,
                                 ThetaMethod())
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(seed).spawn(4)]
    every = max(1, per_tau // 20)
    model.advance(rs, every, dt)  # compile and warm
    t0 = time.perf_counter()
    recs = []
    steps = 0
    while time.perf_counter() - t0 < budget:
        chunk = 200 * every
        recs.append(model.advance(rs, chunk, dt, record_every=every,
                                  record_dofs=np.arange(fil.n_dofs)))
        steps += chunk
    wall = time.perf_counter() - t0
    rec = np.concatenate(recs, axis=1)
    n = elements
    r2 = (rec[:, :, 3 * n] - rec[:, :, 0]) ** 2 + (rec[:, :, 3 * n + 1] - rec[:, :, 1]) ** 2
    kappa = np.diff(rec[:, :, 2::3], axis=2) / fil.element_lengths[0]
    args = (LENGTH, n, fil.axial_stiffness, fil.shear_stiffness, fil.bending_stiffness, KT)
    exact_r2 = theory.chain_mean_square_end_to_end(*args)
    exact_k2 = theory.chain_mean_square_curvature(fil.element_lengths[0],
                                                  fil.bending_stiffness, KT)
    e_r2 = mean(list(r2))
    e_k2 = mean(list((kappa ** 2).mean(axis=2)))
    acc = float(np.mean([r.statistics.acceptance_rate for r in rs]))
    return {"L_over_lp": ratio, "elements": n, "dt_over_tau1": 1.0 / per_tau,
            "integrator": integrator, "steps": steps * len(rs), "wall_s": wall,
            "acceptance": acc,
            "R2_bias": e_r2.value / exact_r2 - 1, "R2_se": e_r2.standard_error / exact_r2,
            "kappa2_bias": e_k2.value / exact_k2 - 1,
            "kappa2_se": e_k2.standard_error / exact_k2}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=float, default=15.0, help="wall seconds per point")
    ap.add_argument("--quick", action="store_true", help="a 4-point smoke grid")
    ap.add_argument("--steps", default="theta,fixman,metropolis",
                    help="comma-separated steps to run (theta, fixman, metropolis)")
    a = ap.parse_args(argv)
    ratios = (0.6, 4.0) if a.quick else (0.1, 0.6, 2.0, 4.0)
    ns = (10,) if a.quick else (10, 20)
    dts = (100,) if a.quick else (100, 1000)
    rows = []
    print(f"{'L/lp':>5} {'N':>3} {'dt/tau1':>8} {'integrator':>10} {'acc':>6} "
          f"{'<R^2> bias':>18} {'<kappa^2> bias':>18} {'wall s':>7}")
    for ratio in ratios:
        for n in ns:
            for k in dts:
                for integ in a.steps.split(","):
                    r = run_point(ratio, n, k, integ, a.budget, seed=17)
                    rows.append(r)
                    print(f"{ratio:5.3g} {n:3d} {1 / k:8.0e} {integ:>10} {r['acceptance']:6.3f} "
                          f"{100 * r['R2_bias']:+8.2f} +- {100 * r['R2_se']:5.2f} % "
                          f"{100 * r['kappa2_bias']:+8.2f} +- {100 * r['kappa2_se']:5.2f} % "
                          f"{r['wall_s']:7.1f}", flush=True)
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    tag = "" if a.steps == "theta,fixman,metropolis" else "_" + a.steps.replace(",", "_")
    (out / f"regime_map{tag}.json").write_text(json.dumps(rows, indent=1))
    print(json.dumps({"points": len(rows)}))


if __name__ == "__main__":
    main()
