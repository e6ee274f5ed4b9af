"""Regime map in 3-D: the Metropolis-adjusted rod step against the exact discrete chain.

The 3-D twin of benchmarks/regime_map.py (issue 11). A circular rod (SolidCircle, r = 8 nm,
L = 2 um, kBT = 4.1e-3 pN um, water) with the stiffnesses of
tests/test_rod3d_free_chain.py: EI2 = EI3 = EI = kBT L/(L/lp), EA set so that an element's
thermal axial force sqrt(kBT EA/l0) is 0.1 of its Euler load pi^2 EI/l0^2, k2GA = k3GA =
EA/2, GJ = EI/1.3; rotational drag 100 zeta_t l0^2/12 per length about every axis (as in
that test). It is run with polyfem.rod3d.BrownianRod3D, the chain proposal, compiled, over
L/lp x N x dt = tau_1/k, tau_1 the longest Euler-Bernoulli bending relaxation time of the
boundary case, zeta_t L^4/(EI (q_1 L)^4) with q_1 L = 4.730 (free) or 1.875 (grafted).
Each run starts its realizations from exact equilibrium draws (rod3d.equilibrium,
spawned seeds, no burn-in) and steps for a fixed wall budget: realization 0 runs for
budget/realizations seconds, the others take the same number of steps. Measured:

* free ends: <R^2> of the end-to-end vector against the exact discrete chain
  (theory.chain3d.free_chain_mean_square_end_to_end, quadrature);
* grafted ends: the tip <y^2> and <z^2> against the exact discrete chain; chain3d has no
  closed form for it, so the reference is sampled (theory.chain3d.sample_chains: node 0
  clamped, the chain built from independent exact element strains, the law of
  sample_chain_nodes; --oracle-samples draws, default 2e5). By the symmetry of the circle
  <y^2> = <z^2>, so both are compared with the sample mean of (y^2 + z^2)/2; its SE
  enters the bias SE;
* hinged ends (``--boundaries hinged``; polyfem.rod3d's 'hinged-twist-free', stepped by the
  default manifold step, q_1 L = pi): <R^2> and the midpoint <(y^2 + z^2)/2> against the
  exact hinged chain (theory.chain3d.hinged_chain_statistics, --oracle-samples weighted
  draws, its SE entering the bias SE), initial
  states from rod3d.equilibrium.hinged_chain;
* all: the MSD of the end-to-end vector (free and hinged, 3 components) or of the tip's
  transverse position (grafted, y and z) at lags 0.01, 0.1 and 1 tau_1, against the run of
  the same point at the finest dt that was run (no extrapolation; a lag shorter than a step
  is left out);
* the acceptance rate, the fractions rejected for turning a node by more than the
  proposal's bound (pi/2 for the chain proposal, free and grafted; 0.9 pi for the hinged
  manifold step, `hinged_manifold.MAX_TURN`), and
  the wall and CPU time of each run.

SEs come from polyfem.statistics.mean (blocking per realization, realizations pooled);
flags: 'u' an SE the estimator calls unreliable, '*' an SE above 0.3 %, '!' a bias beyond
4 SE. Prints a table and writes <out>.json (every estimate, one run per line) and
<out>.txt (the table and a summary); the JSON is rewritten after every run, and --resume
keeps the runs already in it.

    python benchmarks/regime_map_3d.py --quick --budget 1 --out /tmp/rm3d   # smoke, 16 runs
    python benchmarks/regime_map_3d.py --budget 4                           # 108 runs
"""
from __future__ import annotations

import argparse
import json
import logging
import math
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import regime_map  # noqa: E402  (the 2-D map: its MSD-reference bookkeeping)

from polyfem.rod3d.brownian import BrownianRod3D, slender_body_drag
from polyfem.rod3d.equilibrium import hinged_chain, sample_states
from polyfem.rod3d.rod import Rod3D, RodState
from polyfem.section import SolidCircle
from polyfem.statistics import mean
from polyfem.statistics.correlated import UnreliableEstimateWarning
from polyfem.theory import chain3d

KT = 4.1e-3        # pN um
LENGTH = 2.0       # um
RADIUS = 0.008     # um
VISCOSITY = 1e-3   # pN s/um^2
Q1 = {"free": 4.730040744862704, "grafted": 1.8751040687119611, "hinged": math.pi}  # q_1 L
LAGS = (0.01, 0.1, 1.0)   # tau_1
SE_TARGET = 0.003
Z_LIMIT = 4.0
REALIZATIONS = 4
BOUNDARIES = ("free", "grafted", "hinged")
#: the default grid (--boundaries hinged adds the hinged runs: a separate --out)
FULL = {"ratios": (1e-3, 0.1, 0.6, 2.0, 4.0, 10.0), "ns": (10, 20, 40), "dts": (10, 100, 1000),
        "boundaries": BOUNDARIES[:2]}
QUICK = {"ratios": (0.6, 4.0), "ns": (10, 20), "dts": (10, 100), "boundaries": BOUNDARIES[:2]}
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "benchmarks" / "regime_map_3d"


def stiffness(ratio, elements):
    """(EA, k2GA, k3GA, GJ, EI2, EI3) of tests/test_rod3d_free_chain.py for L/lp = ratio.

    EI = kBT L/ratio (lp = EI/kBT); EA such that sqrt(kBT EA/l0) = 0.1 pi^2 EI/l0^2, so
    the thermal axial strain is kBT l0/(0.1 pi^2 EI) = 1.01 (L/lp)/N rms (it grows with
    L/lp; the runs record it as ``axial_strain_rms``)."""
    ei = KT * LENGTH / ratio
    l0 = LENGTH / elements
    ea = (0.1 * math.pi ** 2 * ei / l0 ** 1.5) ** 2 / KT
    return (ea, 0.5 * ea, 0.5 * ea, ei / 1.3, ei, ei)


def build_rod(ratio, elements, boundary):
    """The rod; 'hinged' is polyfem.rod3d's 'hinged-twist-free' (a scene's 3-D hinge)."""
    return Rod3D(LENGTH, elements, stiffness(ratio, elements), SolidCircle(radius=RADIUS),
                 boundary="hinged-twist-free" if boundary == "hinged" else boundary)


_HINGED = {}


def hinged_reference(ratio, elements, samples=200_000, seed=31):
    """The exact hinged chain (theory.chain3d.hinged_chain_statistics, weighted draws):
    <R^2> and the midpoint <y^2> (= <z^2>) with their SEs, um^2. Cached."""
    key = (ratio, elements, samples)
    if key not in _HINGED:
        t0 = time.perf_counter()
        st = chain3d.hinged_chain_statistics(elements, LENGTH, KT, stiffness(ratio, elements),
                                             samples=samples,
                                             rng=[seed, int(round(ratio * 1e4)), elements])
        _HINGED[key] = {"samples": samples, "seconds": time.perf_counter() - t0,
                        "R2": st["mean_square"], "mid": st["y_mid_mean_square"]}
    return _HINGED[key]


def relaxation_time(rod, boundary):
    """tau_1 = zeta_t L^4/(EI (q_1 L)^4), s (Euler-Bernoulli; shear left out)."""
    zeta = slender_body_drag(VISCOSITY, LENGTH, rod.section.diameter)
    return zeta * LENGTH ** 4 / (rod.bending_stiffnesses[0] * Q1[boundary] ** 4)


def rotational_drag(rod):
    """100 zeta_t l0^2/12 per length, pN s (tests/test_rod3d_free_chain.py)."""
    zeta = slender_body_drag(VISCOSITY, LENGTH, rod.section.diameter)
    return 100 * zeta * (LENGTH / rod.elements) ** 2 / 12


_ORACLE = {}


def grafted_reference(ratio, elements, samples=200_000, seed=23, batch=50_000):
    """Exact tip moments of the grafted chain by direct sampling (theory.chain3d.sample_chains,
    node 0 clamped with R_0 = I): a dict with <y^2>, <z^2> and the symmetric estimate
    <(y^2 + z^2)/2> (um^2), each with its SE (iid draws), the number of draws and the
    seconds taken. Cached per (ratio, elements, samples)."""
    key = (ratio, elements, samples)
    if key in _ORACLE:
        return _ORACLE[key]
    t0 = time.perf_counter()
    rng = np.random.default_rng([seed, int(round(ratio * 1e4)), elements])
    st = stiffness(ratio, elements)
    cols = []
    left = int(samples)
    while left > 0:
        m = min(batch, left)
        tip, _ = chain3d.sample_chains(m, elements, LENGTH, KT, st, rng)
        cols.append(tip[:, 1:] ** 2)
        left -= m
    sq = np.concatenate(cols)
    sym = sq.mean(axis=1)
    m = sq.shape[0]
    out = {"samples": m, "seconds": time.perf_counter() - t0,
           "y2": float(sq[:, 0].mean()), "y2_se": float(sq[:, 0].std(ddof=1) / math.sqrt(m)),
           "z2": float(sq[:, 1].mean()), "z2_se": float(sq[:, 1].std(ddof=1) / math.sqrt(m)),
           "sym": float(sym.mean()), "sym_se": float(sym.std(ddof=1) / math.sqrt(m))}
    _ORACLE[key] = out
    return out


def estimate(series):
    """(value, SE, unreliable) of the mean of correlated per-realization series."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", UnreliableEstimateWarning)
        e = mean(list(series))
    bad = any(issubclass(w.category, UnreliableEstimateWarning) for w in caught)
    return float(e.value), float(e.standard_error), bad


def _compare(name, series, exact, exact_se=0.0):
    value, se, bad = estimate(series)
    return {name: value, f"{name}_exact": exact, f"{name}_exact_se": exact_se / exact,
            f"{name}_bias": value / exact - 1,
            f"{name}_se": float(math.hypot(se / exact, value * exact_se / exact ** 2)),
            f"{name}_sim_se": se / exact, f"{name}_unreliable": bad}


def _observe(boundary):
    if boundary == "free":
        return lambda s: s.positions[-1] - s.positions[0]
    if boundary == "hinged":   # the end-to-end vector, then the midpoint's y and z
        return lambda s: np.concatenate([s.positions[-1] - s.positions[0],
                                         s.positions[s.positions.shape[0] // 2, 1:]])
    return lambda s: s.positions[-1, 1:].copy()


def run_point(ratio, elements, per_tau, boundary, budget, seed=29, oracle_samples=200_000):
    """One run: a dict of the settings, the estimates and the work done."""
    rod = build_rod(ratio, elements, boundary)
    tau = relaxation_time(rod, boundary)
    dt = tau / per_tau
    zr = rotational_drag(rod)
    observe = _observe(boundary)
    key = [seed, BOUNDARIES.index(boundary), int(round(ratio * 1e4)), elements, per_tau]
    # compile and warm outside the timed part, on a throwaway chain
    warm = BrownianRod3D(rod, KT, dt, seed=0, rotational_drag_per_length=zr)
    warm.run(rod.reference_state(), 3, observe=observe)
    series, stats = [], []
    steps = None
    c0 = time.process_time()
    t0 = time.perf_counter()
    for i, ss in enumerate(np.random.SeedSequence(key).spawn(REALIZATIONS)):
        rng = np.random.default_rng(ss)
        if boundary == "hinged":
            x, q, _ = hinged_chain(rod, KT, 1, rng)
        else:
            x, q = sample_states(rod, KT, 1, rng)
        bd = BrownianRod3D(rod, KT, dt, seed=rng, rotational_drag_per_length=zr)
        s = RodState(np.ascontiguousarray(x[0]), np.ascontiguousarray(q[0]))
        parts = [observe(s)[None, :]]
        if i == 0:
            # chunks of at most 0.25 s, the last one cut to the time left
            share = budget / REALIZATIONS
            ta, chunk, taken = time.perf_counter(), 50, 0
            while True:
                s, rec = bd.run(s, chunk, observe=observe)
                parts.append(rec)
                taken += chunk
                spent = time.perf_counter() - ta
                left = share - spent
                if left <= 0:
                    break
                chunk = max(10, int(min(0.25, left) * taken / spent))
            steps = taken
        else:
            s, rec = bd.run(s, steps, observe=observe)
            parts.append(rec)
        series.append(np.concatenate(parts))
        stats.append(bd.stats)
    wall = time.perf_counter() - t0
    cpu = time.process_time() - c0
    total = steps * REALIZATIONS
    row = {"boundary": boundary, "L_over_lp": ratio, "elements": elements, "per_tau": per_tau,
           "dt_over_tau1": 1.0 / per_tau, "tau1_s": tau, "dt_s": dt,
           "stiffness": list(rod.stiffness[0]), "rotational_drag": zr,
           "axial_strain_rms": float(math.sqrt(KT / (rod.stiffness[0][0] * LENGTH / elements))),
           "realizations": REALIZATIONS, "steps_per_realization": steps,
           "duration_tau1": steps / per_tau, "wall_s": wall, "cpu_s": cpu,
           "us_per_step": 1e6 * wall / total,
           "acceptance": sum(st.accepted for st in stats) / total,
           "acceptance_min": min(st.acceptance_rate for st in stats),
           "chart_rejections": sum(st.chart_rejections for st in stats) / total,
           "factorisation_rejections": sum(st.newton_failures for st in stats) / total,
           "reverse_failures": sum(st.reverse_failures for st in stats) / total,
           "proposal": bd.proposal}
    if boundary == "free":
        exact = chain3d.free_chain_mean_square_end_to_end(elements, LENGTH, KT, rod.stiffness[0])
        row.update(_compare("R2", [np.sum(r ** 2, axis=1) for r in series], exact))
    elif boundary == "hinged":
        ref = hinged_reference(ratio, elements, oracle_samples)
        row["oracle"] = {"samples": ref["samples"], "seconds": ref["seconds"]}
        row.update(_compare("R2", [np.sum(r[:, :3] ** 2, axis=1) for r in series], *ref["R2"]))
        row.update(_compare("mid_yz2", [0.5 * np.sum(r[:, 3:] ** 2, axis=1) for r in series],
                            *ref["mid"]))
        series = [r[:, :3] for r in series]   # the MSD of the end-to-end vector
    else:
        ref = grafted_reference(ratio, elements, oracle_samples)
        row["oracle"] = ref
        for j, name in enumerate(("tip_y2", "tip_z2")):
            row.update(_compare(name, [r[:, j] ** 2 for r in series], ref["sym"], ref["sym_se"]))
    for lag in LAGS:
        k = int(round(lag * per_tau))
        if k < 1 or k >= steps // 2:
            continue
        d = [np.sum((r[k:] - r[:-k]) ** 2, axis=1) for r in series]
        value, se, bad = estimate(d)
        row[f"msd_{lag}"], row[f"msd_{lag}_se"], row[f"msd_{lag}_unreliable"] = value, se, bad
    return row


def attach_msd_references(rows):
    """MSD bias of each run against the run of the same point at the finest dt
    (benchmarks/regime_map.py's, with the 3-D grid's point key)."""
    return regime_map.attach_msd_references(
        rows, key=lambda r: (r["boundary"], r["L_over_lp"], r["elements"]), lags=LAGS)


EQUILIBRIUM = ("R2", "tip_y2", "tip_z2", "mid_yz2")


def _cell(bias, se, unreliable=False):
    if bias is None:
        return f"{'-':>21}"
    flag = ("u" if unreliable else "") + ("*" if se > SE_TARGET else "") + \
        ("!" if abs(bias) > Z_LIMIT * se else "")
    return f"{100 * bias:+8.3f} +-{100 * se:6.3f}{flag:<3}"


HEADER = (f"{'bc':>4} {'L/lp':>5} {'N':>3} {'dt/tau1':>7} {'acc':>6} {'>turn':>5} "
          f"{'eq. 1 %':>21} {'eq. 2 %':>21} "
          + " ".join(f"{'MSD(' + str(g) + ') %':>21}" for g in LAGS)
          + f" {'tau1/r':>7} {'us/st':>6} {'wall s':>6} {'cpu s':>6}")

LEGEND = ("bias +- SE in % of the exact discrete chain; eq. 1 / eq. 2: free <R^2> / -, "
          "grafted tip <y^2> / <z^2> (reference: 2e5 exact chain draws, its SE included), "
          "hinged <R^2> / midpoint <(y^2 + z^2)/2> (reference: the exact hinged chain, "
          "--oracle-samples weighted draws, its SE included); "
          "MSD (end-to-end vector, free and hinged; tip y and z, grafted) at lags in tau_1, "
          "in % of the "
          "finest-dt run of the same point; acc: acceptance; >turn: fraction of the steps "
          "rejected for turning a node by more than the proposal's bound (pi/2 free and "
          "grafted, 0.9 pi hinged); u: SE flagged unreliable by the "
          f"estimator, *: SE > {100 * SE_TARGET:.1f} %, !: |bias| > {Z_LIMIT:g} SE; tau1/r: "
          f"duration of each of the {REALIZATIONS} realizations in tau_1; us/st: wall "
          "microseconds per step; wall/cpu s: one run")


def format_row(r):
    head = (f"{r['boundary'][:4]:>4} {r['L_over_lp']:5.3g} {r['elements']:3d} "
            f"{1 / r['per_tau']:7.0e}")
    if "error" in r:
        return f"{head} failed: {r['error']}"
    names = {"free": ("R2", None), "hinged": ("R2", "mid_yz2")}.get(r["boundary"],
                                                                     ("tip_y2", "tip_z2"))
    cells = [_cell(r.get(n + "_bias"), r.get(n + "_se", 0.0), r.get(n + "_unreliable", False))
             if n else _cell(None, 0.0) for n in names]
    for lag in LAGS:
        n = f"msd_{lag}"
        cells.append(_cell(r.get(n + "_bias"), r.get(n + "_bias_se", 0.0),
                           r.get(n + "_unreliable", False)))
    return (f"{head} {r['acceptance']:6.4f} {r['chart_rejections']:5.3f} " + " ".join(cells)
            + f" {r['duration_tau1']:7.3g} {r['us_per_step']:6.0f} {r['wall_s']:6.1f} "
              f"{r['cpu_s']:6.1f}")


#: a run whose realizations accept fewer steps than this on average has hardly moved from
#: its exact initial draws: its estimates are those of ~4 draws, and the blocking SE of a
#: nearly constant series is meaningless (usually flagged 'u')
FROZEN_ACCEPTED = 100


def accepted_per_realization(r):
    return r["acceptance"] * r["steps_per_realization"]


def summary(rows):
    """Counts (within 4 SE, SE <= target, SE flagged unreliable) per kind of estimate and
    dt, the frozen runs and the acceptance collapse, the cost, and the estimates beyond
    4 SE (largest |z| first; those of frozen runs listed apart)."""
    ok = [r for r in rows if "error" not in r]
    kinds = {"equilibrium": [(n, n + "_se") for n in EQUILIBRIUM]}
    for g in LAGS:
        kinds[f"msd {g} tau_1"] = [(f"msd_{g}", f"msd_{g}_bias_se")]
    lines = [f"{len(rows)} runs ({len(rows) - len(ok)} failed)"]
    beyond = []
    for kind, names in kinds.items():
        per_dt = {}
        for r in ok:
            for name, se_name in names:
                bias = r.get(name + "_bias")
                if bias is None:
                    continue
                se = r[se_name]
                frozen = accepted_per_realization(r) < FROZEN_ACCEPTED
                c = per_dt.setdefault(r["per_tau"], [0, 0, 0, 0, 0])
                c[0] += 1
                c[1] += abs(bias) <= Z_LIMIT * se
                c[2] += se <= SE_TARGET
                c[3] += bool(r.get(name + "_unreliable", False))
                c[4] += frozen
                if abs(bias) > Z_LIMIT * se:
                    beyond.append((abs(bias) / se if se > 0 else np.inf, name, bias, se, r,
                                   frozen))
        for k in sorted(per_dt):
            n, within, small, bad, frozen = per_dt[k]
            lines.append(f"  {kind:>15}, dt = tau_1/{k:<4}: {n:3d} estimates, {within:3d} "
                         f"within {Z_LIMIT:g} SE, {small:3d} with SE <= {100 * SE_TARGET:.1f} %, "
                         f"{bad:3d} SEs flagged unreliable, {frozen:3d} of frozen runs")
    low = sorted((r for r in ok if r["acceptance"] < 0.1), key=lambda r: r["acceptance"])
    lines.append(f"acceptance < 0.1 in {len(low)} runs (frozen: fewer than {FROZEN_ACCEPTED} "
                 "accepted steps per realization):")
    for r in low:
        lines.append(f"  {r['boundary']:>7} L/lp {r['L_over_lp']:<5g} N {r['elements']:>2} "
                     f"dt tau_1/{r['per_tau']:<4}: {r['acceptance']:.2e} (>turn: "
                     f"{r['chart_rejections']:.3f}; {accepted_per_realization(r):.0f} accepted "
                     "per realization" + (", frozen)" if accepted_per_realization(r)
                                          < FROZEN_ACCEPTED else ")"))
    if ok:
        walls = np.array([r["wall_s"] for r in ok])
        lines.append(f"wall per run {walls.min():.1f}-{walls.max():.1f} s, total "
                     f"{walls.sum() / 60:.1f} min of stepping; us per step by N: " + ", ".join(
                         f"{n}: {np.median([r['us_per_step'] for r in ok if r['elements'] == n]):.0f}"
                         for n in sorted({r['elements'] for r in ok})))
    beyond.sort(key=lambda c: -c[0])
    for frozen in (False, True):
        these = [c for c in beyond if c[5] == frozen]
        lines.append(f"{len(these)} estimates beyond {Z_LIMIT:g} SE in "
                     + ("frozen runs (not a test: ~4 exact draws, SE meaningless):" if frozen
                        else "runs that moved:"))
        for z, name, bias, se, r, _ in these:
            unrel = " u" if r.get(name + "_unreliable") else ""
            lines.append(f"  {name:>9} {r['boundary']:>7} L/lp {r['L_over_lp']:<5g} N "
                         f"{r['elements']:>2} dt tau_1/{r['per_tau']:<4} acc "
                         f"{r['acceptance']:.2e}: {100 * bias:+.3g} +- {100 * se:.2g} % "
                         f"(z = {bias / se if se > 0 else math.copysign(np.inf, bias):+.1f}{unrel})")
    return lines


def _floats(text):
    return tuple(float(x) for x in text.split(","))


def _ints(text):
    return tuple(int(x) for x in text.split(","))


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=float, default=4.0, help="wall seconds of stepping per run")
    ap.add_argument("--quick", action="store_true", help="a 2 x 2 x 2 smoke grid (16 runs)")
    ap.add_argument("--ratios", help="comma-separated L/lp")
    ap.add_argument("--ns", help="comma-separated element counts")
    ap.add_argument("--dts", help="comma-separated k of dt = tau_1/k")
    ap.add_argument("--boundaries", help="comma-separated of free, grafted, hinged")
    ap.add_argument("--oracle-samples", type=int, default=200_000,
                    help="exact chain draws for the grafted and hinged references")
    ap.add_argument("--out", default=str(DEFAULT_OUT),
                    help="file stem of the results (.json and .txt are written)")
    ap.add_argument("--resume", action="store_true", help="keep the runs already in <out>.json")
    ap.add_argument("--report", action="store_true",
                    help="run nothing: rewrite <out>.txt (table and summary) from <out>.json")
    a = ap.parse_args(argv)
    grid = dict(QUICK if a.quick else FULL)
    for axis, conv in (("ratios", _floats), ("ns", _ints), ("dts", _ints)):
        if getattr(a, axis):
            grid[axis] = conv(getattr(a, axis))
    if a.boundaries:
        grid["boundaries"] = tuple(x.strip() for x in a.boundaries.split(","))
        bad = [b for b in grid["boundaries"] if b not in BOUNDARIES]
        if bad:
            raise SystemExit(f"unknown boundaries {bad}; choose from {', '.join(BOUNDARIES)}")
    return a, grid


def points(grid):
    """(boundary, ratio, N, k) in run order: coarse steps first, so that a run cut short
    leaves whole dt levels (the finest level, the MSD reference, comes last)."""
    return [(bc, ratio, n, k) for k in sorted(grid["dts"]) for ratio in grid["ratios"]
            for n in grid["ns"] for bc in grid["boundaries"]]


def _write(stem, meta, rows, table=None):
    runs = ",\n".join(json.dumps(r) for r in rows)
    Path(stem + ".json").write_text(f'{{"meta": {json.dumps(meta)},\n"runs": [\n{runs}\n]}}\n')
    if table is not None:
        Path(stem + ".txt").write_text(f"{meta['command']}\n\n{LEGEND}\n\n{table}\n")


def main(argv=None):
    a, grid = parse(argv)
    logging.getLogger("polyfem").setLevel(logging.ERROR)
    stem = str(Path(a.out).with_suffix("")) if a.out.endswith((".json", ".txt")) else a.out
    Path(stem).parent.mkdir(parents=True, exist_ok=True)
    command = "python benchmarks/regime_map_3d.py " + " ".join(
        argv if argv is not None else sys.argv[1:])
    rows = []
    path = Path(stem + ".json")
    if a.report:
        stored = json.loads(path.read_text())
        rows = attach_msd_references(stored["runs"])
        table = "\n".join([HEADER] + [format_row(r) for r in rows] + [""] + summary(rows))
        _write(stem, stored["meta"], rows, table)
        print(table)
        return 0
    if a.resume and path.exists():
        stored = json.loads(path.read_text())
        rows = stored["runs"]
        if stored["meta"]["command"] != command:
            command = stored["meta"]["command"] + "; then " + command
    meta = {"command": command, "budget_s_per_run": a.budget, "realizations": REALIZATIONS,
            "lags_tau1": LAGS, "grid": {k: list(v) for k, v in grid.items()},
            "length_um": LENGTH, "radius_um": RADIUS, "kT_pN_um": KT,
            "viscosity": VISCOSITY, "oracle_samples": a.oracle_samples,
            "started_utc": time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())}
    done = {(r["boundary"], r["L_over_lp"], r["elements"], r["per_tau"]) for r in rows}
    print(HEADER, flush=True)
    for r in rows:
        print(format_row(r), flush=True)
    for bc, ratio, n, k in points(grid):
        if (bc, ratio, n, k) in done:
            continue
        try:
            r = run_point(ratio, n, k, bc, a.budget, oracle_samples=a.oracle_samples)
        except Exception as err:  # a failed run is a result: record it, go on
            r = {"boundary": bc, "L_over_lp": ratio, "elements": n, "per_tau": k,
                 "error": f"{type(err).__name__}: {err}"}
        rows.append(r)
        print(format_row(r), flush=True)
        _write(stem, meta, rows)
    attach_msd_references(rows)
    meta["finished_utc"] = time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())
    table = "\n".join([HEADER] + [format_row(r) for r in rows] + [""] + summary(rows))
    _write(stem, meta, rows, table)
    print("\n" + table)
    return 0


if __name__ == "__main__":
    sys.exit(main())
