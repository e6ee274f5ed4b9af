"""Kernel costs: internal force + tangent per element, and the linear solvers.

For N = 20, 200, 2000 (and 20000 for the solvers): median of repeats of
  * the compiled element kernel (force + consistent tangent into the band),
    per element, and the numpy reference (forms/reference.py) for comparison;
  * solving the implicit-step system C + h K: the compiled block-tridiagonal
    Cholesky (factor + solve), scipy's banded Cholesky, scipy.sparse SuperLU and
    pyamg (smoothed aggregation, to 1e-10) -- the evidence for keeping the banded
    solver at every size.

    python benchmarks/bench_kernels.py [--json out.json]
"""
import argparse
import json
import sys
import time

import numpy as np
from numba import njit

from polyfem import kernels
from polyfem.beam import Filament, band_to_dense
from polyfem.dynamics.drag import Drag
from polyfem.forms import reference
from polyfem.material import make_material


def median_time(fn, repeats=7, inner=1):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(inner):
            fn()
        ts.append((time.perf_counter() - t) / inner)
    return float(np.median(ts))


@njit(cache=False)  # never cached: a cached caller would not see kernel edits
def _loop_force_tangent(q, l0, params, response, measure, f, band, work, nrep):
    e = 0.0
    for _ in range(nrep):
        e += kernels.beam_force_tangent(q, l0, params, response, measure, f, band, work)
    return e


@njit(cache=False)  # never cached: a cached caller would not see kernel edits
def _loop_block_solve(h0, x0, nrep):
    h = h0.copy()
    x = x0.copy()
    for _ in range(nrep):
        h[:, :] = h0
        kernels.cholesky_block3(h)
        x[:] = x0
        kernels.cholesky_solve_block3(h, x)
    return x[0]


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    mat = make_material("isotropic", E=1.3e9)
    rng = np.random.default_rng(0)
    rows = []
    print(f"{'N':>6} {'kernel ns/el':>13} {'numpy ns/el':>12} {'block chol us':>14} "
          f"{'scipy band us':>14} {'SuperLU us':>11} {'pyamg us':>10}")
    for n_el in [20, 200, 2000, 20000]:
        fil = Filament(10.0, n_el, mat, boundary="grafted")
        q = fil.reference_state() + rng.normal(0, 1e-3, fil.n_dofs)
        q[:3] = 0.0
        f = np.zeros(fil.n_dofs)
        band = np.zeros((6, fil.n_dofs))
        work = kernels.make_work()
        args_k = (q, fil.element_lengths, fil.params, fil.law.response, fil.measure_code, f, band, work)
        _loop_force_tangent(*args_k, 2)
        nrep = max(1, 200000 // n_el)
        t_k = median_time(lambda: _loop_force_tangent(*args_k, nrep)) / nrep / n_el * 1e9
        if n_el <= 2000:
            t_np = median_time(lambda: reference.assemble(q, fil.element_lengths, fil.law),
                               repeats=3) / n_el * 1e9
        else:
            t_np = float("nan")
        # implicit-step matrix H = C + h K at the straight state (fixed DOFs as identity rows)
        kernels.beam_force_tangent(fil.reference_state(), fil.element_lengths, fil.params,
                                   fil.law.response, fil.measure_code, f, band, work)
        cband = Drag(2e-3).band(fil)
        h = cband + 1e-4 * band
        for d in fil.fixed_dofs:
            h[:, d] = 0.0
            for k in range(1, 6):
                if d - k >= 0:
                    h[k, d - k] = 0.0
            h[0, d] = 1.0
        b = rng.normal(size=fil.n_dofs)
        _loop_block_solve(h, b, 2)
        nrep = max(1, 20000 // n_el)
        t_block = median_time(lambda: _loop_block_solve(h, b, nrep)) / nrep * 1e6
        from scipy.linalg import solveh_banded
        t_band = median_time(lambda: solveh_banded(h, b, lower=True), inner=max(1, 200 // n_el)) * 1e6
        import scipy.sparse as sp
        from scipy.sparse.linalg import spsolve
        dense_ok = n_el <= 2000
        hs = sp.csc_matrix(band_to_dense(h)) if dense_ok else None
        if hs is None:
            # assemble sparse from the band without a dense detour
            rows_i, cols_i, vals = [], [], []
            nn = h.shape[1]
            for k in range(6):
                j = np.arange(nn - k)
                rows_i += [j + k, j] if k else [j]
                cols_i += [j, j + k] if k else [j]
                vals += [h[k, :nn - k], h[k, :nn - k]] if k else [h[0]]
            hs = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows_i), np.concatenate(cols_i))),
                               shape=(nn, nn))
        t_lu = median_time(lambda: spsolve(hs, b), repeats=5) * 1e6
        try:
            import pyamg
            ml = None

            def amg():
                nonlocal ml
                ml = pyamg.smoothed_aggregation_solver(hs.tocsr())
                return ml.solve(b, tol=1e-10, maxiter=200)

            t_amg = median_time(amg, repeats=3) * 1e6
            x_amg = amg()
            amg_err = float(np.linalg.norm(hs @ x_amg - b) / np.linalg.norm(b))
        except Exception as exc:  # pyamg may fail to converge on this indefinite-scaled system
            t_amg, amg_err = float("nan"), str(exc)
        rows.append({"elements": n_el, "kernel_ns_per_element": t_k, "numpy_ns_per_element": t_np,
                     "block_cholesky_us": t_block, "scipy_banded_us": t_band, "superlu_us": t_lu,
                     "pyamg_us": t_amg, "pyamg_relative_residual": amg_err})
        print(f"{n_el:>6} {t_k:>13.1f} {t_np:>12.0f} {t_block:>14.2f} {t_band:>14.1f} "
              f"{t_lu:>11.1f} {t_amg:>10.1f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    sys.exit(main())
