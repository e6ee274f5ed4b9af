"""3-D Brownian dynamics against the exact equilibrium of the discrete chain and the
rotational diffusion of a rigid rod (docs/model3d.md sections 3-4). Statistical
tests: fixed seeds, 4 SE (batch means), power noted in each docstring."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from polyfem.rod3d.brownian import BrownianRod3D, rotational_drag, slender_body_drag
from polyfem.rod3d.rod import Rod3D
from polyfem.section import Rectangle, SolidCircle
from polyfem.theory import chain3d as chain

KT = 4.1e-3  # pN um


def batch_mean(x, batches=20):
    """Mean and its standard error from batch means (correlated samples)."""
    b = np.array([c.mean() for c in np.array_split(np.asarray(x, float), batches)])
    return float(np.mean(x)), float(b.std(ddof=1) / math.sqrt(batches))


def rectangle_rod(length=2.0, elements=8, l_over_lp=0.1, boundary="grafted", ratio=0.1):
    """A 2:1 rectangle (EI3 = 4 EI2) with axial and shear stiffness set so that the
    thermal axial force of an element is ``ratio`` times its Euler load (the regime
    where the step's acceptance is useful; docs/model3d.md section 3)."""
    l0 = length / elements
    ei2 = KT * length / l_over_lp
    ea = (ratio * math.pi ** 2 * ei2 / l0 ** 1.5) ** 2 / KT
    stiffness = (ea, 0.5 * ea, 0.5 * ea, 1.05 * ei2, ei2, 4 * ei2)
    return Rod3D(length, elements, stiffness, Rectangle(width=0.02, height=0.01),
                 boundary=boundary)


def grafted_time_step(rod, factor=1.0):
    """factor / lambda_1 of the grafted rod's slowest bending mode (s)."""
    zeta = slender_body_drag(1e-3, rod.length, rod.section.diameter)
    return factor * zeta / (min(rod.bending_stiffnesses) * (1.875 / rod.length) ** 4)


@pytest.mark.parametrize("proposal", ["chain", "newton"])
def test_proposal_is_reversible_in_the_linear_limit(proposal):
    """Accept rate -> 1 as kT -> 0 and the spread of log a scales as sqrt(kT) (the
    leading nonlinearity): 100 x kT gives 10 x the spread (within a factor 1.6). The
    Newton proposal's reverse solve returns to the start (its root is the unique one)."""
    spreads = []
    for kT in (1e-12, 1e-10):
        rod = rectangle_rod()
        bd = BrownianRod3D(rod, kT, grafted_time_step(rod), seed=3, proposal=proposal,
                           reverse_check=(proposal == "newton"))
        bd.run(rod.reference_state(), 60)
        la = np.array(bd.stats.log_accept)
        assert bd.stats.acceptance_rate > 0.97
        assert bd.stats.reverse_failures == 0 and bd.stats.chart_rejections == 0
        spreads.append(np.std(la))
    assert 10 / 1.6 < spreads[1] / spreads[0] < 10 * 1.6


def _grafted_run(steps, seed, proposal="chain"):
    rod = rectangle_rod()
    bd = BrownianRod3D(rod, KT, grafted_time_step(rod), seed=seed, proposal=proposal)
    _, obs = bd.run(rod.reference_state(), steps,
                    observe=lambda s: np.concatenate([s.positions[-1], rod.tip_rotation_vector(s)]))
    tip, rot = chain.sample_chains(400000, rod.elements, rod.length, KT, rod.stiffness[0],
                                   np.random.default_rng(11))
    twist = Rotation.from_matrix(rot).as_rotvec()[:, 0]  # log of the tip rotation, x part
    return rod, bd, obs[steps // 10:], tip, twist


def _check_grafted(rod, obs, tip, twist, tol_se=4.0):
    out = {}
    for name, sample, exact in (("y2", obs[:, 1] ** 2, np.mean(tip[:, 1] ** 2)),
                                ("z2", obs[:, 2] ** 2, np.mean(tip[:, 2] ** 2)),
                                ("twist2", obs[:, 3] ** 2, np.mean(twist ** 2))):
        m, se = batch_mean(sample)
        out[name] = (m, se, exact, (m - exact) / se)
        assert abs(m - exact) < tol_se * se, (name, m, se, exact)
        assert se < 0.1 * exact   # power: a factor 2 in the noise would fail
    return out


def test_grafted_tip_cloud_and_twist_match_the_exact_discrete_chain():
    """Grafted 2:1 rectangle, L = 0.1 lp (weak plane), N = 8, dt = 1/lambda_1: <y^2>, <z^2>
    (differing 4-fold) and the tip twist <phi^2> against direct samples of the exact
    chain (independent strains, Haar-weighted relative rotations); SE ~ 5 %."""
    rod, bd, obs, tip, twist = _grafted_run(5000, seed=2)
    out = _check_grafted(rod, obs, tip, twist)
    assert out["z2"][2] > 3 * out["y2"][2]
    assert bd.stats.acceptance_rate > 0.3
    # kBT x compliance (linear theory) is within 4 % of the exact chain here
    ea, k2, k3, gj, ei2, ei3 = rod.stiffness[0]
    n, length = rod.elements, rod.length
    cy = KT * (length ** 3 / (3 * ei3) * (1 - 1 / (4 * n ** 2)) + length / k2)
    assert out["y2"][2] == pytest.approx(cy, rel=0.04)
    assert np.mean(twist ** 2) == pytest.approx(KT * length / gj, rel=0.04)


@pytest.mark.slow
def test_grafted_tip_cloud_long_run_one_percent():
    """As above with 1e5 steps (SE ~ 1 %), chain proposal."""
    rod, bd, obs, tip, twist = _grafted_run(100000, seed=5)
    out = _check_grafted(rod, obs, tip, twist)
    print({k: tuple(round(v, 6) for v in val) for k, val in out.items()},
          "accept", bd.stats.acceptance_rate)


@pytest.mark.parametrize("l_over_lp,steps,rotational_factor,n,dt_factor", [
    (1e-3, 4000, 1.0, 10, 1.0), (1.0, 8000, 100.0, 10, 1.0),
    pytest.param(3.0, 200000, 100.0, 20, 0.1, marks=pytest.mark.slow)])
def test_free_chain_end_to_end_matches_the_exact_discrete_chain(l_over_lp, steps,
                                                                 rotational_factor, n,
                                                                 dt_factor):
    """Free circular rod, N = 10: <L^2 - R^2> (the thermal shortening, incl. stretch)
    against the exact discrete value (quadrature of the Haar-weighted relative
    rotations); SE < 10 % of it, so a factor 2 in kT would fail. At L = lp the
    rotational drag is raised 100-fold (any positive friction leaves the
    equilibrium unchanged) so that the step resolves the rotations: with the
    section's own drag most proposals turn a node by more than pi/2 and are
    rejected (acceptance 0.05, docs/model3d.md). Slow: L = 3 lp, N = 20, dt = tau_1/10
    (acceptance 0.06); at L = 10 lp the acceptance is ~0 and no dynamics test exists."""
    length = 2.0
    ei = KT * length / l_over_lp
    l0 = length / n
    ea = (0.1 * math.pi ** 2 * ei / l0 ** 1.5) ** 2 / KT
    stiffness = (ea, 0.5 * ea, 0.5 * ea, ei / 1.3, ei, ei)
    rod = Rod3D(length, n, stiffness, SolidCircle(radius=0.008), boundary="free")
    zeta = slender_body_drag(1e-3, length, rod.section.diameter)
    h = dt_factor / (ei * (4.73 / length) ** 4 / zeta)
    bd = BrownianRod3D(rod, KT, h, seed=7,
                       rotational_drag_per_length=rotational_factor * zeta * l0 ** 2 / 12)
    _, r = bd.run(rod.reference_state(), steps,
                  observe=lambda s: np.sum((s.positions[-1] - s.positions[0]) ** 2))
    short = length ** 2 - r[steps // 10:]
    exact = length ** 2 - chain.free_chain_mean_square_end_to_end(n, length, KT, stiffness)
    m, se = batch_mean(short)
    assert abs(m - exact) < 4 * se, (m, se, exact, bd.stats.acceptance_rate)
    assert se < 0.1 * exact
    assert bd.stats.acceptance_rate > (0.3 if l_over_lp <= 1 else 0.03)


def test_short_stiff_rod_diffuses_rotationally_with_the_friction_used():
    """Free rod, N = 2, L = 0.25 um, L/lp = 1e-4: the chord correlation decays as
    exp(-2 D_perp t) and the section director E2 as exp(-(D_perp + D_par) t), with
    D_perp = kT/(zeta_t L^3/8 + zeta_r L) (lumped nodes at -L/2, 0, L/2) and
    D_par = kT/(zeta_r L); 2 D_par dt = 1e-3, 2e5 steps, SE ~ 2 %.

    A rejected step is a step without motion, so the dynamics is exact only as the
    acceptance tends to 1: at 10 x this dt (acceptance 0.925) the chord correlation at
    2 D_perp t = 0.5 is measured 0.647 +- 0.007 against 0.607 (7 % slow); here the
    acceptance is 0.976."""
    length = 0.25
    sec = SolidCircle(radius=0.0125)
    ei = KT * length / 1e-4
    rod = Rod3D(length, 2, (1e3 * ei / length ** 2, 1e3 * ei / length ** 2,
                            1e3 * ei / length ** 2, ei / 1.3, ei, ei), sec, boundary="free")
    zt = slender_body_drag(1e-3, length, sec.diameter)
    # a spin drag of the size of the tumbling drag (zeta_r = zeta_t L^2/8; the section's
    # own 4 pi eta r^2 would make spin 20 x faster than tumbling and this test 20 x longer)
    zr = zt * length ** 2 / 8
    assert zr > rotational_drag(1e-3, sec.radius)
    d_perp = KT / (zt * length ** 3 / 8 + zr * length)
    d_par = KT / (zr * length)
    h = 0.0005 / d_par
    bd = BrownianRod3D(rod, KT, h, seed=9, rotational_drag_per_length=zr)
    steps = 200000

    def observe(s):
        t = s.positions[-1] - s.positions[0]
        return np.concatenate([t / np.linalg.norm(t), s.frames()[1][:, 1]])

    _, obs = bd.run(rod.reference_state(), steps, observe=observe)
    assert bd.stats.acceptance_rate > 0.97
    for cols, rate in ((slice(0, 3), 2 * d_perp), (slice(3, 6), d_perp + d_par)):
        lag = int(0.5 / (rate * h))
        v = obs[:, cols]
        c = np.sum(v[:-lag] * v[lag:], axis=1)
        m, se = batch_mean(c)
        exact = math.exp(-rate * lag * h)
        assert abs(m - exact) < 4 * se, (m, se, exact)
        assert se < 0.1 * (1 - exact)


@pytest.mark.parametrize("boundary", ["grafted", "free"])
def test_compiled_chain_step_equals_its_numpy_twin(boundary):
    """Same random numbers, same trajectory (1e-10 um) and the same log a (1e-8)."""
    rod = rectangle_rod(boundary=boundary)
    runs = []
    for compiled in (False, True):
        bd = BrownianRod3D(rod, KT, 0.02 * grafted_time_step(rod), seed=3, compiled=compiled)
        _, obs = bd.run(rod.reference_state(), 150, observe=lambda s: s.positions.copy())
        runs.append((obs, np.array(bd.stats.log_accept), bd.stats.accepted))
    assert runs[0][2] == runs[1][2] > 10
    assert np.abs(runs[0][0] - runs[1][0]).max() < 1e-10
    assert np.abs(runs[0][1] - runs[1][1]).max() < 1e-8


def test_dead_tip_force_shifts_the_grafted_tip_cloud_by_the_static_deflection():
    """Grafted microtubule tube, L = 10 um, tip force F along z: the mean tip deflection is
    the static deflection under F (linear regime: the equilibrium is the thermal Gaussian
    about the static solution), 4 SE; the y cloud stays centred."""
    from polyfem.material import make_material
    from polyfem.rod3d.statics import nodal_loads, solve_static
    from polyfem.section import HollowCircle

    length, n = 10.0, 20
    rod = Rod3D(length, n, make_material("isotropic", E=1.3e9), HollowCircle(),
                boundary="grafted")
    ei = min(rod.bending_stiffnesses)
    loads = nodal_loads(rod, force=(0.0, 0.0, 0.4 * ei / length ** 2))
    static = solve_static(rod, loads, steps=2).state.positions[-1]
    zeta = slender_body_drag(1e-3, length, rod.section.diameter)
    tau1 = zeta / (ei * (1.875 / length) ** 4)
    bd = BrownianRod3D(rod, KT, tau1 / 20, seed=5, loads=loads)
    _, tip = bd.run(rod.reference_state(), 3000, observe=lambda s: s.positions[-1].copy())
    tip = tip[300:]
    mz, sz = batch_mean(tip[:, 2])
    my, sy = batch_mean(tip[:, 1])
    assert abs(mz - static[2]) < 4 * sz, (mz, sz, static[2])
    assert abs(my) < 4 * sy
    assert sz < 0.1 * static[2]
    assert bd.stats.acceptance_rate > 0.9
