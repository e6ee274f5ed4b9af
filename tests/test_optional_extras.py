"""matplotlib, tqdm and dask are optional extras (pyproject.toml: plots, progress,
cluster): with none of them importable, `import polyfem`, a serial run of the default
scene through the CLI and `polyfem summary` work, the progress bar becomes plain
lines, and what needs a missing one (`polyfem report`, the 'dask' executor) says so
in one line naming the extra, with exit status 2, before any work.

Each check runs in a subprocess whose ``sys.meta_path`` refuses the three packages
(and ``distributed``), as if they were not installed.
"""
import subprocess
import sys

import pytest

BLOCKED = ("matplotlib", "tqdm", "dask", "distributed")

BLOCKER = f"""
import sys
class _NotInstalled:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {BLOCKED!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}} (blocked by the test)")
sys.meta_path.insert(0, _NotInstalled())
for _m in [m for m in sys.modules if m.split(".")[0] in {BLOCKED!r}]:
    del sys.modules[_m]
"""

CLI = BLOCKER + """
import runpy
sys.argv[0] = "polyfem"
runpy.run_module("polyfem.cli", run_name="__main__", alter_sys=False)
"""

#: the default scene, made short (the kernels are those of the full run)
SHORT_DEFAULT = ["--default", "--executor", "serial", "--set", "ensemble.realizations=2",
                 "--set", "run.duration=2 tau"]


def _python(code, *args, cwd):
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, capture_output=True,
                          text=True, timeout=120)


def _polyfem(*args, cwd):
    return _python(CLI, *args, cwd=cwd)


def _one_line(stderr):
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    return lines[0]


def test_import_polyfem_and_the_library_need_none_of_them(tmp_path):
    code = BLOCKER + f"""
import io
for name in {BLOCKED!r}:
    try:
        __import__(name)
    except ImportError:
        pass
    else:
        raise AssertionError(name + " was importable")
import polyfem as pf
import polyfem.cli, polyfem.run, polyfem.report, polyfem.plots, polyfem.ensemble
assert pf.Filament and pf.run_scene and pf.load_scene
from polyfem.ensemble import tqdm_progress
from polyfem.ensemble.executors import _resolve_executor
from polyfem.errors import MissingExtraError, ParameterError
assert _resolve_executor("serial", None)[0] == "serial"
assert _resolve_executor("processes", 2)[0] == "processes"
for executor in ("dask", "tcp://127.0.0.1:8786"):
    try:
        _resolve_executor(executor, None)
    except MissingExtraError as exc:
        assert "pip install 'polyfem-filament[cluster]'" in str(exc), exc
        assert isinstance(exc, ParameterError)
    else:
        raise AssertionError(executor)
try:
    polyfem.plots.require_matplotlib()
except MissingExtraError as exc:
    assert "matplotlib" in str(exc) and "polyfem-filament[plots]" in str(exc), exc
else:
    raise AssertionError("matplotlib")
out = io.StringIO()
bar = tqdm_progress(file=out, starting="compiling")
for done in range(4):
    bar(done, 3, 0.1 * done)
lines = out.getvalue().splitlines()
assert lines[0].startswith("realizations: 0/3 (compiling)"), lines
assert "polyfem-filament[progress]" in lines[0], lines
assert lines[-1] == "realizations: 3/3", lines
assert not [m for m in sys.modules if m.split(".")[0] in {BLOCKED!r}]
print("ok")
"""
    proc = _python(code, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("extras")
    proc = _polyfem("run", *SHORT_DEFAULT, "-o", "short.h5", cwd=d)
    return d, proc


def test_a_serial_run_of_the_default_scene_and_its_summary(short_run):
    d, proc = short_run
    assert proc.returncode == 0, proc.stderr
    assert (d / "short.h5").is_file()
    assert "realizations: 2/2" in proc.stderr.splitlines(), proc.stderr  # plain progress lines
    assert "<y_tip^2>" in proc.stdout
    summary = _polyfem("summary", "short.h5", cwd=d)
    assert summary.returncode == 0, summary.stderr
    assert "<y_tip^2>" in summary.stdout


def test_report_without_matplotlib_is_one_line_and_exit_2(short_run):
    d, _ = short_run
    proc = _polyfem("report", "short.h5", "-d", "rep", cwd=d)
    assert proc.returncode == 2
    line = _one_line(proc.stderr)
    assert line.startswith("polyfem: error: ") and "matplotlib" in line, line
    assert "pip install 'polyfem-filament[plots]'" in line, line
    assert not (d / "rep").exists()


def test_the_dask_executor_without_dask_is_one_line_and_exit_2(tmp_path):
    proc = _polyfem("run", "--default", "--executor", "dask", "-o", "dask.h5", cwd=tmp_path)
    assert proc.returncode == 2
    line = _one_line(proc.stderr)
    assert "'dask' executor" in line and "pip install 'polyfem-filament[cluster]'" in line, line
    assert not (tmp_path / "dask.h5").exists()
