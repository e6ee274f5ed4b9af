"""Does the hinged 3-D microtubule's MSD depend on dt? (docs/model3d.md section 3.4)

The default hinged (twist-free) microtubule of benchmarks/hinged_chain_3d.py (L = 10 um,
N = 10, spin drag, the default manifold step) from exact hinged draws, ``--realizations``
realizations of 20 tau_c at dt = tau_c/100 and tau_c/200: the MSD of the midpoint's y
(um^2) at lags of 0.01, 0.1 and 1 tau_c, and its ratio (dt/2 over dt) with the SE of the
ratio (independent realizations, first order). Prints the acceptances and the ratios.

    python benchmarks/hinged_msd_dt_3d.py [--realizations 64] [--workers 2]
"""
import argparse
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hinged_chain_3d import RODS, SCENE  # noqa: E402

from polyfem.rod3d.brownian import BrownianRod3D  # noqa: E402
from polyfem.rod3d.equilibrium import hinged_chain  # noqa: E402
from polyfem.rod3d.rod import RodState  # noqa: E402
from polyfem.scene import parse_scene  # noqa: E402
from polyfem.scene.builders3d import build_rod3d  # noqa: E402

DURATION = 20.0   # tau_c per realization
LAGS = (0.01, 0.1, 1.0)   # tau_c


def _series(args):
    fraction, seed = args
    pt = parse_scene(SCENE.format(kind="hinged", n=10, **RODS["microtubule"])).points[0]
    rod = build_rod3d(pt)
    kT, zeta = pt.physics["kT"], pt.physics["drag_coefficient"]
    tau_c = zeta * rod.length ** 4 / (min(rod.bending_stiffnesses) * np.pi ** 4)
    rng = np.random.default_rng(seed)
    x, q, _ = hinged_chain(rod, kT, 1, rng)
    bd = BrownianRod3D(rod, kT, fraction * tau_c, seed=rng, translational_drag=zeta,
                       rotational_drag_per_length=pt.physics["rotational_drag"])
    _, obs = bd.run(RodState(x[0], q[0]), int(round(DURATION / fraction)),
                    observe=lambda s: s.positions[5, 1])
    return obs, bd.stats.acceptance_rate


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realizations", type=int, default=64)
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    out = {}
    with ProcessPoolExecutor(a.workers) as pool:
        for fraction in (0.01, 0.005):
            t0 = time.time()
            res = list(pool.map(_series, [(fraction, [5, i]) for i in range(a.realizations)]))
            rows = []
            for lag in LAGS:
                k = int(round(lag / fraction))
                per = np.array([np.mean((r[0][k:] - r[0][:-k]) ** 2) for r in res])
                rows.append((per.mean(), per.std(ddof=1) / math.sqrt(per.size)))
            out[fraction] = rows
            print(f"dt = tau_c x {fraction}: acceptance {np.mean([r[1] for r in res]):.4f}, "
                  f"{time.time() - t0:.0f} s", flush=True)
    for lag, (m1, s1), (m2, s2) in zip(LAGS, out[0.01], out[0.005]):
        ratio = m2 / m1
        print(f"lag {lag} tau_c: MSD(dt/2)/MSD(dt) = {ratio:.4f} +- "
              f"{ratio * math.hypot(s1 / m1, s2 / m2):.4f}")


if __name__ == "__main__":
    main()
