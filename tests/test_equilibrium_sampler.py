"""run.integrator = "equilibrium": exact draws of the discretised model's equilibrium
(free and grafted ends: independent; hinged: an independence-Metropolis chain), held
against closed forms and the exact chain oracles."""
import math

import numpy as np
import pytest
from conftest import KT
from simulation import microtubule

from polyfem import theory
from polyfem.dynamics.integrator import EquilibriumSampler
from polyfem.dynamics.model import BrownianFilament
from polyfem.errors import ParameterError
from polyfem.material import make_material
from polyfem.run import run_scene


def test_grafted_chi6_tip_variance_matches_the_exact_reissner_chain():
    fil = microtubule(10.0, 20, chi=6, boundary="grafted")
    model = BrownianFilament(fil, kT=KT, integrator=EquilibriumSampler(), time_step=1e-3)
    q = model.equilibrium_samples(np.random.default_rng(5), 400_000)
    y2 = q[:, -2] ** 2
    value, se = y2.mean(), y2.std(ddof=1) / np.sqrt(y2.size)
    exact = theory.reissner_chain_tip_moments(10.0, 20, fil.bending_stiffness, KT,
                                              shear_stiffness=fil.shear_stiffness).mean_square_y
    assert se / exact < 0.0025
    assert abs(value - exact) < 4 * se, (value, se, exact)


def test_free_flexible_chain_end_to_end_moments_match_the_exact_chain():
    """L = 4 lp, N = 40 (actin-like): <R^2> against the closed form, <R> and Var R against
    the oracle's own direct sampler (polyfem.theory.chain, written separately)."""
    lp = 2.5
    fil = microtubule(10.0, 40, boundary="free",
                      material=make_material("isotropic", E=lp * KT / 1.66897e-8, nu=0.3))
    model = BrownianFilament(fil, kT=KT, integrator=EquilibriumSampler(), time_step=1e-3)
    q = model.equilibrium_samples(np.random.default_rng(6), 400_000)
    r = np.hypot(q[:, -3] - q[:, 0], q[:, -2] - q[:, 1])
    args = (10.0, 40, fil.axial_stiffness, fil.shear_stiffness, fil.bending_stiffness, KT)
    exact_r2 = theory.chain_mean_square_end_to_end(*args)
    se_r2 = (r ** 2).std(ddof=1) / np.sqrt(r.size)
    assert se_r2 / exact_r2 < 0.0025
    assert abs((r ** 2).mean() - exact_r2) < 4 * se_r2
    ref = theory.chain_end_to_end_statistics(*args, samples=400_000, rng=7)
    m, se_m = ref["mean"]
    assert abs(r.mean() - m) < 4 * np.hypot(se_m, r.std(ddof=1) / np.sqrt(r.size))
    v, se_v = ref["variance"]
    assert abs(r.var(ddof=1) - v) < 4 * np.sqrt(2) * se_v


def test_hinged_sampler_matches_the_exact_hinged_chain():
    """Hinged ends, L = 2 lp, N = 10: the simulator's independence-Metropolis chain (free
    draws turned onto the chord, accepted with R/R') against the oracle's weighted free
    chain (docs/THEORY.md section 10.6), <R^2> at SE <= 0.25 % (blocking SE of the chain)
    and <kappa^2>; the free chain's <R^2> is 5 % above, far outside."""
    from polyfem.statistics import mean

    lp = 5.0
    fil = microtubule(10.0, 10, boundary="hinged",
                      material=make_material("isotropic", E=lp * KT / 1.66897e-8, nu=0.3))
    model = BrownianFilament(fil, kT=KT, integrator=EquilibriumSampler(), time_step=1e-3)
    rs = [model.new_realization(s) for s in np.random.SeedSequence(9).spawn(4)]
    rec = model.advance(rs, 100_000, 1e-3, record_every=1, record_dofs=np.arange(fil.n_dofs))
    assert np.all(rec[:, :, 1] == 0.0) and np.all(rec[:, :, -2] == 0.0)
    r2 = (rec[:, :, -3] - rec[:, :, 0]) ** 2
    k2 = np.mean((np.diff(rec[:, :, 2::3], axis=2) / 1.0) ** 2, axis=2)
    exact = theory.hinged_chain_statistics(10.0, 10, fil.axial_stiffness, fil.shear_stiffness,
                                           fil.bending_stiffness, KT, samples=4_000_000, rng=3)
    for est, key, power in ((mean(list(r2)), "mean_square", 0.0025),
                            (mean(list(k2)), "mean_square_curvature", 0.0025)):
        ref, ref_se = exact[key]
        assert est.standard_error / ref <= power, (key, est.standard_error / ref)
        assert abs(est.value - ref) < 4 * np.hypot(est.standard_error, ref_se), (key, est, ref)
    free = theory.chain_mean_square_end_to_end(10.0, 10, fil.axial_stiffness,
                                               fil.shear_stiffness, fil.bending_stiffness, KT)
    assert free / exact["mean_square"][0] - 1 > 0.04


SCENE = """
[filament]
length = 10.0
elements = 20
[material]
model = "transversely-isotropic"
E1 = 1.3e9
nu = 0.3
chi = 6
[boundary]
kind = "grafted"
[run]
integrator = "equilibrium"
dt = "tau/10"
duration = "10000 tau"
equilibration = 0
[ensemble]
realizations = 4
seed = 3
executor = "serial"
[observe]
tip = { every = "tau/10" }
"""


def test_a_scene_with_the_equilibrium_sampler_reproduces_the_tip_variance(tmp_path):
    summary = run_scene(SCENE, tmp_path / "eq.h5")
    (row,) = [r for r in summary["comparison"] if r["quantity"] == "<y_tip^2>"]
    assert row["se"] / row["theory"] < 0.0025, row
    assert abs(row["z"]) < 4, row
    assert summary["work"]["integrator"] == "EquilibriumSampler"


FLEXIBLE = """
[filament]
length = 10.0
elements = 40
[material]
model = "isotropic"
E = 6.06e5
nu = 0.3
[boundary]
kind = "free"
[run]
integrator = "equilibrium"
dt = "tau/10"
duration = "20000 tau"
equilibration = 0
[ensemble]
realizations = 4
seed = 5
executor = "serial"
[observe]
end_to_end = { every = "tau/10" }
"""


def test_summary_rows_of_a_flexible_free_filament_hold_the_exact_chain(tmp_path):
    """L = 4 lp (lp = EI/kT = 2.5 um): the <R>, Var R and <R^2> rows carry the
    exact discrete chain (Var R is 2.7 x the small-deflection series
    L^4/(180 lp^2) (1 - 3 L/(14 lp)) here) and agree."""
    summary = run_scene(FLEXIBLE, tmp_path / "flex.h5")
    rows = {r["quantity"]: r for r in summary["comparison"]}
    for q in ("<R>", "Var R", "<R^2>"):
        r = rows[q]
        assert "exact discrete chain" in r["note"], r
        assert r["se"] / r["theory"] < 0.01, r
        assert abs(r["z"]) < 4, r


HINGED_FLEXIBLE = """
title = "hinged, L = 2 lp"
[filament]
length = 10.0
elements = 10
[material]
model = "isotropic"
persistence_length = 5.0
nu = 0.3
[boundary]
kind = "hinged"
[run]
integrator = "equilibrium"
duration = "2000 tau"
dt = "tau/10"
[observe]
end_to_end = {}
[ensemble]
realizations = 4
"""


def test_summary_rows_of_a_flexible_hinged_filament_hold_the_exact_hinged_chain(tmp_path):
    """Hinged, L = 2 lp, through a scene: the <R>, Var R and <R^2> rows carry the exact
    hinged chain (docs/THEORY.md 10.6) and agree; <R^2> at SE <= 0.25 %."""
    summary = run_scene(HINGED_FLEXIBLE, tmp_path / "hinged.h5")
    rows = {r["quantity"]: r for r in summary["comparison"]}
    for q in ("<R>", "Var R", "<R^2>"):
        r = rows[q]
        assert "exact hinged chain" in r["note"], r
        assert abs(r["z"]) < 4, r
    assert rows["<R^2>"]["se"] / rows["<R^2>"]["theory"] < 0.0025, rows["<R^2>"]


def test_the_sampler_refuses_loads_it_would_ignore():
    """The sampler draws the unloaded chain's independent strains: a tip force given
    through the library API is refused, not silently dropped."""
    fil = microtubule(10.0, 10, boundary="grafted")
    loads = np.zeros(fil.reference_state().size)
    loads[-2] = 1.0
    with pytest.raises(ParameterError, match="unloaded chain"):
        BrownianFilament(fil, None, KT, EquilibriumSampler(), loads=loads, time_step=1e-4)


#: the sampler scene as a flexible isotropic grafted filament, with the default integrator
AUTO = (SCENE.replace('model = "transversely-isotropic"\nE1 = 1.3e9\nnu = 0.3\nchi = 6',
                      'model = "isotropic"\npersistence_length = 5.0\nnu = 0.3')
        .replace("elements = 20", "elements = 10").replace('integrator = "equilibrium"\n', "")
        .replace('dt = "tau/10"', 'dt = "tau/1000"').replace("10000 tau", "8000 tau"))


def test_auto_integrator_draws_the_exact_equilibrium_of_a_flexible_grafted_tip_cloud(tmp_path):
    """run.integrator = 'auto' (the default) on a flexible grafted filament that asks only
    for the tip cloud: the theta step would sample the rigid-constraint measure (+3.9 %
    tip <y^2> at L = 2 lp), so 'auto' runs the equilibrium sampler; the tip <y^2> holds
    the exact discrete chain within 4 SE at SE <= 0.25 %, and the step line says why."""
    from polyfem.scene import parse_scene

    point = parse_scene(AUTO).points[0]
    assert point.values["run"]["integrator"] == "equilibrium"
    assert "rigid-constraint" in point.integrator_reason
    summary = run_scene(AUTO, tmp_path / "auto.h5")
    (row,) = [r for r in summary["comparison"] if r["quantity"] == "<y_tip^2>"]
    assert row["se"] / row["theory"] <= 0.0025, row
    assert abs(row["z"]) < 4, row
    assert "run.integrator = 'auto'" in summary["work"]["integrator_settings"]["chosen_by"]


def test_auto_integrator_keeps_the_theta_step_where_it_is_exact_or_asked_for():
    """'auto' is the theta step for the stiff microtubule (whose scene keeps its canonical
    form: 'theta'), for a scene that measures a time correlation (an MSD), and for one
    that sets a theta-step key (run.theta); a flexible free filament with static
    observables only gets the sampler even where no note on its theta step fires."""
    from polyfem.scene import parse_scene

    stiff = parse_scene(AUTO.replace("persistence_length = 5.0", "persistence_length = 5000.0"))
    assert stiff.points[0].values["run"]["integrator"] == "theta"
    assert stiff.data["run"]["integrator"] == "theta"
    assert stiff.points[0].integrator_reason is None
    for extra in ("[observe.end_to_end_msd]\n", ""):
        text = AUTO + extra if extra else AUTO.replace("[run]\n", "[run]\ntheta = 0.9\n")
        if extra:
            text = text.replace('kind = "grafted"', 'kind = "free"')
        scene = parse_scene(text)
        assert scene.points[0].values["run"]["integrator"] == "theta", text
        assert scene.data["run"]["integrator"] == "theta"
    # ... but not for the free flexible filament without the MSD, whose kick is small
    # (0.09 element lengths) and whose theta step has the Fixman force: a flexible chain
    free = parse_scene(AUTO.replace('kind = "grafted"', 'kind = "free"')).points[0]
    assert free.values["run"]["integrator"] == "equilibrium"
    assert "a flexible filament" in free.integrator_reason


SHEAR_SOFT_MSD = """
title = "grafted chi = 6 microtubule with an MSD"
[filament]
length = 10.0
elements = 20
[material]
model = "transversely-isotropic"
chi = 6
[boundary]
kind = "grafted"
[run]
duration = "{duration} tau"
dt = "tau/{k}"
[ensemble]
realizations = 8
seed = 5
executor = "serial"
[observe]
end_to_end_msd = {{}}
"""


def test_auto_runs_the_metropolis_step_where_the_theta_step_would_thermalize_the_rotations():
    """A chi = 6 microtubule (rms thermal shear angle 0.18 rad per element) with an MSD:
    the theta step's default drag would relax the rotations in 10 dt, a friction that
    changes with dt, so 'auto' runs the Metropolis step with the physical Rayleigh drag
    and says why. Without the MSD (equilibrium only: thermalized rotations leave the
    Boltzmann distribution unchanged), with the paper's schedule, or with a rotational
    drag named, the theta step stays; an isotropic microtubule with an MSD keeps it too.
    Hinged ends take the Metropolis step as well (since 2026-12-25)."""
    from polyfem.scene import build_simulation, parse_scene

    scene = parse_scene(SHEAR_SOFT_MSD.format(duration=1, k=1000))
    point = scene.points[0]
    assert point.values["run"]["integrator"] == "metropolis"
    assert point.integrator_reason.startswith("rms thermal shear angle 0.18 rad per element")
    assert scene.data["run"]["integrator"] == "auto"
    sim = build_simulation(point)
    assert sim.model.drag.rotational == "rayleigh"
    assert "thermalize" in sim.model.integrator.describe()["chosen_by"]
    for change in (("end_to_end_msd = {}", "tip = {}"), ("chi = 6", "chi = 0"),
                   ("[run]\n", "[run]\nschedule = 'paper'\n"),
                   ("[boundary]", "[fluid]\nrotational_drag = 'rayleigh'\n[boundary]")):
        text = SHEAR_SOFT_MSD.format(duration=1, k=1000).replace(*change)
        if "paper" in change[1]:
            text = text.replace('dt = "tau/1000"\n', "")
        other = parse_scene(text)
        assert other.points[0].values["run"]["integrator"] == "theta", change
        assert other.data["run"]["integrator"] == "theta", change
    # hinged ends take it too (the chain proposal on the hinged states, docs/model.md 10.5)
    hinged = parse_scene(SHEAR_SOFT_MSD.format(duration=1, k=1000).replace(
        'kind = "grafted"', 'kind = "hinged"')).points[0]
    assert hinged.values["run"]["integrator"] == "metropolis"
    assert build_simulation(hinged).model.proposal_used == "hinged-manifold"
    # where 'auto' keeps the thermalized theta step with an MSD (the paper's schedule),
    # check says so
    from polyfem.scene.builders import step_advice

    paper = parse_scene(SHEAR_SOFT_MSD.format(duration=1, k=1000).replace(
        "[run]\n", "[run]\nschedule = 'paper'\n").replace('dt = "tau/1000"\n', "")).points[0]
    assert paper.values["run"]["integrator"] == "theta"
    assert any("thermalizes the rotations" in a and "depends on dt" in a
               for a in step_advice(paper))
    assert not any("thermalizes" in a for a in step_advice(parse_scene(
        SHEAR_SOFT_MSD.format(duration=1, k=1000).replace("end_to_end_msd = {}", "tip = {}")
    ).points[0]))


@pytest.mark.long
def test_the_shear_soft_msd_that_auto_runs_does_not_depend_on_dt(tmp_path):
    """The point of the rule above, measured: grafted chi = 6, L = 10 um, N = 20, the
    end-to-end MSD at 0.01 and 0.1 tau_c at dt = tau_c/1000 and tau_c/2000 (8 x 400 and
    8 x 200 tau_c, ~110 s). With 'auto' (the Metropolis step, Rayleigh drag) the two agree
    within 4 SE of their difference (-0.2 +- 2.8 % and -1.0 +- 3.4 % when measured); the
    theta step's thermalized rotations moved the 0.01 tau_c lag by +23 % (z ~ 9), so this
    test fails on that friction. The equilibrium of the same step is held at SE <= 0.25 %
    in tests/test_metropolis.py."""
    runs = [run_scene(SHEAR_SOFT_MSD.format(duration=400000 // k, k=k), tmp_path / f"m{k}.h5")
            for k in (1000, 2000)]
    for run in runs:
        assert run["work"]["integrator_settings"]["integrator"] == "metropolis"
    for lag in (0.01, 0.1):
        vals = []
        for run in runs:
            m, tau = run["end_to_end_msd"], run["tau_c"]
            i = int(np.argmin(np.abs(np.asarray(m["t"]) - lag * tau)))
            assert abs(m["t"][i] / (lag * tau) - 1) < 0.1
            vals.append((m["value"][i], m["se"][i]))
        (a, sa), (b, sb) = vals
        assert abs(a - b) < 4 * math.hypot(sa, sb), (lag, a, b, sa, sb)
        assert math.hypot(sa, sb) / a < 0.05, (lag, sa / a, sb / b)


def test_the_tip_x_variance_row_includes_the_axial_strains_that_the_step_samples():
    """Var x_tip of a short grafted microtubule (L = 3 um: the stretch kT L/EA is ~10 % of
    it) from 2e6 exact draws: within 4 SE (SE <= 0.25 %) of the summary's reference, the
    exact chain with its axial strains, and far from the chain without them; the
    summary's row uses the former for the steps that sample those strains."""
    from polyfem.compare import tip_predictions

    fil = microtubule(3.0, 10, boundary="grafted")
    model = BrownianFilament(fil, kT=KT, integrator=EquilibriumSampler(), time_step=1e-4)
    gen = np.random.default_rng(11)
    x = np.concatenate([model.equilibrium_samples(gen, 250_000)[:, 3 * fil.elements]
                        for _ in range(8)])
    tt = tip_predictions(3.0, fil.elements, fil.bending_stiffness, fil.shear_stiffness,
                         fil.axial_stiffness, KT)
    d2 = (x - x.mean()) ** 2
    var, se = d2.mean(), d2.std() / np.sqrt(d2.size)
    reference = tt["x_var"] + tt["x_var_stretch"]
    assert se / reference <= 0.0025
    assert abs(var - reference) < 4 * se, (var, reference, se)
    assert abs(var - tt["x_var"]) > 8 * se
