"""Ensembles: bitwise reproducible across executors, resumable, deterministic stopping."""
import io
import os
import time

import h5py
import numpy as np
import pytest

from polyfem.ensemble import (
    EnsembleResult,
    RealizationError,
    paper_rule,
    run_ensemble,
    target_error_rule,
    tqdm_progress,
)
from polyfem.errors import ParameterError
from polyfem.seeding import point_seed, realization_seeds
from polyfem.store import Store, sha256_hex

HASH = sha256_hex("random walk test scene")
SEED = 20240509


# ---------------------------------------------------------------------------
# dummy tasks (module level: picklable, importable in spawned workers)
# ---------------------------------------------------------------------------
class RandomWalk:
    """A 2-D random walk of ``steps`` Gaussian steps (um), one per realization."""

    def __init__(self, steps=3000, sleep_s=0.0):
        self.steps = steps
        self.sleep_s = sleep_s

    def run(self, index, seed):
        rng = np.random.default_rng(seed)
        path = np.cumsum(rng.normal(size=(self.steps, 2)), axis=0)
        if self.sleep_s:
            # uneven durations so that realizations finish out of order
            time.sleep(self.sleep_s * (1 + (7 * index) % 3))
        return {"path_um": path,
                "msd_um2": float(np.sum(path[-1] ** 2)),
                "max_x_step": int(np.argmax(path[:, 0])),
                "index": index}


class FailOnce(RandomWalk):
    """A random walk that raises at realization ``fail_at`` while ``flag`` exists."""

    def __init__(self, flag, fail_at, steps=3000, sleep_s=0.0):
        super().__init__(steps, sleep_s)
        self.flag = str(flag)
        self.fail_at = fail_at

    def run(self, index, seed):
        if index == self.fail_at and os.path.exists(self.flag):
            raise FloatingPointError(f"simulated blow-up at realization {index}")
        return super().run(index, seed)


class MustNotRun:
    def run(self, index, seed):  # pragma: no cover - reaching it is the failure
        raise AssertionError("work started before the arguments were checked")


class BadOutput:
    def run(self, index, seed):
        return {"label": "not a number"}


def assert_bitwise_equal(a, b):
    """Two lists of results (dicts) are identical: same keys, dtypes, shapes and bytes."""
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert list(ra) == list(rb)
        for key in ra:
            x, y = np.asarray(ra[key]), np.asarray(rb[key])
            assert x.dtype == y.dtype and x.shape == y.shape, key
            assert x.tobytes() == y.tobytes(), key
            assert type(ra[key]) is type(rb[key]), key


@pytest.fixture(scope="module")
def reference():
    return run_ensemble(RandomWalk(), 8, SEED)


@pytest.fixture(scope="module")
def dask_client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                       dashboard_address=":0")
    client = distributed.Client(cluster)
    yield client
    client.close()
    cluster.close()


def make_store(path, **kw):
    return Store.create(path, "# random walk\nsteps = 3000\n", HASH, SEED, {}, **kw)


# ---------------------------------------------------------------------------
# reproducibility across executors
# ---------------------------------------------------------------------------
def test_serial_ensemble_uses_realization_seeds_in_index_order(reference):
    seeds = realization_seeds(SEED, 8)
    assert reference.indices == list(range(8))
    assert reference.executor == "serial" and reference.workers == 1
    for i, r in enumerate(reference.results):
        assert r["index"] == i
        direct = RandomWalk().run(i, seeds[i])["path_um"]
        assert np.array_equal(r["path_um"], direct)
    assert isinstance(reference.results[0]["msd_um2"], np.float64)
    assert reference.stack("path_um").shape == (8, 3000, 2)


def test_two_processes_give_bitwise_the_serial_results(reference):
    res = run_ensemble(RandomWalk(sleep_s=0.01), 8, SEED, executor="processes", workers=2)
    assert res.executor == "processes" and res.workers == 2
    assert res.indices == reference.indices
    assert_bitwise_equal(res.results, reference.results)


def test_dask_local_cluster_gives_bitwise_the_serial_results(reference, dask_client):
    res = run_ensemble(RandomWalk(sleep_s=0.01), 8, SEED, executor=dask_client)
    assert res.executor.startswith("dask:") and res.workers == 2
    assert_bitwise_equal(res.results, reference.results)


def test_dask_scheduler_address_is_accepted(reference, dask_client):
    res = run_ensemble(RandomWalk(), 3, SEED, executor=dask_client.scheduler.address)
    assert_bitwise_equal(res.results, reference.results[:3])


def test_different_seed_gives_different_walks(reference):
    other = run_ensemble(RandomWalk(), 2, SEED + 1)
    assert not np.array_equal(other.results[0]["path_um"], reference.results[0]["path_um"])


def test_sweep_point_streams_are_used_through_the_store(tmp_path):
    with make_store(tmp_path / "sweep.h5", points=[{"a": 1}, {"a": 2}]) as s:
        r0 = run_ensemble(RandomWalk(), 2, store=s.point(0))
        r1 = run_ensemble(RandomWalk(), 2, store=s.point(1))
    direct = run_ensemble(RandomWalk(), 2, point_seed(SEED, 1))
    assert_bitwise_equal(r1.results, direct.results)
    assert not np.array_equal(r0.results[0]["path_um"], r1.results[0]["path_um"])


# ---------------------------------------------------------------------------
# streaming to a store, failure and resume
# ---------------------------------------------------------------------------
def test_results_stream_to_the_store_with_timing(tmp_path, reference):
    with make_store(tmp_path / "out.h5") as s:
        res = run_ensemble(RandomWalk(), 8, store=s)
        p = s.point(0)
        assert p.completed_indices() == list(range(8)) and p.used_indices() == list(range(8))
        stored = [p.read_realization(i).arrays for i in range(8)]
        (timing,) = p.read_timing()
        r5 = p.read_realization(5)
    assert_bitwise_equal(stored, reference.results)
    assert_bitwise_equal(res.results, reference.results)
    assert timing["status"] == "completed" and timing["realizations_computed"] == 8
    assert timing["executor"] == "serial" and timing["wall_s"] > 0
    assert r5.attrs["elapsed_s"] > 0 and list(r5.attrs["seed_spawn_key"]) == [5]


@pytest.mark.parametrize("executor", ["serial", "processes"])
def test_interrupted_run_resumes_to_the_uninterrupted_result(tmp_path, reference, executor):
    flag = tmp_path / "fail.flag"
    flag.touch()
    path = tmp_path / "out.h5"
    task = FailOnce(flag, fail_at=5, sleep_s=0.01)
    workers = 2 if executor == "processes" else None
    with make_store(path) as s:
        with pytest.raises(RealizationError, match="realization 5 failed: FloatingPointError: "
                                                   "simulated blow-up") as err:
            run_ensemble(task, 8, store=s, executor=executor, workers=workers)
        assert err.value.index == 5 and isinstance(err.value.__cause__, FloatingPointError)
        assert "simulated blow-up" in err.value.remote_traceback
        done = s.point(0).completed_indices()
        assert s.point(0).read_timing()[-1]["status"] == "failed"
    if executor == "serial":
        assert done == [0, 1, 2, 3, 4]  # exactly the realizations that finished
    else:
        assert set(range(5)) <= set(done) and 5 not in done
    # what is on disk is right, bitwise
    with Store.open(path) as s:
        assert_bitwise_equal([s.point(0).read_realization(i).arrays for i in done],
                             [reference.results[i] for i in done])
    flag.unlink()
    with Store.open(path, "a", scene_hash=HASH, seed=SEED) as s:
        res = run_ensemble(task, 8, store=s, executor=executor, workers=workers)
        assert s.point(0).completed_indices() == list(range(8))
    assert res.reused == done and sorted(res.computed + res.reused) == list(range(8))
    assert_bitwise_equal(res.results, reference.results)


def test_half_written_realization_is_ignored_and_redone(tmp_path, reference):
    path = tmp_path / "out.h5"
    with make_store(path) as s:
        run_ensemble(RandomWalk(), 4, store=s)
    with h5py.File(path, "r+") as f:  # a crash while realization 4 was being written
        g = f["points/0/realizations"].create_group("000004")
        g.create_dataset("path_um", data=np.zeros((3000, 2)))
    with Store.open(path, "a") as s:
        assert s.point(0).completed_indices() == [0, 1, 2, 3]
        res = run_ensemble(RandomWalk(), 6, store=s)
        assert s.point(0).completed_indices() == list(range(6))
        assert s.point(0).incomplete_indices() == []
    assert res.reused == [0, 1, 2, 3] and res.computed == [4, 5]
    assert_bitwise_equal(res.results, reference.results[:6])


def test_fully_stored_ensemble_is_read_back_without_starting_workers(tmp_path, reference):
    with make_store(tmp_path / "out.h5") as s:
        run_ensemble(RandomWalk(), 8, store=s)
        res = run_ensemble(MustNotRun(), 8, store=s, executor="processes", workers=2)
    assert res.workers == 0 and res.computed == [] and res.reused == list(range(8))
    assert_bitwise_equal(res.results, reference.results)


def test_failure_is_reported_from_dask_too(tmp_path, dask_client):
    flag = tmp_path / "fail.flag"
    flag.touch()
    with pytest.raises(RealizationError, match="realization 2 failed: FloatingPointError"):
        run_ensemble(FailOnce(flag, fail_at=2), 6, SEED, executor=dask_client)


def test_failure_beyond_the_stopping_point_does_not_matter(tmp_path):
    flag = tmp_path / "fail.flag"
    flag.touch()
    rule = lambda results: len(results) >= 3  # noqa: E731 - evaluated in this process
    for executor, workers in (("serial", None), ("processes", 2)):
        res = run_ensemble(FailOnce(flag, fail_at=4, sleep_s=0.01), 8, SEED,
                           executor=executor, workers=workers, stop_rule=rule,
                           max_in_flight=6)
        assert res.indices == [0, 1, 2] and res.stopped_by_rule


def test_bad_task_output_is_a_realization_error():
    with pytest.raises(RealizationError, match="realization 0 failed: TypeError: .*'label'"):
        run_ensemble(BadOutput(), 2, SEED)


# ---------------------------------------------------------------------------
# stopping rules
# ---------------------------------------------------------------------------
def final_msd(result):
    return result["msd_um2"]


def test_stop_rule_gives_the_same_used_set_serially_and_in_processes(tmp_path):
    rule = target_error_rule(final_msd, 0.25)
    serial = run_ensemble(RandomWalk(), 60, SEED, stop_rule=rule, min_realizations=5)
    assert serial.stopped_by_rule and 5 <= len(serial) < 60
    k = len(serial)
    # the first prefix on which the rule holds, evaluated in index order
    for m in range(5, k):
        assert not target_error_rule(final_msd, 0.25)(serial.results[:m])
    assert target_error_rule(final_msd, 0.25)(serial.results)
    with make_store(tmp_path / "out.h5") as s:
        par = run_ensemble(RandomWalk(sleep_s=0.01), 60, store=s, executor="processes",
                           workers=2, stop_rule=target_error_rule(final_msd, 0.25),
                           min_realizations=5)
        p = s.point(0)
        assert p.used_indices() == list(range(k))
        stored_unused = sorted(set(p.completed_indices()) - set(range(k)))
        assert s.point(0).read_timing()[-1]["realizations_used"] == k
    assert par.indices == serial.indices and par.stopped_by_rule
    assert_bitwise_equal(par.results, serial.results)
    assert par.unused == stored_unused  # finished anyway: stored, marked unused
    assert all(i >= k for i in par.unused)


def test_paper_rule_stops_where_the_running_mean_settles():
    res = run_ensemble(RandomWalk(steps=200), 200, SEED,
                       stop_rule=paper_rule(final_msd, window=5, tolerance=0.03))
    values = [final_msd(r) for r in res.results]
    running = np.cumsum(values) / np.arange(1, len(values) + 1)
    changes = np.abs(np.diff(running[-6:])) / running[-6:-1]
    assert res.stopped_by_rule and np.all(changes < 0.03)
    assert len(res) < 200


def test_stop_rule_on_a_resumed_run_uses_the_same_prefix(tmp_path):
    serial = run_ensemble(RandomWalk(), 60, SEED, stop_rule=target_error_rule(final_msd, 0.25),
                          min_realizations=5)
    with make_store(tmp_path / "out.h5") as s:
        run_ensemble(RandomWalk(), 3, store=s)  # a first, short session
        res = run_ensemble(RandomWalk(), 60, store=s, min_realizations=5,
                           stop_rule=target_error_rule(final_msd, 0.25))
    assert res.indices == serial.indices and res.reused == [0, 1, 2]
    assert_bitwise_equal(res.results, serial.results)


def test_on_result_sees_used_realizations_in_index_order():
    seen = []
    res = run_ensemble(RandomWalk(sleep_s=0.005), 6, SEED, executor="processes", workers=2,
                       on_result=lambda i, r: seen.append((i, int(r["index"]))),
                       stop_rule=lambda results: len(results) == 4)
    assert seen == [(0, 0), (1, 1), (2, 2), (3, 3)] and res.indices == [0, 1, 2, 3]


# ---------------------------------------------------------------------------
# progress
# ---------------------------------------------------------------------------
def test_progress_callback_counts_realizations_and_time():
    calls = []
    run_ensemble(RandomWalk(), 5, SEED, progress=lambda *a: calls.append(a))
    assert [c[0] for c in calls] == [0, 1, 2, 3, 4, 5]
    assert all(c[1] == 5 for c in calls)
    assert all(b[2] >= a[2] for a, b in zip(calls, calls[1:]))


def test_tqdm_progress_shows_done_and_total():
    out = io.StringIO()
    bar = tqdm_progress(file=out, mininterval=0)
    run_ensemble(RandomWalk(steps=10), 6, SEED, progress=bar)
    text = out.getvalue()
    assert "6/6" in text and "realizations" in text


# ---------------------------------------------------------------------------
# bad arguments: refused before any work
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, message", [
    ({"realizations": 0}, r"realizations must be an integer in \[1, 1000000\]; got 0"),
    ({"realizations": 2.5}, "realizations must be an integer"),
    ({"executor": "threads"}, "executor must be one of 'serial', 'processes', 'dask'"),
    ({"executor": 3}, "executor must be one of"),
    ({"executor": "processes", "workers": 0}, r"workers must be an integer in \[1, 4096\]"),
    ({"executor": "processes", "workers": "2"}, "workers must be an integer"),
    ({"workers": 2}, "workers must be 1 .* for the serial executor; got 2"),
    ({"min_realizations": 5}, r"min_realizations must be an integer in \[1, 3\]"),
    ({"stop_rule": 3}, "stop_rule must be callable"),
    ({"progress": "tqdm"}, "progress must be callable"),
    ({"seed": None}, "seed must be given"),
    ({"seed": -1}, "seed must be an integer"),
    ({"max_in_flight": 0}, "max_in_flight must be an integer"),
    ({"store": "out.h5"}, "store must be a polyfem.store.Point"),
])
def test_bad_arguments_are_refused_before_any_work(kwargs, message):
    args = {"realizations": 3, "seed": SEED, **kwargs}
    with pytest.raises(ParameterError, match=message):
        run_ensemble(MustNotRun(), **args)


def test_unpicklable_task_is_refused_for_processes():
    class Local(RandomWalk):  # defined in a function: not importable by a worker
        pass

    with pytest.raises(ParameterError, match="task must be picklable"):
        run_ensemble(Local(), 2, SEED, executor="processes", workers=2)
    with pytest.raises(ParameterError, match="task must have a method run"):
        run_ensemble(object(), 2, SEED)


def test_store_of_another_seed_or_read_only_is_refused(tmp_path):
    path = tmp_path / "out.h5"
    with make_store(path) as s:
        with pytest.raises(ParameterError, match="refusing to mix: point 0"):
            run_ensemble(MustNotRun(), 2, SEED + 1, store=s.point(0))
    with Store.open(path) as s:
        with pytest.raises(ParameterError, match="read-only"):
            run_ensemble(MustNotRun(), 2, store=s.point(0))
    with make_store(tmp_path / "sweep.h5", points=[{}, {}]) as s:
        with pytest.raises(ParameterError, match="pass one of them"):
            run_ensemble(MustNotRun(), 2, store=s)


def test_result_type():
    res = run_ensemble(RandomWalk(steps=5), 2, SEED)
    assert isinstance(res, EnsembleResult) and len(res) == 2 and res.requested == 2
    assert res.wall_time > 0 and len(res.realization_times) == 2
    with pytest.raises(ParameterError, match="name must be one of the observables"):
        res.stack("nope")


class ReusesItsBuffer:
    """Writes every realization into the same preallocated array (allocation-free stepping)."""

    def __init__(self):
        self.buffer = np.empty(50)

    def run(self, index, seed):
        self.buffer[:] = np.random.default_rng(seed).normal(size=50)
        return {"y": self.buffer}


def test_serial_results_do_not_alias_a_reused_task_buffer():
    serial = run_ensemble(ReusesItsBuffer(), 3, SEED)
    par = run_ensemble(ReusesItsBuffer(), 3, SEED, executor="processes", workers=2)
    assert not np.array_equal(serial.results[0]["y"], serial.results[1]["y"])
    assert_bitwise_equal(serial.results, par.results)


def test_local_dask_cluster_is_started_and_closed(reference):
    res = run_ensemble(RandomWalk(), 2, SEED, executor="dask", workers=2)
    assert res.executor == "dask" and res.workers == 2
    assert_bitwise_equal(res.results, reference.results[:2])


def test_tqdm_bar_ends_at_the_stopping_point():
    out = io.StringIO()
    res = run_ensemble(RandomWalk(steps=10), 50, SEED,
                       progress=tqdm_progress(file=out, mininterval=0),
                       stop_rule=lambda results: len(results) == 7)
    assert len(res) == 7 and "7/7" in out.getvalue()


def test_stop_rule_gives_the_same_used_set_on_dask(dask_client):
    serial = run_ensemble(RandomWalk(), 60, SEED, stop_rule=target_error_rule(final_msd, 0.25),
                          min_realizations=5)
    dask = run_ensemble(RandomWalk(sleep_s=0.01), 60, SEED, executor=dask_client,
                        stop_rule=target_error_rule(final_msd, 0.25), min_realizations=5)
    assert dask.indices == serial.indices
    assert_bitwise_equal(dask.results, serial.results)


def test_a_rule_object_can_be_reused_for_another_ensemble():
    rule = target_error_rule(final_msd, 0.25)
    first = run_ensemble(RandomWalk(), 60, SEED, stop_rule=rule, min_realizations=5)
    second = run_ensemble(RandomWalk(), 60, SEED + 7, stop_rule=rule, min_realizations=5)
    fresh = run_ensemble(RandomWalk(), 60, SEED + 7, min_realizations=5,
                         stop_rule=target_error_rule(final_msd, 0.25))
    assert second.indices == fresh.indices and len(first) >= 5
