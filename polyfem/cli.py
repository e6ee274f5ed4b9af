"""The ``polyfem`` command line.

::

    polyfem run SCENE.toml [-o OUT.h5] [--set KEY=VALUE ...] [--executor E] [--workers N]
                           [--no-progress] [--json]
    polyfem run --default [-o OUT.h5]        the built-in grafted-microtubule scene
    polyfem check SCENE.toml [--set ...]     validate and list the points (no run)
    polyfem summary OUT.h5 [--json]          measured +- SE next to theory
    polyfem report OUT.h5 -d DIR             PNG figures and report.md
    polyfem materials                        installed material plugins

Bad input (:class:`~polyfem.errors.ParameterError`) and unrecoverable solver
failures (:class:`~polyfem.errors.ConvergenceError`) print one line and exit
with status 2. The progress bar lives here only; the library never prints.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import sys
import threading
import warnings
from pathlib import Path
from typing import List, Optional

from .errors import ConvergenceError, FileError, ParameterError

__all__ = ["main", "format_summary"]

EXIT_ERROR = 2
#: beside the progress bar until the first realization is in
_STARTING = "compiling or loading the kernels (the first time: about a minute)"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="polyfem",
        description="Finite-element Brownian dynamics of a semiflexible filament in 2-D.")
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scene into an HDF5 results file (resumable)")
    r.add_argument("scene", nargs="?", help="scene file (TOML)")
    r.add_argument("--default", action="store_true",
                   help="run the built-in default scene (a grafted microtubule)")
    r.add_argument("-o", "--output", help="results file (default: <scene name>.h5); an "
                   "existing file of the same scene is resumed")
    r.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scene key, e.g. --set ensemble.realizations=4 "
                   "--set run.duration='\"20 tau\"' (TOML values; repeatable)")
    r.add_argument("--executor", choices=["serial", "processes", "dask"],
                   help="override ensemble.executor")
    r.add_argument("--workers", type=int, help="override ensemble.workers")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--yes", action="store_true",
                   help="run even if the estimated wall time is above the limit "
                   "(run.max_estimated_time)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON")

    c = sub.add_parser("check", help="validate a scene and list its points without running")
    c.add_argument("scene", nargs="?", help="scene file (TOML)")
    c.add_argument("--default", action="store_true", help="the built-in default scene")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")

    s = sub.add_parser("summary", help="print the measured quantities next to theory")
    s.add_argument("results", help="results file (HDF5)")
    s.add_argument("--json", action="store_true", help="JSON instead of the table")

    rep = sub.add_parser("report", help="write PNG figures and report.md")
    rep.add_argument("results", help="results file (HDF5)")
    rep.add_argument("-d", "--directory", required=True, help="output directory")

    sub.add_parser("materials", help="list the installed material plugins")
    return p


def main(argv: Optional[List[str]] = None) -> int:
    """Entry point of the ``polyfem`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    seen = set()
    _log_to_stderr()

    def show(message, category, filename, lineno, file=None, line=None):
        text = str(message).splitlines()[0]
        if text not in seen:
            seen.add(text)
            print(f"polyfem: warning: {text}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        try:
            return _dispatch(args)
        except BrokenPipeError:
            # the reader went away (`polyfem summary ... | head`): stop quietly, as Unix tools do
            import os

            os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return 0
        except (ParameterError, ConvergenceError) as exc:
            print(f"polyfem: error: {_one_line(exc)}", file=sys.stderr)
            return EXIT_ERROR
        except OSError as exc:
            # a file problem the checks did not foresee (disk full, permissions ...)
            name = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            print(f"polyfem: error: {name}{exc.strerror or _one_line(exc)}", file=sys.stderr)
            return EXIT_ERROR
        except KeyboardInterrupt:
            print("polyfem: interrupted; finished realizations are kept, run the same command "
                  "again to resume", file=sys.stderr)
            return 130


def _log_to_stderr():
    """Library log records (e.g. a time step too large for the mesh) as one-line
    messages on stderr, unless the caller configured logging."""
    import logging

    root = logging.getLogger("polyfem")
    if not root.handlers and not logging.getLogger().handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("polyfem: %(levelname)s: %(message)s"))
        root.addHandler(handler)
        root.setLevel(logging.WARNING)


def _one_line(exc) -> str:
    return " ".join(str(exc).split())


def _dispatch(args) -> int:
    if args.command == "run":
        return _cmd_run(args)
    if args.command == "check":
        return _cmd_check(args)
    if args.command == "summary":
        return _cmd_summary(args)
    if args.command == "report":
        return _cmd_report(args)
    if args.command == "materials":
        return _cmd_materials()
    raise AssertionError(args.command)  # pragma: no cover


def _scene_arg(args):
    from .scene import default_scene_path

    if args.default and args.scene:
        raise ParameterError("give either a scene file or --default, not both")
    if args.default:
        return default_scene_path()
    if not args.scene:
        raise ParameterError("a scene file is required (or --default for the built-in scene)")
    return check_scene_file(Path(args.scene))


def check_scene_file(path: Path) -> Path:
    """``path`` if it is a readable UTF-8 text file, else one-line :class:`FileError`."""
    if path.is_dir():
        raise FileError(f"{path} is a directory; the scene must be a TOML file")
    if not path.exists():
        raise FileError(f"scene file {path} does not exist")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FileError(f"cannot read scene file {path}: {exc.strerror or exc}") from None
    if b"\0" in data:
        raise FileError(f"{path} is a binary file, not a scene (a scene is a UTF-8 TOML text "
                        "file, see docs/scenes.md)")
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FileError(f"{path} is not UTF-8 text (byte {exc.start}); a scene is a UTF-8 "
                        "TOML text file, see docs/scenes.md") from None
    return path


def _overrides(items):
    from .scene import parse_override

    return dict(parse_override(item) for item in items)


def _cmd_run(args) -> int:
    from .ensemble import tqdm_progress
    from .ensemble.executors import require_executor
    from .run import resolve_executor, run_scene
    from .scene import load_scene

    path = _scene_arg(args)
    scene = load_scene(path, overrides=_overrides(args.set))
    # a missing optional package (dask for the 'dask' executor) is the only line printed
    require_executor(resolve_executor(scene, args.executor, args.workers)[0])
    out = Path(args.output) if args.output else Path(
        "polyfem-default.h5" if args.default else Path(path).with_suffix(".h5").name)

    def progress(point, n_points):
        desc = f"point {point.index + 1}/{n_points}" if n_points > 1 else "realizations"
        if point.label:
            desc += f" ({point.label})"
        return tqdm_progress(desc=desc, file=sys.stderr, leave=True,
                             starting=_STARTING if point.index == 0 else None)

    from .store import Store

    # every refusal before the estimate, so that an error is the only line
    Store.check_resumable(out, scene.hash, scene.data["ensemble"]["seed"],
                          [p.parameters for p in scene.points] if scene.is_sweep else None)
    _check_estimate(scene, args, _stored(out))
    with _one_interrupt():
        summary = run_scene(scene, out, executor=args.executor, workers=args.workers,
                            progress=None if args.no_progress else progress)
    if args.json:
        from .jsontree import plain

        print(json.dumps(plain(summary, strict=True), indent=1))
    else:
        print(format_summary(summary, out))
    return 0


@contextlib.contextmanager
def _one_interrupt():
    """The first Ctrl-C stops the run: a stop request that the ensemble polls while
    it waits for workers (an exception raised there could land in a weakref
    callback and be dropped, or interrupt a write), else KeyboardInterrupt at
    once; later ones are ignored while the run stores what finished and ends
    its workers (a few seconds), so that a second Ctrl-C cannot break that
    clean-up into a traceback."""
    from .ensemble.lifeline import clear_stop, interrupts_deferred, request_stop, stop_requested

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def first(signum, frame):
        if stop_requested():
            return  # the clean-up is under way
        request_stop()
        if not interrupts_deferred():  # the ensemble polls the request while it waits
            raise KeyboardInterrupt

    clear_stop()
    previous = signal.signal(signal.SIGINT, first)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
        clear_stop()


def _build_notes(point) -> list:
    """Build ``point``'s task (:func:`polyfem.scene.build_task`; a refusal raises
    ParameterError) and return the warnings it logged, which `run` would print."""
    import logging

    from .scene import build_task

    class _Collect(logging.Handler):
        def __init__(self):
            super().__init__(logging.WARNING)
            self.messages = []

        def emit(self, record):
            self.messages.append(record.getMessage())

    logger = logging.getLogger("polyfem")
    saved = logger.handlers[:], logger.propagate
    collect = _Collect()
    logger.handlers[:] = [collect]
    logger.propagate = False
    try:
        build_task(point)
    finally:
        logger.handlers[:], logger.propagate = saved
    return collect.messages


def _cmd_check(args) -> int:
    from .cost import COMPILE_S, estimate, format_duration
    from .scene import load_scene
    from .scene.builders import step_advice

    scene = load_scene(_scene_arg(args), overrides=_overrides(args.set))
    # every point's task, as `run` builds it before any work: its refusals (an unstable
    # step, a 3-D step that would not move) are check's too, and its warnings become notes
    built_notes = [_build_notes(p) for p in scene.points]
    cost = estimate(scene)
    print(f"{scene.source}: valid scene {scene.title!r}, {len(scene.points)} point(s), "
          f"hash {scene.hash[:16]}")
    for p, c in zip(scene.points, cost.points):
        ph = p.physics
        print(f"  [{p.index}] {p.label or 'no sweep'}: EI = {ph['bending_stiffness']:.4g} pN um^2, "
              f"GA = {ph['shear_stiffness']:.4g} pN, lp = EI/kT = {ph['persistence_length']:.4g} "
              f"um, tau_c = {p.tau_c:.4g} s ({ph['tau_convention']})")
        if ph.get("dimension") == 3:
            ei2, ei3 = ph["bending_stiffnesses"]
            print(f"      3-D rod: EI2 = {ei2:.4g}, EI3 = {ei3:.4g}, GJ = "
                  f"{ph['torsional_stiffness']:.4g} pN um^2, rotational drag "
                  f"{ph['rotational_drag']:.4g} pN s ({ph['rotational_drag_model']}); "
                  f"run.integrator {ph['integrator']!r}"
                  + (f", proposal {ph['proposal']!r}" if ph["integrator"] == "metropolis" else ""))
        if ph["mode"] == "brownian":
            sec = p.seconds
            print(f"      dt = {sec['run.dt']:.3g} s, duration = {sec['run.duration']:.3g} s, "
                  f"{c.steps} steps x {c.elements} elements per realization, "
                  f"realizations = {c.realizations}; estimated "
                  f"{format_duration(c.realization_s)} per realization")
        else:
            print("      static solve")
        chosen = p.values["run"]["integrator"]
        if p.integrator_reason and chosen == "metropolis":
            print("      note: run.integrator = 'auto' runs 'metropolis' here (the "
                  "Metropolis-adjusted step: exact equilibrium, physical friction; the scene "
                  f"asks for time correlations), because {p.integrator_reason}")
        elif p.integrator_reason:
            print("      note: run.integrator = 'auto' runs 'equilibrium' here (exact draws of the "
                  "model's equilibrium, no dynamics; the scene asks for static observables "
                  "only), because "
                  + ("the theta step would not sample it" if p.dimension == 2 else
                     "the Metropolis step would pay for dynamics that the scene does not use")
                  + f": {p.integrator_reason}")
        if p.integrator_reason and p.dimension == 2:
            p.values["run"]["integrator"] = "theta"   # the notes on the step it replaces
            try:
                for advice in step_advice(p):
                    print(f"      note (theta step): {advice}")
            finally:
                p.values["run"]["integrator"] = chosen
        advice = step_advice(p)
        for note in advice:
            print(f"      note: {note}")
        for note in built_notes[p.index]:
            if note not in advice:
                print(f"      note: {note}")
    limit = scene.data["ensemble"]["max_estimated_time"]
    print(f"estimated wall time {format_duration(cost.wall_s)} on {cost.workers} worker(s) "
          f"(plus about {format_duration(COMPILE_S)} of one-off compilation in a fresh "
          f"install); limit ensemble.max_estimated_time = {format_duration(limit)}")
    return 0


def _stored(out: Path):
    """Complete realizations per point of an existing (already verified) results file."""
    from .store import Store

    if not out.exists():
        return None
    with Store.open(out) as store:
        return [len(p.completed_indices()) for p in store.points]


def _check_estimate(scene, args, done=None) -> None:
    """Print the estimated wall time; refuse above ensemble.max_estimated_time without --yes."""
    from .cost import estimate, format_duration

    cost = estimate(scene, args.executor, args.workers, done)
    limit = scene.data["ensemble"]["max_estimated_time"]
    print(f"polyfem: estimated wall time {format_duration(cost.wall_s)} "
          f"({cost.element_steps:.3g} element-steps on {cost.workers} worker(s)"
          + (f"; {sum(done)} realization(s) already stored" if done else "") + ")",
          file=sys.stderr)
    if cost.wall_s > limit and not args.yes:
        raise ParameterError(
            f"the estimated wall time {format_duration(cost.wall_s)} is above the limit "
            f"ensemble.max_estimated_time = {limit:g} s ({format_duration(limit)}); pass --yes "
            "to run it anyway, raise the limit in the scene, or use fewer steps, elements or "
            "realizations (`polyfem check` shows them)")


def _cmd_summary(args) -> int:
    from .run import read_results

    summary = read_results(args.results)
    if args.json:
        from .jsontree import plain

        print(json.dumps(plain(summary, strict=True), indent=1))
    else:
        print(format_summary(summary, args.results))
    return 0


def _cmd_report(args) -> int:
    from .plots import require_matplotlib
    from .report import write_report
    from .run import read_results

    require_matplotlib()  # the one-line MissingExtraError before any work
    read_results(args.results)  # verified before anything is written
    directory = _report_directory(Path(args.directory))
    try:
        files = write_report(args.results, directory)
    except OSError as exc:
        raise FileError(f"cannot write the report to {directory}: "
                        f"{exc.strerror or _one_line(exc)}") from None
    for f in files:
        print(f)
    return 0


def _report_directory(d: Path) -> Path:
    """The report's directory, checked: a directory (new or existing) that we may write."""
    if d.exists() and not d.is_dir():
        raise FileError(f"{d} exists and is not a directory; give a new or existing directory "
                        "for the report (-d DIR)")
    parent = d
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise FileError(f"cannot write the report to {d}: {parent} is not a writable directory")
    return d


def _cmd_materials() -> int:
    from .material import available_materials, failed_materials
    from .scene.schema import MATERIAL_PARAMETER_DEFAULTS

    print("name  (plugin)\n    parameter          unit      default          range        meaning")
    for name, cls in available_materials().items():
        doc = (cls.__doc__ or "").strip().splitlines()
        print(f"{name}  ({cls.__module__}:{cls.__name__})")
        if doc:
            print(f"    {doc[0]}")
        groups = {p: g for g in getattr(cls, "exactly_one_of", ()) for p in g}
        for pname, spec in cls.parameters.items():
            rng = spec.range_text()
            if spec.default is not None:
                default = f"{spec.default:g}"
            elif pname in MATERIAL_PARAMETER_DEFAULTS:
                default = f"{MATERIAL_PARAMETER_DEFAULTS[pname]:g} (scene)"
            elif pname in groups:
                default = "one of " + "/".join(groups[pname])
            else:
                default = "required"
            print(f"    {pname:<18} {spec.unit or '-':<9} {default:<16} {rng:<12} "
                  f"{spec.description}")
        for g in getattr(cls, "exactly_one_of", ()):
            print(f"    give exactly one of {', '.join(g)}")
        modulus = next((p for p in MATERIAL_PARAMETER_DEFAULTS if p in cls.parameters), None)
        if modulus:
            print(f"    in a scene, {modulus} defaults to the seed paper's microtubule and may be "
                  "replaced by persistence_length (um, at fluid.kT) or bending_rigidity "
                  "(pN um^2)")
    for name, why in failed_materials().items():
        print(f"{name}  (failed to load: {why})")
    return 0


# ---------------------------------------------------------------------------
# formatting
# ---------------------------------------------------------------------------
def _pm(value, se) -> str:
    from .estimate import format_value_error

    return format_value_error(value, se)


def _table(rows) -> List[str]:
    head = ("quantity", "measured +- SE", "theory", "z", "note")
    body = []
    for r in rows:
        unit = f" ({r['unit']})" if r.get("unit") else ""
        z = "" if r.get("z") is None else f"{r['z']:+.2f}"
        theory = "" if r.get("theory") is None else f"{r['theory']:.6g}"
        body.append((r["quantity"] + unit, _pm(r.get("measured"), r.get("se")), theory, z,
                     r.get("note", "")))
    widths = [max(len(x[i]) for x in [head] + body) for i in range(4)]
    lines = ["  " + "  ".join(h.ljust(w) for h, w in zip(head[:4], widths)) + "  " + head[4]]
    for b in body:
        lines.append("  " + "  ".join(c.ljust(w) for c, w in zip(b[:4], widths)) + "  " + b[4])
    return lines


def _point_block(p) -> List[str]:
    if not p.get("finished", True) and "comparison" not in p:
        of = p.get("realizations_requested")
        return [f"  not finished: {p.get('realizations_stored', 0)}"
                + (f" of {of}" if of is not None else "") + " realization(s) stored"]
    lines = []
    tau = p.get("tau_c")
    if p.get("mode") == "static":
        st = p.get("static", {})
        rot = st.get("tip_rotation", float("nan"))
        rot = ("[" + ", ".join(f"{r:.6g}" for r in rot) + "]" if isinstance(rot, list)
               else f"{rot:.6g}")
        lines.append(f"  static solve: {st.get('load_steps')} load steps, "
                     f"{st.get('newton_iterations')} Newton iterations; tip {st.get('tip_position')}"
                     f" um, rotation {rot} rad")
    else:
        other = "tau_paper" if p.get("tau_convention") == "exact" else "tau_exact"
        other_name = "the seed paper's q1*" if other == "tau_paper" else "the exact q1"
        lines.append(f"  tau_c = {tau:.4g} s ({p.get('tau_convention')} convention; {other_name} "
                     f"gives {p.get(other):.4g} s), realizations {p.get('realizations')}"
                     + (" (stopped by target error)" if p.get("stopped_by_rule") else "")
                     + f", wall time {p.get('wall_time_s', 0.0):.1f} s")
    work = p.get("work") or {}
    settings = work.get("integrator_settings") or {}
    if settings:
        text = ", ".join(f"{k} {v}" for k, v in settings.items() if k != "integrator")
        acc = work.get("acceptance_rate")
        lines.append(f"  step: {settings.get('integrator')} ({text})"
                     + (f"; acceptance {acc:.4f}" if settings.get("integrator") == "metropolis"
                        and acc is not None else ""))
        if (settings.get("integrator") == "metropolis" and acc is not None
                and acc < LOW_ACCEPTANCE):
            lines.append(f"  note: acceptance {acc:.3g} < {LOW_ACCEPTANCE:g}: a rejected step "
                         "does not move, so the MSDs and other time correlations run slow by "
                         "about the rejected fraction and are not the physical dynamics (a "
                         "short stiff rod's chord correlation: 7 % slow at acceptance 0.925, "
                         "docs/model3d.md section 3); the equilibrium rows stay exact"
                         + (", but from few independent states" if acc < 0.1 else ""))
    if work.get("drag"):
        lines.append(f"  drag: {work['drag']}")
    if settings.get("dimension") == 3 and settings.get("integrator") == "metropolis":
        manifold = settings.get("proposal") == "hinged-manifold"
        lines.append(f"  rejections: {work.get('chart_rejection_rate', 0.0):.4f} of the steps "
                     f"turned a node by more than {settings.get('node_turn_limit', 'pi/2')}, "
                     f"{work.get('newton_failure_rate', 0.0):.4f} had no "
                     + ("projection onto the hinged states or no factorisable step matrix, "
                        f"{work.get('reverse_failure_rate', 0.0):.4f} failed the reverse check"
                        if manifold else "factorisable step matrix / Newton root"))
    note = (p.get("theory") or {}).get("note")
    if note:
        lines.append(f"  note: {note}")
    rows = p.get("comparison") or []
    if rows:
        lines += _table(rows)
    elif p.get("mode") != "static":
        lines.append("  (no theory for this combination of boundary and observables)")
    return lines


#: Metropolis acceptance below which the summary says that the dynamics are slowed
LOW_ACCEPTANCE = 0.98


def format_summary(summary: dict, path=None) -> str:
    """The human-readable summary: a table "quantity | measured +- SE | theory | z"
    per point, with tau_c, realizations and wall time."""
    lines = [f"polyfem: {summary.get('title') or 'results'}" + (f"  [{path}]" if path else "")]
    prov = summary.get("provenance") or {}
    git = prov.get("git_revision")
    head = (f"  scene hash {str(summary.get('scene_hash'))[:16]}, seed {summary.get('seed')}, "
            f"polyfem {prov.get('polyfem')}" + (f" (git {git[:10]})" if git else ""))
    if "points" in summary:  # without a sweep the point's own line says it
        head += (f"; {summary.get('realizations')} realizations, wall time "
                 f"{summary.get('wall_time_s', 0.0):.1f} s")
    lines.append(head)
    if "points" in summary:
        for p in summary["points"]:
            lines.append("")
            lines.append(f"point {p.get('index')}: {p.get('label') or p.get('parameters')}")
            lines += _point_block(p)
        lines += _sweep_table(summary["points"])
    else:
        lines += _point_block(summary)
    if summary.get("being_written"):
        lines.append("")
        lines.append(f"  a run is writing this file now: {summary.get('realizations_stored', 0)} "
                     "realization(s) in so far (as of its last flush)")
    elif not summary.get("finished", True):
        lines.append("")
        lines.append("  to finish it, run the same `polyfem run` command again (it resumes)")
    return "\n".join(lines)


#: theory columns of the sweep table, shown where the summaries hold them (the
#: first one present is the reference of z)
LP_MODELS = (("persistence_length_chain", "chain"),
             ("persistence_length_static", "static Timoshenko"),
             ("persistence_length_abaqus", "Abaqus emulation"))


def _sweep_table(points) -> List[str]:
    from .compare import z_score

    rows = [p for p in points if p.get("persistence_length") and (p.get("theory") or {}).get("tip")]
    if not rows:
        return []
    models = [(key, name) for key, name in LP_MODELS
              if any(key in p["theory"]["tip"] for p in rows)]
    widths = [max(len(name), 8) for _, name in models]
    lines = ["", "persistence length over the sweep (um):",
             "  point  parameters                          lp measured +- SE     "
             + "  ".join(name.ljust(w) for (_, name), w in zip(models, widths)) + "  z"]
    for p in rows:
        lp, tt = p["persistence_length"], p["theory"]["tip"]
        theory = [tt.get(key, float("nan")) for key, _ in models]
        z = z_score(lp["value"], lp.get("se"), theory[0]) if models else None
        lines.append(f"  {p['index']:<5}  {p.get('label', ''):<34}  {_pm(lp['value'], lp['se']):<20}  "
                     + "  ".join(f"{v:<{w}.5g}" for v, w in zip(theory, widths))
                     + f"  {float('nan') if z is None else z:+.2f}")
    return lines


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
