"""Large rotations: a free filament several persistence lengths long samples the
exact 2-D worm-like chain (issue 3, item 5; THEORY.md section 7)."""

from conftest import KT
from simulation import microtubule, quiet, run

from polyfem import theory
from polyfem.dynamics.drag import Drag
from polyfem.material import make_material
from polyfem.statistics import mean

quiet()


def test_free_filament_of_four_persistence_lengths_samples_the_discrete_wlc():
    """L = 4 lp (lp = 2.5 um), N = 10: <R^2> matches the exact discrete-chain value
    l0^2 [N + 2 sum (N - d) exp(-(d - 1/2) l0/(2 lp))] within 4 SE; the continuum
    4 lp L [1 - (2 lp/L)(1 - exp(-L/(2 lp)))] lies 10 % away (> 4 SE: the test
    resolves the discretisation)."""
    length, elements, lp = 10.0, 10, 2.5
    section_i = 1.66897e-8  # microtubule tube, um^4
    young = lp * KT / section_i
    fil = microtubule(length, elements, boundary="free",
                      material=make_material("isotropic", E=young, nu=0.3))
    zeta = 2e-3
    tau1 = zeta * length ** 4 / (fil.bending_stiffness * 4.730041 ** 4)
    dt = tau1 / 400
    model, rec = run(fil, dt, 160_000, realizations=4, seed=21, record_every=40,
                     drag=Drag(zeta), equilibrate=2000, initial="straight")
    dx = rec[:, :, 3 * elements] - rec[:, :, 0]
    dy = rec[:, :, 3 * elements + 1] - rec[:, :, 1]
    est = mean(list(dx ** 2 + dy ** 2))
    discrete = theory.discrete_mean_square_end_to_end(length, elements, lp)
    continuum = theory.mean_square_end_to_end(length, lp)
    assert est.agrees_with(discrete, n_se=4), (est, discrete)
    assert abs(continuum - discrete) > 4 * est.standard_error
