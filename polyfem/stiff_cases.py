"""Stiff and extreme cases: does a run finish (or stop with a clear error)?

One grafted filament per case, parametrised by the anisotropy chi (None:
isotropic), L/lp, dt/tau_1 and theta; the material is the microtubule tube with
E1 chosen so that lp = E1 I/kBT gives the requested L/lp at L = 10 um.
Each case starts from the linearised equilibrium, runs a few hundred steps and
reports: the outcome ("ok", or the error message), Newton iterations per step,
rejected solves, the mean elastic energy against the equipartition bound
(n_free kBT/2: no mode may carry more than kBT/2 on average; cold stiff modes carry
less) and the tip variance against the Timoshenko equipartition value.

Used by benchmarks/stiff_cases.py (the full grid, printed as a table) and by
tests/test_stiff_cases.py (a fast subset).
"""
from __future__ import annotations

import math
import time
import warnings
from typing import Optional

import numpy as np

from .beam import Filament
from .dynamics.drag import default_drag, slender_body_drag
from .dynamics.integrator import ThetaMethod
from .dynamics.model import BrownianFilament
from .errors import ConvergenceError, ParameterError
from .material import make_material
from .section import HollowCircle
from .units import KBT_PAPER

__all__ = ["stiff_case"]


def stiff_case(chi: Optional[float], length_over_lp: float, dt_over_tau: float, theta: float,
                steps: int = 400, elements: int = 20, length: float = 10.0, seed: int = 0,
                kT: float = KBT_PAPER) -> dict:
    """Run one stiff/extreme case; never raises for numerical failure (reported)."""
    section = HollowCircle()
    lp = length / length_over_lp
    e1 = lp * kT / section.second_moment
    if chi is None:
        mat = make_material("isotropic", E=e1, nu=0.3)
    else:
        mat = make_material("transversely-isotropic", E1=e1, nu=0.3, chi=chi)
    fil = Filament(length, elements, mat, section, boundary="grafted")
    zeta = slender_body_drag(1e-3, length, section.diameter)
    ei, ga = fil.bending_stiffness, fil.shear_stiffness
    # lowest grafted mode with quasi-static shear (a cheap closed form is enough here)
    q1 = 1.875104 / length
    tau = zeta * (1.0 / (ei * q1 ** 4) + 1.0 / (ga * q1 ** 2))
    dt = dt_over_tau * tau
    model = BrownianFilament(fil, default_drag(fil, kT, dt, coefficient=zeta), kT,
                             ThetaMethod(theta=theta))
    r = model.new_realization(np.random.SeedSequence(seed), initial="equilibrium")
    tip_y = 3 * elements + 1
    energies = []
    out = {"chi": chi, "L/lp": length_over_lp, "dt/tau": dt_over_tau, "theta": theta,
           "dt": dt, "tau": tau, "rotational_drag": model.drag.rotational}
    t0 = time.perf_counter()
    ys = []
    try:
        model.check_stability(dt)  # what a scene would refuse up front
        every = max(steps // 40, 1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for _ in range(steps // every):
                rec = model.advance([r], every, dt, record_every=every, record_dofs=[tip_y])
                ys.append(rec[0, -1, 0])
                energies.append(fil.energy(r.q))
        out["outcome"] = "ok"
    except (ConvergenceError, ParameterError) as exc:
        # ParameterError: refused before any step (BrownianFilament.check_stability)
        out["outcome"] = f"error: {exc}"
    out["wall_s"] = time.perf_counter() - t0
    st = r.statistics
    out["newton_per_step"] = st.newton_per_step
    out["rejected_solves"] = st.rejected_solves
    out["finite"] = bool(np.all(np.isfinite(r.q)))
    n_free = int(model.free.sum())
    out["energy_ratio"] = (float(np.mean(energies)) / (n_free * kT / 2)) if energies else math.nan
    exact_y2 = kT * (length ** 3 / (3 * ei) + length / ga)
    out["tip_variance_ratio"] = (float(np.mean(np.square(ys))) / exact_y2) if ys else math.nan
    return out
