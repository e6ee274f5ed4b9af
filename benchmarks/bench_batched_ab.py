"""The batched Metropolis chain step of this tree against the same kernel of an older commit,
interleaved in one process (issue 14: before/after on one noisy machine).

The older commit's package is copied under another name (``polyfem_old``; its kernels
import each other relatively) and both ``run_block_batched`` get the same model arrays,
initial states and noise rows (built by this tree, as benchmarks/bench_batched.py builds
them). Batch 8 (``--batch``), one numba thread, per realization-step of the kernel alone (noise drawn
beforehand); 'draw' is this tree's ``NoiseLayout.draw``. Medians and minima of repeats with
old and new alternating, and the median of the per-repeat ratios.

    git worktree add /tmp/old <commit>
    python benchmarks/bench_batched_ab.py --old-tree /tmp/old [--sizes 20,200,2000]
                                          [--batch 8] [--repeats 25] [--json out.json]
"""
import argparse
import importlib
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import warnings

import numba
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import bench_batched as bb  # noqa: E402

from polyfem.kernels import metropolis_batched  # noqa: E402


def old_kernel(tree):
    """run_block_batched of the package in the git tree ``tree``, imported as polyfem_old."""
    where = tempfile.mkdtemp(prefix="polyfem_old_")
    shutil.copytree(os.path.join(tree, "polyfem"), os.path.join(where, "polyfem_old"),
                    ignore=shutil.ignore_patterns("__pycache__"))
    sys.path.insert(0, where)
    return importlib.import_module("polyfem_old.kernels.metropolis_batched").run_block_batched


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--old-tree", required=True, help="a checkout (git worktree) of the older commit")
    ap.add_argument("--sizes", default="20,200,2000")
    ap.add_argument("--repeats", type=int, default=25)
    ap.add_argument("--batch", type=int, default=8)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    old_commit = subprocess.run(["git", "-C", args.old_tree, "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True).stdout.strip()
    kernels = {"old": old_kernel(args.old_tree), "new": metropolis_batched.run_block_batched}
    numba.set_num_threads(1)
    b = args.batch
    print(f"batched Metropolis chain step, batch {b}, one thread: old = {old_commit}, "
          "new = this tree")
    print(f"{'N':>5} {'old med us':>10} {'old min':>8} {'new med us':>10} {'new min':>8} "
          f"{'new/old':>7} {'draw us':>7} {'bitwise':>7}")
    rows = []
    for n in (int(s) for s in args.sizes.split(",")):
        steps = max(10, int(16000 * 20 / n) // 8) // 2
        model, dt, q0, noise, draw = bb.setup(n, b, steps)
        for k in kernels.values():
            bb.run(k, model, dt, q0, noise[:, :2])
        times = {k: [] for k in kernels}
        outs = {}
        for _ in range(args.repeats):
            for name, k in kernels.items():
                seconds, outs[name] = bb.run(k, model, dt, q0, noise)
                times[name].append(seconds / (steps * b) * 1e6)
        bitwise = all(np.array_equal(x, y) for x, y in zip(outs["old"], outs["new"]))
        old, new = np.array(times["old"]), np.array(times["new"])
        row = {"elements": n, "batch": b, "steps": steps, "repeats": args.repeats,
               "old_median_us": float(np.median(old)), "old_min_us": float(old.min()),
               "new_median_us": float(np.median(new)), "new_min_us": float(new.min()),
               "median_ratio_new_over_old": float(np.median(new / old)),
               "draw_us": draw * 1e6, "bitwise_equal": bitwise}
        rows.append(row)
        print(f"{n:>5} {row['old_median_us']:>10.3f} {row['old_min_us']:>8.3f} "
              f"{row['new_median_us']:>10.3f} {row['new_min_us']:>8.3f} "
              f"{row['median_ratio_new_over_old']:>7.3f} {row['draw_us']:>7.2f} {str(bitwise):>7}",
              flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"old_commit": old_commit, "machine": platform.processor() or platform.machine(),
                       "numba": numba.__version__, "rows": rows}, fh, indent=1)


if __name__ == "__main__":
    main()
