"""The hinged 3-D chain proposal's equilibrium at large deflection, to an SE of ~0.25 %.

The case of the long test ``tests/test_rod3d_hinged_chain.py::
test_hinged_chain_dynamics_samples_the_exact_hinged_chain_at_large_deflection`` (L = 2 lp,
N = 4, twist-free hinged ends, dt = tau_1/10, rotational drag 100 zeta l0^2/12; chains of
6000 steps, each from an exact hinged draw), with ``--chains`` chains instead of the test's 64:
the test's SE on <R^2> is 0.8 %; ~700 chains give ~0.25 %. Chains run in batches of
``--batch`` in ``--workers`` processes; each finished batch is written to ``--out`` (a
directory of .npz files), so an interrupted run keeps what it finished and a rerun with the
same arguments skips the batches it has. Prints <R^2>, midpoint <y^2>, <z^2> and the tip
twist <phi^2> against the exact hinged chain (1e6 weighted draws, the test's oracle call),
as measured/exact +- SE, and writes JSON (--json).

    python benchmarks/hinged_chain_equilibrium_3d.py [--chains 704] [--seed 2201]
        [--proposal hinged-chain|hinged-manifold] [--rotational-drag-factor 1]
        [--workers 2] [--out hinged_eq_batches]
        [--json out.json]
"""
import argparse
import json
import math
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_rod3d_hinged_chain import KT, _large_deflection_case, _large_deflection_chains  # noqa: E402

from polyfem.theory import chain3d  # noqa: E402

STEPS = 6000
KEYS = ("mean_square", "y_mid_mean_square", "z_mid_mean_square", "twist_mean_square")


def _batch(args):
    start, stop, seed, path, proposal, factor = args
    sums, acc = _large_deflection_chains(range(start, stop), STEPS, seed, proposal, factor)
    np.savez(path, sums=sums, acc=acc)
    return path


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--chains", type=int, default=704)
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--seed", type=int, default=2201)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="hinged_eq_batches")
    ap.add_argument("--proposal", default="hinged-chain",
                    choices=("hinged-chain", "hinged-manifold"))
    ap.add_argument("--rotational-drag-factor", type=float, default=1.0,
                    help="scales the case's rotational drag (equilibrium-neutral; 1e-4 "
                         "makes the nodes turn by up to ~pi per step)")
    ap.add_argument("--json")
    a = ap.parse_args()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tag = a.proposal + ("" if a.rotational_drag_factor == 1.0
                        else f"_drag{a.rotational_drag_factor:g}")
    todo = []
    for start in range(0, a.chains, a.batch):
        stop = min(start + a.batch, a.chains)
        path = out / f"{tag}_seed{a.seed}_{start:05d}_{stop:05d}.npz"
        if not path.exists():
            todo.append((start, stop, a.seed, str(path), a.proposal, a.rotational_drag_factor))
    with ProcessPoolExecutor(a.workers) as pool:
        for done in pool.map(_batch, todo):
            print("finished", done, flush=True)
    parts = [np.load(p) for p in sorted(out.glob(f"{tag}_seed{a.seed}_*.npz"))]
    sums = np.concatenate([p["sums"] for p in parts])
    acc = np.concatenate([p["acc"] for p in parts])
    rod, st, _ = _large_deflection_case()
    exact = chain3d.hinged_chain_statistics(rod.elements, rod.length, KT, st,
                                            samples=1_000_000, rng=5)
    rows = {}
    print(f"{a.proposal}, rotational drag x {a.rotational_drag_factor:g}: {sums.shape[0]} "
          f"chains x {STEPS} steps, acceptance {acc.mean():.4f}")
    print(f"{'observable':>20} {'measured/exact':>15} {'SE':>8} {'z':>7}")
    for row, key in zip(sums.T, KEYS):
        value, se = row.mean(), row.std(ddof=1) / math.sqrt(row.size)
        ref, ref_se = exact[key]
        z = (value - ref) / math.hypot(se, ref_se)
        rows[key] = {"ratio": value / ref, "se": se / ref, "oracle_se": ref_se / ref, "z": z}
        print(f"{key:>20} {value / ref:15.4f} {se / ref:8.4f} {z:+7.2f}")
    if a.json:
        Path(a.json).write_text(json.dumps({"chains": int(sums.shape[0]), "steps": STEPS,
                                            "seed": a.seed, "proposal": a.proposal,
                                            "rotational_drag_factor": a.rotational_drag_factor,
                                            "acceptance": float(acc.mean()),
                                            "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
