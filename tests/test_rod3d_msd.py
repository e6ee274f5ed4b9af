"""The compiled 3-D dynamics (the chain-proposal step of BrownianRod3D, the step the 3-D
scenes use) against the linear tip MSD theory of a grafted rod
(polyfem.theory.grafted3d; docs/model3d.md section 8): the long-lag plateaus in y, z and
twist at SE <= 0.25 %, and the short-lag MSDs at the SE a test can afford (1-2 %).

The rod: a 2:1 rectangle (EI3 = 4 EI2, so y and z relax 4-fold apart), L = 10 um, in
water, with E set so that L/lp = 1e-6 (lp of the weak plane): deep in the linear regime,
where the exact chain lies within ~1e-6 of the linear variances and the chain proposal
accepts ~0.998 (a rejected step is a step without motion: it slows the dynamics by the
rejection fraction). Every realization starts from an exact equilibrium draw; the SE is
that of the mean over independent realizations."""
import math

import numpy as np
import pytest
from scipy.linalg import eigh

from polyfem import theory
from polyfem.linear_response import discrete_tip_msd_3d
from polyfem.material import make_material
from polyfem.rod3d.brownian import BrownianRod3D
from polyfem.rod3d.equilibrium import sample_states
from polyfem.rod3d.rod import Rod3D, RodState
from polyfem.rod3d.rotations import log_quaternion, quaternion_conjugate, quaternion_multiply
from polyfem.section import Rectangle
from polyfem.theory.grafted3d import tip_msd_3d, twist_relaxation_time

KT = 4.1e-3  # pN um
LENGTH = 10.0
SECTION = Rectangle(width=0.04, height=0.02)
Q1 = 1.8751040687119611  # q_1 L of the clamped-free beam


def stiff_rectangle(elements, l_over_lp=1e-6):
    e = KT * LENGTH / l_over_lp / SECTION.second_moment_2
    return Rod3D(LENGTH, elements, make_material("isotropic", E=e), SECTION, boundary="grafted")


def times(rod, bd):
    """(tau_1 of y, tau_1 of z, tau_0 of the twist), s."""
    ea, k2, k3, gj, ei2, ei3 = rod.stiffness[0]
    zt = bd.translational_drag
    t1y = zt * LENGTH ** 4 / (ei3 * Q1 ** 4)
    t1z = zt * LENGTH ** 4 / (ei2 * Q1 ** 4)
    return t1y, t1z, twist_relaxation_time(LENGTH, gj, bd.rotational_drag)


def theory_at(rod, bd, t):
    ea, k2, k3, gj, ei2, ei3 = rod.stiffness[0]
    return tip_msd_3d(t, LENGTH, (ei2, ei3), gj, bd.translational_drag, bd.rotational_drag, KT,
                      shear_stiffnesses=(k2, k3))


def tip_series(rod, dt, steps, realizations, seed):
    """Tip (y, z, twist) after every step, (realizations, steps, 3), and the acceptance.
    The twist is the x component of log(R_tip R_ref^T) (Rod3D.tip_rotation_vector),
    computed after the run from the recorded tip quaternions."""
    out, accepted = [], 0
    ref = quaternion_conjugate(rod.frame)
    for ss in np.random.SeedSequence(seed).spawn(realizations):
        rng = np.random.default_rng(ss)
        x, q = sample_states(rod, KT, 1, rng)
        bd = BrownianRod3D(rod, KT, dt, seed=rng)
        _, obs = bd.run(RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0])), steps,
                        observe=lambda s: np.concatenate([s.positions[-1, 1:],
                                                          s.quaternions[-1]]))
        twist = log_quaternion(quaternion_multiply(obs[:, 2:], ref))[:, 0]
        out.append(np.column_stack([obs[:, :2], twist]))
        accepted += bd.stats.accepted
    return np.array(out), accepted / (steps * realizations), bd


def msd_over_realizations(series, lag):
    """Time-origin-averaged MSD per realization at ``lag`` steps; mean and SE, per column."""
    per = ((series[:, lag:] - series[:, :-lag]) ** 2).mean(axis=1)
    return per.mean(axis=0), per.std(axis=0, ddof=1) / math.sqrt(per.shape[0])


def test_discrete_model_tends_to_the_mode_sums_as_n_minus_2():
    """The exact linear response of the discretised rod (eigenmodes of K_mat against the
    lumped friction C) converges to the continuum mode sums as N^-2 at lag 0.3 tau_1 (y),
    0.075 tau_1 (z) and 0.3 tau_0 (twist); its plateau is twice kT x the discrete
    compliance (the element factor 1 - 1/(4N^2) on the bending term) to 1e-6 (the round-off
    of the eigenproblem: K_mat spans 1e15 here). Pins the
    discretisation errors quoted in docs/model3d.md section 8 and in the tests below."""
    errors = {}
    for n in (10, 20, 40):
        rod = stiff_rectangle(n)
        bd = BrownianRod3D(rod, KT, 1.0)
        t1y, t1z, t0 = times(rod, bd)
        fr = rod.free_dofs
        k = rod.material_stiffness(rod.reference_state())[np.ix_(fr, fr)]
        lam, phi = eigh(k, np.diag(bd.friction[fr]))
        ea, k2, k3, gj, ei2, ei3 = rod.stiffness[0]
        be = {k: v[0] for k, v in discrete_tip_msd_3d(rod, bd.friction, KT, 0.3 * t1y / 4000,
                                                        [4000]).items()}
        be["twist"] = discrete_tip_msd_3d(rod, bd.friction, KT, 0.3 * t0 / 4000, [4000])["twist"][0]
        for key, offset, lag in (("y", 1, 0.3 * t1y), ("z", 2, 0.3 * t1y), ("twist", 3, 0.3 * t0)):
            w = phi[list(fr).index(6 * n + offset)] ** 2 / lam
            fe = 2 * KT * (-np.expm1(-np.array([lag, 1e6 * t1z])[:, None] * lam)) @ w
            th = theory_at(rod, bd, lag)[key]
            errors[n, key] = fe[0] / th - 1
            # the summary's discrete response (backward Euler) tends to it as dt -> 0
            assert be[key] == pytest.approx(fe[0], rel=2e-3 if key == "twist" else 5e-4), \
                (n, key)
            plateau = {"y": 2 * theory.timoshenko_tip_variance(LENGTH, ei3, k2, KT, elements=n),
                       "z": 2 * theory.timoshenko_tip_variance(LENGTH, ei2, k3, KT, elements=n),
                       "twist": 2 * KT * LENGTH / gj}[key]
            assert fe[1] == pytest.approx(plateau, rel=1e-6), (n, key)
    for key in ("y", "z", "twist"):
        assert errors[10, key] < 0 and errors[20, key] < 0
        assert 3.3 < errors[10, key] / errors[20, key] < 4.7, (key, errors)
        assert 3.3 < errors[20, key] / errors[40, key] < 4.7, (key, errors)
    assert abs(errors[20, "y"]) < 0.0035 and abs(errors[20, "z"]) < 0.0065
    assert abs(errors[20, "twist"]) < 0.0015


@pytest.mark.slow
def test_grafted_3d_msd_plateaus_are_twice_kT_times_the_compliances():
    """Long lag (20 tau_1 of the weak plane, 10 steps of dt = 2 tau_1; N = 4): the y, z and
    twist MSDs are 2 kT x the discrete Timoshenko compliance of each plane and
    2 kT L/(G J), SE <= 0.25 % each (32 x 32000 steps, ~50 s on the shared machine;
    measured/exact 0.9990 +- 0.0016, 0.9981 +- 0.0018, 0.9986 +- 0.0015). Power: the continuum
    compliance (without the element factor 1 - 1/(4N^2) = 0.984) is > 5 SE off in y and z;
    the planes swapped are 4-fold off. The twist relaxes ~1e4 times faster than this step
    (independent samples)."""
    rod = stiff_rectangle(4)
    ea, k2, k3, gj, ei2, ei3 = rod.stiffness[0]
    t1y, t1z, t0 = times(rod, BrownianRod3D(rod, KT, 1.0))
    series, acceptance, bd = tip_series(rod, 2 * t1z, 32000, 32, seed=31)
    value, se = msd_over_realizations(series, 10)
    n = rod.elements
    exact = [2 * theory.timoshenko_tip_variance(LENGTH, ei3, k2, KT, elements=n),
             2 * theory.timoshenko_tip_variance(LENGTH, ei2, k3, KT, elements=n),
             2 * KT * LENGTH / gj]
    continuum = theory_at(rod, bd, 20 * t1z)
    print("acceptance", acceptance, "value/exact", value / exact, "SE/exact", se / exact)
    for i, key in enumerate(("y", "z", "twist")):
        assert se[i] / exact[i] <= 0.0025, (key, se[i] / exact[i])
        assert abs(value[i] - exact[i]) < 4 * se[i], (key, value[i] / exact[i], se[i] / exact[i])
        if key != "twist":
            assert abs(value[i] - continuum[key]) > 5 * se[i], key   # the element factor resolved
    assert abs(value[0] - exact[1]) > 100 * se[0]
    assert acceptance > 0.99


@pytest.mark.slow
def test_grafted_3d_short_lag_bending_msd_is_the_mode_sum_of_each_plane():
    """Short lag 0.3 tau_1 of y (= 0.075 tau_1 of z), dt = tau_1(y)/200, N = 20: the y- and
    z-MSDs against the mode sums (the MSD is 28 % and 10 % of its plateau there), SE 1.2 %
    and 1.6 % (16 x 20000 steps, ~50 s; measured/theory 0.989 +- 0.012, 1.007 +- 0.016).
    A 0.25 % SE would take ~40 times longer (~6e4 tau_1 of
    data at 200 steps each) and is not affordable in a test. Known biases, all below
    0.5 SE: the N = 20 elements -0.30 % (y) / -0.61 % (z), backward Euler at this dt
    -0.19 % / -0.14 % (both exact linear response of the discrete model,
    test_discrete_model_tends_to_the_mode_sums_as_n_minus_2), rejections (~0.2 % of the
    steps) at most their fraction. Power: a drag 15 % off moves both by > 4 SE; a factor 2
    by ~30 SE; the planes swapped (EI 4-fold) by > 15 SE."""
    rod = stiff_rectangle(20)
    t1y, t1z, t0 = times(rod, BrownianRod3D(rod, KT, 1.0))
    dt = t1y / 200
    series, acceptance, bd = tip_series(rod, dt, 20000, 16, seed=32)
    lag = 60
    value, se = msd_over_realizations(series[:, :, :2], lag)
    th = theory_at(rod, bd, lag * dt)
    exact = np.array([th["y"], th["z"]])
    slow = theory_at(rod, BrownianRod3D(rod, KT, dt, translational_drag=1.15
                                        * bd.translational_drag), lag * dt)
    print("acceptance", acceptance, "value/theory", value / exact, "SE/theory", se / exact)
    for i, key in enumerate(("y", "z")):
        assert se[i] / exact[i] < 0.025, (key, se[i] / exact[i])
        assert abs(value[i] - exact[i]) < 4 * se[i], (key, value[i] / exact[i], se[i] / exact[i])
        assert abs(slow[key] - exact[i]) > 4 * se[i], key
    assert acceptance > 0.99


@pytest.mark.slow
def test_grafted_3d_short_lag_twist_msd_is_the_torsion_mode_sum():
    """Short lag 0.3 tau_0 of the twist (tau_0 = 4 zeta_r L^2/(pi^2 GJ), spin drag
    4 pi eta r^2 of the equal-area circle), dt = tau_0/200, N = 20: the tip twist MSD
    (48 % of its plateau there) against the torsion mode sum, SE 0.8 % (16 x 12500 steps,
    ~35 s; measured/theory 0.9974 +- 0.0082; 0.25 % would take 10 times longer and is not
    affordable in a test). Known biases: the elements -0.13 %,
    backward Euler -0.21 % (exact linear response of the discrete model). Power: a spin
    drag 15 % off moves the theory by > 4 SE."""
    rod = stiff_rectangle(20)
    t1y, t1z, t0 = times(rod, BrownianRod3D(rod, KT, 1.0))
    dt = t0 / 200
    series, acceptance, bd = tip_series(rod, dt, 12500, 16, seed=33)
    lag = 60
    value, se = msd_over_realizations(series[:, :, 2:], lag)
    exact = theory_at(rod, bd, lag * dt)["twist"]
    slow = theory.twist_msd(lag * dt, LENGTH, rod.torsional_stiffness,
                            1.15 * bd.rotational_drag, KT)
    print("acceptance", acceptance, "value/theory", value / exact, "SE/theory", se / exact)
    assert se[0] / exact < 0.025
    assert abs(value[0] - exact) < 4 * se[0], (value[0] / exact, se[0] / exact)
    assert abs(slow - exact) > 4 * se[0]
    assert acceptance > 0.99
