"""The Fixman pseudo-potential of the frozen axial and shear strains
(polyfem/kernels/fixman.py, docs/THEORY.md section 10): the O(N) kernel against the dense
numpy twin, its force against finite differences, and the identity that makes
(kBT/2) ln det Z the right potential for the Reissner chain,
det(J^T C J) = const det C det(B C^-1 B^T), on strongly bent shapes."""
import math

import numpy as np
import pytest

from polyfem.kernels import fixman as fx
from polyfem.kernels import fixman_reference as fr

KT = 4.045e-3


def _chain(r0, psi, a, b, l0):
    pb = 0.5 * (psi[1:] + psi[:-1])
    q = np.zeros(3 * psi.size)
    q[2::3] = psi
    q[0::3] = r0[0] + np.concatenate([[0.0], np.cumsum(l0 * (a * np.cos(pb) - b * np.sin(pb)))])
    q[1::3] = r0[1] + np.concatenate([[0.0], np.cumsum(l0 * (a * np.sin(pb) + b * np.cos(pb)))])
    return q


def _bent(gen, n, spread=0.6):
    l0 = 0.4 * (1 + 0.2 * gen.random(n))
    psi = np.cumsum(gen.standard_normal(n + 1) * spread)
    a = 1 + 0.02 * gen.standard_normal(n)
    b = 0.03 * gen.standard_normal(n)
    return l0, psi, a, b, _chain(gen.standard_normal(2), psi, a, b, l0)


@pytest.mark.parametrize("n", [1, 2, 7, 30])
def test_kernel_matches_the_dense_twin_and_finite_differences(n):
    gen = np.random.default_rng(n)
    l0, psi, a, b, q = _bent(gen, n)
    cinv = 1.0 / (0.5 + gen.random(q.size))
    cinv[2::3] *= 300.0  # a small rotational drag, as the Rayleigh one
    free = np.ones(q.size, bool)
    free[:3] = False
    out = np.zeros(q.size)
    logdet = fx.fixman_force(q, l0, cinv, KT, free, out, *fx.fixman_work(n))
    assert logdet == pytest.approx(fr.log_det_metric(q, l0, cinv), rel=1e-12, abs=1e-10)
    ref = fr.fixman_force(q, l0, cinv, KT, free)
    np.testing.assert_allclose(out, ref, rtol=0, atol=1e-7 * np.abs(ref).max())
    assert np.all(out[:3] == 0.0)


def test_rigid_constraint_weight_is_det_z_for_bent_chains():
    """ln det(J^T C J) - ln det Z is the same for every shape (J = dx/d(r0, psi) at fixed
    strains), so sqrt(det Z) is the whole rigid-constraint weight (constant C)."""
    gen = np.random.default_rng(5)
    n = 8
    c = 0.5 + gen.random(3 * (n + 1))
    diffs = []
    l0 = None
    for _ in range(4):
        lk, psi, a, b, q = _bent(gen, n)
        l0 = lk if l0 is None else l0  # one set of element lengths for all shapes
        q = _chain(q[:2], psi, a, b, l0)
        s0 = np.concatenate([q[:2], psi])
        jac = np.zeros((q.size, s0.size))
        h = 1e-6
        for k in range(s0.size):
            up, dn = s0.copy(), s0.copy()
            up[k] += h
            dn[k] -= h
            jac[:, k] = (_chain(up[:2], up[2:], a, b, l0) - _chain(dn[:2], dn[2:], a, b, l0)) / (2 * h)
        g = jac.T @ (c[:, None] * jac)
        diffs.append(np.linalg.slogdet(g)[1] - fr.log_det_metric(q, l0, 1.0 / c))
    assert np.ptp(diffs) < 1e-6


# -- the theta step with the Fixman force ------------------------------------------------
def _free_chain(elements=5, length_over_lp=2.0):
    from conftest import microtubule_material

    from polyfem.beam import Filament
    fil = Filament(10.0, elements, microtubule_material(None), boundary="free")
    fil.params[:, 2] = KT * fil.length / length_over_lp  # EI = kT lp
    return fil


def test_theta_step_adds_the_trapezoidal_kernel_force_to_the_dead_loads():
    """One step with fixman_correction is the plain step whose dead loads are
    F + (F_F(q0) + F_F(q1))/2, q1 the end of the plain step with loads F + F_F(q0): to the
    Newton tolerance (1e-6 um, 1e-6 rad), since the second solve starts from q1 and the
    plain one from q0 (measured: 9e-11); the start-of-step force alone ends > 100
    tolerances away (measured: 7.6e-3)."""
    from polyfem.dynamics.drag import Drag
    from polyfem.dynamics.integrator import ThetaMethod
    from polyfem.dynamics.model import BrownianFilament

    fil = _free_chain()
    drag = Drag(2e-3, rotational="rayleigh")
    dt = 0.05
    with_f = BrownianFilament(fil, drag, KT, ThetaMethod(fixman_correction=True))

    def force(q):
        out = np.zeros(fil.n_dofs)
        fx.fixman_force(q, fil.element_lengths, with_f.fixman_cinv, KT, with_f.free, out,
                        *fx.fixman_work(fil.elements))
        return out

    def plain_step(loads):
        model = BrownianFilament(fil, drag, KT, ThetaMethod(), loads=loads)
        r = model.new_realization(4, initial="equilibrium")
        model.advance([r], 1, dt)
        return r.q

    r1 = with_f.new_realization(4, initial="equilibrium")
    q0 = r1.q.copy()
    f0 = force(q0)
    assert np.abs(f0).max() > 0
    q1 = plain_step(f0)
    expected = plain_step(0.5 * (f0 + force(q1)))
    with_f.advance([r1], 1, dt)
    assert np.abs(r1.q - expected).max() <= 1e-6, np.abs(r1.q - expected).max()
    assert np.abs(q1 - expected).max() > 100e-6, np.abs(q1 - expected).max()
    assert with_f.integrator.describe()["fixman_correction"] is True


@pytest.mark.parametrize("drag_kw,needs", [({"kind": "consistent"}, "lumped"),
                                           ({"rotational": "none"}, "rotational drag"),
                                           ({"shear_damping_time": 1e-3}, "shear-rate")])
def test_fixman_correction_is_refused_where_the_drag_is_not_diagonal_or_frees_the_shear(
        drag_kw, needs):
    from polyfem.dynamics.drag import Drag
    from polyfem.dynamics.integrator import ThetaMethod
    from polyfem.dynamics.model import BrownianFilament
    from polyfem.errors import ParameterError

    with pytest.raises(ParameterError, match=needs):
        BrownianFilament(_free_chain(), Drag(2e-3, **drag_kw), KT,
                         ThetaMethod(fixman_correction=True))


@pytest.mark.slow
def test_theta_step_with_fixman_force_samples_the_flexible_chain():
    """Free chain, L = 2 lp, N = 5, theta = 1, Rayleigh rotations, dt = tau_1/300: <R^2>
    within 4 SE of the exact discrete chain at SE <= 0.25 %, and <kappa^2> within 4 SE at
    the SE this run has (0.40 %: it sees a 1.6 % error, not 1 %; measured 0.99997 of exact).
    Without the force the same step samples the rigid-constraint measure, <R^2> 1.5-2 % low
    and <kappa^2> +4 % (docs/THEORY.md 10)."""
    from polyfem.dynamics.drag import Drag
    from polyfem.dynamics.integrator import ThetaMethod
    from polyfem.dynamics.model import BrownianFilament
    from polyfem.statistics import mean
    from polyfem.theory.chain import chain_mean_square_end_to_end

    fil = _free_chain()
    tau1 = 2e-3 * fil.length ** 4 / (fil.bending_stiffness * 4.730041 ** 4)
    model = BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT,
                             ThetaMethod(fixman_correction=True))
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(21).spawn(4)]
    n = fil.elements
    rec = model.advance(rs, STEPS_FIXMAN, tau1 / 300, record_every=6,
                        record_dofs=np.arange(fil.n_dofs))
    r2 = (rec[:, :, 3 * n] - rec[:, :, 0]) ** 2 + (rec[:, :, 3 * n + 1] - rec[:, :, 1]) ** 2
    est = mean(list(r2))
    exact = chain_mean_square_end_to_end(fil.length, n, fil.axial_stiffness,
                                         fil.shear_stiffness, fil.bending_stiffness, KT)
    assert est.standard_error <= 0.0025 * exact, est
    assert abs(est.value - exact) <= 4 * est.standard_error, (est, exact)
    k2 = mean(list(np.mean((np.diff(rec[:, :, 2::3], axis=2) / fil.element_lengths[0]) ** 2,
                           axis=2)))
    exact_k2 = KT / (fil.bending_stiffness * fil.element_lengths[0])
    assert k2.standard_error <= 0.0045 * exact_k2, k2
    assert abs(k2.value - exact_k2) <= 4 * k2.standard_error, (k2, exact_k2)


STEPS_FIXMAN = 1080000


def test_fixman_correction_is_refused_for_shear_soft_filaments():
    """chi = 6: the thermal shear angle is 0.18 rad, the shear is not frozen, and the
    rigid-constraint factor would move <y_tip^2> by +2 % (reweighted exact draws)."""
    from conftest import microtubule_material

    from polyfem.beam import Filament
    from polyfem.dynamics.drag import Drag
    from polyfem.dynamics.integrator import ThetaMethod
    from polyfem.dynamics.model import BrownianFilament
    from polyfem.errors import ParameterError

    fil = Filament(10.0, 20, microtubule_material(6), boundary="grafted")
    with pytest.raises(ParameterError, match="metropolis"):
        BrownianFilament(fil, Drag(2e-3), KT, ThetaMethod(fixman_correction=True))


def test_scene_key_reaches_the_step_and_bad_drags_are_refused_at_parse():
    """run.fixman_correction = true: 'auto' rotations become 'rayleigh' and the model runs
    the corrected step; a consistent drag or thermalized rotations are refused in one line
    naming the key, before any work."""
    from polyfem.errors import ParameterError
    from polyfem.scene import build_simulation, parse_scene

    base = ("[filament]\nlength = 10.0\nelements = 10\n[material]\nmodel = 'isotropic'\n"
            "persistence_length = 5.0\nnu = 0.3\n[boundary]\nkind = 'free'\n"
            "[run]\nfixman_correction = true\n{extra}\n[observe]\nend_to_end = {{}}\n")
    sim = build_simulation(parse_scene(base.format(extra="")).points[0])
    assert sim.model.fixman and sim.model.drag.rotational == "rayleigh"
    assert sim.model.integrator.describe()["fixman_correction"] is True
    for fluid in ("drag_matrix = 'consistent'", "rotational_drag = 'thermalized'"):
        with pytest.raises(ParameterError, match="run.fixman_correction"):
            parse_scene(base.format(extra="") + f"[fluid]\n{fluid}\n")
    with pytest.raises(ParameterError, match="run.fixman_correction"):
        parse_scene(base.format(extra="integrator = 'metropolis'"))


def _end_to_end_msd(per_tau, duration, lag, seed=31, ratio=0.6):
    """MSD of the end-to-end vector (um^2) at ``lag`` tau_1 and its SE (16 blocks per
    realization): free, L = ``ratio`` lp, N = 10, theta + Fixman force, Rayleigh rotations."""
    from polyfem.beam import Filament
    from polyfem.dynamics.drag import Drag
    from polyfem.dynamics.integrator import ThetaMethod
    from polyfem.dynamics.model import BrownianFilament
    from polyfem.material import make_material
    from polyfem.section import HollowCircle

    section = HollowCircle()
    mat = make_material("isotropic", E=(10.0 / ratio) * KT / section.second_moment, nu=0.3)
    fil = Filament(10.0, 10, mat, section=section, boundary="free")
    tau1 = 2e-3 * fil.length ** 4 / (fil.bending_stiffness * 4.730041 ** 4)
    model = BrownianFilament(fil, Drag(2e-3, rotational="rayleigh"), KT,
                             ThetaMethod(fixman_correction=True))
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(seed).spawn(4)]
    every = per_tau // 50
    steps = int(duration * per_tau) // every * every
    n = fil.elements
    rec = model.advance(rs, steps, tau1 / per_tau, record_every=every,
                        record_dofs=[0, 1, 3 * n, 3 * n + 1])
    ex, ey = rec[:, :, 2] - rec[:, :, 0], rec[:, :, 3] - rec[:, :, 1]
    k = int(round(lag * 50))
    d = (ex[:, k:] - ex[:, :-k]) ** 2 + (ey[:, k:] - ey[:, :-k]) ** 2
    m = d.shape[1] // 16 * 16
    blocks = d[:, :m].reshape(4, 16, -1).mean(axis=2).ravel()
    return blocks.mean(), blocks.std(ddof=1) / np.sqrt(blocks.size)


@pytest.mark.slow
def test_flexible_msd_does_not_move_when_dt_is_halved():
    """Actin-like free filament, L = 0.6 lp, N = 10, physical friction, no rejections: the
    end-to-end MSD at 0.02 tau_1 at dt = tau_1/100 and tau_1/200 agree within 4 SE of
    their difference, SE 0.23 % (measured: -0.6 %, z = -2.6; the step's error is first
    order in dt, docs/benchmarks.md)."""
    coarse, se_c = _end_to_end_msd(100, 3000, 0.02)
    fine, se_f = _end_to_end_msd(200, 3000, 0.02)
    se = math.hypot(se_c, se_f)
    assert se <= 0.0025 * fine, (se, fine)
    assert abs(coarse - fine) <= 4 * se, (coarse, fine, se)


@pytest.mark.long
def test_flexible_msd_at_L_4_lp_does_not_move_when_dt_is_halved_below_the_kick_rule():
    """L = 4 lp, N = 10: at tau_1/100 the thermal displacement is 0.64 element lengths per
    step (polyfem warns above 0.2) and the MSD is 3-5 % above its dt -> 0 limit
    (docs/benchmarks.md); at tau_1/800 (kick 0.23) and /1600 the MSD at 0.02 tau_1 agrees
    within 4 SE of the difference at SE <= 0.25 % (4 x 2400 tau_1 each, ~10 min)."""
    coarse, se_c = _end_to_end_msd(800, 2400, 0.02, ratio=4.0)
    fine, se_f = _end_to_end_msd(1600, 2400, 0.02, ratio=4.0)
    se = math.hypot(se_c, se_f)
    assert se <= 0.0025 * fine, (coarse, fine, se)
    assert abs(coarse - fine) <= 4 * se, (coarse, fine, se)


@pytest.mark.parametrize("extra, ratio, on", [
    ("", 4.0, True),                                    # free actin, L = 4 lp: on
    ("", 0.6, True),
    ("", 0.01, False),                                  # stiff: the bias is < 0.1 %
    ("[run]\nfixman_correction = false\n", 4.0, False),  # as given
    ("[run]\nintegrator = 'metropolis'\n", 4.0, False),  # exact without it
    ("[fluid]\ndrag_matrix = 'consistent'\n", 4.0, False),
    ("[fluid]\nrotational_drag = 'thermalized'\n", 4.0, False),
    ("[fluid]\nfriction = 'anisotropic'\n", 4.0, False),
])
def test_auto_fixman_force_is_on_for_flexible_filaments_where_the_model_accepts_it(
        extra, ratio, on):
    """run.fixman_correction = 'auto' (the default) turns the force on for L/lp >=
    FIXMAN_AUTO_RATIO where the step accepts it, and off elsewhere, without an error; the
    step line of the work record says which ran, and `check` no longer advises the force
    for a flexible filament that has it."""
    from polyfem.scene import build_simulation, parse_scene
    from polyfem.scene.builders import step_advice

    text = ("[filament]\nlength = 10.0\nelements = 10\n[material]\nmodel = 'isotropic'\n"
            f"persistence_length = {10.0 / ratio}\nnu = 0.3\n[boundary]\nkind = 'free'\n"
            # an MSD: the scene needs dynamics, so 'auto' keeps the theta step
            "[observe]\nend_to_end = {}\nend_to_end_msd = {}\n")
    head, _, tail = text.partition("[observe]")
    scene = parse_scene(head + extra + "[observe]" + tail)
    sim = build_simulation(scene.points[0])
    assert sim.model.fixman is on
    assert sim.model.integrator.describe().get("fixman_correction", False) is on
    if on:
        assert sim.model.drag.rotational == "rayleigh"
        assert not any("rigid-constraint" in a for a in step_advice(scene.points[0]))


def test_auto_fixman_force_is_off_for_shear_soft_filaments():
    """A flexible shear-soft filament (chi = 3, L = 2 lp: thermal shear angle ~0.2 rad >
    0.03): 'auto' leaves the force off (the step cannot take it) instead of refusing the
    scene, and `check` names the Metropolis step for it."""
    from polyfem.scene import build_simulation, parse_scene
    from polyfem.scene.builders import step_advice

    text = ("[filament]\nlength = 10.0\nelements = 10\n[material]\n"
            "model = 'transversely-isotropic'\nE1 = 1.2e6\nnu = 0.3\nchi = 3\n"
            "[boundary]\nkind = 'free'\n[run]\nintegrator = 'theta'\n"
            "[observe]\nend_to_end = {}\n")
    point = parse_scene(text).points[0]
    assert point.values["filament"]["length"] / point.physics["persistence_length"] > 1.5
    sim = build_simulation(point)
    assert not sim.model.fixman
    assert any("run.integrator = 'metropolis'" in a for a in step_advice(point))
