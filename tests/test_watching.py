"""Reading a run in progress: summary and report work on a results file that a run is
writing (it holds the HDF5 write lock; readers open it without a lock, verified and
retried, see docs/results.md), say how many realizations are in, and do not disturb it."""
import json
import subprocess
import sys
import time

from polyfem.cli import main

# each realization ~0.5-1 s on one core
SCENE = """
title = "watched run"
[filament]
length = 10.0
elements = 10
[run]
dt = "tau/20"
duration = "2000 tau"
equilibration = "1 tau"
[ensemble]
realizations = 8
seed = 9
executor = "serial"
workers = 1
[observe]
tip = {every = "tau/2"}
"""


def test_summary_and_report_read_a_file_while_a_run_writes_it(tmp_path, capsys):
    scene = tmp_path / "watched.toml"
    scene.write_text(SCENE)
    out = tmp_path / "watched.h5"
    run = subprocess.Popen([sys.executable, "-m", "polyfem.cli", "run", str(scene), "-o",
                            str(out), "--no-progress"], stdout=subprocess.DEVNULL,
                           stderr=open(tmp_path / "stderr", "w"))
    seen = []
    t0 = time.monotonic()
    while run.poll() is None and time.monotonic() - t0 < 240:
        if out.exists():
            capsys.readouterr()
            rc = main(["summary", str(out), "--json"])
            captured = capsys.readouterr()
            assert rc == 0, captured.err
            s = json.loads(captured.out)
            if s["being_written"]:
                seen.append(s["realizations_stored"])
                if s["realizations_stored"] >= 1 and len(seen) >= 3:
                    assert main(["summary", str(out)]) == 0
                    text = capsys.readouterr().out
                    assert "a run is writing this file now" in text
                    assert "of 8 realization(s) stored" in text
                    assert main(["report", str(out), "-d", str(tmp_path / "report")]) == 0
                    assert "not finished" in (tmp_path / "report" / "report.md").read_text()
                    capsys.readouterr()
                    # a second run on the same file is refused in one line, the first goes on
                    assert main(["run", str(scene), "-o", str(out), "--no-progress"]) == 2
                    err = capsys.readouterr().err.strip().splitlines()
                    assert len(err) == 1 and "open for writing by another process" in err[0]
                    break
        time.sleep(0.2)
    assert run.wait(timeout=240) == 0, (tmp_path / "stderr").read_text()
    assert seen and seen == sorted(seen) and max(seen) >= 1, seen
    capsys.readouterr()
    assert main(["summary", str(out), "--json"]) == 0
    final = json.loads(capsys.readouterr().out)
    assert final["finished"] and not final["being_written"] and final["realizations"] == 8
