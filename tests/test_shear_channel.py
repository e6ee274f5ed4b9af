"""The discrete-FDT correction of the stiff strain channels (run.equilibrium_correction,
docs/model.md section 5): with the default ('all': axial, shear and bending, the axial and
shear ones held in the step as stress offsets) the theta = 1 step gives the exact chain's
equilibrium at a coarse step for the paper's shear-soft microtubule, where the bending-only
correction (the default before 2026-12-22) is -9.5 % (chi = 6, tau_c/10); it stays stable on
shear-stiff elements, where the dead-impulse form of the same correction was not; and it
samples the whole axial stretch at a step 1e5 times its relaxation time."""
import numpy as np
import pytest

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag, slender_body_drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.material import make_material
from polyfem.statistics import mean
from polyfem.units import KBT_PAPER as KT


def _grafted(material, channels, realization_taus, seed=3):
    fil = Filament(10.0, 20, material, boundary="grafted")
    zeta = slender_body_drag(1e-3, 10.0, fil.section.diameter)
    tau = theory.longest_relaxation_time("grafted", 10.0, fil.bending_stiffness, zeta,
                                         shear_stiffness=fil.shear_stiffness)
    integrator = ThetaMethod() if channels is None else ThetaMethod(equilibrium_correction=channels)
    model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), KT, integrator)
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(seed).spawn(4)]
    rec = model.advance(rs, 10 * realization_taus, tau / 10, record_every=1,
                        record_dofs=[3 * 20 + 1])
    exact = theory.reissner_chain_tip_moments(10.0, 20, fil.bending_stiffness, KT,
                                              shear_stiffness=fil.shear_stiffness).mean_square_y
    return mean(list(rec[:, :, 0] ** 2)), exact


def _chi6():
    return make_material("transversely-isotropic", E1=1.3e9, chi=6)


@pytest.mark.slow
def test_default_correction_is_exact_at_chi_6_and_a_coarse_step():
    """chi = 6, L = 10 um, N = 20, Rayleigh rotations, dt = tau_c/10, 4 x 72000 tau_c (~40 s):
    tip <y^2> within 4 SE of the exact Reissner chain at SE <= 0.25 % (measured
    +0.25 +- 0.24 %)."""
    assert ThetaMethod().equilibrium_correction == ("axial", "shear", "bending")
    est, exact = _grafted(_chi6(), None, 72000)
    assert est.standard_error <= 0.0025 * exact, est
    assert abs(est.value - exact) <= 4 * est.standard_error, (est, exact)


def test_bending_only_correction_is_biased_there():
    """The same step with the bending-only correction: tip <y^2> far below the exact chain
    (measured -9.5 %), the bias `polyfem check` names for shear-soft elements."""
    est, exact = _grafted(_chi6(), ("bending",), 4000)
    assert est.value / exact - 1 < -0.05 and abs(est.value - exact) > 4 * est.standard_error


def test_default_correction_is_stable_on_shear_stiff_elements_at_a_coarse_step():
    """Isotropic (12 EI/(k_sGA l0^2) = 0.011) at tau_c/10, 4 x 4000 tau_c: the dead-impulse
    form of the shear and axial correction made the energy guard stop this run (24 x
    equipartition after ~1000 tau_c); the offsets run it through, with the tip <y^2> within
    4 SE of the exact chain (here at ~1 % SE: a stability test; the 0.25 % one is
    test_default_correction_is_exact_on_shear_stiff_elements, marked long)."""
    est, exact = _grafted(make_material("isotropic", E=1.3e9), None, 4000, seed=41)
    assert abs(est.value - exact) <= 4 * est.standard_error, (est, exact)


@pytest.mark.long
def test_default_correction_is_exact_on_shear_stiff_elements():
    """The isotropic microtubule at tau_c/10, 4 x 110000 tau_c (~2 min): tip <y^2> within 4 SE
    of the exact chain at SE <= 0.25 % (measured at 72000 tau_c: +0.01 +- 0.29 %)."""
    est, exact = _grafted(make_material("isotropic", E=1.3e9), None, 110000)
    assert est.standard_error <= 0.0025 * exact, est
    assert abs(est.value - exact) <= 4 * est.standard_error, (est, exact)


@pytest.mark.parametrize("channels, sampled", [(None, True), (("bending",), False)])
def test_axial_stretch_is_sampled_whole_at_a_step_far_above_its_relaxation_time(channels, sampled):
    """Free microtubule, L = 10 um, N = 20, dt = tau_c/300 (~1e5 axial relaxation times):
    with the default the element strains have Var eps = kT/(EA l0), the exact chain's
    (docs/THEORY.md section 7), within 4 SE at SE <= 0.25 % (4 x 8000 steps, 640000
    strains); with the bending-only correction backward Euler keeps 2/(2 + lambda dt) of it
    (the linear response: ~1e-3)."""
    fil = Filament(10.0, 20, make_material("isotropic", E=1.3e9), boundary="free")
    zeta = slender_body_drag(1e-3, 10.0, fil.section.diameter)
    tau = theory.longest_relaxation_time("free", 10.0, fil.bending_stiffness, zeta)
    integrator = ThetaMethod() if channels is None else ThetaMethod(equilibrium_correction=channels)
    model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), KT, integrator)
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(17).spawn(4)]
    steps = 8000
    rec = model.advance(rs, steps, tau / 300, record_every=1,
                        record_dofs=list(range(fil.n_dofs)))
    eps = np.array([[fil.strains(q)[:, 0] for q in r] for r in rec])  # (4, steps, 20)
    var = theory.chain_strain_variances(0.5, fil.axial_stiffness, None, 1.0, KT)[0]
    per_record = (eps ** 2).mean(axis=2) / var
    est = mean(list(per_record))
    if sampled:
        assert est.standard_error <= 0.0025, est
        assert abs(est.value - 1.0) <= 4 * est.standard_error, est
    else:
        assert est.value < 0.01, est
