"""Hinged ends (both end nodes held in y) in the flexible regime: the theta step with the
Fixman force (run.fixman_correction) against the exact hinged chain (the free chain
weighted by 1/R, polyfem.theory.hinged_chain_statistics, docs/THEORY.md section 10.6).

The plain theta step is off there (docs/model.md section 10.4: at L = 0.6 lp, N = 10,
tau_1/100 <R^2> +0.9 % at z = 8 and the midpoint <y^2> -13 %; at L = 2 lp <R^2> +5.6 %).
"""
import numpy as np
import pytest
from conftest import check_against, hinged_microtubule_section_filament

from polyfem import theory
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.statistics import mean

KT = 4.045e-3   # pN um
ZETA = 2e-3     # pN s/um^2
LENGTH = 10.0   # um


def _run(ratio, elements, per_tau, tau1_run, seed):
    fil = hinged_microtubule_section_filament(LENGTH, ratio, elements)
    tau1 = ZETA * LENGTH ** 4 / (fil.bending_stiffness * np.pi ** 4)  # hinged mode 1
    dt = tau1 / per_tau
    model = BrownianFilament(fil, Drag(ZETA, rotational="rayleigh"), KT,
                             ThetaMethod(fixman_correction=True))
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(seed).spawn(4)]
    model.advance(rs, 10 * per_tau, dt)  # the linearised start relaxes in ~tau_1
    every = per_tau // 20
    rec = model.advance(rs, int(tau1_run * per_tau), dt, record_every=every,
                        record_dofs=np.arange(fil.n_dofs))
    n = elements
    r2 = (rec[:, :, 3 * n] - rec[:, :, 0]) ** 2
    k2 = np.mean((np.diff(rec[:, :, 2::3], axis=2) / fil.element_lengths[0]) ** 2, axis=2)
    exact = theory.hinged_chain_statistics(LENGTH, n, fil.axial_stiffness, fil.shear_stiffness,
                                           fil.bending_stiffness, KT, samples=4_000_000, rng=1)
    return mean(list(r2)), mean(list(k2)), exact



@pytest.mark.slow
def test_fixman_hinged_mean_square_end_to_end_at_L_0_6_lp():
    """L = 0.6 lp, N = 10, dt = tau_1/100, 4 x 320 tau_1: <R^2> to 4 SE at SE <= 0.25 %
    (a 1 % error fails); <kappa^2> is held too, at the SE of this run (~0.6 %)."""
    r2, k2, exact = _run(0.6, 10, 100, 320, seed=21)
    check_against(r2, exact["mean_square"], 0.0025)
    check_against(k2, exact["mean_square_curvature"], 0.01)


@pytest.mark.long
def test_fixman_hinged_at_L_2_lp():
    """L = 2 lp, N = 10, dt = tau_1/1000 (a thermal kick of 0.20 element lengths, polyfem's
    own advice), 4 x 3600 tau_1 (~5.5 min): <R^2> and <kappa^2> to 4 SE at SE <= 0.25 %
    (measured 0.99841 +- 0.00223 and 1.00265 +- 0.00178; at 3000 tau_1 the <R^2> SE was
    0.247 %); the 1/R weight moves <R^2> by -5.1 % from the free chain. The step's
    first-order remainder in <kappa^2> at coarser steps (seed 22): +1.20 +- 0.19 % at
    tau_1/100 (kick 0.64; this test ran there until the hinged Newton update was fixed,
    when half of its steps took the safeguarded iteration), +0.43 +- 0.17 % at tau_1/300
    (+0.73 +- 0.17 % with the Fixman second solve warm-started), -0.11 +- 0.30 % at
    tau_1/1000 (4 x 1200 tau_1)."""
    r2, k2, exact = _run(2.0, 10, 1000, 3600, seed=22)
    check_against(r2, exact["mean_square"], 0.0025)
    check_against(k2, exact["mean_square_curvature"], 0.0025)
