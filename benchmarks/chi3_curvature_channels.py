"""<kappa^2> of the theta step at chi = 3, L/lp = 1e-3, tau/1000: three equilibrium_correction settings."""
import logging
import time

import numpy as np

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.material import make_material
from polyfem.section import HollowCircle
from polyfem.statistics import mean

logging.getLogger("polyfem").setLevel(logging.ERROR)
KT, ZETA, L, N = 4.045e-3, 2e-3, 10.0, 10
sec = HollowCircle()
mat = make_material("transversely-isotropic", E1=1e4 * KT / sec.second_moment, chi=3)
fil = Filament(L, N, mat, section=sec, boundary="free")
tau = theory.longest_relaxation_time("free", L, fil.bending_stiffness, ZETA,
                                     shear_stiffness=fil.shear_stiffness)
exact = theory.chain_mean_square_curvature(fil.element_lengths[0], fil.bending_stiffness, KT)
for ec in ((), ("bending",), ("shear", "bending")):
    per_tau = 1000
    model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT,
                             ThetaMethod(equilibrium_correction=ec))
    rs = [model.new_realization(s, initial="equilibrium") for s in np.random.SeedSequence(5).spawn(4)]
    every = per_tau // 50
    t0, recs = time.perf_counter(), []
    while time.perf_counter() - t0 < 10.0:
        recs.append(model.advance(rs, 200 * every, tau / per_tau, record_every=every,
                                  record_dofs=np.arange(2, 3 * N + 3, 3)))
    psi = np.concatenate(recs, axis=1)
    e = mean(list(((np.diff(psi, axis=2) / fil.element_lengths[0]) ** 2).mean(axis=2)))
    print(f"equilibrium_correction={ec!r:<22} tau/{per_tau}: <kappa^2>/exact - 1 = "
          f"{100 * (e.value / exact - 1):+6.2f} +- {100 * e.standard_error / exact:.2f} %", flush=True)
