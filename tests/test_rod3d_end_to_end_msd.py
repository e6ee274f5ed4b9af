"""The end-to-end MSD of a free or hinged 3-D rod: the continuum mode sums of both bending
planes plus the stretch (polyfem.theory.end_to_end_msd_3d), the exact linear response of the
discretised rod (polyfem.linear_response.discrete_end_to_end_msd_3d), and the compiled
dynamics against them (docs/model3d.md section 8.1).

The rod: a 4 nm x 2 nm rectangle (EI3 = 4 EI2, so the two planes' contractions differ
16-fold), L = 10 um, in water, with E set so that L/lp = 1e-6 (lp of the weak plane); the
stretch plateau 2 kT L/EA is then 0.56 of the bending one (on a thicker section it
dominates, as (lp/L) (h/L)^2)."""
import math

import numpy as np
import pytest

from polyfem import theory
from polyfem.linear_response import discrete_end_to_end_msd_3d, msd_with_rejections
from polyfem.material import make_material
from polyfem.rod3d.brownian import BrownianRod3D
from polyfem.rod3d.equilibrium import sample_states
from polyfem.rod3d.rod import Rod3D, RodState
from polyfem.section import Rectangle

KT = 4.1e-3  # pN um
LENGTH = 10.0
Q1_FREE = 4.730040744862704  # q_1 L of the free-free beam


def rectangle_rod(elements, boundary, width=0.004, height=0.002, l_over_lp=1e-6):
    section = Rectangle(width=width, height=height)
    e = KT * LENGTH / l_over_lp / section.second_moment_2
    return Rod3D(LENGTH, elements, make_material("isotropic", E=e), section, boundary=boundary)


def tau_1(rod, zeta):
    """Longest bending relaxation time of the weak plane (free-free), s."""
    return zeta * LENGTH ** 4 / (min(rod.bending_stiffnesses) * Q1_FREE ** 4)


def continuum(rod, zeta, t):
    ea, _, _, _, ei2, ei3 = rod.stiffness[0]
    return theory.end_to_end_msd_3d(t, rod.boundary, LENGTH, (ei2, ei3), zeta, KT,
                                    axial_stiffness=ea)


@pytest.mark.parametrize("boundary", ["free", "hinged"])
def test_discrete_end_to_end_msd_tends_to_the_mode_sums_as_n_minus_2(boundary):
    """At lags 0.1, 1 and 10 tau_1, dt = 1e-7 tau_1 (backward Euler converged), the
    discrete rod's linear response approaches the continuum sum of both planes and the
    stretch as N^-2 (N = 10, 20, 40; measured ratios 3.3-3.8, then 3.6-4.0), and lies within
    0.35 % of it at N = 40. (On a thicker section the shear and the sections' rotational
    friction, which the continuum leaves out, change the short lags beyond this law; at
    N = 80 this rod's K_mat spans ~1e16 and the eigenproblem loses the soft modes to
    round-off.)
    Power: the continuum with the weak plane counted twice is > 5 % off at the plateau;
    without the stretch, > 3 %."""
    zeta = BrownianRod3D(rectangle_rod(10, boundary), KT, 1.0).translational_drag
    errors = {}
    for n in (10, 20, 40):
        rod = rectangle_rod(n, boundary)
        bd = BrownianRod3D(rod, KT, 1.0)
        t1 = tau_1(rod, zeta)
        dt = 1e-7 * t1
        t = np.array([0.1, 1.0, 10.0]) * t1
        errors[n] = discrete_end_to_end_msd_3d(rod, bd.friction, KT, dt, t / dt) \
            / continuum(rod, zeta, t) - 1.0
    for i in range(3):
        assert errors[10][i] < 0 and errors[20][i] < 0, errors
        assert 3.2 < errors[10][i] / errors[20][i] < 4.7, (i, errors)
        assert 3.5 < errors[20][i] / errors[40][i] < 4.5, (i, errors)
        assert abs(errors[40][i]) < 0.005, errors
    rod = rectangle_rod(40, boundary)
    ea, _, _, _, ei2, ei3 = rod.stiffness[0]
    t = np.array([10.0 * tau_1(rod, zeta)])
    exact = continuum(rod, zeta, t)[0]
    weak_twice = theory.end_to_end_msd_3d(t, boundary, LENGTH, (ei2, ei2), zeta, KT,
                                          axial_stiffness=ea)[0]
    no_stretch = theory.end_to_end_msd_3d(t, boundary, LENGTH, (ei2, ei3), zeta, KT)[0]
    assert weak_twice / exact - 1 > 0.05 and 1 - no_stretch / exact > 0.03


def test_3d_mode_sum_is_the_two_planes_and_the_stretch_at_its_limits():
    """The plateau (t -> infinity) is L^4/(90 lp2^2) + L^4/(90 lp3^2) + 2 kT L/EA, twice
    the variance of R to second order (THEORY.md section 2.2 per plane), and at short times
    each hinged plane follows the 2-D law (c_h x^(3/4) - x) L^4/lp^2, x = t/tau_L of that
    plane (THEORY.md section 2.4; the two terms are exact to 1e-12 at x = 1e-6)."""
    ei2, ei3, ea, zeta = 3.0, 12.0, 40.0, 2.0
    plateau = theory.end_to_end_msd_3d([1e12], "free", LENGTH, (ei2, ei3), zeta, KT,
                                       axial_stiffness=ea)[0]
    expected = LENGTH ** 4 / 90 * ((KT / ei2) ** 2 + (KT / ei3) ** 2) + 2 * KT * LENGTH / ea
    assert plateau == pytest.approx(expected, rel=1e-9)
    t = 1e-6 * zeta * LENGTH ** 4 / ei3
    c = theory.SHORT_TIME_COEFFICIENT_HINGED
    short = sum((c * x ** 0.75 - x) * LENGTH ** 4 * (KT / ei) ** 2
                for ei, x in ((e, t * e / (zeta * LENGTH ** 4)) for e in (ei2, ei3)))
    got = theory.end_to_end_msd_3d([t], "hinged", LENGTH, (ei2, ei3), zeta, KT)[0]
    assert got == pytest.approx(short, rel=1e-9)


def _series_of(rod, dt, steps, seeds):
    """|R| after every step for each SeedSequence in seeds, from exact equilibrium draws;
    and the number of accepted steps."""
    out, accepted = [], 0
    for ss in seeds:
        rng = np.random.default_rng(ss)
        x, q = sample_states(rod, KT, 1, rng)
        bd = BrownianRod3D(rod, KT, dt, seed=rng)
        _, obs = bd.run(RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0])), steps,
                        observe=lambda s: np.array([np.linalg.norm(s.positions[-1]
                                                                   - s.positions[0])]))
        out.append(obs[:, 0])
        accepted += bd.stats.accepted
    return out, accepted


def end_to_end_series(rod, dt, steps, realizations, seed, workers=1):
    """|R| after every step, (realizations, steps), from exact equilibrium draws; the
    acceptance; and a BrownianRod3D of this dt (its friction). ``workers`` processes share
    the realizations; the numbers do not depend on how many."""
    seeds = np.random.SeedSequence(seed).spawn(realizations)
    if workers == 1:
        out, accepted = _series_of(rod, dt, steps, seeds)
    else:
        from concurrent.futures import ProcessPoolExecutor

        chunks = [seeds[i::workers] for i in range(workers)]
        with ProcessPoolExecutor(workers) as pool:
            parts = list(pool.map(_series_of, [rod] * workers, [dt] * workers,
                                  [steps] * workers, chunks))
        out = [None] * realizations
        for i, (series, _) in enumerate(parts):
            out[i::workers] = series
        accepted = sum(a for _, a in parts)
    return np.array(out), accepted / (steps * realizations), BrownianRod3D(rod, KT, dt)


@pytest.mark.slow
def test_free_3d_end_to_end_msd_is_the_discrete_linear_response():
    """The compiled chain-proposal dynamics (free, N = 10, dt = tau_1/200, 32 x 20000
    steps from exact draws) against the summary's reference, the discretised rod's exact
    linear response, at lags 0.01 and 0.1 tau_1 (~60 s): measured 0.9955 +- 0.0023 and
    0.9985 +- 0.0061; with another seed (48 x 20000) 0.9958 +- 0.0019 and 0.9929 +- 0.0046. The step rejects
    1.9 % of its proposals, and a rejected step is a step without motion: it slows the
    bending part of the MSD by up to that fraction (-0.4 to -0.7 % of the total here), the
    one known bias, within the tolerance. Power: the same theory with a drag 15 % higher,
    or with the weak plane's EI for both planes, is > 4 SE away at the 0.1 tau_1 lag.
    A 0.25 % SE at 0.1 tau_1 would take ~6 times this run; the test is at the SE it can
    afford (docs/model3d.md section 8.1)."""
    rod = rectangle_rod(10, "free")
    zeta = BrownianRod3D(rod, KT, 1.0).translational_drag
    dt = tau_1(rod, zeta) / 200
    series, acceptance, bd = end_to_end_series(rod, dt, 20000, 32, seed=41)
    lags = np.array([2, 20])
    exact = discrete_end_to_end_msd_3d(rod, bd.friction, KT, dt, lags)
    slow = discrete_end_to_end_msd_3d(rod, 1.15 * bd.friction, KT, dt, lags)
    ea, _, _, _, ei2, ei3 = rod.stiffness[0]
    weak_twice = theory.end_to_end_msd_3d(lags * dt, "free", LENGTH, (ei2, ei2), zeta, KT,
                                          axial_stiffness=ea) \
        * exact / continuum(rod, zeta, lags * dt)
    values, ses = [], []
    for lag in lags:
        per = ((series[:, lag:] - series[:, :-lag]) ** 2).mean(axis=1)
        values.append(per.mean())
        ses.append(per.std(ddof=1) / math.sqrt(per.size))
    values, ses = np.array(values), np.array(ses)
    print("acceptance", acceptance, "measured/exact", values / exact, "SE", ses / exact)
    assert np.all(ses / exact < 0.007), ses / exact
    assert np.all(np.abs(values - exact) < 4 * ses), (values / exact, ses / exact)
    assert abs(slow[1] - exact[1]) > 4 * ses[1] and abs(weak_twice[1] - exact[1]) > 4 * ses[1]
    assert acceptance > 0.97


@pytest.mark.long
def test_free_3d_end_to_end_msd_at_a_quarter_percent_is_the_response_slowed_by_rejections():
    """The same dynamics at SE <= 0.25 % (256 x 20000 steps in two processes, ~6 min): at
    lags of 1, 2, 5 and 20 steps (0.005-0.1 tau_1) the measured MSD is the discrete linear
    response of a chain that rejects its steps at random with the run's own rejected
    fraction (linear_response.msd_with_rejections; acceptance 0.989 with the centroid
    anchor, 0.981 with node 0). That model is the whole one-step deficit: a rejected step
    does not move, so the one-step MSD is a times the response's, 1.1 % low, which the test
    sees at > 4 SE against the response that accepts every step. Measured (seed 202,
    180 s, centroid anchor): 0.9991 +- 0.0008, 1.0005 +- 0.0008, 0.9992 +- 0.0010,
    0.9957 +- 0.0021 of the model at lags 1, 2, 5, 20 (0.9890 and 0.9936 of the every-step
    response at lags 1 and 20); with node 0 (246 s): 0.9991, 1.0007, 0.9993, 0.9968, and
    96 realizations of seed 101: z = +0.71, +0.68, +0.40, +0.42."""
    rod = rectangle_rod(10, "free")
    zeta = BrownianRod3D(rod, KT, 1.0).translational_drag
    dt = tau_1(rod, zeta) / 200
    series, acceptance, bd = end_to_end_series(rod, dt, 20000, 256, seed=202, workers=2)
    lags = np.array([1, 2, 5, 20])
    steps = np.arange(0, lags.max() + 1)
    every = discrete_end_to_end_msd_3d(rod, bd.friction, KT, dt, np.maximum(steps, 1))
    every[0] = 0.0
    model = msd_with_rejections(every, acceptance, lags)
    for lag, expected in zip(lags, model):
        per = ((series[:, lag:] - series[:, :-lag]) ** 2).mean(axis=1)
        value, se = per.mean(), per.std(ddof=1) / math.sqrt(per.size)
        print("lag", lag, "measured/model", value / expected, "SE", se / expected,
              "measured/every-step response", value / every[lag])
        assert se / expected <= 0.0025
        assert abs(value - expected) < 4 * se
        if lag == 1:
            assert every[lag] - value > 4 * se  # the rejections are seen
    assert 0.97 < acceptance < 0.99


FREE_MICROTUBULE_3D = """
title = "free 3-D microtubule, end-to-end MSD"
[filament]
dimension = 3
length = 10.0
elements = 6
[material]
model = "isotropic"
E = 1.3e9
nu = 0.3
[boundary]
kind = "free"
[run]
integrator = "metropolis"
dt = "tau/50"
duration = "40 tau"
equilibration = "0 tau"
initial = "equilibrium"
[ensemble]
realizations = 4
seed = 3
executor = "serial"
[observe]
end_to_end_msd = {}
"""


def test_3d_summary_holds_the_end_to_end_msd_against_the_discrete_rod(tmp_path):
    """A free 3-D microtubule (L/lp = 0.002) run by the scene, with the element rotational
    drag zeta l0^2/12 and dt = tau_c/500 (acceptance ~0.99): the summary's MSD rows sit at
    the report lags beside the discretised rod's exact linear response (and the continuum
    where the two agree to 2 %), within 4 SE from 1 tau_c on (SE 10-25 %, a display check),
    and at 0.1 tau_c (SE ~3 %), the response taking the run's few rejections as random steps
    without motion. The theory's plateau is the sum of both planes. With the spin drag at
    tau_c/5 the step accepts 0.91 (at tau_c/50 0.98; 0.84 there with the chain anchored at
    node 0 instead of its centroid), where the rejected steps are not random
    (compare.RANDOM_REJECTION_MIN_ACCEPTANCE): the MSD is shown with no theory, and the note
    says why. Above L/lp = 0.03 (E 1300-fold lower) the MSD is shown with no theory."""
    from polyfem.run import run_scene

    resolved = (FREE_MICROTUBULE_3D.replace("[boundary]", '[fluid]\nrotational_drag = '
                                            '"element"\n[boundary]')
                .replace('dt = "tau/50"', 'dt = "tau/500"'))
    s = run_scene(resolved, tmp_path / "mt.h5")
    tm = s["theory"]["end_to_end_msd"]
    ph = s["physics"]
    ea, _, _, _, ei2, ei3 = ph["stiffness_3d"]
    kT, L = ph["kT"], ph["length"]
    assert tm["plateau"] == pytest.approx(L ** 4 / 90 * ((kT / ei2) ** 2 + (kT / ei3) ** 2))
    assert tm["stretch_sampled"] == 1.0
    rows = [r for r in s["comparison"] if r["quantity"].startswith("MSD(")]
    disc = [r for r in rows if "discretised model" in r["note"]]
    assert len(disc) >= 3 and all(r["theory"] is not None for r in rows), rows
    assert any("largest lag" in r["quantity"] for r in rows)
    acceptance = s["work"]["acceptance_rate"]
    assert acceptance > 0.98 and f"acceptance {acceptance:.4g}" in disc[0]["note"]
    for r in disc:
        assert abs(r["z"]) < 4, r
    spin = run_scene(FREE_MICROTUBULE_3D.replace('duration = "40 tau"', 'duration = "4 tau"')
                     .replace('dt = "tau/50"', 'dt = "tau/5"'), tmp_path / "spin.h5")
    acceptance = spin["work"]["acceptance_rate"]
    assert 0.85 < acceptance < 0.95
    rows = [r for r in spin["comparison"] if r["quantity"].startswith("MSD(")]
    assert rows and all(r["theory"] is None and f"accepted {acceptance:.3g}" in r["note"]
                        for r in rows), rows
    soft = run_scene(FREE_MICROTUBULE_3D.replace("E = 1.3e9", "E = 1.0e6")
                     .replace('duration = "40 tau"', 'duration = "4 tau"')
                     .replace("realizations = 4", "realizations = 2"), tmp_path / "soft.h5")
    assert "end_to_end_msd" not in soft["theory"]
    rows = [r for r in soft["comparison"] if r["quantity"].startswith("MSD(")]
    assert rows and all(r["theory"] is None and "no theory holds" in r["note"] for r in rows)
