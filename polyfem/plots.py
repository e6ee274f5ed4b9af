"""Figures drawn from stored results only (never by recomputing a simulation).

Each function takes what :func:`polyfem.run.read_results` returns (a point
summary, or the list of points of a sweep) and, for the tip cloud, the raw tip
samples read from the results file, writes a PNG and returns its path.
matplotlib is imported inside the functions and used through its Agg canvas,
so importing polyfem never needs it and no global backend is switched; it is
the ``plots`` extra, and without it :func:`require_matplotlib` raises a
one-line :class:`~polyfem.errors.MissingExtraError`.

Units: lengths um, times s (plotted as t / tau_c).
"""
from __future__ import annotations

from pathlib import Path
from typing import Mapping, Optional, Sequence

import numpy as np

from . import compare
from .errors import require_extra

__all__ = ["msd_figure", "tip_cloud_figure", "persistence_sweep_figure", "static_figure",
           "require_matplotlib"]

_DPI = 110


def require_matplotlib(needed_for: str = "drawing the figures (polyfem report)"):
    """matplotlib, or a :class:`~polyfem.errors.MissingExtraError` naming the
    ``plots`` extra; called before anything is written."""
    return require_extra("matplotlib", needed_for)


def _figure(width=6.4, height=4.8):
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=_DPI)
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=_DPI, bbox_inches="tight")
    return path


def _label(point: Mapping) -> str:
    return point.get("label") or point.get("title") or ""


def msd_figure(points: Sequence[Mapping], path, title: str = "") -> Optional[Path]:
    """F(t) = MSD 90 lp^2/L^4 against t/tau_c (log-log): measured with a +-1 SE
    band, the exact mode sum without stretch (solid) and with the axial stretch
    term (dashed), THEORY.md section 2.3. Returns None if no point has an MSD."""
    pts = [p for p in points if p.get("end_to_end_msd") and np.size(p["end_to_end_msd"]["t"])]
    if not pts:
        return None
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    colors = [f"C{i % 10}" for i in range(len(pts))]
    for p, c in zip(pts, colors):
        m = p["end_to_end_msd"]
        tau = p["tau_c"]
        x = np.asarray(m["t"], float) / tau
        f = np.asarray(m["F"], float)
        se = np.asarray(m["F_se"], float)
        ok = (x > 0) & np.isfinite(f) & (f > 0)
        name = _label(p) or p.get("physics", {}).get("boundary", "")
        ax.plot(x[ok], f[ok], "o", ms=2.5, color=c,
                label="measured" if len(pts) == 1 else f"measured {name}".strip())
        lo = np.clip(f - np.nan_to_num(se), 1e-300, None)
        ax.fill_between(x[ok], lo[ok], (f + np.nan_to_num(se))[ok], color=c, alpha=0.25, lw=0)
        th = (p.get("theory") or {}).get("end_to_end_msd")
        if th and np.size(th["t"]):
            tx = np.asarray(th["t"], float) / tau
            k = tx > 0
            ax.plot(tx[k], np.asarray(th["F"], float)[k], "-", color=c, lw=1.2,
                    label="theory (mode sum, no stretch)")
            ax.plot(tx[k], np.asarray(th["F_with_stretch"], float)[k], "--", color=c, lw=0.9,
                    label=f"theory with axial stretch (+{100 * th['stretch_share']:.2g} %)")
            if th.get("F_discrete") is not None and np.size(th["F_discrete"]) == np.size(th["t"]):
                ax.plot(tx[k], np.asarray(th["F_discrete"], float)[k], ":", color="k", lw=1.2,
                        label="discretised model, exact linear response")
    # F = 1 is the small-deflection plateau: drawn only beside a valid theory (a flexible
    # filament's plateau is 2 Var R of its exact chain, not this)
    if any((p.get("theory") or {}).get("end_to_end_msd") for p in pts):
        ax.axhline(1.0, color="0.5", lw=0.6, ls=":")
    ax.set_xscale("log")
    ax.set_yscale("log")
    conv = pts[0].get("tau_convention", "exact")
    ax.set_xlabel(f"t / tau_c  (tau_c: {conv} lowest mode)")
    ax.set_ylabel("F(t) = MSD(R) 90 lp^2 / L^4")
    ax.set_title(title or "End-to-end MSD, rescaled")
    ax.legend(fontsize=7, loc="lower right")
    ax.grid(True, which="both", alpha=0.2)
    return _save(fig, path)


def tip_cloud_figure(point: Mapping, x, y, path, title: str = "",
                     max_points: int = 20000) -> Optional[Path]:
    """Tip cloud of a grafted filament with the marginals P(x) and P(y).

    Histograms of all stored samples with Poisson error bars (sqrt(counts); the
    samples are correlated in time, so these bars understate the scatter);
    theory: P(y) Gaussian with the exact discrete chain's <y^2> and P(x) of the
    weakly bending WLC with lp = EI/kT (THEORY.md section 3.2; drawn only when
    the shear compliance is below 1 % of the bending compliance).
    """
    from .statistics import histogram_density

    x = np.asarray(x, float).ravel()
    y = np.asarray(y, float).ravel()
    if x.size < 2:
        return None
    fig = _figure(7.0, 6.0)
    gs = fig.add_gridspec(2, 2, width_ratios=(3, 1.2), height_ratios=(1.2, 3), wspace=0.06,
                          hspace=0.06)
    ax = fig.add_subplot(gs[1, 0])
    axx = fig.add_subplot(gs[0, 0], sharex=ax)
    axy = fig.add_subplot(gs[1, 1], sharey=ax)
    step = max(1, x.size // max_points)
    ax.plot(x[::step], y[::step], ".", ms=1.0, alpha=0.3, color="C0", rasterized=True)
    ax.set_xlabel("tip x (um)")
    ax.set_ylabel("tip y (um)")
    # P(x) has a long tail toward short x: bin the bulk (samples below the
    # range still count in the normalisation)
    hx = histogram_density(x, bins=50, range=(float(np.quantile(x, 0.002)), float(x.max())))
    hy = histogram_density(y, bins=50)
    axx.errorbar(hx.centers, hx.density, yerr=hx.error, fmt=".", ms=3, color="C0", lw=0.8,
                 label="measured")
    axy.errorbar(hy.density, hy.centers, xerr=hy.error, fmt=".", ms=3, color="C0", lw=0.8)
    phys = point.get("physics", {})
    tt = (point.get("theory") or {}).get("tip")
    if tt:
        xs = np.linspace(hx.edges[0], hx.edges[-1], 400)
        ys = np.linspace(hy.edges[0], hy.edges[-1], 400)
        # the WLC P(x) ignores shear, which adds to Var x (THEORY.md 3.3): drawn only
        # where the shear compliance is below 1 % of the bending one
        shear_share = 3 * phys["bending_stiffness"] / (phys["shear_stiffness"]
                                                       * phys["length"] ** 2)
        if shear_share < 0.01:
            axx.plot(xs, compare.tip_x_pdf(xs, phys["length"], phys["persistence_length"]),
                     "-", color="C3", lw=1.2, label="WLC P(x)")
        axy.plot(compare.tip_y_pdf(ys, tt["y_var"]), ys, "-", color="C3", lw=1.2,
                 label="Gaussian, chain <y^2>")
        axx.legend(fontsize=7, loc="upper left")
        axy.legend(fontsize=7, loc="lower right")
    axx.set_ylabel("P(x) (1/um)")
    axy.set_xlabel("P(y) (1/um)")
    for a in (axx,):
        a.tick_params(labelbottom=False)
    axy.tick_params(labelleft=False)
    n = point.get("tip", {}).get("samples", x.size)
    fig.suptitle(title or f"Tip cloud ({n} samples)", fontsize=10)
    return _save(fig, path)


def tip_cloud_3d_figure(point: Mapping, y, z, path, title: str = "",
                        max_points: int = 20000) -> Optional[Path]:
    """The tip cloud of a grafted 3-D filament in the y-z plane, with the marginals P(y)
    and P(z) (Poisson error bars; the samples are correlated, so these bars understate
    the scatter) and theory: Gaussians with the exact discrete 3-D chain's <y^2> and
    <z^2> (docs/model3d.md section 4; direct sampling, polyfem.compare)."""
    from .statistics import histogram_density

    y = np.asarray(y, float).ravel()
    z = np.asarray(z, float).ravel()
    if y.size < 2:
        return None
    fig = _figure(6.5, 6.5)
    gs = fig.add_gridspec(2, 2, width_ratios=(3, 1.2), height_ratios=(1.2, 3), wspace=0.06,
                          hspace=0.06)
    ax = fig.add_subplot(gs[1, 0])
    axy = fig.add_subplot(gs[0, 0], sharex=ax)
    axz = fig.add_subplot(gs[1, 1], sharey=ax)
    step = max(1, y.size // max_points)
    ax.plot(y[::step], z[::step], ".", ms=1.0, alpha=0.3, color="C0", rasterized=True)
    ax.set_xlabel("tip y (um)")
    ax.set_ylabel("tip z (um)")
    hy = histogram_density(y, bins=50)
    hz = histogram_density(z, bins=50)
    axy.errorbar(hy.centers, hy.density, yerr=hy.error, fmt=".", ms=3, color="C0", lw=0.8,
                 label="measured")
    axz.errorbar(hz.density, hz.centers, xerr=hz.error, fmt=".", ms=3, color="C0", lw=0.8)
    chain = ((point.get("theory") or {}).get("tip") or {}).get("chain")
    if chain:
        ys = np.linspace(hy.edges[0], hy.edges[-1], 400)
        zs = np.linspace(hz.edges[0], hz.edges[-1], 400)
        axy.plot(ys, compare.tip_y_pdf(ys, chain["y_mean_square"]), "-", color="C3", lw=1.2,
                 label="Gaussian, chain <y^2>")
        axz.plot(compare.tip_y_pdf(zs, chain["z_mean_square"]), zs, "-", color="C3", lw=1.2,
                 label="chain <z^2>")
        axy.legend(fontsize=7, loc="upper left")
        axz.legend(fontsize=7, loc="lower right")
    axy.set_ylabel("P(y) (1/um)")
    axz.set_xlabel("P(z) (1/um)")
    axy.tick_params(labelbottom=False)
    axz.tick_params(labelleft=False)
    n = point.get("tip", {}).get("samples", y.size)
    fig.suptitle(title or f"Tip cloud in y and z ({n} samples)", fontsize=10)
    return _save(fig, path)


def _group_key(point: Mapping, along: str) -> tuple:
    return tuple((k, v) for k, v in sorted(point.get("parameters", {}).items()) if k != along)


def _group_label(key: tuple) -> str:
    if not key:
        return ""
    return ", ".join(f"{k.split('.')[-1]} = {v:g}" if isinstance(v, float) else
                     f"{k.split('.')[-1]} = {v}" for k, v in key)


def persistence_sweep_figure(points: Sequence[Mapping], path, title: str = "") -> Optional[Path]:
    """lp = L^3/(3 <y^2>) against L, one series per value of the other swept
    parameters (e.g. chi), with the static Timoshenko cantilever model
    lp/(1 + 3EI/(k_sGA L^2)) dashed (THEORY.md section 3.1, the exact
    small-deflection answer) and the Abaqus-emulation lp_eff dotted (the
    hypothesis of THEORY.md section 3.1 for the seed paper's chi = 6 result).
    Returns None unless the sweep varies ``filament.length`` with a tip observable."""
    pts = [p for p in points if p.get("persistence_length") and (p.get("theory") or {}).get("tip")
           and "filament.length" in p.get("parameters", {})]
    if len(pts) < 2:
        return None
    groups: dict = {}
    for p in pts:
        groups.setdefault(_group_key(p, "filament.length"), []).append(p)
    fig = _figure(7.0, 5.0)
    ax = fig.add_subplot(1, 1, 1)
    for i, (key, members) in enumerate(groups.items()):
        c = f"C{i % 10}"
        members = sorted(members, key=lambda p: p["physics"]["length"])
        L = np.array([p["physics"]["length"] for p in members])
        lp = np.array([p["persistence_length"]["value"] for p in members])
        se = np.array([p["persistence_length"]["se"] for p in members])
        ax.errorbar(L, lp, yerr=se, fmt="o", color=c, ms=4, capsize=2,
                    label=_group_label(key) or "measured")
        ph = members[0]["physics"]
        Ls = np.linspace(0.8 * L.min(), 1.05 * L.max(), 200)
        models = compare.persistence_length_models(
            Ls, ph["bending_stiffness"], ph["shear_stiffness_physical"], ph["kT"],
            ph["elements"], ph["area"], ph["second_moment"])
        ax.plot(Ls, models["static"], "--", color=c, lw=1.0)
        ax.plot(Ls, models["abaqus"], ":", color=c, lw=1.0)
    ax.plot([], [], "k--", lw=1.0, label="static Timoshenko cantilever")
    ax.plot([], [], "k:", lw=1.0, label="Abaqus f_p emulation (hypothesis)")
    ax.set_yscale("log")
    ax.set_xlabel("contour length L (um)")
    ax.set_ylabel("lp = L^3 / (3 <y_tip^2>)  (um)")
    ax.set_title(title or "Persistence length of grafted filaments")
    ax.legend(fontsize=7, loc="best", ncol=2)
    ax.grid(True, which="both", alpha=0.2)
    return _save(fig, path)


def static_figure(points: Sequence[Mapping], path, title: str = "") -> Optional[Path]:
    """Static tip deflection against the load, with the linear cantilever, the
    elastica and the arc where they apply (docs/model.md section 2)."""
    pts = [p for p in points if p.get("static") and (p.get("theory") or {}).get("static")]
    if not pts:
        return None
    fig = _figure()
    ax = fig.add_subplot(1, 1, 1)
    rows = []
    for p in pts:
        ph = p["physics"]
        fy, m = ph["tip_force"][1], ph["tip_moment"]
        load, kind = (fy * ph["length"] ** 2 / ph["bending_stiffness"], "force") if fy else \
            (m * ph["length"] / ph["bending_stiffness"], "moment")
        th = p["theory"]["static"]
        rows.append((load, p["static"]["tip_position"][1] / ph["length"], th, kind, ph))
    rows.sort(key=lambda r: r[0])
    ax.plot([r[0] for r in rows], [r[1] for r in rows], "o", color="C0", label="polyfem")
    kinds = {r[3] for r in rows}
    if len(kinds) == 1:
        # smooth theory curves over the load range, same filament
        ph = rows[-1][4]
        scale = ph["length"] ** 2 / ph["bending_stiffness"] if kinds == {"force"} else \
            ph["length"] / ph["bending_stiffness"]
        top = max(r[0] for r in rows)
        loads = np.linspace(top / 200, top, 200)
        curves: dict = {}
        for load in loads:
            force = (0.0, load / scale) if kinds == {"force"} else (0.0, 0.0)
            moment = 0.0 if kinds == {"force"} else load / scale
            th = compare.static_predictions(ph["length"], ph["elements"], ph["bending_stiffness"],
                                            ph["shear_stiffness"], ph["axial_stiffness"], force,
                                            moment)
            for name in ("elastica", "linear_cantilever", "arc"):
                if name in th:
                    curves.setdefault(name, []).append((load, th[name]["tip_position"][1]
                                                        / ph["length"]))
        for name, style in (("elastica", "-"), ("linear_cantilever", "--"), ("arc", "-.")):
            if name in curves:
                xs, ys = zip(*curves[name])
                ax.plot(xs, ys, style, color="C3" if name != "linear_cantilever" else "0.4",
                        lw=1.0, label=name.replace("_", " "))
    kinds = {r[3] for r in rows}
    ax.set_xlabel("P L^2 / EI" if kinds == {"force"} else
                  ("M L / EI" if kinds == {"moment"} else "load (dimensionless)"))
    ax.set_ylabel("tip deflection y / L")
    ax.set_title(title or "Static cantilever")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.2)
    return _save(fig, path)
