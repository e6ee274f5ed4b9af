"""The shear channel's discrete-FDT correction (run.equilibrium_correction = 'bending+shear',
docs/model.md section 5, docs/chi3_curvature_bias.md): with it the theta = 1 step gives the
exact chain's equilibrium at a coarse step for the paper's shear-soft microtubule, where the
default bending-only correction is -9.5 % (chi = 6, tau_c/10)."""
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


def _tip_y2(channels, realization_taus, seed=3):
    fil = Filament(10.0, 20, make_material("transversely-isotropic", E1=1.3e9, chi=6),
                   boundary="grafted")
    zeta = slender_body_drag(1e-3, 10.0, fil.section.diameter)
    tau = theory.longest_relaxation_time("grafted", 10.0, fil.bending_stiffness, zeta,
                                         shear_stiffness=fil.shear_stiffness)
    model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), KT,
                             ThetaMethod(equilibrium_correction=channels))
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(seed).spawn(4)]
    rec = model.advance(rs, 10 * realization_taus, tau / 10, record_every=1,
                        record_dofs=[3 * 20 + 1])
    exact = theory.reissner_chain_tip_moments(10.0, 20, fil.bending_stiffness, KT,
                                              shear_stiffness=fil.shear_stiffness).mean_square_y
    return mean(list(rec[:, :, 0] ** 2)), exact


@pytest.mark.slow
def test_bending_and_shear_correction_is_exact_at_chi_6_and_a_coarse_step():
    """chi = 6, L = 10 um, N = 20, Rayleigh rotations, dt = tau_c/10, 4 x 72000 tau_c (~35 s): tip
    <y^2> within 4 SE of the exact Reissner chain at SE <= 0.25 %."""
    est, exact = _tip_y2(("shear", "bending"), 72000)
    assert est.standard_error <= 0.0025 * exact, est
    assert abs(est.value - exact) <= 4 * est.standard_error, (est, exact)


def test_bending_only_correction_is_biased_there():
    """The same step with the default correction: tip <y^2> far below the exact chain
    (measured -9.5 %), the bias `polyfem check` names for shear-soft elements."""
    est, exact = _tip_y2(("bending",), 4000)
    assert est.value / exact - 1 < -0.05 and abs(est.value - exact) > 4 * est.standard_error


def test_shear_correction_on_shear_stiff_elements_stops_with_the_reason_named():
    """Isotropic (12 EI/(k_sGA l0^2) = 0.011) at tau_c/10: the shear channel's correction
    noise destabilises the nonlinear beam; the energy guard stops the run and names the key
    and the setting that works ('bending'), not theta."""
    from polyfem.errors import ConvergenceError

    fil = Filament(10.0, 20, make_material("isotropic", E=1.3e9), boundary="grafted")
    zeta = slender_body_drag(1e-3, 10.0, fil.section.diameter)
    tau = theory.longest_relaxation_time("grafted", 10.0, fil.bending_stiffness, zeta)
    model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), KT,
                             ThetaMethod(equilibrium_correction=("shear", "bending")))
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(41).spawn(4)]
    with pytest.raises(ConvergenceError, match="equilibrium_correction = 'shear\\+bending'.*'bending'"):
        model.advance(rs, 40_000, tau / 10)
