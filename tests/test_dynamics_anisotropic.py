"""Anisotropic friction (Cyron & Wall 2010; off by default): zeta_par along the
chord, zeta_perp across it."""
import numpy as np
from conftest import KT
from simulation import grafted_relaxation_time, microtubule, quiet, run

from polyfem import theory
from polyfem.dynamics.drag import default_drag, slender_body_drag
from polyfem.statistics import mean_square

quiet()


def test_free_rod_diffuses_twice_as_fast_along_its_axis_as_across():
    """A stiff free rod (L = 2 um): centre-of-mass diffusion D_par = kBT/(zeta_par L)
    along x (its axis) and D_perp = kBT/(zeta_perp L) across, zeta_par = zeta_perp/2,
    over times short against rotational diffusion; the isotropic default gives
    the same D in both directions (negative control)."""
    fil = microtubule(2.0, 8, boundary="free")
    zeta = slender_body_drag(1e-3, 2.0, fil.section.diameter)
    dt, steps = 1e-4, 400  # rotational diffusion angle ~ sqrt(2 Dr t) ~ 0.01 rad
    out = {}
    for aniso in (True, False):
        drag = default_drag(fil, KT, dt, coefficient=zeta, anisotropic=aniso)
        model, rec = run(fil, dt, steps, realizations=256, seed=5, record_every=steps, drag=drag,
                         initial="straight")
        x = rec[:, -1, 0::3].mean(axis=1) - fil.reference_state()[0::3].mean()
        y = rec[:, -1, 1::3].mean(axis=1)
        t = dt * steps
        out[aniso] = (mean_square(x, method="iid"), mean_square(y, method="iid"), t)
    (mx, my, t) = out[True]
    d_perp = KT / (zeta * 2.0)
    assert mx.agrees_with(2 * (2 * d_perp) * t, n_se=4), mx
    assert my.agrees_with(2 * d_perp * t, n_se=4), my
    (ix, iy, _) = out[False]
    assert ix.agrees_with(2 * d_perp * t, n_se=4) and iy.agrees_with(2 * d_perp * t, n_se=4)
    assert abs(mx.value - ix.value) > 4 * np.hypot(mx.standard_error, ix.standard_error)


def test_anisotropic_friction_leaves_the_grafted_equilibrium_unchanged():
    """<y_tip^2> with anisotropic friction still equals the Timoshenko
    equipartition value within 4 SE (friction changes rates, not the Boltzmann
    weight; the Ito drift term is omitted and this bounds its effect)."""
    fil = microtubule(10.0, 20)
    zeta = slender_body_drag(1e-3, 10.0, fil.section.diameter)
    dt = grafted_relaxation_time(fil, zeta) / 200
    drag = default_drag(fil, KT, dt, coefficient=zeta, anisotropic=True)
    model, rec = run(fil, dt, 60_000, realizations=4, seed=9, record_every=20, drag=drag,
                     equilibrate=400, record_dofs=[3 * fil.elements + 1])
    est = mean_square(list(rec[:, :, 0]))
    expected = theory.timoshenko_tip_variance(10.0, fil.bending_stiffness, fil.shear_stiffness, KT,
                                              elements=fil.elements)
    assert est.agrees_with(expected, n_se=4), (est, expected)
    assert 4 * est.standard_error < 0.25 * expected


def test_director_based_mobility_is_divergence_free():
    """(div M)_a = sum_b dM_ab/dq_b = 0 for the lumped anisotropic friction about the nodal
    directors (finite differences at a deflected state): no kBT div M drift exists."""
    from polyfem.beam import band_to_dense
    from polyfem.dynamics.model import BrownianFilament
    from polyfem.kernels.drag import _anisotropic_drag

    fil = microtubule(4.0, 6, boundary="free")
    drag = default_drag(fil, KT, 1e-4, anisotropic=True)
    model = BrownianFilament(fil, drag, KT)
    q = model.new_realization(3, initial="equilibrium").q
    q[2::3] += np.linspace(0.0, 1.5, fil.n_nodes)  # large rotations
    n = fil.n_dofs

    def mobility(state):
        c = np.empty_like(model.drag_band)
        _anisotropic_drag(state, fil.element_lengths, model.anisotropy, model.drag_band, c,
                          np.zeros((fil.n_nodes, 3)))
        return np.linalg.inv(band_to_dense(c))

    div = np.zeros(n)
    eps = 1e-6
    for b in range(n):
        dq = np.zeros(n)
        dq[b] = eps
        div += (mobility(q + dq)[:, b] - mobility(q - dq)[:, b]) / (2 * eps)
    scale = np.abs(mobility(q)).max()
    assert np.abs(div).max() < 1e-6 * scale, np.abs(div).max() / scale


def test_flexible_equilibrium_with_anisotropic_friction_is_the_exact_chain():
    """L = 2 lp free filament, anisotropic friction, Metropolis-adjusted step at
    dt = tau_1/20: <R^2> within 4 SE of the exact chain (SE <= 0.5 %)."""
    from polyfem.dynamics.integrator import MetropolisAdjusted
    from polyfem.dynamics.model import BrownianFilament
    from polyfem.material import make_material
    from polyfem.statistics import mean

    lp = 5.0
    fil = microtubule(10.0, 10, boundary="free",
                      material=make_material("isotropic", E=lp * KT / 1.66897e-8, nu=0.3))
    zeta = 2e-3
    tau1 = zeta * 10.0 ** 4 / (fil.bending_stiffness * 4.730041 ** 4)
    drag = default_drag(fil, KT, tau1 / 20, coefficient=zeta, rotational="rayleigh",
                        anisotropic=True)
    model = BrownianFilament(fil, drag, KT, MetropolisAdjusted())
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(8).spawn(4)]
    rec = model.advance(rs, 120_000, tau1 / 20, record_every=10,
                        record_dofs=np.array([0, 1, 3 * 10, 3 * 10 + 1]))
    r2 = mean(list((rec[:, :, 2] - rec[:, :, 0]) ** 2 + (rec[:, :, 3] - rec[:, :, 1]) ** 2))
    exact = theory.chain_mean_square_end_to_end(10.0, 10, fil.axial_stiffness,
                                                fil.shear_stiffness, fil.bending_stiffness, KT)
    assert r2.standard_error / exact < 0.005, r2
    assert r2.agrees_with(exact, n_se=4), (r2, exact)
