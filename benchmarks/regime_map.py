"""Regime map: bias +- SE of the equilibrium and the MSD against the exact discrete chain.

A filament of L = 10 um with the microtubule section (E1 chosen for L/lp, lp = EI/kT) is run
for L/lp, the anisotropy chi (transversely isotropic, E1/G12 = 10^chi; 'iso' is the
isotropic nu = 0.3 material), the element count N and dt = tau / k, tau being the longest
relaxation time of the lowest bending mode with shear (theory.longest_relaxation_time:
tau_1 of the free chain, tau_c of the grafted one). Each run starts from exact equilibrium
draws of several realizations (spawned seeds, no burn-in) and steps for a fixed wall
budget. Measured against the exact discrete Reissner chain (polyfem.theory):

* free ends: <R^2> (end-to-end) and <kappa^2> (mean over the elements);
* grafted ends: the tip <y^2> (theory.reissner_chain_tip_moments);
* hinged ends (``--boundaries hinged``): <R^2>, <kappa^2> and the midpoint <y^2> of the
  exact hinged chain (theory.hinged_chain_statistics, ``HINGED_SAMPLES`` weighted draws per
  point; its SE is added to the run's in quadrature);
* all (``msd``): the MSD of the end-to-end vector (free), of the tip y (grafted) or of the
  midpoint y (hinged) at
  lags 0.1, 0.3 and 1 tau, against the run of the same point (boundary, L/lp, chi, N,
  step) at the finest dt that was run (no extrapolation; the finest run itself has none).

SEs come from polyfem.statistics.mean (blocking per realization, realizations pooled); a
'u' marks an SE the estimator flags unreliable (series not much longer than its
correlation time), a '*' an SE above 0.3 %, a '!' a bias beyond 4 SE.

Steps (``--steps``): 'theta' (default theta method, default drag), 'fixman' (theta with
the Fixman force, Rayleigh rotational drag), 'metropolis' (Metropolis-adjusted, Rayleigh
drag), 'recommended' (fixman where the model accepts it, else metropolis: the Fixman force
is refused for thermal shear angles above 0.03 rad per element, docs/model.md 10.4).
Wall time per run is one core's; the CPU time is printed beside it (the machine may be
shared). Prints a table and writes JSON (benchmarks/results/<name>.json; with ``--docs``
also docs/benchmarks/<name>.txt and .json).

    python benchmarks/regime_map.py [--budget SECONDS_PER_RUN] [--quick] [--steps S,...]
    python benchmarks/regime_map.py --full --budget 8 --docs   # 324 runs, ~46 min
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag, default_drag
from polyfem.dynamics.integrator import MetropolisAdjusted, ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.errors import ParameterError
from polyfem.material import make_material
from polyfem.section import HollowCircle
from polyfem.statistics import mean
from polyfem.statistics.correlated import UnreliableEstimateWarning

KT = 4.045e-3  # pN um
ZETA = 2e-3    # pN s/um^2
LENGTH = 10.0  # um
LAGS = (0.1, 0.3, 1.0)  # tau
SE_TARGET = 0.003
Z_LIMIT = 4.0
REALIZATIONS = 4
STEPS = ("theta", "fixman", "metropolis", "recommended")
OBSERVABLES = ("R2", "kappa2", "tip_y2", "mid_y2", "msd")
BOUNDARIES = ("free", "grafted", "hinged")
#: weighted draws of the exact hinged chain per (L/lp, chi, N)
HINGED_SAMPLES = 1_000_000
FULL = {"ratios": (1e-3, 0.1, 0.6, 2.0, 4.0, 10.0), "chis": ("0", "3", "6"),
        "ns": (10, 20, 40), "dts": (10, 100, 1000), "steps": ("recommended",),
        "observables": OBSERVABLES}
LEGACY = {"ratios": (0.1, 0.6, 2.0, 4.0), "chis": ("iso",), "ns": (10, 20), "dts": (100, 1000),
          "steps": ("theta", "fixman", "metropolis"), "observables": ("R2", "kappa2")}
QUICK = {"ratios": (0.6, 4.0), "chis": ("iso",), "ns": (10,), "dts": (100,)}


def filament(ratio, elements, chi="iso", boundary="free"):
    """A microtubule-section filament whose E (E1) gives L/lp = ratio (lp = EI/kT).

    ``chi``: 'iso' (isotropic, nu = 0.3) or the anisotropy order of the transversely
    isotropic material (E1/G12 = 10^chi)."""
    section = HollowCircle()
    e1 = (LENGTH / ratio) * KT / section.second_moment
    if chi == "iso":
        mat = make_material("isotropic", E=e1, nu=0.3)
    else:
        mat = make_material("transversely-isotropic", E1=e1, chi=float(chi))
    return Filament(LENGTH, elements, mat, section=section, boundary=boundary)


def relaxation_time(fil, boundary):
    """tau (s) of the lowest bending mode with shear (quasi-static Timoshenko modes)."""
    return theory.longest_relaxation_time(boundary, LENGTH, fil.bending_stiffness, ZETA,
                                          shear_stiffness=fil.shear_stiffness)


def build_model(fil, step, dt):
    """(model, step actually used, why) for the requested step name."""
    rayleigh = Drag(ZETA, rotational="rayleigh")
    if step == "recommended":
        try:
            return (BrownianFilament(fil, rayleigh, KT, ThetaMethod(fixman_correction=True)),
                    "fixman", "")
        except ParameterError as err:
            return (BrownianFilament(fil, rayleigh, KT, MetropolisAdjusted()), "metropolis",
                    str(err))
    if step == "metropolis":
        return BrownianFilament(fil, rayleigh, KT, MetropolisAdjusted()), step, ""
    if step == "fixman":
        return BrownianFilament(fil, rayleigh, KT, ThetaMethod(fixman_correction=True)), step, ""
    return (BrownianFilament(fil, default_drag(fil, KT, dt, coefficient=ZETA), KT,
                             ThetaMethod()), step, "")


def estimate(series):
    """(value, SE, unreliable) of the mean of correlated per-realization series."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnreliableEstimateWarning)
        e = mean(list(series))
    bad = any(issubclass(w.category, UnreliableEstimateWarning) for w in caught)
    return float(e.value), float(e.standard_error), bad


def _observable_row(name, series, exact, exact_se=0.0):
    value, se, bad = estimate(series)
    return {f"{name}": value, f"{name}_exact": exact, f"{name}_bias": value / exact - 1,
            f"{name}_se": float(np.hypot(se, value * exact_se / exact)) / exact,
            f"{name}_unreliable": bad}


_HINGED = {}


def hinged_exact(ratio, chi, elements, fil):
    """theory.hinged_chain_statistics of the point (cached; HINGED_SAMPLES draws, seed 1)."""
    key = (ratio, chi, elements)
    if key not in _HINGED:
        _HINGED[key] = theory.hinged_chain_statistics(
            LENGTH, elements, fil.axial_stiffness, fil.shear_stiffness, fil.bending_stiffness,
            KT, samples=HINGED_SAMPLES, rng=1)
    return _HINGED[key]


def run_point(ratio, elements, per_tau, step, budget, seed=17, chi="iso", boundary="free",
              observables=("R2", "kappa2")):
    """One run: returns a dict of the settings, the estimates and the work done."""
    fil = filament(ratio, elements, chi, boundary)
    tau = relaxation_time(fil, boundary)
    dt = tau / per_tau
    model, used, why = build_model(fil, step, dt)
    n = elements
    key = [seed, BOUNDARIES.index(boundary), int(round(ratio * 1e4)),
           999 if chi == "iso" else int(float(chi) * 10), n, per_tau]
    rs = [model.new_realization(s, initial="equilibrium")
          for s in np.random.SeedSequence(key).spawn(REALIZATIONS)]
    every = max(1, per_tau // 50)
    if boundary == "free":
        dofs = np.concatenate([[0, 1, 3 * n, 3 * n + 1], np.arange(2, 3 * n + 3, 3)])
    elif boundary == "hinged":
        dofs = np.concatenate([[0, 3 * n, 3 * (n // 2) + 1], np.arange(2, 3 * n + 3, 3)])
    else:
        dofs = np.array([3 * n + 1])
    model.advance(rs, every, dt)  # compile and warm
    series = {k: [] for k in ("r2", "k2", "ex", "ey", "y", "ym")}
    chunk = 200 * every
    steps = 0
    c0 = time.process_time()
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < budget:
        ta = time.perf_counter()
        rec = model.advance(rs, chunk, dt, record_every=every, record_dofs=dofs)
        steps += chunk
        if boundary == "free":
            ex, ey = rec[:, :, 2] - rec[:, :, 0], rec[:, :, 3] - rec[:, :, 1]
            series["ex"].append(ex)
            series["ey"].append(ey)
            series["r2"].append(ex ** 2 + ey ** 2)
            kappa = np.diff(rec[:, :, 4:], axis=2) / fil.element_lengths[0]
            series["k2"].append((kappa ** 2).mean(axis=2))
        elif boundary == "hinged":
            series["r2"].append((rec[:, :, 1] - rec[:, :, 0]) ** 2)
            series["ym"].append(rec[:, :, 2])
            kappa = np.diff(rec[:, :, 3:], axis=2) / fil.element_lengths[0]
            series["k2"].append((kappa ** 2).mean(axis=2))
        else:
            series["y"].append(rec[:, :, 0])
        spent = time.perf_counter() - ta
        # chunks of about 0.5 s, a whole number of records
        chunk = max(every, int(chunk * min(4.0, 0.5 / max(spent, 1e-3))) // every * every)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    data = {k: np.concatenate(v, axis=1) for k, v in series.items() if v}
    row = {"boundary": boundary, "L_over_lp": ratio, "chi": chi, "elements": n,
           "per_tau": per_tau, "dt_over_tau": 1.0 / per_tau, "tau_s": tau, "step": step,
           "integrator": used, "why": why, "realizations": REALIZATIONS,
           "steps": steps * len(rs), "duration_tau": steps / per_tau, "wall_s": wall,
           "cpu_s": cpu, "shear_angle_rad": float(np.sqrt(KT / (fil.shear_stiffness
                                                                * fil.element_lengths[0]))),
           "acceptance": float(np.mean([r.statistics.acceptance_rate for r in rs]))}
    l0 = fil.element_lengths[0]
    if boundary == "free":
        if "R2" in observables:
            row.update(_observable_row("R2", data["r2"], theory.chain_mean_square_end_to_end(
                LENGTH, n, fil.axial_stiffness, fil.shear_stiffness, fil.bending_stiffness, KT)))
        if "kappa2" in observables:
            row.update(_observable_row("kappa2", data["k2"], theory.chain_mean_square_curvature(
                l0, fil.bending_stiffness, KT)))
    elif boundary == "hinged":
        exact = hinged_exact(ratio, chi, n, fil)
        for name, key_, data_key in (("R2", "mean_square", "r2"),
                                     ("kappa2", "mean_square_curvature", "k2"),
                                     ("mid_y2", "mean_square_midpoint", "ym")):
            if name in observables:
                series_ = data[data_key] ** 2 if name == "mid_y2" else data[data_key]
                row.update(_observable_row(name, series_, *exact[key_]))
    elif "tip_y2" in observables:
        exact = theory.reissner_chain_tip_moments(
            LENGTH, n, fil.bending_stiffness, KT, shear_stiffness=fil.shear_stiffness,
            axial_stiffness=fil.axial_stiffness).mean_square_y
        row.update(_observable_row("tip_y2", data["y"] ** 2, exact))
    if "msd" in observables:
        for lag in LAGS:
            k = int(round(lag * per_tau / every))
            if boundary == "free":
                ex, ey = data["ex"], data["ey"]
                d = (ex[:, k:] - ex[:, :-k]) ** 2 + (ey[:, k:] - ey[:, :-k]) ** 2
            else:
                y = data["y" if boundary == "grafted" else "ym"]
                d = (y[:, k:] - y[:, :-k]) ** 2
            if d.shape[1] < 2:
                continue
            value, se, bad = estimate(d)
            row[f"msd_{lag}"], row[f"msd_{lag}_se"] = value, se
            row[f"msd_{lag}_unreliable"] = bad
    return row


def _point_key(r):
    return (r["boundary"], r["L_over_lp"], r["chi"], r["elements"], r["step"])


def attach_msd_references(rows, key=_point_key, lags=LAGS):
    """MSD bias of each run against the run of the same point (``key``) at the finest dt,
    at the lags ``lags`` (tau_1); benchmarks/regime_map_3d.py passes its own key."""
    groups = {}
    for r in rows:
        if "error" in r:
            continue
        groups.setdefault(key(r), []).append(r)
    for group in groups.values():
        ref = max(group, key=lambda r: r["per_tau"])
        for r in group:
            for lag in lags:
                name = f"msd_{lag}"
                for suffix in ("_bias", "_bias_se", "_ref_per_tau"):
                    r.pop(name + suffix, None)
                if r is ref or name not in r or name not in ref:
                    continue
                r[name + "_bias"] = r[name] / ref[name] - 1
                r[name + "_bias_se"] = float(np.hypot(r[name + "_se"] / ref[name],
                                                      r[name] * ref[name + "_se"]
                                                      / ref[name] ** 2))
                r[name + "_ref_per_tau"] = ref["per_tau"]
    return rows


def _cell(bias, se, unreliable=False):
    if bias is None:
        return f"{'-':>21}"
    flag = ("u" if unreliable else "") + ("*" if se > SE_TARGET else "") + \
        ("!" if abs(bias) > Z_LIMIT * se else "")
    return f"{100 * bias:+8.3f} +-{100 * se:6.3f}{flag:<3}"


HEADER = (f"{'bc':>4} {'L/lp':>5} {'chi':>3} {'N':>3} {'dt/tau':>6} {'step':>10} {'acc':>5} "
          f"{'<R^2> %':>21} {'<kappa^2> %':>21} {'<y_tip^2>|<y_mid^2> %':>21} "
          + " ".join(f"{'MSD(' + str(g) + ') %':>21}" for g in LAGS)
          + f" {'tau/run':>7} {'wall s':>6} {'cpu s':>6}")


LEGEND = (f"bias +- SE in % of the exact chain (MSD: of the finest-dt run of the same point); "
          f"u: SE flagged unreliable by the estimator, *: SE > {100 * SE_TARGET:.1f} %, "
          f"!: |bias| > {Z_LIMIT:g} SE; (r): the recommended step; tau/run: duration of each "
          f"of the {REALIZATIONS} realizations in tau; wall/cpu s: one run")


def summary(rows, skipped):
    """Lines naming the biases beyond 4 SE (largest |z| first) and the SE counts."""
    cells, over, total = [], 0, 0
    for r in rows:
        if "error" in r:
            continue
        names = [(n, n + "_se") for n in ("R2", "kappa2", "tip_y2", "mid_y2")]
        names += [(f"msd_{g}", f"msd_{g}_bias_se") for g in LAGS]
        for name, se_name in names:
            bias = r.get(name + "_bias")
            if bias is None:
                continue
            se = r[se_name]
            total += 1
            over += se > SE_TARGET
            if abs(bias) > Z_LIMIT * se:
                cells.append((abs(bias) / se if se > 0 else np.inf, name, bias, se, r))
    cells.sort(key=lambda c: -c[0])
    failed = [r for r in rows if "error" in r]
    lines = [f"{len(rows)} runs ({len(failed)} failed), {len(skipped)} skipped; "
             f"{total} estimates, {over} with SE > {100 * SE_TARGET:.1f} %, "
             f"{len(cells)} biased beyond {Z_LIMIT:g} SE:"]
    for z, name, bias, se, r in cells:
        lines.append(f"  {name:>8} {r['boundary']:>7} L/lp {r['L_over_lp']:<5g} chi "
                     f"{r['chi']:>3} N {r['elements']:>2} dt tau/{r['per_tau']:<4} "
                     f"{r['integrator']:>10} acc {r['acceptance']:.3f}: "
                     f"{100 * bias:+.3g} +- {100 * se:.2g} % (z = {bias / se:+.1f})")
    return lines


def format_row(r):
    if "error" in r:
        return (f"{r['boundary'][:4]:>4} {r['L_over_lp']:5.3g} {r['chi']:>3} {r['elements']:3d} "
                f"{1 / r['per_tau']:6.0e} {r['step']:>10} failed: {r['error']}")
    cells = []
    for name in ("R2", "kappa2", "tip_y2"):
        if name == "tip_y2" and r["boundary"] == "hinged":
            name = "mid_y2"
        cells.append(_cell(r.get(name + "_bias"), r.get(name + "_se", 0.0),
                           r.get(name + "_unreliable", False)))
    for lag in LAGS:
        name = f"msd_{lag}"
        cells.append(_cell(r.get(name + "_bias"), r.get(name + "_bias_se", 0.0),
                           r.get(name + "_unreliable", False)))
    step = r["integrator"] if r["step"] != "recommended" else r["integrator"][:6] + "(r)"
    return (f"{r['boundary'][:4]:>4} {r['L_over_lp']:5.3g} {r['chi']:>3} {r['elements']:3d} "
            f"{1 / r['per_tau']:6.0e} {step:>10} {r['acceptance']:5.3f} " + " ".join(cells)
            + f" {r['duration_tau']:7.3g} {r['wall_s']:6.1f} {r['cpu_s']:6.1f}")


def _floats(text):
    return tuple(float(x) for x in text.split(","))


def _ints(text):
    return tuple(int(x) for x in text.split(","))


def _names(text, allowed):
    names = tuple(x.strip() for x in text.split(","))
    bad = [x for x in names if x not in allowed]
    if bad:
        raise SystemExit(f"unknown {bad}; choose from {', '.join(allowed)}")
    return names


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=float, default=15.0, help="wall seconds per run")
    ap.add_argument("--quick", action="store_true", help="a 4-point smoke grid")
    ap.add_argument("--full", action="store_true",
                    help="the issue-10 grid (L/lp 1e-3..10, chi 0,3,6, N 10,20,40, "
                         "tau/10..tau/1000, the recommended step, all observables)")
    ap.add_argument("--steps", help="comma-separated steps (theta, fixman, metropolis, "
                                    "recommended); default theta,fixman,metropolis "
                                    "(recommended with --full)")
    ap.add_argument("--ratios", help="comma-separated L/lp")
    ap.add_argument("--chis", help="comma-separated chi (E1/G12 = 10^chi) or 'iso'")
    ap.add_argument("--ns", help="comma-separated element counts")
    ap.add_argument("--dts", help="comma-separated k of dt = tau/k")
    ap.add_argument("--ns-fine", help="element counts run at the finest dt of --dts "
                                      "(default: all of --ns)")
    ap.add_argument("--observables", help="comma-separated of R2, kappa2 (free, hinged "
                                          "ends), tip_y2 (grafted), mid_y2 (hinged), msd "
                                          "(all)")
    ap.add_argument("--boundaries", help="comma-separated of free, grafted, hinged (default: "
                                         "free and grafted, as the observables need)")
    ap.add_argument("--name", help="file stem of the results (default regime_map[_tag])")
    ap.add_argument("--docs", action="store_true",
                    help="also write docs/benchmarks/<name>.txt and .json")
    ap.add_argument("--resume", action="store_true",
                    help="keep the runs already in benchmarks/results/<name>.json")
    a = ap.parse_args(argv)
    grid = dict(FULL if a.full else LEGACY)
    if a.quick:
        grid.update(QUICK)
    for axis, conv in (("ratios", _floats), ("ns", _ints), ("dts", _ints)):
        if getattr(a, axis):
            grid[axis] = conv(getattr(a, axis))
    if a.chis:
        grid["chis"] = tuple(x.strip() for x in a.chis.split(","))
    if a.steps:
        grid["steps"] = _names(a.steps, STEPS)
    if a.observables:
        grid["observables"] = _names(a.observables, OBSERVABLES)
    grid["ns_fine"] = _ints(a.ns_fine) if a.ns_fine else grid["ns"]
    if a.boundaries:
        grid["boundaries"] = _names(a.boundaries, BOUNDARIES)
    if a.name:
        name = a.name
    elif a.full:
        name = "regime_map_full"
    else:
        default = "theta,fixman,metropolis"
        steps = ",".join(grid["steps"])
        name = "regime_map" + ("" if steps == default else "_" + steps.replace(",", "_"))
    return a, grid, name


def points(grid):
    """(boundary, ratio, chi, N, k, step) in run order, and what was left out."""
    obs = grid["observables"]
    boundaries = grid.get("boundaries") or [
        b for b, need in (("free", {"R2", "kappa2", "msd"}), ("grafted", {"tip_y2", "msd"}))
        if need & set(obs)]
    finest = max(grid["dts"])
    out, skipped = [], []
    # coarse steps first: a run cut short leaves whole dt levels
    for k in sorted(grid["dts"]):
        for ratio in grid["ratios"]:
            for chi in grid["chis"]:
                for n in grid["ns"]:
                    for step in grid["steps"]:
                        for bc in boundaries:
                            p = (bc, ratio, chi, n, k, step)
                            if k == finest and n not in grid["ns_fine"] and len(grid["dts"]) > 1:
                                skipped.append(p)
                            else:
                                out.append(p)
    return out, skipped


def main(argv=None):
    a, grid, name = parse(argv)
    logging.getLogger("polyfem").setLevel(logging.ERROR)
    todo, skipped = points(grid)
    out = Path(__file__).resolve().parent / "results"
    out.mkdir(exist_ok=True)
    path = out / f"{name}.json"
    rows = []
    command = "python benchmarks/regime_map.py " + " ".join(
        argv if argv is not None else sys.argv[1:])
    if a.resume and path.exists():
        stored = json.loads(path.read_text())
        rows = stored["runs"]
        if stored["meta"]["command"] != command:
            command = stored["meta"]["command"] + "; then " + command
    done = {(r["boundary"], r["L_over_lp"], r["chi"], r["elements"], r["per_tau"], r["step"])
            for r in rows}
    meta = {"command": command, "budget_s_per_run": a.budget, "realizations": REALIZATIONS,
        "lags_tau": LAGS, "grid": {k: list(v) for k, v in grid.items()},
        "skipped": [list(p) for p in skipped]}
    print(HEADER, flush=True)
    for r in rows:
        print(format_row(r), flush=True)
    for bc, ratio, chi, n, k, step in todo:
        if (bc, ratio, chi, n, k, step) in done:
            continue
        try:
            r = run_point(ratio, n, k, step, a.budget, chi=chi, boundary=bc,
                          observables=grid["observables"])
        except Exception as err:  # a failed run is a result: record it, go on
            r = {"boundary": bc, "L_over_lp": ratio, "chi": chi, "elements": n,
                 "per_tau": k, "step": step, "error": f"{type(err).__name__}: {err}"}
        rows.append(r)
        print(format_row(r), flush=True)
        path.write_text(json.dumps({"meta": meta, "runs": rows}, indent=1))
    attach_msd_references(rows)
    table = "\n".join([HEADER] + [format_row(r) for r in rows] + [""]
                      + summary(rows, skipped))
    doc = {"meta": meta, "runs": rows}
    path.write_text(json.dumps(doc, indent=1))
    if a.docs:
        docs = Path(__file__).resolve().parent.parent / "docs" / "benchmarks"
        # one run per line: the docs copy stays diffable and half the size
        runs = ",\n".join(json.dumps(r) for r in rows)
        (docs / f"{name}.json").write_text(
            f'{{"meta": {json.dumps(meta)},\n"runs": [\n{runs}\n]}}\n')
        (docs / f"{name}.txt").write_text(f"{meta['command']}\n\n{LEGEND}\n\n{table}\n")
    print("\n" + table)
    print(json.dumps({"runs": len(rows), "skipped": len(skipped)}))


if __name__ == "__main__":
    main()
