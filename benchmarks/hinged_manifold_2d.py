"""The hinged planar Metropolis step on its constraint manifold (docs/model.md section 10.5).

Part 1, acceptance (``--steps`` steps of 2 realizations from exact hinged draws, one run):
hinged microtubule-section filaments of benchmarks/regime_map.py (L = 10 um, E set by
L/lp, Rayleigh rotational drag, water), L/lp in {0.002, 0.1, 0.6, 2, 4, 10}, N in {10, 40},
dt in {tau_1/10, /100, /1000} (hinged tau_1 = zeta L^4/(EI pi^4)): the manifold step
(polyfem.kernels.hinged_manifold, the default for hinged ends) against the Newton proposal
(``MetropolisAdjusted(proposal="cartesian")``, the hinged step before), with the
microseconds per realization-step of each.

Part 2, dt halving (``--realizations`` per dt, independent seeds, from exact hinged
draws, 20 tau_1 each): the hinged microtubule of examples/ex02 (L = 20 um, N = 20,
E = 1.3e9 pN/um^2, Rayleigh rotational drag) at dt = tau_1/100, /200 and /400: the MSD of
the midpoint's y and of the end-to-end distance at lags of 0.01, 0.1 and 1 tau_1, and the
ratios (dt/2 over dt) with their first-order SEs.

    python benchmarks/hinged_manifold_2d.py [--steps 400] [--realizations 256] [--json out.json]
"""
import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from regime_map import KT, LENGTH, ZETA, filament  # noqa: E402

from polyfem.dynamics.drag import Drag  # noqa: E402
from polyfem.dynamics.integrator import MetropolisAdjusted  # noqa: E402
from polyfem.dynamics.model import BrownianFilament  # noqa: E402
from polyfem.scene import load_scene  # noqa: E402
from polyfem.scene.builders import build_filament  # noqa: E402

RATIOS = (0.002, 0.1, 0.6, 2.0, 4.0, 10.0)
NS = (10, 40)
PER_TAU = (10, 100, 1000)
LAGS = (0.01, 0.1, 1.0)   # tau_1
DURATION = 20.0           # tau_1 per realization


def tau1(fil, length=LENGTH, zeta=ZETA):
    return zeta * length ** 4 / (fil.bending_stiffness * np.pi ** 4)


def acceptance(ratio, n, per_tau, steps, proposal):
    fil = filament(ratio, n, boundary="hinged")
    model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT,
                             MetropolisAdjusted(proposal=proposal))
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(1).spawn(2)]
    t0 = time.perf_counter()
    model.advance(rs, steps, tau1(fil) / per_tau)
    us = (time.perf_counter() - t0) / (2 * steps) * 1e6
    return float(np.mean([r.statistics.acceptance_rate for r in rs])), us


def microtubule_model():
    """examples/ex02's filament and drag coefficient (its scene point), Rayleigh rotations."""
    pt = load_scene(Path(__file__).resolve().parents[1] / "examples" / "ex02_hinged_msd.toml").points[0]
    fil = build_filament(pt)
    zeta = pt.physics["drag_coefficient"]
    model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), pt.physics["kT"],
                             MetropolisAdjusted(), threads=True)
    return model, tau1(fil, fil.length, zeta)


def msd_series(model, per_tau, realizations, seed):
    """Midpoint y and end-to-end distance (um) of ``realizations`` series of 20 tau_1."""
    fil = model.filament
    n = fil.element_lengths.size
    dt = microtubule_model.tau / per_tau
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(seed).spawn(realizations)]
    dofs = np.array([3 * (n // 2) + 1, 0, 3 * n])
    t0 = time.perf_counter()
    rec = model.advance(rs, int(round(DURATION * per_tau)), dt, record_every=1, record_dofs=dofs)
    wall = time.perf_counter() - t0
    acc = float(np.mean([r.statistics.acceptance_rate for r in rs]))
    return rec[:, :, 0], rec[:, :, 2] - rec[:, :, 1], acc, wall


def msd_at(series, k):
    """Per-realization time-averaged MSD at a lag of k records."""
    return np.mean((series[:, k:] - series[:, :-k]) ** 2, axis=1)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--realizations", type=int, default=256)
    ap.add_argument("--skip-acceptance", action="store_true")
    ap.add_argument("--json")
    a = ap.parse_args()
    out = {"acceptance": [], "dt_halving": {}}
    if not a.skip_acceptance:
        print("| L/lp | N | manifold tau_1/10 | /100 | /1000 | Newton tau_1/10 | /100 | /1000 "
              "| us/step manifold | Newton |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for ratio in RATIOS:
            for n in NS:
                row = {"ratio": ratio, "N": n}
                for prop, name in (("auto", "manifold"), ("cartesian", "newton")):
                    vals = [acceptance(ratio, n, k, a.steps, prop) for k in PER_TAU]
                    row[name] = [v[0] for v in vals]
                    row[name + "_us"] = float(np.median([v[1] for v in vals]))
                out["acceptance"].append(row)
                print(f"| {ratio:g} | {n} | " + " | ".join(f"{v:.3f}" for v in row["manifold"])
                      + " | " + " | ".join(f"{v:.3f}" for v in row["newton"])
                      + f" | {row['manifold_us']:.0f} | {row['newton_us']:.0f} |", flush=True)
    model, tau = microtubule_model()
    microtubule_model.tau = tau
    res = {}
    for per_tau, seed in ((100, 71), (200, 72), (400, 73)):
        ym, r, acc, wall = msd_series(model, per_tau, a.realizations, seed)
        res[per_tau] = (ym, r)
        print(f"dt = tau_1/{per_tau}: acceptance {acc:.4f}, {wall:.0f} s", flush=True)
        out["dt_halving"][f"acceptance_tau/{per_tau}"] = acc
    for name, idx in (("midpoint y", 0), ("end-to-end R", 1)):
        for lag in LAGS:
            for coarse in (100, 200):
                m1 = msd_at(res[coarse][idx], int(round(lag * coarse)))
                m2 = msd_at(res[2 * coarse][idx], int(round(lag * 2 * coarse)))
                ratio = m2.mean() / m1.mean()
                se = ratio * np.hypot(m1.std(ddof=1) / np.sqrt(m1.size) / m1.mean(),
                                      m2.std(ddof=1) / np.sqrt(m2.size) / m2.mean())
                print(f"{name}, lag {lag} tau_1: MSD(tau_1/{2 * coarse})/MSD(tau_1/{coarse}) "
                      f"= {ratio:.4f} +- {se:.4f}")
                out["dt_halving"][f"{name} lag {lag} tau_1/{coarse}"] = [float(ratio), float(se)]
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
