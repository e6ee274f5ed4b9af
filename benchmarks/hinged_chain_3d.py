"""Acceptance of the hinged 3-D proposals: the chain proposal along the hinged chart
against the Newton proposal (docs/model3d.md section 3.3).

Hinged (twist free) rods as a scene builds them (`filament.dimension = 3`, water,
kBT = 4.1e-3 pN um, the spin drag zeta_r = 4 pi eta r^2 about every axis unless scaled):

* a microtubule (the default tube, E = 1.3 GPa, L = 10 um, L/lp = 0.0019), N = 10 and 20;
* an actin rod (solid circle r = 3.5 nm, lp = 17 um, L = 10.2 um = 0.6 lp), N = 10;

at dt = tau_c/10, /100, /1000 (tau_c = zeta L^4/(EI pi^4), the hinged rod's slowest
bending mode), each from one exact hinged draw (seed 1): the chain proposal
(`proposal="hinged-chain"`, the default for hinged ends) and the Newton proposal. Then
the microtubule at N = 10, tau_c/100 with zeta_r scaled by 10^2, 10^4, 10^6 (any positive
friction leaves the equilibrium unchanged): the rejections follow the unresolved section
rotations, as for the free chain proposal (section 3.2).

Prints a table and writes JSON (--json). One run; acceptances from ``--steps`` steps (the
Newton proposal ``--newton-steps``), wall milliseconds per step.

    python benchmarks/hinged_chain_3d.py [--steps 400] [--newton-steps 100] [--json out.json]
"""
import argparse
import json
import os
import time

import numpy as np

from polyfem.rod3d.brownian import BrownianRod3D
from polyfem.rod3d.equilibrium import hinged_chain
from polyfem.rod3d.rod import RodState
from polyfem.scene import parse_scene
from polyfem.scene.builders3d import build_rod3d

SCENE = """
title = "hinged 3-D rod"
[filament]
dimension = 3
length = {length}
elements = {n}
{section}
[material]
model = "isotropic"
{material}
[boundary]
kind = "{kind}"
[run]
duration = "1 tau"
[observe]
end_to_end = {{}}
"""

RODS = {
    "microtubule": dict(length=10.0, section="", material="E = 1.3e9\nnu = 0.3"),
    "actin": dict(length=10.2, section='[section]\nshape = "circle"\nouter_radius = 0.0035',
                  material="persistence_length = 17.0"),
}


def write_json(path, data):
    """Write ``data`` to ``path`` (its folder made if needed); nothing if ``path`` is empty."""
    if path:
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as fh:
            json.dump(data, fh, indent=1)


def run_case(rod_name, n, dt_over_tau, proposal, steps, drag_factor=1.0, seed=1, **options):
    """One row: ``steps`` steps of ``proposal`` from one exact hinged draw; ``options`` go
    to BrownianRod3D (e.g. manifold_chord_weight)."""
    spec = RODS[rod_name]
    pt = parse_scene(SCENE.format(kind="hinged", n=n, **spec)).points[0]
    rod = build_rod3d(pt)
    kT = pt.physics["kT"]
    zeta = pt.physics["drag_coefficient"]
    tau_c = zeta * rod.length ** 4 / (min(rod.bending_stiffnesses) * np.pi ** 4)
    x, q, _ = hinged_chain(rod, kT, 1, np.random.default_rng(seed))
    bd = BrownianRod3D(rod, kT, dt_over_tau * tau_c, seed=seed, proposal=proposal,
                       translational_drag=zeta,
                       rotational_drag_per_length=drag_factor * pt.physics["rotational_drag"],
                       **options)
    t0 = time.perf_counter()
    bd.run(RodState(x[0].copy(), q[0].copy()), steps)
    wall = time.perf_counter() - t0
    st = bd.stats
    return {"rod": rod_name, "N": n, "L_over_lp": rod.length / pt.physics["persistence_length"],
            "dt_over_tau_c": dt_over_tau, "proposal": proposal, "drag_factor": drag_factor,
            "steps": st.steps, "acceptance": st.acceptance_rate,
            "newton_failures": st.newton_failures / st.steps,
            "chart_rejections": st.chart_rejections / st.steps,
            "reverse_failures": st.reverse_failures / st.steps,
            "ms_per_step": 1e3 * wall / st.steps, **options}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--newton-steps", type=int, default=100)
    ap.add_argument("--json", default="benchmarks/results/hinged_chain_3d.json")
    a = ap.parse_args()
    rows = []
    for rod_name, ns in (("microtubule", (10, 20)), ("actin", (10,))):
        for n in ns:
            for k in (0.1, 0.01, 0.001):
                rows.append(run_case(rod_name, n, k, "hinged-chain", a.steps))
                if n == 10:
                    rows.append(run_case(rod_name, n, k, "newton", a.newton_steps))
    for f in (1e2, 1e4, 1e6):
        rows.append(run_case("microtubule", 10, 0.01, "hinged-chain", a.steps, drag_factor=f))
    print(f"{'rod':>12} {'N':>3} {'L/lp':>7} {'dt/tau_c':>8} {'proposal':>13} {'zeta_r x':>8} "
          f"{'steps':>5} {'accept':>7} {'failed':>7} {'chart':>6} {'ms/step':>8}")
    for r in rows:
        print(f"{r['rod']:>12} {r['N']:>3} {r['L_over_lp']:>7.3g} {r['dt_over_tau_c']:>8g} "
              f"{r['proposal']:>13} {r['drag_factor']:>8g} {r['steps']:>5} "
              f"{r['acceptance']:>7.3f} {r['newton_failures']:>7.3f} "
              f"{r['chart_rejections']:>6.3f} {r['ms_per_step']:>8.2f}")
    write_json(a.json, {"rows": rows, "steps": a.steps, "newton_steps": a.newton_steps})


if __name__ == "__main__":
    main()
