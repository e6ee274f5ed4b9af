"""Ctrl-C and a killed parent: `polyfem run` with two worker processes (and on a local
dask cluster) stops within seconds of one SIGINT to its process group, keeps every
finished realization, and leaves no process behind; SIGKILL of the parent takes its
workers with it. Processes are found by parent id through /proc."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from polyfem.run import read_results

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")

# each realization ~4 s on one core (10 elements, 600000 steps)
LONG = """
title = "long realizations for interrupt tests"
[filament]
length = 10.0
elements = 10
[run]
dt = "tau/20"
duration = "30000 tau"
equilibration = "1 tau"
[ensemble]
realizations = 12
seed = 3
executor = "processes"
workers = 2
[observe]
tip = {every = "tau/2"}
"""


def children(pid):
    """Process ids whose parent is ``pid`` (from /proc/<id>/stat)."""
    out = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(entry.name))
    return out


def descendants(pid):
    found, todo = [], [pid]
    while todo:
        for c in children(todo.pop()):
            found.append(c)
            todo.append(c)
    return found


def alive(pid):
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


def start_run(tmp_path, executor, extra=()):
    scene = tmp_path / "long.toml"
    scene.write_text(LONG)
    out = tmp_path / "long.h5"
    argv = [sys.executable, "-m", "polyfem.cli", "run", str(scene), "-o", str(out),
            "--no-progress", "--executor", executor, "--yes", *extra]
    # output to files: a pipe would keep the test waiting for orphaned workers
    proc = subprocess.Popen(argv, stdout=open(tmp_path / "stdout", "w"),
                            stderr=open(tmp_path / "stderr", "w"),
                            start_new_session=True)  # its own group, like a terminal job
    proc.stderr_path = tmp_path / "stderr"
    return proc, out


def wait_for_realizations(proc, out, n, workers, timeout=240.0):
    """Poll the results file (read while the run writes it) until ``n`` are stored;
    return the worker processes seen meanwhile."""
    t0 = time.monotonic()
    seen = set()
    while time.monotonic() - t0 < timeout:
        assert proc.poll() is None, proc.stderr_path.read_text()
        seen.update(descendants(proc.pid))
        if out.exists():
            try:
                stored = read_results(out).get("realizations_stored", 0)
            except Exception:
                stored = 0
            if stored >= n and len(seen) >= workers:
                return seen, stored
        time.sleep(0.3)
    proc.kill()
    raise AssertionError(f"no {n} realizations within {timeout} s: "
                         f"{proc.stderr_path.read_text()}")


def assert_gone(pids, within):
    t0 = time.monotonic()
    while time.monotonic() - t0 < within:
        left = [p for p in pids if alive(p)]
        if not left:
            return
        time.sleep(0.2)
    raise AssertionError(f"processes still running {within} s later: {left}")


@pytest.mark.parametrize("executor", ["processes", "dask", "serial"])
def test_one_ctrl_c_stops_the_run_keeps_finished_work_and_leaves_no_process(tmp_path, executor):
    serial = executor == "serial"
    proc, out = start_run(tmp_path, executor, ["--workers", "1"] if serial else [])
    seen, stored = wait_for_realizations(proc, out, 1, workers=0 if serial else 2)
    os.killpg(proc.pid, signal.SIGINT)  # what a terminal's Ctrl-C does
    t0 = time.monotonic()
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise AssertionError("the run was still going 20 s after Ctrl-C")
    stopped_in = time.monotonic() - t0
    err = proc.stderr_path.read_text()
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert "interrupted" in err
    assert stopped_in < 15.0, stopped_in
    assert_gone(seen, within=5.0)
    summary = read_results(out)
    assert summary["realizations_stored"] >= stored >= 1
    assert not summary["finished"]


@pytest.mark.parametrize("executor", ["processes", "dask"])
def test_killed_parent_takes_its_workers_with_it(tmp_path, executor):
    proc, out = start_run(tmp_path, executor)
    seen, _ = wait_for_realizations(proc, out, 0, workers=2)
    time.sleep(1.0)  # workers started and computing
    seen.update(descendants(proc.pid))
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    try:
        assert_gone(seen, within=10.0)
    finally:
        for p in seen:
            if alive(p):
                os.kill(p, signal.SIGKILL)


def test_ctrl_c_before_the_first_realization_leaves_no_empty_file(tmp_path):
    proc, out = start_run(tmp_path, "serial", ["--workers", "1"])
    t0 = time.monotonic()
    while not out.exists() and time.monotonic() - t0 < 120:
        assert proc.poll() is None, proc.stderr_path.read_text()
        time.sleep(0.1)
    time.sleep(0.5)  # the first realization (about 4 s) is running
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=20) == 130
    err = proc.stderr_path.read_text()
    assert "Traceback" not in err and "removed" in err, err
    assert not out.exists()
