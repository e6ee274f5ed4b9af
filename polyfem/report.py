"""A Markdown report with figures, read from a results file only.

:func:`write_report` reads the summary (:func:`polyfem.run.read_results`) and,
for tip clouds, the stored tip samples of the used realizations, draws the
figures of :mod:`polyfem.plots` and writes ``report.md`` with the tables
"quantity | measured +- SE | theory | z", tau_c, realizations, wall time,
provenance and the scene text. Nothing is recomputed.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import List

import numpy as np

from . import plots

__all__ = ["write_report", "tip_samples"]

#: Tip-cloud figures are drawn per point for sweeps of at most this many points.
MAX_CLOUDS = 6


def tip_samples(path, point_index: int = 0, columns=("x", "y")):
    """All stored tip samples (default x, y; ``columns=("y", "z")`` in 3-D) of the used
    realizations of a point, um."""
    from .store import Store

    out = [[] for _ in columns]
    with Store.open(path, "r") as store:
        for r in store.point(point_index).iter_realizations():
            if r.used is False or any(f"tip.{c}" not in r.arrays for c in columns):
                continue
            for o, c in zip(out, columns):
                o.append(np.asarray(r.arrays[f"tip.{c}"], float))
    if not out[0]:
        return tuple(np.zeros(0) for _ in columns)
    return tuple(np.concatenate(o) for o in out)


def _fmt(v, digits=6):
    if v is None:
        return ""
    if isinstance(v, float) and not math.isfinite(v):
        return "nan"
    return f"{v:.{digits}g}"


def _pm(value, se) -> str:
    from .estimate import format_value_error

    return format_value_error(value, se, missing="").replace("+/-", "±")


def _md(text: str) -> str:
    """Escape what Markdown would read as HTML or table syntax (<y^2>, |)."""
    return str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace(
        "|", "\\|")


def _md_table(rows) -> List[str]:
    out = ["| quantity | measured ± SE | theory | z | note |", "|---|---|---|---|---|"]
    for r in rows:
        unit = f" ({r['unit']})" if r.get("unit") else ""
        z = "" if r.get("z") is None else f"{r['z']:+.2f}"
        out.append(f"| {_md(r['quantity'] + unit)} | {_pm(r.get('measured'), r.get('se'))} | "
                   f"{_fmt(r.get('theory'))} | {z} | {_md(r.get('note', ''))} |")
    return out


def _point_section(p, images) -> List[str]:
    lines = []
    if not p.get("finished", True) and "comparison" not in p:
        return [f"Not finished: {p.get('realizations_stored', 0)} realization(s) stored.", ""]
    if p.get("mode") == "static":
        st = p["static"]
        lines.append(f"Static solve: tip at ({_fmt(st['tip_position'][0])}, "
                     f"{_fmt(st['tip_position'][1])}) um, rotation {_fmt(st['tip_rotation'])} rad "
                     f"({st['load_steps']} load steps, {st['newton_iterations']} Newton iterations).")
    else:
        lines.append(f"tau_c = {_fmt(p['tau_c'], 4)} s ({p.get('tau_convention')} convention; "
                     f"exact {_fmt(p['tau_exact'], 4)} s, seed paper's q1* {_fmt(p['tau_paper'], 4)} s); "
                     f"{p.get('realizations')} realizations"
                     + (" (stopped by the target error)" if p.get("stopped_by_rule") else "")
                     + f"; wall time {p.get('wall_time_s', 0.0):.1f} s.")
    note = (p.get("theory") or {}).get("note")
    if note:
        lines += ["", f"Note: {note}."]
    lines.append("")
    if p.get("comparison"):
        lines += _md_table(p["comparison"])
        lines.append("")
    for img, caption in images:
        lines += [f"![{_md(caption)}]({img})", "", f"*{_md(caption)}*", ""]
    return lines


def write_report(results_path, directory) -> List[Path]:
    """Write the figures and ``report.md`` for a results file into ``directory``.

    Returns the paths written (``report.md`` last).  Needs matplotlib (the
    ``plots`` extra): without it a :class:`~polyfem.errors.MissingExtraError`
    is raised before anything is written.
    """
    from .run import read_results

    plots.require_matplotlib()
    results_path = Path(results_path)
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    summary = read_results(results_path)
    points = summary.get("points") or [dict(summary, index=0)]
    title = summary.get("title") or results_path.name
    written: List[Path] = []
    per_point: dict = {p.get("index", 0): [] for p in points}

    msd = plots.msd_figure(points, out / "msd.png",
                           title=title if "MSD" in title else f"{title}: end-to-end MSD")
    if msd:
        written.append(msd)
        for p in points:
            if p.get("end_to_end_msd"):
                per_point[p.get("index", 0)].append(
                    (msd.name, "F(t) = MSD 90 lp^2/L^4 against t/tau_c (log-log): measured "
                     "(points, ±1 SE band), the exact continuum mode sum (T2.3) without (solid) and "
                     "with (dashed) the axial stretch, and (dotted, constant schedule) the exact "
                     "linear response of the discretised model at the run's mesh and time step"))
                break
    if len(points) <= MAX_CLOUDS:
        for p in points:
            if not (p.get("tip") or {}).get("samples"):
                continue
            k = p.get("index", 0)
            name = "tip_cloud.png" if len(points) == 1 else f"tip_cloud_{k}.png"
            if (p.get("physics") or {}).get("dimension") == 3:
                if (p.get("physics") or {}).get("boundary") != "grafted":
                    continue   # a free tip diffuses: no cloud to show
                y, z = tip_samples(results_path, k, ("y", "z"))
                fig = plots.tip_cloud_3d_figure(p, y, z, out / name,
                                                title=f"Tip cloud in y and z "
                                                      f"{p.get('label') or ''}".strip())
                if fig:
                    written.append(fig)
                    per_point[k].append((fig.name, "Tip positions in the y-z plane with the "
                                         "marginals P(y), P(z) (Poisson error bars) and the "
                                         "Gaussians of the exact 3-D chain's <y^2>, <z^2> "
                                         "(docs/model3d.md section 4)"))
                continue
            x, y = tip_samples(results_path, k)
            fig = plots.tip_cloud_figure(p, x, y, out / name,
                                         title=f"Tip cloud {p.get('label') or ''}".strip())
            if fig:
                written.append(fig)
                per_point[k].append((fig.name, "Tip positions with the marginals P(x), P(y) "
                                     "(Poisson error bars) and theory: the WLC P(x) and the "
                                     "Gaussian P(y) with the exact chain's <y^2> (T3.2, T3.3)"))
    sweep_fig = plots.persistence_sweep_figure(points, out / "persistence_length.png",
                                               title=f"{title}")
    if sweep_fig:
        written.append(sweep_fig)
    static_fig = plots.static_figure(points, out / "static.png", title=title)
    if static_fig and len(points) > 1:
        written.append(static_fig)

    prov = summary.get("provenance") or {}
    pk = prov.get("packages") or {}
    lines = [f"# {title}", "",
             f"Results file `{results_path.name}`; scene hash `{summary.get('scene_hash')}`, "
             f"seed {summary.get('seed')}; created {summary.get('created_utc')}, "
             f"{summary.get('sessions')} session(s); {summary.get('realizations')} realizations, "
             f"wall time {summary.get('wall_time_s', 0.0):.1f} s.", "",
             f"polyfem {prov.get('polyfem')}, git {prov.get('git_revision')}"
             + (" (dirty)" if prov.get("git_dirty") else "") + "; "
             + ", ".join(f"{k} {v}" for k, v in pk.items() if v) + ".", "",
             "z = (measured - theory) / SE. Theory references and their THEORY.md sections "
             "(T§n) are in the notes; see polyfem/compare.py.", ""]
    if not summary.get("finished", True):
        lines += ["**The run is not finished**; run the same `polyfem run` command again to "
                  "resume.", ""]
    if sweep_fig:
        lines += ["## Persistence length over the sweep", "",
                  f"![lp against L]({sweep_fig.name})", "",
                  "*lp = L^3/(3&lt;y^2&gt;) against L per value of the other swept parameters, with "
                  "the static Timoshenko cantilever model (dashed; the exact small-deflection "
                  "answer by equipartition, T§3.1) and the Abaqus f_p emulation (dotted; the "
                  "T§3.1 hypothesis for the seed paper's chi = 6 result).*", "",
                  "| point | parameters | lp measured ± SE (um) | chain (um) | static Timoshenko "
                  "(um) | Abaqus emulation (um) | z |", "|---|---|---|---|---|---|---|"]
        for p in points:
            lp, tt = p.get("persistence_length"), (p.get("theory") or {}).get("tip")
            if not lp or not tt:
                continue
            z = (lp["value"] - tt["persistence_length_chain"]) / lp["se"] if lp.get("se") else None
            lines.append(f"| {p['index']} | {_md(p.get('label'))} | {_pm(lp['value'], lp['se'])} | "
                         f"{_fmt(tt['persistence_length_chain'], 5)} | "
                         f"{_fmt(tt['persistence_length_static'], 5)} | "
                         f"{_fmt(tt.get('persistence_length_abaqus'), 4)} | "
                         f"{'' if z is None else f'{z:+.2f}'} |")
        lines.append("")
    if static_fig and len(points) > 1:
        lines += ["## Static tip deflection", "", f"![static]({static_fig.name})", ""]
    for p in points:
        k = p.get("index", 0)
        head = f"## Point {k}: {p.get('label')}" if len(points) > 1 else "## Results"
        lines += [head, ""] + _point_section(p, per_point.get(k, []))
    lines += ["## Scene", "", "```toml", (summary.get("scene_text") or "").rstrip(), "```", ""]
    md = out / "report.md"
    md.write_text("\n".join(lines), encoding="utf-8")
    written.append(md)
    return written
