"""Wall time to the grafted tip variance at 1 % (chi = 0 and 6, L = 10 um, N = 20).

Each setting runs 4 realizations from exact equilibrium draws in blocks until the relative
standard error of <y_tip^2> is below 1 %, on one core, and reports the wall time, the
estimate against the exact discrete Reissner chain (its z) and the acceptance rate.
Settings: the theta method (default drag) at tau_c/1000 (what chi = 6 needed before this
round) and tau_c/10, the theta method with the shear channel corrected too ('theta+shear':
equilibrium_correction = ('shear', 'bending'), Rayleigh rotations) at tau_c/10, the
Metropolis-adjusted step at tau_c/10, and the equilibrium sampler. Prints a table and
writes benchmarks/results/time_to_one_percent.json.

    python benchmarks/time_to_one_percent.py [--only chi:integrator:per_tau,...]
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag, default_drag, slender_body_drag
from polyfem.dynamics.integrator import EquilibriumSampler, MetropolisAdjusted, ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.material import make_material
from polyfem.statistics import mean
from polyfem.units import KBT_PAPER as KT

LENGTH, ELEMENTS = 10.0, 20


def model_for(chi, integrator, per_tau):
    mat = (make_material("isotropic", E=1.3e9) if chi is None
           else make_material("transversely-isotropic", E1=1.3e9, chi=chi))
    fil = Filament(LENGTH, ELEMENTS, mat, boundary="grafted")
    zeta = slender_body_drag(1e-3, LENGTH, fil.section.diameter)
    tau = theory.longest_relaxation_time("grafted", LENGTH, fil.bending_stiffness, zeta,
                                         shear_stiffness=fil.shear_stiffness)
    dt = tau / per_tau
    if integrator == "theta":
        model = BrownianFilament(fil, default_drag(fil, KT, dt, coefficient=zeta), KT,
                                 ThetaMethod())
    elif integrator == "theta+shear":
        # the shear channel's discrete-FDT correction too, Rayleigh rotations (docs/model.md 5)
        model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), KT,
                                 ThetaMethod(equilibrium_correction=("shear", "bending")))
    elif integrator == "metropolis":
        model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), KT, MetropolisAdjusted())
    else:
        model = BrownianFilament(fil, Drag(zeta), KT, EquilibriumSampler())
    return model, dt


def time_to(chi, integrator, per_tau, target=0.01, limit_s=300.0):
    model, dt = model_for(chi, integrator, per_tau)
    fil = model.filament
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(41).spawn(4)]
    every = max(1, per_tau // 10)
    model.advance(rs, every, dt)  # compile and warm
    exact = theory.reissner_chain_tip_moments(LENGTH, ELEMENTS, fil.bending_stiffness, KT,
                                              shear_stiffness=fil.shear_stiffness).mean_square_y
    recs = []
    t0 = time.perf_counter()
    block = 2000 * every
    while True:
        recs.append(model.advance(rs, block, dt, record_every=every,
                                  record_dofs=np.array([3 * ELEMENTS + 1])))
        y2 = np.concatenate(recs, axis=1)[:, :, 0] ** 2
        est = mean(list(y2))
        wall = time.perf_counter() - t0
        if est.standard_error / exact < target or wall > limit_s:
            break
    acc = float(np.mean([r.statistics.acceptance_rate for r in rs]))
    return {"chi": chi, "integrator": integrator, "dt_over_tau": 1.0 / per_tau,
            "wall_s": wall, "relative_se": est.standard_error / exact,
            "bias": est.value / exact - 1, "z": (est.value - exact) / est.standard_error,
            "acceptance": acc, "steps": int(y2.shape[1] * every * len(rs))}


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="",
                    help="comma-separated chi:integrator:per_tau settings, e.g. 6:theta+shear:10")
    a = ap.parse_args(argv)
    settings = [(None if c == "0" else int(c), i, int(k)) for c, i, k in
                (x.split(":") for x in a.only.split(",") if x)] or [
        (chi, integ, per) for chi in (None, 6)
        for integ, per in (("theta", 1000), ("theta", 10), ("theta+shear", 10),
                           ("metropolis", 10), ("equilibrium", 10))]
    rows = []
    print(f"{'chi':>4} {'integrator':>11} {'dt/tau':>7} {'wall s':>7} {'rel SE':>7} "
          f"{'bias':>8} {'z':>6} {'acc':>6}")
    for chi, integ, per in settings:
        r = time_to(chi, integ, per)
        rows.append(r)
        print(f"{str(chi or 0):>4} {integ:>11} {1 / per:7.0e} {r['wall_s']:7.2f} "
              f"{100 * r['relative_se']:6.2f}% {100 * r['bias']:+7.2f}% {r['z']:+6.1f} "
              f"{r['acceptance']:6.3f}", flush=True)
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    (out / "time_to_one_percent.json").write_text(json.dumps(rows, indent=1))
    print(json.dumps({"rows": len(rows)}))


if __name__ == "__main__":
    main()
