"""The constraint-manifold step for hinged 3-D ends against the hinged chart's step
(docs/model3d.md section 3.4): acceptance and cost per step.

The rods of benchmarks/hinged_chain_3d.py (hinged, twist free; spin drag
zeta_r = 4 pi eta r^2 about every axis): a microtubule (L = 10 um, N = 10 and 20) and an
actin rod (L = 0.6 lp, N = 10), each from one exact hinged draw (seed 1), at dt from
tau_c/10 down to 1e-5 tau_c (microtubule N = 10). Proposals:

* ``hinged-chain``: the linear increment along the hinged chart (section 3.3);
* ``hinged-manifold``, beta = 0 (the default): the same increment on the level set of the
  hinge in free chain coordinates, projected back along the node rotations;
* ``hinged-manifold``, beta = 1: projected along the Euclidean normal, which also
  stretches the chords (the prototype of the last round);
* ``hinged-manifold``, beta = 0, ``compiled=False``: the numpy twin of the compiled step
  (same draws, so the same acceptance; its cost is the reference for the compiled one).

Prints a table and writes JSON (--json). One run; acceptances from ``--steps`` steps,
wall milliseconds per step.

    python benchmarks/hinged_manifold_3d.py [--steps 400] [--json out.json]
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from hinged_chain_3d import run_case, write_json  # noqa: E402

CASES = ([("microtubule", 10, k) for k in (0.1, 0.01, 0.001, 1e-4, 1e-5)]
         + [("microtubule", 20, k) for k in (0.1, 0.01, 0.001)]
         + [("actin", 10, k) for k in (0.1, 0.01, 0.001)])
VARIANTS = (("hinged-chain", {}), ("hinged-manifold", {"manifold_chord_weight": 0.0}),
            ("hinged-manifold", {"manifold_chord_weight": 1.0}),
            ("hinged-manifold", {"manifold_chord_weight": 0.0, "compiled": False}))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400)
    ap.add_argument("--json", default="benchmarks/results/hinged_manifold_3d.json")
    a = ap.parse_args()
    # compile the steps before timing
    run_case("microtubule", 4, 0.01, "hinged-manifold", 2)
    run_case("microtubule", 4, 0.01, "hinged-chain", 2)
    rows = [run_case(rod, n, k, proposal, a.steps, **options)
            for rod, n, k in CASES for proposal, options in VARIANTS]
    print(f"{'rod':>12} {'N':>3} {'dt/tau_c':>8} {'proposal':>16} {'beta':>5} {'accept':>7} "
          f"{'chart':>6} {'reverse':>7} {'compiled':>8} {'ms/step':>8}")
    for r in rows:
        beta = r.get("manifold_chord_weight", "")
        print(f"{r['rod']:>12} {r['N']:>3} {r['dt_over_tau_c']:>8g} {r['proposal']:>16} "
              f"{beta!s:>5} {r['acceptance']:>7.3f} {r['chart_rejections']:>6.3f} "
              f"{r['reverse_failures']:>7.3f} {str(r.get('compiled', True)):>8} "
              f"{r['ms_per_step']:>8.3f}")
    write_json(a.json, {"rows": rows, "steps": a.steps})


if __name__ == "__main__":
    main()
