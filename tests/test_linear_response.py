"""The exact linear response of the discretised model (polyfem.linear_response) against
closed forms: the stationary share of the axial stretch in the end-to-end MSD.

The linear part u_x(L) - u_x(0) of R is the axial stretch, variance kT L/EA (THEORY.md
section 2.2). Its modes relax in ~1e-8 s, far below any step, so the theta step samples
the fraction 2/(2 + lambda h) of it (the uncorrected AR(1) variance, theta = 1) unless
the axial channel carries the discrete-FDT correction, which makes it exact at any dt."""
import numpy as np
import pytest
from conftest import KT, microtubule_material

from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.linear_response import discrete_linear_end_to_end_msd


def _model(channels):
    fil = Filament(10.0, 20, microtubule_material(None), boundary="free")
    return BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT,
                            ThetaMethod(equilibrium_correction=channels))


@pytest.mark.parametrize("dt", [1e-7, 1e-5, 1e-3])
def test_the_stretch_plateau_is_exact_at_any_dt_with_the_axial_correction(dt):
    model = _model(("axial", "shear", "bending"))
    fil = model.filament
    plateau = discrete_linear_end_to_end_msd(model, [10 ** 9], dt)[0]
    assert plateau == pytest.approx(2 * KT * fil.length / fil.axial_stiffness, rel=1e-6)


def test_without_the_axial_correction_the_step_samples_a_dt_dependent_share_of_it():
    """With the default (bending) correction the stretch is cooled: at dt = 1e-3 s
    (lambda h ~ 1e5) almost nothing is left, at 1e-9 s (lambda h << 1) all of it."""
    model = _model(("bending",))
    fil = model.filament
    full = 2 * KT * fil.length / fil.axial_stiffness
    coarse = discrete_linear_end_to_end_msd(model, [10 ** 9], 1e-3)[0]
    fine = discrete_linear_end_to_end_msd(model, [10 ** 12], 1e-11)[0]
    assert coarse < 1e-3 * full
    assert fine == pytest.approx(full, rel=1e-2)


def test_msd_with_rejections_is_the_binomial_time_change():
    """A chain that rejects at random runs on K ~ Binomial(k, a) accepted steps: an MSD
    linear in the steps becomes a k c, a saturated one (1 - rho^K) becomes
    1 - (1 - a + a rho)^k (the generating function), and a = 1 changes nothing."""
    from polyfem.linear_response import msd_with_rejections

    k = np.arange(0, 41)
    lags = np.array([1, 3, 40])
    assert np.allclose(msd_with_rejections(2.5 * k, 0.9, lags), 0.9 * 2.5 * lags, rtol=1e-12)
    rho = 0.8
    got = msd_with_rejections(1.0 - rho ** k, 0.7, lags)
    assert np.allclose(got, 1.0 - (1.0 - 0.7 + 0.7 * rho) ** lags, rtol=1e-12)
    assert np.array_equal(msd_with_rejections(1.0 - rho ** k, 1.0, lags), 1.0 - rho ** lags)
