"""Stiff and extreme cases grid (issue 3 item 8, issue 6): does every run finish
or stop with a clear error, with no NaN and energies inside the equipartition bound?

Grid: chi in {isotropic, 0, 2, 4, 6, 8} x L/lp in {1e-4, 1e-2, 1, 10}
x dt/tau_1 in {1e-6, 1e-3, 1} x theta in {1/2, 1}; grafted, N = 20, L = 10 um,
started from the exact strain-space equilibrium draw, `--steps` steps each.

Columns: outcome, Newton iterations per step, rejected (split) solves, the mean
elastic energy over n_free kBT/2 (the equipartition bound: <= 1; cold stiff modes
make it < 1) and the wall time.

    python benchmarks/stiff_cases.py [--steps 2000] [--json out.json] [--quick]
"""
import argparse
import itertools
import json
import sys
import time

from polyfem.stiff_cases import stiff_case


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--json", help="write the rows to this JSON file")
    ap.add_argument("--quick", action="store_true", help="a 16-case corner subset")
    args = ap.parse_args(argv)
    chis = [None, 0, 2, 4, 6, 8]
    llps = [1e-4, 1e-2, 1.0, 10.0]
    dts = [1e-6, 1e-3, 1.0]
    thetas = [0.5, 1.0]
    if args.quick:
        chis, llps, dts = [None, 8], [1e-4, 10.0], [1e-6, 1.0]
    rows = []
    hdr = (f"{'chi':>4} {'L/lp':>7} {'dt/tau':>7} {'theta':>5} {'rotations':>11} {'it/step':>8} "
           f"{'rejected':>8} {'E/bound':>8} {'wall s':>7}  outcome")
    print(hdr)
    print("-" * len(hdr))
    t0 = time.time()
    for chi, llp, dtt, th in itertools.product(chis, llps, dts, thetas):
        r = stiff_case(chi, llp, dtt, th, steps=args.steps)
        rows.append(r)
        chi_s = "iso" if chi is None else f"{chi:g}"
        print(f"{chi_s:>4} {llp:>7.0e} {dtt:>7.0e} {th:>5.2f} {r['rotational_drag']:>11} "
              f"{r['newton_per_step']:>8.1f} {r['rejected_solves']:>8d} {r['energy_ratio']:>8.3f} "
              f"{r['wall_s']:>7.2f}  {r['outcome'][:100]}", flush=True)
    bad = [r for r in rows if not r["finite"]
           or (r["outcome"] == "ok" and not r["energy_ratio"] <= 1.5)]
    print(f"\n{len(rows)} cases in {time.time() - t0:.0f} s; finished: "
          f"{sum(r['outcome'] == 'ok' for r in rows)}, stopped with an error: "
          f"{sum(r['outcome'] != 'ok' for r in rows)}, NaN or energy above bound: {len(bad)}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=str)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
