"""Hinged 3-D ends through scenes (boundary.kind = 'hinged' with filament.dimension = 3:
node 0 a ball joint, node N held in y and z, every rotation free; polyfem.rod3d's
'hinged-twist-free'): the exact hinged equilibrium (independence Metropolis on the free
chain weighted by 1/R^2) and the Metropolis-adjusted steps (the chain proposal along the
hinged chart by default, docs/model3d.md section 3.3, and the Newton step), their summary rows
against the oracle polyfem.theory.chain3d.hinged_chain_statistics (docs/model3d.md
section 4.1)."""
import numpy as np
import pytest
from conftest import refused_line

from polyfem.errors import ParameterError
from polyfem.rod3d import Rod3D
from polyfem.rod3d.equilibrium import hinged_chain, hinged_proposals
from polyfem.run import run_scene
from polyfem.scene import build_task, parse_scene
from polyfem.theory import chain3d

HINGED_ACTIN_3D = """
title = "hinged actin-like filament in 3-D, L = lp"
[filament]
dimension = 3
length = 17.0
elements = 10
[section]
shape = "circle"
outer_radius = 0.0035
[material]
model = "isotropic"
persistence_length = 17.0
nu = 0.3
[fluid]
rotational_drag = "element"
[boundary]
kind = "hinged"
[run]
integrator = "equilibrium"
dt = "tau/100"
duration = "1000 tau"
[ensemble]
realizations = 4
seed = 11
executor = "serial"
[observe]
end_to_end = {}
tip = {}
"""


def _rows(summary):
    return {r["quantity"]: r for r in summary["comparison"]}


def test_hinged_3d_scene_maps_to_the_twist_free_rod_and_the_manifold_step():
    s = parse_scene(HINGED_ACTIN_3D.replace('integrator = "equilibrium"',
                                            'integrator = "metropolis"')
                    .replace('dt = "tau/100"', 'dt = "1e-6 tau"'))
    task = build_task(s.points[0])
    assert task.rod.boundary == "hinged-twist-free"
    assert s.points[0].physics["proposal"] == "hinged-manifold"
    assert task.resolved_proposal == "hinged-manifold"
    newton = parse_scene(HINGED_ACTIN_3D.replace(
        'integrator = "equilibrium"', 'integrator = "metropolis"\nproposal = "newton"')
        .replace('dt = "tau/100"', 'dt = "1e-6 tau"'))
    assert build_task(newton.points[0]).resolved_proposal == "newton"


def test_a_hinged_3d_step_that_would_not_move_is_refused_before_any_work(tmp_path, capsys,
                                                                       monkeypatch):
    """L = lp at tau_c/100, run.proposal = 'newton': the Newton proposal's pilot (50 steps
    from an exact hinged state) accepts none. `run` and `check` refuse the scene in one line naming run.dt and
    run.integrator = 'equilibrium', exit 2, and `run` leaves no results file. The
    refusal's claim, checked with the guard switched off: a realization of 20 steps
    records one state throughout (its MSD is 0 at every lag), and the summary says that
    the acceptance is low."""
    from polyfem.cli import format_summary
    from polyfem.scene import builders3d

    text = (HINGED_ACTIN_3D.replace('integrator = "equilibrium"',
                                    'integrator = "metropolis"\nequilibration = "0 tau"\n'
                                    'proposal = "newton"')
            .replace('duration = "1000 tau"', 'duration = "0.2 tau"')
            .replace("realizations = 4", "realizations = 1")
            .replace("end_to_end = {}\ntip = {}\n", "end_to_end_msd = {}\n"))
    path, out = tmp_path / "stuck.toml", tmp_path / "stuck.h5"
    path.write_text(text)
    err = refused_line(path, out, capsys)
    assert "run.dt = " in err and "a pilot of 50 Metropolis steps" in err, err
    assert "accepted 0.00" in err and "run.integrator = 'equilibrium'" in err, err
    monkeypatch.setattr(builders3d, "metropolis_pilot_advice", lambda point, sim: None)
    task = build_task(parse_scene(text).points[0])
    r = task.run(0, np.random.SeedSequence(1))
    assert int(r["stats.accepted"]) == 0 and int(r["stats.steps"]) == 20
    assert r["end_to_end_msd.msd"].size > 3 and np.all(r["end_to_end_msd.msd"] == 0.0)
    summary = run_scene(text, out)
    assert "note: acceptance 0 < 0.98: a rejected step does not move" in format_summary(summary)


def test_hinged_3d_chain_proposal_is_refused_in_one_line():
    with pytest.raises(ParameterError, match="run.proposal: 'chain' needs free or grafted "
                       "ends; hinged 3-D ends are stepped by 'hinged-manifold'"):
        parse_scene(HINGED_ACTIN_3D.replace('integrator = "equilibrium"',
                                            'integrator = "metropolis"\nproposal = "chain"'))
    for proposal, kind in (("hinged-chain", "free"), ("hinged-manifold", "grafted")):
        with pytest.raises(ParameterError, match=f"run.proposal: '{proposal}' needs hinged "
                           "ends; free and grafted 3-D ends are stepped by 'chain'"):
            parse_scene(HINGED_ACTIN_3D.replace('integrator = "equilibrium"',
                                                'integrator = "metropolis"\n'
                                                f'proposal = "{proposal}"')
                        .replace('kind = "hinged"', f'kind = "{kind}"'))


def test_simulator_hinged_states_meet_the_constraints():
    """The simulator's own hinged draws: node 0 at the origin, node N on the x axis, unit
    quaternions; both chord directions occur."""
    rod = Rod3D(2.0, 6, (50.0, 20.0, 30.0, 0.3, 0.4, 0.8), boundary="hinged-twist-free")
    x, q, r = hinged_proposals(rod, 0.1, 2000, np.random.default_rng(0))
    assert np.all(x[:, 0] == 0.0) and np.all(x[:, -1, 1:] == 0.0)
    assert np.allclose(np.abs(x[:, -1, 0]), r, rtol=1e-12)
    assert np.allclose(np.linalg.norm(q, axis=2), 1.0)
    assert 0.45 < np.mean(x[:, -1, 0] > 0) < 0.55
    with pytest.raises(ParameterError, match="hinged sampler needs 'hinged-twist-free'"):
        hinged_chain(Rod3D(2.0, 6, (50.0, 20.0, 30.0, 0.3, 0.4, 0.8), boundary="hinged"), 0.1,
                     5, np.random.default_rng(0))


def test_hinged_3d_equilibrium_scene_holds_the_exact_hinged_chain(tmp_path):
    """L = lp (actin-like, N = 10), 4 x 1e5 records of the independence-Metropolis chain:
    <R^2>, <R>, Var R and the tip twist <phi^2> within 4 SE of the oracle rows, SE on
    <R^2> <= 0.25 %. Power: the free chain's <R^2> is far outside (the weight 1/R^2 moves
    it by several per cent)."""
    s = run_scene(HINGED_ACTIN_3D, tmp_path / "hinged.h5")
    rows = _rows(s)
    for name in ("<R^2>", "<R>", "Var R", "<phi_tip^2> (twist)"):
        assert abs(rows[name]["z"]) < 4, rows[name]
    e2e = s["end_to_end"]
    assert e2e["mean_square_se"] / e2e["mean_square"] < 0.0025
    ph = s["physics"]
    free = chain3d.free_chain_mean_square_end_to_end(ph["elements"], ph["length"], ph["kT"],
                                                     ph["stiffness_3d"])
    assert abs(free - e2e["mean_square"]) > 20 * e2e["mean_square_se"]
    assert 0.5 < s["work"]["acceptance_rate"] < 1.0
    assert "<y_tip^2>" not in rows


@pytest.mark.slow
def test_hinged_3d_metropolis_scene_keeps_the_exact_hinged_chain():
    """The Metropolis-adjusted Newton step at L = lp (N = 10, dt = 1e-6 tau_c, where it
    accepts ~0.86 of the proposals; at 1e-5 tau_c 0.10, at 1e-2 tau_c none: docs/model3d.md
    section 3), 16 realizations of 200 steps from exact hinged states (~15 s): the means of
    R^2, R and the tip twist^2 over the realizations within 4 SE of the oracle
    (compare.chain3d_hinged_statistics). Power, stated plainly: the run barely moves from
    its 16 independent starts, so the SE (the spread of the 16 realization means, ~7 % on
    <R^2>; the summary's own SEs are flagged unreliable for such short series) is that of
    16 exact draws; the test guards that the scene runs the Newton step on the twist-free
    rod and that the step does not drive the states away from the equilibrium."""
    from polyfem.compare import chain3d_hinged_statistics

    text = (HINGED_ACTIN_3D.replace('integrator = "equilibrium"',
                                    'integrator = "metropolis"\nequilibration = "0 tau"\n'
                                    'proposal = "newton"')
            .replace('dt = "tau/100"', 'dt = "1e-6 tau"')
            .replace('duration = "1000 tau"', 'duration = "2e-4 tau"'))
    point = parse_scene(text).points[0]
    task = build_task(point)
    assert task.describe()["proposal"] == "newton"
    seeds = np.random.SeedSequence(5).spawn(16)
    results = [task.run(i, seed) for i, seed in enumerate(seeds)]
    acc = sum(int(r["stats.accepted"]) for r in results) / sum(int(r["stats.steps"])
                                                                for r in results)
    assert acc > 0.6, acc
    ph = point.physics
    exact = chain3d_hinged_statistics(ph["length"], ph["elements"], ph["kT"],
                                      ph["stiffness_3d"])
    for key, values in (("mean_square", [np.mean(r["end_to_end.R"] ** 2) for r in results]),
                        ("mean", [np.mean(r["end_to_end.R"]) for r in results]),
                        ("twist_mean_square", [np.mean(r["tip.twist"] ** 2) for r in results])):
        v = np.asarray(values)
        se = v.std(ddof=1) / np.sqrt(v.size)
        assert abs(v.mean() - exact[key]) < 4 * np.hypot(se, exact[key + "_se"]), \
            (key, v.mean(), se, exact[key])


def _hinged_microtubule_3d():
    """The free 3-D microtubule scene of tests/test_rod3d_end_to_end_msd.py made hinged, with
    every step key at its default, dt = tau_c/100, 2 x 2 tau_c, <R> and the MSD observed."""
    from test_rod3d_end_to_end_msd import FREE_MICROTUBULE_3D

    return (FREE_MICROTUBULE_3D.replace('kind = "free"', 'kind = "hinged"')
            .replace('integrator = "metropolis"\n', '').replace('dt = "tau/50"', 'dt = "tau/100"')
            .replace('duration = "40 tau"', 'duration = "2 tau"')
            .replace("realizations = 4", "realizations = 2")
            .replace("end_to_end_msd = {}", "end_to_end = {}\nend_to_end_msd = {}"))


def test_hinged_3d_microtubule_with_an_msd_runs_the_manifold_step(tmp_path, capsys):
    """A hinged microtubule with an MSD at tau_c/100, the spin drag, every default: `check`
    passes (the Newton proposal's pilot accepted none of these steps), the run takes the
    manifold step, accepts > 0.9 of its steps (docs/model3d.md section 3.4; the chart's
    step accepted ~0.8 here), and the summary's step line names it. Mechanics only: the
    equilibrium of this step is tested in tests/test_rod3d_hinged_manifold.py."""
    from polyfem.cli import format_summary, main

    text = _hinged_microtubule_3d()
    path = tmp_path / "hmt.toml"
    path.write_text(text)
    assert main(["check", str(path)]) == 0
    assert "proposal 'hinged-manifold'" in capsys.readouterr().out
    summary = run_scene(text, tmp_path / "hmt.h5")
    text = format_summary(summary)
    assert "proposal hinged-manifold" in text
    assert summary["work"]["acceptance_rate"] > 0.9
    rows = _rows(summary)
    assert "exact hinged 3-D chain" in rows["<R^2>"]["note"]
