"""<kappa^2> of the theta step moves away from the exact chain as dt -> 0 (chi = 3, stiff rod)."""
import logging
import time

import numpy as np

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import MetropolisAdjusted, ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.material import make_material
from polyfem.section import HollowCircle
from polyfem.statistics import mean

logging.getLogger("polyfem").setLevel(logging.ERROR)
KT, ZETA, L, N = 4.045e-3, 2e-3, 10.0, 10
sec = HollowCircle()
for chi, integ, per_tau in ((3, ThetaMethod(), 10), (3, ThetaMethod(), 1000), (3, ThetaMethod(), 10000),
                            (3, MetropolisAdjusted(), 1000), (0, ThetaMethod(), 10000)):
    mat = make_material("transversely-isotropic", E1=1e4 * KT / sec.second_moment, chi=chi)  # L/lp = 1e-3
    fil = Filament(L, N, mat, section=sec, boundary="free")
    tau = theory.longest_relaxation_time("free", L, fil.bending_stiffness, ZETA,
                                         shear_stiffness=fil.shear_stiffness)
    dt = tau / per_tau
    model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT, integ)
    rs = [model.new_realization(s, initial="equilibrium") for s in np.random.SeedSequence(5).spawn(4)]
    every = max(1, per_tau // 50)
    t0, recs = time.perf_counter(), []
    while time.perf_counter() - t0 < 10.0:
        recs.append(model.advance(rs, 200 * every, dt, record_every=every,
                                  record_dofs=np.arange(2, 3 * N + 3, 3)))
    psi = np.concatenate(recs, axis=1)
    k2 = ((np.diff(psi, axis=2) / fil.element_lengths[0]) ** 2).mean(axis=2)
    e = mean(list(k2))
    exact = theory.chain_mean_square_curvature(fil.element_lengths[0], fil.bending_stiffness, KT)
    print(f"chi {chi} {type(integ).__name__:>18} dt = tau/{per_tau:<5} <kappa^2>/exact - 1 = "
          f"{100 * (e.value / exact - 1):+6.2f} +- {100 * e.standard_error / exact:.2f} %  "
          f"({psi.shape[1] * every / per_tau:.0f} tau per realization)", flush=True)
