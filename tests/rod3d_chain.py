"""The flexible free 3-D rod of the statistical chain tests (not installed, not a test
module): its construction and the <R^2> run against the exact discrete chain."""
import math

import numpy as np

from polyfem.rod3d.brownian import BrownianRod3D, slender_body_drag
from polyfem.rod3d.equilibrium import sample_states
from polyfem.rod3d.rod import Rod3D, RodState
from polyfem.section import SolidCircle
from polyfem.theory import chain3d as chain

KT = 4.1e-3  # pN um


def flexible_free_rod(l_over_lp, elements=10, length=2.0):
    """Free circular rod of L/lp = l_over_lp (lp = EI/kT), EA and GA set so that an
    element's thermal axial force is 0.1 of its Euler load. Returns (rod, stiffness, EI
    (pN um^2), zeta (pN s/um^2, slender body))."""
    ei = KT * length / l_over_lp
    l0 = length / elements
    ea = (0.1 * math.pi ** 2 * ei / l0 ** 1.5) ** 2 / KT
    stiffness = (ea, 0.5 * ea, 0.5 * ea, ei / 1.3, ei, ei)
    rod = Rod3D(length, elements, stiffness, SolidCircle(radius=0.008), boundary="free")
    return rod, stiffness, ei, slender_body_drag(1e-3, length, rod.section.diameter)


def free_chain_mean_square(l_over_lp, dt_factor, steps, seed, realizations=16,
                           rotational_drag_factor=100.0, **step):
    """<R^2> of the free rod (N = 10, L = 2 um) through the compiled chain-proposal step at
    dt = dt_factor/lambda_1, rotational drag ``rotational_drag_factor`` zeta l0^2/12 (None:
    the section's own spin drag 4 pi eta r^2, :func:`polyfem.rod3d.brownian.rotational_drag`),
    ``realizations`` runs of ``steps`` steps from exact draws; ``step``: more BrownianRod3D
    arguments.
    Returns (mean, SE over realizations, exact discrete chain, continuum WLC, acceptance)."""
    length, n = 2.0, 10
    rod, stiffness, ei, zeta = flexible_free_rod(l_over_lp, n, length)
    l0 = length / n
    dt = dt_factor * zeta / (ei * (4.73 / length) ** 4)
    per, accepted = [], 0
    for ss in np.random.SeedSequence(seed).spawn(realizations):
        rng = np.random.default_rng(ss)
        x, q = sample_states(rod, KT, 1, rng)
        drag = (None if rotational_drag_factor is None
                else rotational_drag_factor * zeta * l0 ** 2 / 12)
        bd = BrownianRod3D(rod, KT, dt, seed=rng, rotational_drag_per_length=drag, **step)
        _, r2 = bd.run(RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0])), steps,
                       observe=lambda s: np.sum((s.positions[-1] - s.positions[0]) ** 2))
        per.append(r2.mean())
        accepted += bd.stats.accepted
    per = np.array(per)
    value, se = per.mean(), per.std(ddof=1) / math.sqrt(per.size)
    exact = chain.free_chain_mean_square_end_to_end(n, length, KT, stiffness)
    continuum = chain.wlc_mean_square_end_to_end_3d(length, ei / KT)
    return value, se, exact, continuum, accepted / (realizations * steps)
