"""A free actin filament in 3-D: <R^2> from the Metropolis-adjusted Brownian step against
the exact discrete chain and the continuum worm-like chain (docs/model3d.md).

    python examples/ex07_free_actin_3d.py [steps]

Actin: L = 4 um, lp = 17 um (E chosen for EI = lp kBT on a solid 3.5 nm radius
section), N = 10, water, the section's own spin drag 4 pi eta r^2 about every axis (the
default; the chain proposal, anchored at the filament's friction-weighted centroid,
accepts about half the steps at dt = tau_1; docs/model3d.md section 3).
"""
import math
import sys

import numpy as np

from polyfem.rod3d.brownian import BrownianRod3D, slender_body_drag
from polyfem.rod3d.rod import Rod3D
from polyfem.section import SolidCircle
from polyfem.theory.chain3d import free_chain_mean_square_end_to_end, wlc_mean_square_end_to_end_3d

KT = 4.1e-3  # pN um


def run(steps=20000, seed=1):
    """Returns a dict with the measured <R^2> (um^2), its SE, the exact discrete and the
    continuum values and the acceptance rate."""
    length, n, lp = 4.0, 10, 17.0
    sec = SolidCircle(radius=0.0035)
    ei = lp * KT
    ea = 2.6e9 * sec.area * 1e-3   # a softened axial stiffness (docs/model3d.md, limits)
    stiffness = (ea, 0.5 * ea, 0.5 * ea, ei / 1.3, ei, ei)
    rod = Rod3D(length, n, stiffness, sec, boundary="free")
    zeta = slender_body_drag(1e-3, length, sec.diameter)
    tau1 = zeta / (ei * (4.73 / length) ** 4)
    bd = BrownianRod3D(rod, KT, tau1, viscosity=1e-3, seed=seed)
    _, r2 = bd.run(rod.reference_state(), steps,
                   observe=lambda s: float(np.sum((s.positions[-1] - s.positions[0]) ** 2)))
    r2 = r2[steps // 10:]
    batches = np.array([b.mean() for b in np.array_split(r2, 20)])
    return {"R2": float(r2.mean()), "se": float(batches.std(ddof=1) / math.sqrt(20)),
            "exact_discrete": free_chain_mean_square_end_to_end(n, length, KT, stiffness),
            "continuum": wlc_mean_square_end_to_end_3d(length, lp),
            "acceptance": bd.stats.acceptance_rate}


if __name__ == "__main__":
    res = run(int(sys.argv[1]) if len(sys.argv) > 1 else 20000)
    print(f"<R^2> = {res['R2']:.5f} +- {res['se']:.5f} um^2 (acceptance {res['acceptance']:.2f}); "
          f"exact discrete chain {res['exact_discrete']:.5f}, continuum WLC {res['continuum']:.5f}")
