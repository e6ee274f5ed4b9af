"""The package's dependencies run one way (docs/architecture.md):

base (errors, units, the Estimate value, seeding, provenance)
-> geometry and materials -> element forms -> kernels -> filament, statics, dynamics
-> statistics, observables, simulations, results store and ensembles
-> theory comparison -> scenes, CLI, reports, plots.

The exact theory (polyfem.theory) is the oracle: it imports nothing of polyfem but
errors and units, and only comparison, scene, summary, report and CLI code imports
it, so the simulator cannot borrow from what checks it. Every import is read from
the source (ast), function-level ones included.
"""
import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "polyfem"

#: module (or package) -> layer; the longest matching prefix wins
LAYERS = {
    "polyfem": 0, "polyfem.errors": 0, "polyfem.units": 0, "polyfem.estimate": 0,
    "polyfem.seeding": 0, "polyfem.provenance": 0, "polyfem.builtin_law": 0,
    "polyfem.geometry": 1, "polyfem.section": 1, "polyfem.material": 1, "polyfem.boundary": 1,
    "polyfem.forms": 2,
    "polyfem.kernels": 3,
    "polyfem.beam": 4, "polyfem.static": 4, "polyfem.dynamics": 4,
    "polyfem.statistics": 5, "polyfem.correlator": 5, "polyfem.observables": 5,
    "polyfem.simulation": 5, "polyfem.store": 5, "polyfem.ensemble": 5,
    "polyfem.observables3d": 5, "polyfem.simulation3d": 5,
    "polyfem.compare": 6, "polyfem.linear_response": 6,
    "polyfem.scene": 7, "polyfem.run": 7, "polyfem.report": 7, "polyfem.plots": 7,
    "polyfem.cli": 7, "polyfem.stiff_cases": 7, "polyfem.cost": 7,
    "polyfem.rod3d": 4,
}
#: the oracle: outside the layers
THEORY = "polyfem.theory"
THEORY_MAY_IMPORT = {"polyfem.errors", "polyfem.units", THEORY}
#: the only importers of the theory (comparison, scenes' tau_c, summaries, reports, CLI)
THEORY_IMPORTERS = {"polyfem.compare", "polyfem.scene", "polyfem.run", "polyfem.report",
                    "polyfem.plots", "polyfem.cli"}
#: what the simulator (layers 0-5) must never import
PRESENTATION = {THEORY, "polyfem.compare", "polyfem.plots", "polyfem.cli", "polyfem.report"}
#: the compiled kernels see arrays only: of polyfem they import kernels, errors and
#: the built-in linear law (plain Python, importing nothing), which they compile in
KERNELS_MAY_IMPORT = {"polyfem.kernels", "polyfem.errors", "polyfem.builtin_law"}
#: known exceptions, to be removed by the owner of the module (none left)
KNOWN: set = set()


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _is_module(name: str) -> bool:
    rel = Path(*name.split("."))
    return (PACKAGE.parent / rel).with_suffix(".py").is_file() \
        or (PACKAGE.parent / rel / "__init__.py").is_file()


def _imports(path: Path):
    """(line, imported polyfem module) for every import in ``path``."""
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "polyfem":
                    yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "polyfem":
                continue
            for alias in node.names:  # "from polyfem import theory" imports a module
                sub = f"{target}.{alias.name}"
                yield node.lineno, sub if _is_module(sub) else target


def _layer(module: str) -> int:
    keys = [k for k in LAYERS if module == k or module.startswith(k + ".")]
    assert keys, f"{module} has no layer in tests/test_layering.py: add it to LAYERS"
    return LAYERS[max(keys, key=len)]


def _within(module: str, names) -> bool:
    return any(module == n or module.startswith(n + ".") for n in names)


def _edges():
    for path in sorted(PACKAGE.rglob("*.py")):
        src = _module_name(path)
        for line, dst in _imports(path):
            if dst != "polyfem" and not _within(dst, {src}):
                yield src, dst, f"{path.relative_to(PACKAGE.parent)}:{line}"


def test_the_import_reader_sees_relative_function_level_and_package_imports():
    edges = {(s, d) for s, d, _ in _edges()}
    assert ("polyfem.compare", "polyfem.theory") in edges          # from polyfem import theory
    assert ("polyfem.scene.builders", "polyfem.dynamics.model") in edges  # in a function
    assert ("polyfem.scene.parsing", "polyfem.scene.validation") in edges  # relative


def test_every_module_has_a_layer():
    for path in PACKAGE.rglob("*.py"):
        name = _module_name(path)
        if not _within(name, {THEORY}):
            _layer(name)


def test_imports_run_down_the_layers():
    bad = [f"{where}: {src} (layer {_layer(src)}) imports {dst} (layer {_layer(dst)})"
           for src, dst, where in _edges()
           if not _within(src, {THEORY}) and not _within(dst, {THEORY})
           and _layer(dst) > _layer(src)]
    assert not bad, "\n".join(bad)


def test_the_theory_imports_only_errors_and_units():
    bad = [f"{where}: {dst}" for src, dst, where in _edges()
           if _within(src, {THEORY}) and not _within(dst, THEORY_MAY_IMPORT)]
    assert not bad, "\n".join(bad)


def test_only_comparison_scene_report_and_cli_code_imports_the_theory():
    bad = [f"{where}: {src}" for src, dst, where in _edges()
           if _within(dst, {THEORY}) and not _within(src, THEORY_IMPORTERS | {THEORY})]
    assert not bad, "\n".join(bad)


def test_the_simulator_never_imports_theory_comparison_plots_or_cli():
    bad = [f"{where}: {src} imports {dst}" for src, dst, where in _edges()
           if not _within(src, {THEORY}) and _layer(src) <= 5 and _within(dst, PRESENTATION)]
    assert not bad, "\n".join(bad)


def test_the_kernels_import_only_kernels_and_errors():
    bad = [f"{where}: {src} imports {dst}" for src, dst, where in _edges()
           if _within(src, {"polyfem.kernels"}) and not _within(dst, KERNELS_MAY_IMPORT)
           and (src, dst) not in KNOWN]
    assert not bad, "\n".join(bad)


def test_known_exceptions_are_still_needed():
    edges = {(s, d) for s, d, _ in _edges()}
    stale = [k for k in KNOWN if k not in edges]
    assert not stale, f"remove the fixed exceptions {stale} from KNOWN"
