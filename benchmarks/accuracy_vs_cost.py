"""Error against run time (issue 6): how accurate is <y_tip^2> (grafted, L = 10 um,
chi = 0 and 6) and the hinged MSD (L = 20 um) for a given wall time?

The error of a simulated estimate has two parts:

* the *discretisation bias* (mesh N, step dt, theta): computed exactly for the
  linearised scheme (polyfem.dynamics.linear_theory-style modal Lyapunov
  solution below: each C-orthonormal mode is an AR(1) process, the impulse
  covariance 2 kT h C + (2 theta - 1) kT h^2 K_bending is projected on the
  modes), against the continuum (T§3.1 for the tip, T§2.3 for the MSD); it is
  checked against the simulation at the calibration run of every setting;
* the *statistical error*, measured: a calibration run per setting gives the
  wall time per tau_1 of simulated time and the integrated autocorrelation
  time of y^2, so the relative SE after a wall time W is
  sqrt(2 * 2 tau_int / T(W)) (y Gaussian: var(y^2) = 2 <y^2>^2).

Total error(W) = sqrt(bias^2 + SE(W)^2). The table marks, per material, the
cheapest setting (least wall time) that reaches 1 % total error.

    python benchmarks/accuracy_vs_cost.py [--json out.json] [--png out.png] [--quick]
"""
import argparse
import json
import math
import sys
import time
import warnings

import numpy as np
from scipy.linalg import eigh

from polyfem import theory
from polyfem.beam import Filament
from polyfem.dynamics.drag import Drag, default_drag, slender_body_drag
from polyfem.dynamics.integrator import MetropolisAdjusted, ThetaMethod
from polyfem.dynamics.model import BrownianFilament
from polyfem.errors import ConvergenceError
from polyfem.forms.timoshenko import stiffness_matrix
from polyfem.material import make_material
from polyfem.statistics import integrated_autocorrelation_time, mean_square
from polyfem.units import KBT_PAPER as KT


def build(chi, length, elements, dt_over_tau, theta, boundary="grafted", integrator="theta"):
    mat = (make_material("isotropic", E=1.3e9) if chi is None
           else make_material("transversely-isotropic", E1=1.3e9, chi=chi))
    fil = Filament(length, elements, mat, boundary=boundary)
    zeta = slender_body_drag(1e-3, length, fil.section.diameter)
    shear = fil.shear_stiffness if chi is not None else None
    tau = theory.longest_relaxation_time(boundary, length, fil.bending_stiffness, zeta,
                                         shear_stiffness=shear)
    dt = dt_over_tau * tau
    if integrator == "metropolis":
        model = BrownianFilament(fil, Drag(zeta, rotational="rayleigh"), KT,
                                 MetropolisAdjusted(), threads=True)
    else:
        model = BrownianFilament(fil, default_drag(fil, KT, dt, coefficient=zeta), KT,
                                 ThetaMethod(theta=theta), threads=True)
    return model, tau, dt, zeta


def linear_scheme_covariance(model, dt):
    """Stationary covariance (free DOFs) of the linearised theta scheme with the
    model's drag, noise and equilibrium correction: modal Lyapunov, exact."""
    fil = model.filament
    free = model.free
    k = fil.tangent_stiffness(fil.reference_state())[np.ix_(free, free)]
    c = model.drag.matrix(fil).toarray()[np.ix_(free, free)]
    lam, phi = eigh(k, c)
    th = model.integrator.theta
    h = lam * dt
    q = 2 * KT * dt * np.eye(lam.size)
    if model.use_fdt:
        p = fil.params
        zero = 1e-300 + 0 * p[:, 0]
        chans = model.fdt_channels
        kc = stiffness_matrix(fil.centreline.mesh(), zero + chans[0] * p[:, 0],
                              zero + chans[1] * p[:, 1], zero + chans[2] * p[:, 2]).toarray()
        q = q + (2 * th - 1) * KT * dt ** 2 * (phi.T @ kc[np.ix_(free, free)] @ phi)
    m = 1.0 + th * h
    a = (1.0 - (1.0 - th) * h) / m
    sig = q / np.outer(m, m) / (1.0 - np.outer(a, a))
    rigid = lam < 1e-6 * fil.bending_stiffness / (model.drag.coefficient * fil.length ** 4)
    sig[rigid, :] = 0.0
    sig[:, rigid] = 0.0
    return phi @ sig @ phi.T, free


def tip_bias(model, dt, chi, length):
    """(bias of the step's stationary <y_tip^2>, reference): the linearised theta scheme's
    exact stationary covariance, or for the Metropolis step (exact equilibrium of the
    discretised model at any dt) the exact Reissner chain; the reference is the continuum
    Timoshenko equipartition kT [L^3/(3EI) + L/(k_sGA)]."""
    if model.metropolis:
        fil = model.filament
        exact = theory.timoshenko_tip_variance(length, fil.bending_stiffness,
                                               fil.shear_stiffness, KT)
        chain = theory.reissner_chain_tip_moments(length, fil.elements, fil.bending_stiffness,
                                                  KT, shear_stiffness=fil.shear_stiffness)
        return chain.mean_square_y / exact - 1.0, exact
    cov, free = linear_scheme_covariance(model, dt)
    fil = model.filament
    i = int(np.searchsorted(np.flatnonzero(free), 3 * fil.elements + 1))
    y2 = cov[i, i]
    exact = theory.timoshenko_tip_variance(length, fil.bending_stiffness, fil.shear_stiffness, KT)
    return y2 / exact - 1.0, exact


def calibrate(model, tau, dt, chi, realizations=2, budget=4.0, max_taus=3000.0):
    """Run ``realizations`` for about ``budget`` seconds of wall time (at most
    max_taus tau_1 each) and measure cost, <y^2> and the autocorrelation time."""
    fil = model.filament
    rs = [model.new_realization(np.random.SeedSequence([11, i]), initial="equilibrium")
          for i in range(realizations)]
    every = max(1, int(round(0.05 * tau / dt)))
    probe = every * max(1, int(round(2 * tau / dt)) // every)
    t0 = time.perf_counter()
    model.advance(rs, probe, dt)
    per_tau = (time.perf_counter() - t0) / (probe * dt / tau)
    taus = min(max_taus, max(20.0, budget / per_tau))
    steps = max(every, int(round(taus * tau / dt)) // every * every)
    t0 = time.perf_counter()
    rec = model.advance(rs, steps, dt, record_every=every, record_dofs=[3 * fil.elements + 1])
    wall = time.perf_counter() - t0
    y = rec[:, :, 0]
    est = mean_square(list(y))
    tau_int = float(np.mean([integrated_autocorrelation_time(v ** 2) for v in y])) * every * dt / tau
    return {"wall_per_tau": wall / (realizations * steps * dt / tau), "y2": est.value,
            "y2_se": est.standard_error, "tau_int_over_tau": tau_int,
            "newton_per_step": float(np.mean([r.statistics.newton_per_step for r in rs]))}


def time_to_error(bias, wall_per_tau, tau_int, target=0.01):
    """Wall time (s) until sqrt(bias^2 + SE^2) <= target, SE^2 = 4 tau_int / T."""
    if abs(bias) >= target:
        return math.inf
    t_needed = 4 * tau_int / (target ** 2 - bias ** 2)
    return t_needed * wall_per_tau


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--json")
    ap.add_argument("--png")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--budget", type=float, default=4.0, help="wall seconds per calibration run")
    ap.add_argument("--materials", default="isotropic,chi=6",
                    help="comma-separated blocks to run (isotropic, chi=6)")
    ap.add_argument("--integrators", default="theta,metropolis",
                    help="theta (theta = 1 and 1/2 over the dt/N grid) and/or metropolis "
                         "(the Metropolis-adjusted step, Rayleigh rotations, N = 20, "
                         "dt = tau/10 and tau/100)")
    ap.add_argument("--no-msd", action="store_true", help="skip the hinged MSD block")
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    dts = [1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 1e-4] if not args.quick else [1e-1, 1e-2, 1e-3]
    ns = [5, 10, 20, 40, 80] if not args.quick else [10, 20]
    rows = []
    for chi, length in [(None, 10.0), (6, 10.0)]:
        name = "isotropic" if chi is None else f"chi={chi}"
        if name not in args.materials.split(","):
            continue
        print(f"\n== grafted {name}, L = {length:g} um: error of <y_tip^2> against Timoshenko "
              f"equipartition")
        print(f"{'N':>4} {'dt/tau':>8} {'step':>10} {'bias(lin)':>10} {'measured':>17} "
              f"{'s/tau':>9} {'Newton':>7} {'tau_int':>8} {'wall to 1%':>11}")
        integrators = args.integrators.split(",")
        settings = ([(n, d, th, "theta") for th in (1.0, 0.5) for d in dts
                     for n in ([20] if d != 1e-2 else ns)] if "theta" in integrators else [])
        if "metropolis" in integrators:
            settings += [(20, d, 1.0, "metropolis") for d in (1e-1, 1e-2)]
        for n, d, th, integ in settings:
            model, tau, dt, zeta = build(chi, length, n, d, th, integrator=integ)
            bias, exact = tip_bias(model, dt, chi, length)
            try:
                cal = calibrate(model, tau, dt, chi, budget=args.budget)
                meas = cal["y2"] / exact - 1
                meas_se = cal["y2_se"] / exact
                # the linear-scheme bias unless the simulation contradicts it (nonlinear effects)
                used = bias if abs(meas - bias) <= 3 * meas_se else meas
                w1 = time_to_error(used, cal["wall_per_tau"], max(cal["tau_int_over_tau"], 0.05))
                outcome = "ok" if used == bias else "nonlinear bias (measured) dominates"
            except ConvergenceError as exc:
                cal, meas, meas_se, w1, outcome = {}, math.nan, math.nan, math.inf, str(exc)[:60]
            row = {"material": name, "length": length, "elements": n, "dt_over_tau": d,
                   "theta": th, "integrator": integ, "linear_bias": bias, "measured_bias": meas,
                   "measured_bias_se": meas_se, "wall_to_1pct_s": w1, "outcome": outcome, **cal}
            rows.append(row)
            step = f"theta={th:g}" if integ == "theta" else "metropolis"
            print(f"{n:>4} {d:>8.0e} {step:>10} {bias:>+10.4f} {meas:>+9.4f}+-{meas_se:<6.4f} "
                  f"{cal.get('wall_per_tau', math.nan):>9.5f} {cal.get('newton_per_step', math.nan):>7.2f} "
                  f"{cal.get('tau_int_over_tau', math.nan):>8.3f} {w1:>11.2f}  "
                  f"{outcome if outcome != 'ok' else ''}", flush=True)
        ok = [r for r in rows if r["material"] == name and math.isfinite(r["wall_to_1pct_s"])]
        if ok:
            best = min(ok, key=lambda r: r["wall_to_1pct_s"])
            best["cheapest_1pct"] = True
            step = (f"theta = {best['theta']}" if best["integrator"] == "theta"
                    else "the Metropolis-adjusted step")
            print(f"-> cheapest setting reaching 1 %: N = {best['elements']}, dt = tau/"
                  f"{1 / best['dt_over_tau']:.0f}, {step}: "
                  f"{best['wall_to_1pct_s']:.1f} s of wall time (one core-pair, threads)")
    if not args.no_msd:
        # hinged MSD: discretisation bias of the MSD at three lags and of the plateau
        from polyfem.linear_response import discrete_end_to_end_msd
        print("\n== hinged L = 20 um: bias of the MSD (exact linear FE scheme vs WLC mode sum)")
        times = (0.01, 0.1, 1.0, 30.0)
        print(f"{'N':>4} {'dt/tau':>8} " + " ".join(f"{'t=' + str(x) + 'tau':>10}" for x in times))
        for n in ns:
            for d in ([1e-3] if n != 20 else dts):
                model, tau, dt, zeta = build(None, 20.0, n, d, 1.0, boundary="hinged")
                lags = np.array([0.01, 0.1, 1.0, 30.0]) * tau
                k = np.maximum(np.rint(lags / dt), 1)
                fe = discrete_end_to_end_msd(model, k, dt)
                cont = theory.end_to_end_msd(k * dt, "hinged", 20.0, model.filament.bending_stiffness,
                                             zeta, KT)
                b = fe / cont - 1
                rows.append({"material": "isotropic", "boundary": "hinged", "length": 20.0,
                             "elements": n, "dt_over_tau": d, "msd_bias_at": [0.01, 0.1, 1.0, 30.0],
                             "msd_bias": b.tolist()})
                print(f"{n:>4} {d:>8.0e} " + " ".join(f"{x:>+10.4f}" for x in b))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1, default=float)
    if args.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
        for ax, name in zip(axes, ["isotropic", "chi=6"]):
            w = np.logspace(-1, 4, 200)
            for r in rows:
                if r.get("material") != name or "wall_per_tau" not in r or r.get("boundary"):
                    continue
                if r["elements"] != 20 and r["dt_over_tau"] == 1e-2 or r["elements"] == 20:
                    se = np.sqrt(4 * max(r["tau_int_over_tau"], 0.05) * r["wall_per_tau"] / w)
                    err = np.sqrt(r["linear_bias"] ** 2 + se ** 2)
                    ls = "-" if r["theta"] == 1.0 else ":"
                    ax.loglog(w, err, ls, lw=1,
                              label=f"N={r['elements']} dt=tau/{1 / r['dt_over_tau']:.0f} th={r['theta']}")
            ax.axhline(0.01, color="k", lw=0.8)
            ax.set_xlabel("wall time (s)")
            ax.set_title(f"grafted {name}, L = 10 um")
        axes[0].set_ylabel("relative error of <y_tip^2>")
        axes[1].legend(fontsize=6, ncol=2)
        fig.tight_layout()
        fig.savefig(args.png, dpi=120)


if __name__ == "__main__":
    sys.exit(main())
