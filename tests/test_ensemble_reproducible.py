"""The same seed gives the same numbers on every executor, and an interrupted run
resumes to the identical final result (issue 4, items 4 and 5), with the real model."""
import os

import numpy as np
import pytest
from conftest import KT, microtubule_material
from simulation import quiet

from polyfem.beam import Filament
from polyfem.dynamics.drag import default_drag
from polyfem.dynamics.integrator import ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.dynamics.schedule import ConstantSchedule
from polyfem.ensemble import RealizationError, run_ensemble
from polyfem.observables import EndToEndMSD, TipPosition
from polyfem.simulation import Simulation
from polyfem.store import Store

quiet()


def small_simulation(chi=6):
    fil = Filament(5.0, 10, microtubule_material(chi), boundary="grafted")
    dt = 2e-4
    model = BrownianFilament(fil, default_drag(fil, KT, dt), KT, ThetaMethod())
    return Simulation(model, ConstantSchedule(dt, 600 * dt, equilibration=50 * dt),
                      [TipPosition(every=5 * dt), EndToEndMSD()])


def assert_identical(a, b):
    assert [r.keys() for r in a] == [r.keys() for r in b]
    for ra, rb in zip(a, b):
        for k in ra:
            if k == "stats.wall_time":
                continue
            assert np.array_equal(np.asarray(ra[k]), np.asarray(rb[k])), k


def test_same_seed_gives_bitwise_identical_results_serially_in_processes_and_on_dask():
    from distributed import Client, LocalCluster

    sim = small_simulation()
    serial = run_ensemble(sim, 4, seed=42, executor="serial").results
    procs = run_ensemble(sim, 4, seed=42, executor="processes", workers=2).results
    assert_identical(serial, procs)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=":0") as cluster, Client(cluster) as client:
        dask = run_ensemble(sim, 4, seed=42, executor=client).results
    assert_identical(serial, dask)
    # and the numbers are not trivially equal: different seeds differ
    other = run_ensemble(sim, 1, seed=43, min_realizations=1).results
    assert not np.array_equal(other[0]["tip.y"], serial[0]["tip.y"])


class FailOnce:
    """Wraps a simulation and raises inside realization ``index`` while ``flag`` exists."""

    def __init__(self, sim, index, flag):
        self.sim, self.index, self.flag = sim, index, flag

    def run(self, index, seed):
        if index == self.index and os.path.exists(self.flag):
            raise FloatingPointError("simulated crash half way through the ensemble")
        return self.sim.run(index, seed)


def test_killed_run_resumes_to_the_identical_result(tmp_path):
    sim = small_simulation()
    flag = tmp_path / "crash"
    flag.write_text("1")
    path = tmp_path / "out.h5"
    with Store.create(path, "scene", "0" * 64, 7) as store:
        with pytest.raises(RealizationError) as err:
            run_ensemble(FailOnce(sim, 3, str(flag)), 6, seed=7, store=store.point(0))
        assert err.value.index == 3
        assert store.point(0).completed_indices() == [0, 1, 2]
    flag.unlink()
    with Store.open(path, "a", scene_hash="0" * 64, seed=7) as store:
        resumed = run_ensemble(FailOnce(sim, 3, str(flag)), 6, seed=7, store=store.point(0))
    uninterrupted = run_ensemble(sim, 6, seed=7)
    assert resumed.reused == 3 or len(resumed.reused) == 3
    assert_identical(resumed.results, uninterrupted.results)
