"""Hostile and damaged files: every file error is one line on stderr with exit status 2,
no traceback, and a file that cannot be read is never modified (its bytes hash the same
before and after summary, report and run)."""
import hashlib
import os
import re
import shutil

import h5py
import numpy as np
import pytest

from polyfem.cli import main
from polyfem.errors import FileError
from polyfem.store import Store, sha256_hex

TINY = """
title = "tiny grafted filament for damaged-file tests"
[filament]
length = 10.0
elements = 4
[run]
dt = "tau/20"
duration = "4 tau"
equilibration = "1 tau"
[ensemble]
realizations = 3
seed = 5
executor = "serial"
[observe]
tip = {every = "tau/10"}
"""


def digest(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def one_line_error(capsys, rc):
    err = capsys.readouterr().err.strip().splitlines()
    errors = [e for e in err if e.startswith("polyfem: error:")]
    assert rc == 2
    assert len(errors) == 1, err
    assert "Traceback" not in "\n".join(err)
    return errors[0]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A real results file of a tiny run (and its scene)."""
    d = tmp_path_factory.mktemp("hostile")
    scene = d / "tiny.toml"
    scene.write_text(TINY)
    out = d / "tiny.h5"
    assert main(["run", str(scene), "-o", str(out), "--no-progress"]) == 0
    return scene, out


def flipped_copy(src, dst, start, n, mask=0xFF):
    data = bytearray(open(src, "rb").read())
    for i in range(start, start + n):
        data[i] ^= mask
    open(dst, "wb").write(bytes(data))
    return dst


def raw_chunk_offset(path):
    """Byte offset of the first stored chunk of a realization's samples."""
    with h5py.File(path, "r") as f:
        ds = f["points/0/realizations/000001/tip.y"]
        assert ds.fletcher32, "every array is written with a Fletcher-32 checksum"
        return ds.id.get_chunk_info(0).byte_offset


def text_offset(path):
    """Offset of the stored scene text (a global-heap string, no HDF5 checksum)."""
    data = open(path, "rb").read()
    return data.index(b"tiny grafted filament for damaged-file tests")


def damage_cases(src, d):
    size = os.path.getsize(src)
    return {
        "4 kB flipped in the middle": flipped_copy(src, d / "mid.h5", size // 2 - 2048, 4096),
        "one flipped chunk byte": flipped_copy(src, d / "chunk.h5", raw_chunk_offset(src) + 7, 1),
        "one flipped bit of the scene text": flipped_copy(src, d / "text.h5",
                                                          text_offset(src) + 3, 1, mask=0x01),
    }


def test_damaged_results_are_refused_in_one_line_and_left_unchanged(results, tmp_path, capsys):
    scene, src = results
    capsys.readouterr()
    for what, bad in damage_cases(src, tmp_path).items():
        before = digest(bad)
        for argv in (["summary", str(bad)],
                     ["report", str(bad), "-d", str(tmp_path / "report")],
                     ["run", str(scene), "-o", str(bad), "--no-progress"]):
            line = one_line_error(capsys, main(argv))
            assert "damaged" in line and str(bad) in line, (what, argv[0], line)
            assert digest(bad) == before, f"{argv[0]} modified the file with {what}"
        assert not (tmp_path / "report").exists(), "no report of a damaged file"


def test_verify_names_the_damaged_object(results, tmp_path):
    _, src = results
    bad = flipped_copy(src, tmp_path / "chunk.h5", raw_chunk_offset(src) + 7, 1)
    with Store.open(bad) as s:
        with pytest.raises(FileError, match=r"realizations/000001/tip\.y"):
            s.verify()
    with Store.open(src) as s:
        counts = s.verify()
    assert counts["realizations"] == 3 and counts["unchecksummed"] == 0


def test_metadata_checksum_damage_is_one_line(results, tmp_path, capsys):
    # a flipped byte inside an object header: HDF5's own metadata checksum
    _, src = results
    data = open(src, "rb").read()
    at = [m.start() for m in re.finditer(b"OHDR", data)][-1] + 20
    bad = flipped_copy(src, tmp_path / "ohdr.h5", at, 1)
    before = digest(bad)
    capsys.readouterr()
    line = one_line_error(capsys, main(["summary", str(bad)]))
    assert "damaged" in line or "cannot open" in line
    assert digest(bad) == before


def test_truncated_and_non_hdf5_results_are_one_line(results, tmp_path, capsys):
    _, src = results
    cut = tmp_path / "cut.h5"
    cut.write_bytes(open(src, "rb").read()[:5000])
    text = tmp_path / "notes.h5"
    text.write_text("not results")
    capsys.readouterr()
    for bad in (cut, text, tmp_path):
        line = one_line_error(capsys, main(["summary", str(bad)]))
        assert str(bad) in line


def test_binary_scene_is_one_line(tmp_path, capsys):
    scene = tmp_path / "scene.toml"
    scene.write_bytes(bytes(range(256)) * 4)
    for cmd in ("run", "check"):
        line = one_line_error(capsys, main([cmd, str(scene)]))
        assert "binary" in line and str(scene) in line
    latin = tmp_path / "latin.toml"
    latin.write_bytes("title = 'caf\xe9'\n".encode("latin-1"))
    assert "UTF-8" in one_line_error(capsys, main(["check", str(latin)]))


def test_directory_as_scene_says_directory(tmp_path, capsys):
    for cmd in ("run", "check"):
        line = one_line_error(capsys, main([cmd, str(tmp_path)]))
        assert "is a directory" in line


def test_report_onto_an_existing_file_is_one_line(results, tmp_path, capsys):
    _, src = results
    target = tmp_path / "report"
    target.write_text("keep me")
    capsys.readouterr()
    line = one_line_error(capsys, main(["report", str(src), "-d", str(target)]))
    assert "not a directory" in line
    assert target.read_text() == "keep me"


def test_report_onto_a_read_only_place_is_one_line(results, capsys):
    _, src = results
    capsys.readouterr()
    # /proc refuses new entries even for root (a chmod'ed folder does not stop root)
    line = one_line_error(capsys, main(["report", str(src), "-d", "/proc/polyfem-report"]))
    assert "/proc/polyfem-report" in line


def test_results_into_a_read_only_place_or_directory_is_one_line(results, tmp_path, capsys):
    scene, src = results
    capsys.readouterr()
    line = one_line_error(capsys, main(["run", str(scene), "-o", "/proc/polyfem.h5",
                                        "--no-progress"]))
    assert "/proc/polyfem.h5" in line
    line = one_line_error(capsys, main(["run", str(scene), "-o", str(tmp_path),
                                        "--no-progress"]))
    assert "directory" in line


def test_read_only_results_file_is_refused_before_any_write(results, tmp_path, capsys):
    if os.geteuid() == 0:
        pytest.skip("root may write a read-only file")
    scene, src = results
    ro = tmp_path / "ro.h5"
    shutil.copy(src, ro)
    ro.chmod(0o444)
    before = digest(ro)
    capsys.readouterr()
    line = one_line_error(capsys, main(["run", str(scene), "-o", str(ro), "--no-progress"]))
    assert "read-only" in line and digest(ro) == before


def test_text_attributes_carry_a_digest_that_plain_h5py_can_check(results):
    _, src = results
    with h5py.File(src, "r") as f:
        text = f.attrs["scene_text"]
        assert f.attrs["scene_text_sha256"].decode() == sha256_hex(text)
        scalar = [ds for ds in f["points/0/realizations/000000"].values() if ds.shape == ()]
        for ds in scalar:  # 0-d values live in the (checksummed) object header
            assert ds.id.get_create_plist().get_layout() == h5py.h5d.COMPACT
        assert np.isfinite(f["points/0/realizations/000000/tip.y"][()]).all()
