"""Why the 3-D Metropolis step rejects: the section rotations relax faster than the step.

A free actin-like rod in 3-D (solid circle r = 3.5 nm, lp = 17 um, nu = 0.3, water,
kBT = 4.1e-3 pN um), L = 10.2 um (L/lp = 0.6), N = 10 and 30, dt = tau_1/1000 of the
scene (`filament.dimension = 3`, the defaults of docs/scenes.md). The chain proposal
(docs/model3d.md section 3) runs from one exact equilibrium draw (seed 0):

* with the physical rotational drag zeta_r = 4 pi eta r^2 and with zeta_r scaled by
  10^2 ... 10^8 (any positive friction leaves the equilibrium unchanged, so only the
  acceptance changes): the acceptance against dt / tau_tw, tau_tw = zeta_r l0^2/GJ the
  relaxation time of an element's twist;
* with the physical drag and one stiffness scaled (GJ x 100, GJ x 10^4, EI x 100,
  EA and GA x 0.01): the acceptance does not follow the flexibility;
* the hinged rod's Newton proposal (N = 10, dt = 1e-5 tau_1): the rms body spin of
  its increment (the C-weighted mean rotation of the sections about their own tangents)
  from the linear step J^-1 eta, with the scheme's noise and with the thermal noise
  2 kBT h C alone, against the free spin diffusion sqrt(2 kBT h / (zeta_r L)).

Prints a table and writes JSON (--json). One run; acceptances from ``--steps`` steps.

    python benchmarks/rotation_resolution_3d.py [--steps 1000] [--json out.json]
"""
import argparse
import json
import time

import numpy as np

from polyfem.rod3d.brownian import BrownianRod3D
from polyfem.rod3d.equilibrium import hinged_chain, sample_states
from polyfem.rod3d.rod import Rod3D, RodState, band_to_dense
from polyfem.scene import parse_scene
from polyfem.scene.builders3d import build_rod3d, twist_relaxation_time

SCENE = """
title = "free actin 3-D"
[filament]
dimension = 3
length = {length}
elements = {n}
[section]
shape = "circle"
outer_radius = 0.0035
[material]
model = "isotropic"
persistence_length = 17.0
[boundary]
kind = "{kind}"
[run]
dt = "{dt}"
duration = "1 tau"
[observe]
end_to_end_msd = {{}}
"""


def point(n, kind="free", dt="tau/1000", length=10.2):
    """The scene point of an actin rod of ``length`` um (default 0.6 lp), N = n."""
    return parse_scene(SCENE.format(n=n, kind=kind, dt=dt, length=length)).points[0]


def acceptance(rod, pt, zeta_r, steps):
    ph = pt.physics
    x, q = sample_states(rod, ph["kT"], 1, np.random.default_rng(0))
    state = RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0]))
    model = BrownianRod3D(rod, ph["kT"], pt.seconds["run.dt"],
                          translational_drag=ph["drag_coefficient"],
                          rotational_drag_per_length=zeta_r, seed=1, proposal="chain")
    model.run(state, steps)
    st = model.stats
    return st.accepted / st.steps, st.chart_rejections / st.steps, model.h


def drag_rows(steps):
    rows = []
    for n in (10, 30):
        pt = point(n)
        rod = build_rod3d(pt)
        zr = pt.physics["rotational_drag"]
        for scale in (1.0, 1e2, 1e4, 1e6, 1e8):
            acc, chart, h = acceptance(rod, pt, zr * scale, steps)
            rows.append({"N": n, "drag_scale": scale, "dt_s": h,
                         "dt_over_tau_twist": h / twist_relaxation_time(rod, zr * scale),
                         "acceptance": acc, "chart_rejections": chart})
    return rows


def stiffness_rows(steps):
    pt = point(10)
    base = build_rod3d(pt)
    s0 = base.stiffness[0].copy()
    rows = []
    for label, scale in (("physical", (1, 1, 1, 1, 1, 1)), ("GJ x 100", (1, 1, 1, 100, 1, 1)),
                         ("GJ x 1e4", (1, 1, 1, 1e4, 1, 1)), ("EI x 100", (1, 1, 1, 1, 100, 100)),
                         ("EA, GA x 0.01", (0.01, 0.01, 0.01, 1, 1, 1))):
        rod = Rod3D(base.length, base.elements, tuple(s0 * np.array(scale, float)),
                    base.section, boundary="free")
        acc, chart, _ = acceptance(rod, pt, pt.physics["rotational_drag"], steps)
        rows.append({"case": label, "acceptance": acc, "chart_rejections": chart})
    return rows


def newton_spin_row():
    """The hinged Newton proposal's linear increment v = J^-1 eta (J = C + h K_s at an
    exact hinged state): its body spin, C-weighted over the nodes."""
    pt = point(10, kind="hinged", dt="tau/100000")
    rod = build_rod3d(pt)
    ph = pt.physics
    x, q, _ = hinged_chain(rod, ph["kT"], 1, np.random.default_rng(0))
    state = RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0]))
    model = BrownianRod3D(rod, ph["kT"], pt.seconds["run.dt"],
                          translational_drag=ph["drag_coefficient"],
                          rotational_drag_per_length=ph["rotational_drag"], seed=1,
                          proposal="newton")
    free, h, kT = model.free, model.h, ph["kT"]
    _, _, ks_band, km_band = rod.force_and_tangents(state)
    ks = band_to_dense(ks_band, 11, 11)[np.ix_(free, free)]
    km = band_to_dense(km_band, 11, 0, symmetric=True)[np.ix_(free, free)]
    c = np.diag(model.friction[free])
    spin = np.zeros((rod.n_nodes, 6))
    spin[:, 3:] = state.frames()[:, :, 0]
    n = spin.reshape(-1)[free]
    w = c @ n / (n @ c @ n)
    jinv = np.linalg.inv(c + h * ks)

    def rms(sigma):
        return float(np.sqrt(w @ jinv @ sigma @ jinv.T @ w))

    return {"dt_s": h, "spin_rms_scheme_noise": rms(kT * h * (2 * c + h * km)),
            "spin_rms_thermal_noise_only": rms(2 * kT * h * c),
            "spin_rms_free_diffusion": float(np.sqrt(2 * kT * h / (n @ c @ n))),
            "norm_Ks_n": float(np.linalg.norm(ks @ n)),
            "norm_KsT_n": float(np.linalg.norm(ks.T @ n)),
            "norm_Kmat_n": float(np.linalg.norm(km @ n))}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    drag = drag_rows(args.steps)
    print(f"{'N':>3} {'zeta_r x':>9} {'dt/tau_tw':>10} {'acceptance':>10} {'turned > bound':>14}")
    for r in drag:
        print(f"{r['N']:>3} {r['drag_scale']:>9.0e} {r['dt_over_tau_twist']:>10.3g} "
              f"{r['acceptance']:>10.3f} {r['chart_rejections']:>14.3f}")
    stiff = stiffness_rows(args.steps)
    print(f"\n{'N = 10, physical drag':<22} {'acceptance':>10} {'turned > bound':>14}")
    for r in stiff:
        print(f"{r['case']:<22} {r['acceptance']:>10.3f} {r['chart_rejections']:>14.3f}")
    spin = newton_spin_row()
    print(f"\nhinged Newton proposal, dt = {spin['dt_s']:.3g} s: body spin of J^-1 eta, rms "
          f"{spin['spin_rms_scheme_noise']:.3g} rad (thermal noise alone "
          f"{spin['spin_rms_thermal_noise_only']:.3g}); free spin diffusion "
          f"{spin['spin_rms_free_diffusion']:.3g} rad; |K_s n| = {spin['norm_Ks_n']:.2g}, "
          f"|K_s^T n| = {spin['norm_KsT_n']:.3g}, |K_mat n| = {spin['norm_Kmat_n']:.3g}")
    out = {"benchmark": "rotation_resolution_3d", "steps": args.steps, "drag": drag,
           "stiffness": stiff, "newton_spin": spin, "wall_s": time.perf_counter() - t0}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    print(json.dumps({"wall_s": out["wall_s"]}))


if __name__ == "__main__":
    main()
