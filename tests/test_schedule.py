"""Time schedules: the constant one and the seed paper's variable stepping."""
import numpy as np
import pytest

from polyfem import theory
from polyfem.dynamics.schedule import ConstantSchedule, PaperSchedule
from polyfem.errors import ParameterError


def test_paper_schedule_equilibrates_coarsely_then_grows_the_step_tenfold_per_decade():
    tau = 0.1
    segs = PaperSchedule.paper(tau).segments()
    assert not segs[0].collect and segs[0].dt == pytest.approx(tau / 100)
    assert segs[0].duration == pytest.approx(tau)
    collect = [s for s in segs if s.collect]
    dts = [s.dt for s in collect]
    assert dts[:4] == pytest.approx([1e-5 * tau, 1e-4 * tau, 1e-3 * tau, 1e-2 * tau])
    assert all(s.steps == 90 for s in collect[:3])
    total = sum(s.duration for s in collect)
    assert 29 * tau <= total < 29 * tau + collect[-1].dt  # ends within one largest step
    # log-spaced sample times: ~90 per decade from 1e-5 tau on
    t = np.cumsum(np.concatenate([np.full(s.steps, s.dt) for s in collect]))
    per_decade = [np.sum((t >= 10.0 ** k * tau) & (t < 10.0 ** (k + 1) * tau)) for k in (-4, -3, -2)]
    assert all(80 <= n <= 100 for n in per_decade), per_decade


def test_constant_schedule_needs_whole_steps_and_names_the_parameter():
    s = ConstantSchedule(1e-3, 1.0, equilibration=0.05).segments()
    assert [(x.steps, x.collect) for x in s] == [(50, False), (1000, True)]
    with pytest.raises(ParameterError, match="run.duration"):
        ConstantSchedule(3e-4, 1e-3).segments()
    with pytest.raises(ParameterError, match="run.dt"):
        ConstantSchedule(-1.0, 1.0)


def test_paper_schedule_single_origin_msd_follows_theory():
    """Hinged L = 20 um with the paper's variable steps and its one-time-origin
    MSD (128 realizations, equilibrium start, exact tau_1): at 12 log-spaced
    sample times from 1e-3 to 20 tau, within 4 SE of the mode sum for the
    local step (each realization's squared increment is chi^2-like, so the
    SE needs many realizations to be trustworthy)."""
    from conftest import KT, microtubule_material

    from polyfem.beam import Filament
    from polyfem.dynamics.drag import default_drag, slender_body_drag
    from polyfem.dynamics.integrator import ThetaMethod
    from polyfem.dynamics.model import BrownianFilament
    from polyfem.ensemble import run_ensemble
    from polyfem.observables import EndToEndMSD
    from polyfem.simulation import Simulation

    fil = Filament(20.0, 20, microtubule_material(), boundary="hinged")
    zeta = slender_body_drag(1e-3, 20.0, fil.section.diameter)
    tau = theory.longest_relaxation_time("hinged", 20.0, fil.bending_stiffness, zeta)
    sched = PaperSchedule.paper(tau)
    model = BrownianFilament(fil, default_drag(fil, KT, sched.coarse_dt, coefficient=zeta), KT,
                             ThetaMethod(), threads=True)
    sim = Simulation(model, sched, [EndToEndMSD(estimator="single-origin")])
    res = run_ensemble(sim, 128, seed=17)
    msd = sim.summarize(res.results)["end_to_end_msd"]
    t, value, se = (np.asarray(msd[k]) for k in ("t", "value", "se"))
    picks = [int(np.argmin(np.abs(t - x * tau))) for x in np.logspace(-3, np.log10(20), 12)]
    sel = np.zeros(t.size, dtype=bool)
    sel[picks] = True
    # the local step of each sample time (the theory of the step that produced it)
    segs = [s for s in sched.segments() if s.collect]
    ends = np.cumsum([s.duration for s in segs])
    local_dt = np.array([segs[min(np.searchsorted(ends, x - 1e-15), len(segs) - 1)].dt for x in t[sel]])
    expected = np.array([theory.end_to_end_msd([x], "hinged", 20.0, fil.bending_stiffness, zeta, KT,
                                               time_step=d)[0] for x, d in zip(t[sel], local_dt)])
    z = (value[sel] - expected) / se[sel]
    assert np.all(np.abs(z) < 4), (t[sel][np.abs(z) >= 4] / tau, z[np.abs(z) >= 4])
