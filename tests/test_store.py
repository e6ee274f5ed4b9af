"""HDF5 results files: layout, round trips, crash safety, refusal to mix scenes."""
import json

import h5py
import numpy as np
import pytest

import polyfem
from polyfem.errors import ParameterError
from polyfem.provenance import PACKAGES, git_revision, provenance
from polyfem.seeding import point_seed, same_stream
from polyfem.statistics import Estimate
from polyfem.store import FORMAT, FORMAT_VERSION, Store, sha256_hex

SCENE = "[filament]\nlength = 10.0  # um\nelements = 20\n"
HASH = sha256_hex("canonical: length=10.0 elements=20")
OTHER_HASH = sha256_hex("canonical: length=20.0 elements=20")


@pytest.fixture
def path(tmp_path):
    return tmp_path / "out.h5"


@pytest.fixture
def store(path):
    s = Store.create(path, SCENE, HASH, 2024, {"who": "test"})
    yield s
    s.close()


def test_root_attributes_are_readable_with_plain_h5py(store, path):
    store.close()
    with h5py.File(path, "r") as f:
        a = f.attrs
        assert a["format"] == FORMAT and a["format_version"] == FORMAT_VERSION
        assert a["scene_text"] == SCENE
        assert a["scene_hash"] == HASH
        assert int(a["seed"]) == 2024
        assert json.loads(a["provenance"]) == {"who": "test"}
        assert "created_utc" in a and not a["sweep"] and a["n_points"] == 1
        assert json.loads(f["points/0"].attrs["parameters"]) == {}


def test_reopened_store_reports_scene_seed_and_provenance(store, path):
    store.close()
    with Store.open(path) as s:
        assert s.scene_text == SCENE and s.scene_hash == HASH and s.seed == 2024
        assert s.provenance == {"who": "test"} and len(s) == 1 and not s.sweep
        assert not s.writable


def test_seed_above_64_bits_round_trips(tmp_path):
    seed = 2**128 - 1
    with Store.create(tmp_path / "big.h5", SCENE, HASH, seed, {}) as s:
        assert s.seed == seed
        assert same_stream(s.point(0).seed, np.random.SeedSequence(seed))


def test_store_of_a_different_scene_is_refused(store, path):
    store.close()
    with pytest.raises(ParameterError, match=r"refusing to mix: .*out\.h5 was produced by a "
                                             r"different scene \(hash " + HASH):
        Store.open(path, "a", scene_hash=OTHER_HASH)
    with pytest.raises(ParameterError, match="refusing to mix: .*different scene"):
        Store.open_or_create(path, SCENE, OTHER_HASH, 2024, {})
    with pytest.raises(ParameterError, match="refusing to mix: .*seed 2024; got seed 5"):
        Store.open_or_create(path, SCENE, HASH, 5, {})
    with Store.open(path, "a", scene_hash=HASH, seed=2024) as s:  # the same scene is fine
        assert s.writable


def test_open_or_create_resumes_and_records_the_session(store, path):
    store.point(0).write_realization(0, {"x": np.arange(3.0)})
    store.close()
    with Store.open_or_create(path, SCENE, HASH, 2024, {"session": 2}) as s:
        assert s.point(0).completed_indices() == [0]
        assert s.resumes == [{"session": 2}]
        assert s.provenance == {"who": "test"}
    with pytest.raises(ParameterError, match="different set of sweep points"):
        Store.open_or_create(path, SCENE, HASH, 2024, {}, points=[{"lp": 1.0}])


def test_existing_file_is_not_overwritten_by_create(store, path):
    with pytest.raises(ParameterError, match="already exists"):
        Store.create(path, SCENE, HASH, 1, {})


def test_bad_arguments_are_refused(path, tmp_path):
    with pytest.raises(ParameterError, match="scene_hash must be a SHA-256"):
        Store.create(path, SCENE, "abc", 1, {})
    with pytest.raises(ParameterError, match="seed must be an integer"):
        Store.create(path, SCENE, HASH, -3, {})
    with pytest.raises(ParameterError, match="provenance must be JSON-serializable"):
        Store.create(path, SCENE, HASH, 1, {"x": object()})
    with pytest.raises(ParameterError, match="compression must be one of"):
        Store.create(path, SCENE, HASH, 1, {}, compression="zstd")
    with pytest.raises(ParameterError, match="points must hold at least one"):
        Store.create(path, SCENE, HASH, 1, {}, points=[])
    assert not path.exists()
    with pytest.raises(ParameterError, match="no results file"):
        Store.open(path)
    with pytest.raises(ParameterError, match="mode must be one of"):
        Store.open(path, "w")
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f.attrs["format"] = "something-else"
    with pytest.raises(ParameterError, match="not a polyfem results file"):
        Store.open(other)
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(ParameterError, match="cannot open"):
        Store.open(text)


def test_realization_arrays_round_trip_bitwise_with_dtype_and_shape(store):
    rng = np.random.default_rng(0)
    arrays = {
        "trajectory": rng.normal(size=(20000, 2)),       # large: chunked + compressed
        "tip_y": rng.normal(size=300).astype(np.float32),
        "counts": np.arange(7, dtype=np.int32),
        "flags": np.array([True, False, True]),
        "spectrum": rng.normal(size=5) + 1j * rng.normal(size=5),
        "nothing": np.zeros((0, 3)),
        "with_nan": np.array([np.nan, np.inf, -0.0]),
        "energy": 1.25,
        "steps": 17,
        "converged": True,
    }
    p = store.point(0)
    p.write_realization(3, arrays, {"elapsed_s": 0.5, "worker": "host:1",
                                    "seed_spawn_key": np.array([3])})
    r = p.read_realization(3)
    assert r.index == 3 and r.used is None
    assert list(r.arrays) == list(arrays)  # key order preserved
    for key, value in arrays.items():
        a = np.asarray(value)
        b = r.arrays[key]
        assert np.asarray(b).dtype == a.dtype and np.shape(b) == a.shape, key
        assert np.asarray(b).tobytes() == a.tobytes(), key
    assert isinstance(r.arrays["energy"], np.float64) and r.arrays["energy"] == 1.25
    assert r.attrs["elapsed_s"] == 0.5 and r.attrs["worker"] == "host:1"
    assert list(r.attrs["seed_spawn_key"]) == [3]
    ds = store._h5()["points/0/realizations/000003/trajectory"]
    assert ds.compression == "gzip" and ds.chunks is not None
    assert ds.chunks[1] == 2 and ds.chunks[0] * 16 <= 1 << 20


def test_lzf_compression_can_be_chosen(tmp_path):
    with Store.create(tmp_path / "lzf.h5", SCENE, HASH, 1, {}, compression="lzf") as s:
        x = np.random.default_rng(1).normal(size=10000)
        s.point(0).write_realization(0, {"x": x})
        assert s._h5()["points/0/realizations/000000/x"].compression == "lzf"
        assert np.array_equal(s.point(0).read_realization(0).arrays["x"], x)


def test_half_written_realization_is_not_counted_and_is_discarded(store, path):
    p = store.point(0)
    p.write_realization(0, {"x": np.ones(3)})
    p.write_realization(1, {"x": np.ones(3)})
    store.close()
    with h5py.File(path, "r+") as f:  # a crash after the datasets, before the flag
        g = f["points/0/realizations"].create_group("000002")
        g.create_dataset("x", data=np.zeros(3))
    with Store.open(path, "a") as s:
        p = s.point(0)
        assert p.completed_indices() == [0, 1]
        assert p.incomplete_indices() == [2]
        assert not p.has_realization(2)
        with pytest.raises(ParameterError, match="realization 2 of point 0 is not stored"):
            p.read_realization(2)
        assert [r.index for r in p.iter_realizations()] == [0, 1]
        assert p.discard_incomplete() == [2]
        assert p.incomplete_indices() == []
        p.write_realization(2, {"x": np.full(3, 2.0)})
        assert np.array_equal(p.read_realization(2).arrays["x"], np.full(3, 2.0))


def test_incomplete_group_is_replaced_by_a_new_write(store, path):
    store.close()
    with h5py.File(path, "r+") as f:
        f["points/0/realizations"].create_group("000000").create_dataset("x", data=[9.0])
    with Store.open(path, "a") as s:
        s.point(0).write_realization(0, {"x": np.array([1.0])})
        assert s.point(0).read_realization(0).arrays["x"][0] == 1.0


def test_failed_write_leaves_no_group(store):
    p = store.point(0)
    with pytest.raises(ParameterError, match="numeric"):
        p.write_realization(0, {"x": np.ones(2), "label": np.array(["a"])})
    with pytest.raises(ParameterError, match="reserved"):
        p.write_realization(0, {"x": np.ones(2)}, {"complete": True})
    with pytest.raises(ParameterError, match="without '/'"):
        p.write_realization(0, {"a/b": np.ones(2)})
    with pytest.raises(ParameterError, match=r"index must be an integer in \[0, 999999\]"):
        p.write_realization(10**6, {"x": np.ones(2)})
    assert p.completed_indices() == [] and p.incomplete_indices() == []


def test_complete_realization_is_not_silently_overwritten(store):
    p = store.point(0)
    p.write_realization(0, {"x": np.ones(2)})
    with pytest.raises(ParameterError, match="already stored"):
        p.write_realization(0, {"x": np.zeros(2)})
    p.write_realization(0, {"x": np.zeros(2)}, overwrite=True)
    assert np.array_equal(p.read_realization(0).arrays["x"], np.zeros(2))


def test_read_only_store_refuses_writes(store, path):
    store.close()
    with Store.open(path, "r") as s:
        with pytest.raises(ParameterError, match="read-only"):
            s.point(0).write_realization(0, {"x": np.ones(1)})
        with pytest.raises(ParameterError, match="read-only"):
            s.write_summary({"a": 1.0})


def test_used_flags(store):
    p = store.point(0)
    for i in range(4):
        p.write_realization(i, {"x": np.full(2, float(i))})
    p.mark_used([0, 1, 2])
    assert p.used_indices() == [0, 1, 2]
    assert [r.index for r in p.iter_realizations(used_only=True)] == [0, 1, 2]
    assert p.read_realization(3).used is False


def test_summary_round_trip_of_nested_scalars_lists_arrays_and_estimates(store):
    lag = np.logspace(-3, 1, 50)
    summary = {
        "persistence_length": Estimate(5200.0, 120.0, 400.0, 3.5),
        "tip": {"variance": 0.0123, "n_samples": 10**6, "unit": "um^2",
                "msd": {"lag_s": lag, "value_um2": lag ** 0.75}},
        "modes": [1.0, 2.5, {"k": np.arange(3)}],
        "converged": True,
        "note": None,
        "bad": float("nan"),
        "big": np.random.default_rng(0).normal(size=(600, 3)),
    }
    store.point(0).write_summary(summary)
    back = store.point(0).read_summary()
    assert back["persistence_length"] == summary["persistence_length"]
    assert back["tip"]["variance"] == 0.0123 and back["tip"]["n_samples"] == 10**6
    assert back["tip"]["unit"] == "um^2"
    assert np.array_equal(back["tip"]["msd"]["lag_s"], lag)
    assert np.array_equal(back["tip"]["msd"]["value_um2"], lag ** 0.75)
    assert back["modes"][:2] == [1.0, 2.5]
    assert np.array_equal(back["modes"][2]["k"], np.arange(3))
    assert back["converged"] is True and back["note"] is None and np.isnan(back["bad"])
    assert np.array_equal(back["big"], summary["big"])
    # plain h5py sees the arrays at their key paths
    g = store._h5()["points/0/summary"]
    assert np.array_equal(g["tip/msd/lag_s"][()], lag)
    assert json.loads(g.attrs["json"])["tip"]["variance"] == 0.0123
    # writing again replaces
    store.point(0).write_summary({"only": 1})
    assert store.point(0).read_summary() == {"only": 1}
    assert store.read_summary() is None
    store.write_summary({"sweep_lp": np.array([1.0, 2.0])})
    assert np.array_equal(store.read_summary()["sweep_lp"], [1.0, 2.0])


def test_summary_rejects_what_it_cannot_store(store):
    with pytest.raises(ParameterError, match="summary value at 'a/b'"):
        store.point(0).write_summary({"a": {"b": object()}})
    with pytest.raises(ParameterError, match="summary key"):
        store.point(0).write_summary({"a/b": 1.0})
    with pytest.raises(ParameterError, match="must not start with"):
        store.point(0).write_summary({"$array": 1.0})
    with pytest.raises(ParameterError, match="summary key"):
        store.point(0).write_summary({1: 1.0})


def test_timing_records_accumulate(store):
    p = store.point(0)
    assert p.read_timing() == []
    p.write_timing({"executor": "serial", "wall_s": 1.5})
    p.write_timing(executor="processes", wall_s=0.7)
    assert p.read_timing() == [{"executor": "serial", "wall_s": 1.5},
                               {"executor": "processes", "wall_s": 0.7}]


def test_sweep_points_have_their_parameters_and_streams(tmp_path):
    pts = [{"persistence_length": 100.0}, {"persistence_length": 5000.0, "boundary": "grafted"}]
    with Store.create(tmp_path / "sweep.h5", SCENE, HASH, 9, {}, points=pts) as s:
        assert s.sweep and len(s) == 2
        assert [p.parameters for p in s] == pts
        for k, p in enumerate(s.points):
            assert same_stream(p.seed, point_seed(9, k))
        assert list(s._h5()["points/1"].attrs["seed_spawn_key"]) == list(point_seed(9, 1).spawn_key)
        s.point(1).write_realization(0, {"x": np.ones(1)})
        assert s.point(0).completed_indices() == [] and s.point(1).completed_indices() == [0]
        with pytest.raises(ParameterError, match=r"point must be an integer in \[0, 1\]"):
            s.point(2)


def test_large_scene_text_is_stored(tmp_path):
    text = "# comment\n" * 20000  # 200 kB, above the classic 64 KiB attribute limit
    with Store.create(tmp_path / "big.h5", text, HASH, 1, {}) as s:
        assert s.scene_text == text


def test_provenance_has_versions_git_host_and_time():
    p = provenance()
    for key in ("polyfem", "python", "platform", "packages", "git_revision", "git_dirty",
                "hostname", "time_utc"):
        assert key in p
    assert p["polyfem"] == polyfem.__version__
    assert set(PACKAGES) <= set(p["packages"])
    assert p["packages"]["numpy"] == np.__version__
    assert p["packages"]["h5py"] == h5py.__version__
    assert p["time_utc"].endswith("+00:00")
    json.dumps(p)  # serialisable as stored
    if p["git_revision"] is not None:
        assert len(p["git_revision"]) == 40 and isinstance(p["git_dirty"], bool)


def test_provenance_without_a_git_checkout_is_none(tmp_path):
    assert git_revision(tmp_path) == {"revision": None, "dirty": None}
    assert git_revision(tmp_path / "missing") == {"revision": None, "dirty": None}


def test_default_provenance_is_collected_at_creation(tmp_path):
    with Store.create(tmp_path / "p.h5", SCENE, HASH, 1) as s:
        assert s.provenance["polyfem"] == polyfem.__version__
