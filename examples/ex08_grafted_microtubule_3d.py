"""A grafted microtubule in 3-D: the tip cloud in y and z and the tip twist against
kBT x the static compliance (docs/model3d.md).

    python examples/ex08_grafted_microtubule_3d.py [steps]

Microtubule tube (r_o = 12.5 nm, r_i = 7.5 nm), E = 1.3 GPa isotropic, L = 10 um,
N = 20, water, dt = tau_1/20 (the chain proposal accepts ~0.9 here).
"""
import math
import sys

import numpy as np

from polyfem.material import make_material
from polyfem.rod3d.brownian import BrownianRod3D, slender_body_drag
from polyfem.rod3d.rod import Rod3D
from polyfem.rod3d.statics import nodal_loads, solve_static
from polyfem.section import HollowCircle

KT = 4.1e-3  # pN um


def run(steps=4000, seed=1):
    """Measured <y^2>, <z^2>, <phi^2> with SE, and kBT x compliance from statics."""
    length, n = 10.0, 20
    rod = Rod3D(length, n, make_material("isotropic", E=1.3e9), HollowCircle(),
                boundary="grafted")
    ei = min(rod.bending_stiffnesses)
    zeta = slender_body_drag(1e-3, length, rod.section.diameter)
    tau1 = zeta / (ei * (1.875 / length) ** 4)
    bd = BrownianRod3D(rod, KT, tau1 / 20, seed=seed)
    _, obs = bd.run(rod.reference_state(), steps,
                    observe=lambda s: np.concatenate([s.positions[-1, 1:],
                                                      rod.tip_rotation_vector(s)[:1]]))
    obs = obs[steps // 10:] ** 2
    out = {"acceptance": bd.stats.acceptance_rate}
    # kBT x compliance from a small static tip load / torque (the linear theory)
    p = 1e-6 * ei / length ** 2
    for k, name in ((1, "y2"), (2, "z2")):
        f = np.zeros(3)
        f[k] = p
        c = solve_static(rod, nodal_loads(rod, force=f), steps=1).state.positions[-1, k] / p
        out[name + "_theory"] = KT * c
    t = 1e-6 * rod.torsional_stiffness / length
    res = solve_static(rod, nodal_loads(rod, moment=(t, 0, 0)), steps=1)
    out["twist2_theory"] = KT * rod.tip_rotation_vector(res.state)[0] / t
    for j, name in enumerate(("y2", "z2", "twist2")):
        b = np.array([c.mean() for c in np.array_split(obs[:, j], 20)])
        out[name] = float(obs[:, j].mean())
        out[name + "_se"] = float(b.std(ddof=1) / math.sqrt(20))
    return out


if __name__ == "__main__":
    r = run(int(sys.argv[1]) if len(sys.argv) > 1 else 4000)
    for name in ("y2", "z2", "twist2"):
        print(f"<{name}> = {r[name]:.4g} +- {r[name + '_se']:.2g} "
              f"(kBT x compliance {r[name + '_theory']:.4g})")
    print(f"acceptance {r['acceptance']:.3f}")
