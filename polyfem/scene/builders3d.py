"""Builders of a 3-D scene point (``filament.dimension = 3``): the
:class:`~polyfem.rod3d.Rod3D`, its simulation (:class:`~polyfem.simulation3d.Simulation3D`)
or its static solve; only the observables the scene asks for are built."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ..errors import ConvergenceError, ParameterError

if TYPE_CHECKING:  # pragma: no cover
    from .points import ScenePoint


#: scene boundary.kind -> polyfem.rod3d boundary (hinged: a ball joint at node 0, node N
#: held in y and z, every rotation free; docs/model3d.md section 4.1)
ROD3D_BOUNDARY = {"free": "free", "grafted": "grafted", "hinged": "hinged-twist-free"}


def auto_integrator3d(point: ScenePoint):
    """``run.integrator = "auto"`` (the 3-D default) for one point: ``("metropolis", None)``,
    or ``("equilibrium", why)`` where the scene needs no dynamics and the Metropolis step
    would pay for it with little return: every observable static (none of
    :data:`~polyfem.scene.builders.DYNAMIC_OBSERVABLES`), no tip force, Brownian mode,
    ``run.proposal`` at its default, and a flexible filament (L/lp >=
    :data:`~polyfem.scene.builders.RIGID_MEASURE_ADVICE_RATIO`), on which the Metropolis
    step is exact but accepts few proposals (docs/model3d.md section 3: free actin with
    spin drag, L/lp = 2, N = 30: 0.07-0.18) and its records are correlated over many
    steps. Every 3-D boundary
    (free, grafted, hinged with twist free) has an exact sampler
    (:mod:`polyfem.rod3d.equilibrium`). ``point.values`` must hold ``"auto"``."""
    from .builders import DYNAMIC_OBSERVABLES, RIGID_MEASURE_ADVICE_RATIO

    v = point.values
    ratio = v["filament"]["length"] / point.physics["persistence_length"]
    if (point.physics["mode"] != "brownian"
            or any(o in v["observe"] for o in DYNAMIC_OBSERVABLES)
            or v["run"].get("proposal", "auto") != "auto"
            or any(f != 0 for f in v["loads"]["tip_force"])
            or ratio < RIGID_MEASURE_ADVICE_RATIO):
        return "metropolis", None
    return "equilibrium", (f"L/lp = {ratio:.3g}: a flexible filament, on which the Metropolis "
                           "step accepts few proposals and its records are correlated over "
                           "many steps")


def build_rod3d(point: ScenePoint):
    """The :class:`~polyfem.rod3d.Rod3D` of a point: section, material plugin (its
    :meth:`~polyfem.material.Material.section_stiffnesses_3d`) and boundary
    (:data:`ROD3D_BOUNDARY`), along x."""
    from ..rod3d import Rod3D

    v = point.values
    return Rod3D(v["filament"]["length"], v["filament"]["elements"], point.material(),
                 section=point.section(), boundary=ROD3D_BOUNDARY[v["boundary"]["kind"]])


def tip_loads(point: ScenePoint, rod):
    """Dead nodal loads (n, 6) of ``loads.tip_force`` / ``tip_moment`` (pN, pN um), or None."""
    from ..rod3d import nodal_loads

    f = point.values["loads"]["tip_force"]
    m = point.values["loads"]["tip_moment"]
    if not any(f) and not any(m):
        return None
    return nodal_loads(rod, force=f, moment=m)


def build_observables3d(point: ScenePoint) -> list:
    """Only the observables the scene asks for (3-D versions)."""
    from ..observables3d import EndToEnd3D, EndToEndMSD3D, Shape3D, TipPosition3D
    from .builders import build_observables

    return build_observables(point, (TipPosition3D, EndToEnd3D, EndToEndMSD3D, Shape3D))


def friction3d(point: ScenePoint):
    """(``fluid.friction``, ``fluid.parallel_drag_ratio``) of a 3-D point; an isotropic
    3-D scene stores neither key (polyfem.scene.validation)."""
    fluid = point.values["fluid"]
    return fluid.get("friction", "isotropic"), float(fluid.get("parallel_drag_ratio", 0.5))


def _drag_description(point: ScenePoint) -> str:
    ph = point.physics
    how = ("slender-body 4 pi eta/ln(L/d)" if point.values["fluid"]["drag"] == "slender-body"
           else "given")
    friction, ratio = friction3d(point)
    if friction == "anisotropic":
        trans = (f"translational anisotropic: {ph['drag_coefficient']:.6g} pN s/um^2 ({how}) "
                 f"across and {ratio:.6g} x that = {ratio * ph['drag_coefficient']:.6g} "
                 "pN s/um^2 along each node's director R(q_i) E1")
    else:
        trans = f"translational {ph['drag_coefficient']:.6g} pN s/um^2 ({how}, isotropic)"
    return (f"{trans}, rotational {ph['rotational_drag']:.6g} pN s "
            f"({ph['rotational_drag_model']}) about every axis, per length, lumped on the "
            "nodes")


def build_simulation3d(point: ScenePoint):
    """The :class:`~polyfem.simulation3d.Simulation3D` of a Brownian 3-D point."""
    from ..simulation3d import Simulation3D

    if point.physics["mode"] != "brownian":
        raise ParameterError(f"run.mode: build_simulation3d needs 'brownian'; got "
                             f"{point.physics['mode']!r}")
    rod = build_rod3d(point)
    s = point.seconds
    dt = s["run.dt"]
    eq_dt = s["run.equilibration_dt"] or dt
    eq_steps = int(round(s["run.equilibration"] / eq_dt)) if s["run.equilibration"] else 0
    ph = point.physics
    friction, ratio = friction3d(point)
    sim = Simulation3D(rod, ph["kT"], dt, point.steps(), build_observables3d(point),
                        equilibration_steps=eq_steps, equilibration_dt=eq_dt,
                        integrator=point.values["run"]["integrator"],
                        proposal=point.values["run"]["proposal"],
                        translational_drag=ph["drag_coefficient"],
                        rotational_drag=ph["rotational_drag"], friction=friction,
                        parallel_drag_ratio=ratio, loads=tip_loads(point, rod),
                        initial=point.values["run"]["initial"],
                        drag_description=_drag_description(point),
                        chosen_by=point.integrator_reason)
    if sim.integrator == "metropolis":
        from .builders import refuse_or_warn

        refuse_or_warn(metropolis_pilot_advice(point, sim))
    return sim


def twist_relaxation_time(rod, rotational_drag: float) -> float:
    """zeta_r l0^2 / GJ, s: the relaxation time of the twist of one element (rotational
    drag ``rotational_drag`` per length, pN s; GJ of the first element, pN um^2). The
    chain proposal resamples the section rotations at every step that is much longer
    (docs/model3d.md section 3.2)."""
    return rotational_drag * rod.element_lengths[0] ** 2 / rod.stiffness[0, 3]


def metropolis_pilot_advice(point: ScenePoint, sim):
    """:func:`polyfem.scene.builders.pilot_advice` for a 3-D Metropolis point (the chain or
    the Newton proposal): the pilot run by :meth:`~polyfem.simulation3d.Simulation3D.pilot`.
    For the chain proposal the line names the twist relaxation time
    (:func:`twist_relaxation_time`) against run.dt."""
    from .builders import PILOT_REFUSE, PILOT_STEPS, pilot_advice

    r = sim.pilot(PILOT_STEPS)
    second = (sim.pilot(PILOT_STEPS, seed=1)["accepted"] if r["accepted"] < PILOT_REFUSE
              else None)
    if sim.resolved_proposal == "newton":
        return pilot_advice(point, r["steps"], r["accepted"], r["newton_failures"],
                            second=second)
    tau_tw = twist_relaxation_time(sim.rod, sim.rotational_drag)
    dt = point.seconds["run.dt"]
    known = (f"an element's twist relaxes in zeta_r l0^2/GJ = {tau_tw:.2g} s "
             f"({tau_tw / dt:.2g} run.dt), and the chain proposal accepts most steps only "
             "where run.dt is far below it (free actin, L/lp = 0.6, N = 10, the rotational "
             "drag scaled so that dt = 180, 1/56 and 1/5600 zeta_r l0^2/GJ: 0.54, 0.96, "
             "1.000; docs/model3d.md section 3.2)")
    if tau_tw / dt < 0.02:
        known += (f"; a run.dt that resolves it (~{tau_tw / 50:.2g} s) takes "
                  f"{50 * dt / tau_tw:.2g} x the steps: no exact 3-D step follows the "
                  "physical time correlations here at a practical cost")
    return pilot_advice(point, r["steps"], r["accepted"], proposal="chain", known=known,
                        second=second)


class StaticTask3D:
    """The static solve of a 3-D point as an ensemble task (one "realization").

    ``run(index, seed)`` ignores the seed and returns ``static.tip_x``, ``tip_y``,
    ``tip_z`` (um), ``static.tip_rotation`` (the spatial rotation vector of the tip
    section, rad), ``static.twist`` (its twist about the first node's tangent, rad),
    ``static.positions``, ``static.quaternions``, ``static.load_steps`` and
    ``static.newton_iterations``.
    """

    def __init__(self, rod, loads, load_steps):
        self.rod = rod
        self.loads = np.zeros((rod.n_nodes, 6)) if loads is None else np.asarray(loads, float)
        self.load_steps = int(load_steps)

    def run(self, index, seed):
        from ..observables3d import tip_twist
        from ..rod3d import solve_static

        res = solve_static(self.rod, self.loads, steps=self.load_steps)
        if not res.converged:
            raise ConvergenceError(f"3-D static solve: {res.message}")
        st = res.state
        x, y, z = st.positions[-1]
        return {"static.tip_x": float(x), "static.tip_y": float(y), "static.tip_z": float(z),
                "static.tip_rotation": np.asarray(self.rod.tip_rotation_vector(st), float),
                "static.twist": float(tip_twist(st.quaternions[None])[0]),
                "static.positions": st.positions, "static.quaternions": st.quaternions,
                "static.load_steps": int(self.load_steps),
                "static.newton_iterations": int(res.newton_iterations)}

    def summarize(self, results) -> dict:
        r = results[0]
        return {"static": {"tip_position": [float(r["static.tip_x"]), float(r["static.tip_y"]),
                                            float(r["static.tip_z"])],
                           "tip_rotation": [float(v) for v in r["static.tip_rotation"]],
                           "twist": float(r["static.twist"]),
                           "load_steps": int(r["static.load_steps"]),
                           "newton_iterations": int(r["static.newton_iterations"])}}


def build_static3d(point: ScenePoint) -> StaticTask3D:
    """The static solve of a 3-D point (``run.mode = "static"``, grafted)."""
    rod = build_rod3d(point)
    return StaticTask3D(rod, tip_loads(point, rod), point.values["run"]["load_steps"])
