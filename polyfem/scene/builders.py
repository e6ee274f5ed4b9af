"""Builders (describe -> build): the filament, drag, schedule, observables and
simulation of a scene point; only the observables the scene asks for are built."""
from __future__ import annotations

import logging
import math
from typing import TYPE_CHECKING

from ..errors import ParameterError
from .static_task import StaticTask

if TYPE_CHECKING:  # pragma: no cover
    from .points import ScenePoint


#: From this L/lp on, the plain theta step's rigid-constraint bias is measured at the
#: per-cent level (docs/model.md section 10.4): `check` and `run` say so.
RIGID_MEASURE_ADVICE_RATIO = 0.5

#: From this L/lp on, ``run.fixman_correction = "auto"`` turns the Fixman force on where the
#: model accepts it (docs/model.md section 10.4): the plain step's <kappa^2> is measured
#: +0.35 to +0.5 % hot at L/lp = 0.1 and +1.5 to +2 % at 0.6 (docs/benchmarks.md, regime
#: map), and the force doubles the cost of a step, which a stiff filament does not need.
FIXMAN_AUTO_RATIO = 0.02
#: the ends for which the automatic Fixman force is measured against the exact chain
#: (grafted ends: not yet; at L = 2 lp, N = 5, tau_c/1000 the plain step's tip <y^2> is
#: +3.9 +- 0.4 % and the corrected one's -4.5 +- 0.4 %, docs/model.md section 10.4)
FIXMAN_AUTO_BOUNDARIES = ("free", "hinged")


#: Above this rms thermal displacement per step (element lengths) `check` and `run` say
#: that the theta step's equilibrium and time correlations depend on dt (docs/reproduction.md
#: section 5a: hinged L/lp = 2.4, N = 10 at 0.70: <R^2> -2.5 %, MSD(0.01 tau_c) +22 %
#: against tau_c/1000; docs/benchmarks.md, the issue-10 grid, beyond 1). Not a guarantee
#: below it: the free L/lp = 4, N = 10 chain at 0.40 has Var R -6.7 % and the MSD at
#: 0.01 tau_c +12 %.
KICK_ADVICE = 0.5

#: From this Timoshenko shear parameter 12 EI/(k_sGA l0^2) of an element on, `check` and
#: `run` say that the uncorrected shear channel makes the theta step's equilibrium depend
#: on dt (chi >= 3 for the microtubule at N = 10-20).
SHEAR_ADVICE_PHI = 0.3
#: the end-to-end MSD notes the dt-dependent stretch share (docs/reproduction.md 6a) when
#: the stretch 2 kT L/EA is at least this fraction of the bending plateau L^4/(90 lp^2)
STRETCH_ADVICE_SHARE = 0.005


def _thermal_shear_angle(point: ScenePoint) -> float:
    """rms thermal shear angle of an element, sqrt(kBT/(k_sGA l0)) (rad), from the point's
    physics (:func:`polyfem.dynamics.drag.thermal_shear_angle` of its filament)."""
    ph = point.physics
    return math.sqrt(ph["kT"] / (ph["shear_stiffness"] * ph["element_length"]))


def _rotations_thermalized(point: ScenePoint):
    """The thermal shear angle (rad) where the theta step's default rotational drag
    (``fluid.rotational_drag = 'auto'``, :func:`polyfem.dynamics.drag.default_drag`)
    thermalizes the rotations, relaxing them in 10 x the largest step; else None."""
    from ..dynamics.drag import THERMALIZE_ABOVE_SHEAR_ANGLE

    angle = _thermal_shear_angle(point)
    if point.values["fluid"]["rotational_drag"] == "auto" and angle > THERMALIZE_ABOVE_SHEAR_ANGLE:
        return angle
    return None


def fixman_force_on(point: ScenePoint) -> bool:
    """Whether the theta step of a 2-D Brownian point carries the Fixman force: ``true``
    as given, ``false`` as given, and ``"auto"`` (the default) on where it applies and the
    filament needs it: L/lp >= :data:`FIXMAN_AUTO_RATIO`, ends in
    :data:`FIXMAN_AUTO_BOUNDARIES`, a lumped isotropic drag without shear-rate damping, a
    physical rotational drag ('auto', 'rayleigh' or a number > 0 pN s) and small thermal
    shear angles sqrt(kBT/(k_sGA l0)) <= FIXMAN_SHEAR_LIMIT (rad)."""
    v, ph = point.values, point.physics
    run = v["run"]
    given = run.get("fixman_correction", "auto")
    if given != "auto":
        return given is True
    if (point.dimension != 2 or ph["mode"] != "brownian"
            or run.get("integrator", "theta") != "theta"):
        return False
    from ..dynamics.model import FIXMAN_SHEAR_LIMIT

    fluid = v["fluid"]
    rot = fluid["rotational_drag"]
    physical_rotation = rot in ("auto", "rayleigh") or (
        not isinstance(rot, str) and float(rot) > 0.0)
    shear_angle = _thermal_shear_angle(point)
    return bool(v["filament"]["length"] / ph["persistence_length"] >= FIXMAN_AUTO_RATIO
                and v["boundary"]["kind"] in FIXMAN_AUTO_BOUNDARIES
                and fluid.get("drag_matrix", "lumped") == "lumped"
                and fluid.get("friction", "isotropic") == "isotropic"
                and float(fluid.get("shear_damping_time", 0.0) or 0.0) == 0.0
                and physical_rotation and shear_angle <= FIXMAN_SHEAR_LIMIT)


#: the observables that the equilibrium sampler cannot measure (time correlations)
DYNAMIC_OBSERVABLES = ("end_to_end_msd",)


def auto_integrator(point: ScenePoint):
    """``run.integrator = "auto"`` (the 2-D default) for one point: ``("theta", None)``;
    ``("metropolis", why)`` for a point with dynamics whose theta step would run with a
    dt-dependent rotational friction (:func:`_thermalized_rotations_avoided`); or
    ``("equilibrium", why)`` where the scene needs no dynamics and the theta step cannot
    sample the model's equilibrium: every observable static (none of
    :data:`DYNAMIC_OBSERVABLES`), no load, Brownian mode, ends and strains that the
    equilibrium sampler draws exactly (free, grafted, hinged; Reissner strains, built-in
    linear law), no theta-step key away from its default (``run.theta``,
    ``run.equilibrium_correction``, ``run.fixman_correction = true``), and either a flexible
    filament (L/lp >= :data:`RIGID_MEASURE_ADVICE_RATIO`) or :func:`step_advice` naming a
    bias of the theta step at this point (``why``: the claim of its first note). ``point.values`` must
    hold ``"theta"`` for the integrator when this is called."""
    v = point.values
    if (point.dimension != 2 or point.physics["mode"] != "brownian"
            or v["run"].get("fixman_correction", "auto") is True
            # a theta-step key set away from its default asks for the theta step
            or v["run"].get("theta", 1.0) != 1.0
            or v["run"].get("equilibrium_correction", "all") != "all"):
        return "theta", None
    if any(o in v["observe"] for o in DYNAMIC_OBSERVABLES):
        why = _thermalized_rotations_avoided(point)
        return ("metropolis", why) if why else ("theta", None)
    if (v["boundary"]["kind"] not in ("free", "grafted", "hinged")
            or any(f != 0 for f in v["loads"]["tip_force"]) or v["loads"]["tip_moment"] != 0):
        return "theta", None
    advice = step_advice(point)
    ratio = v["filament"]["length"] / point.physics["persistence_length"]
    if not advice and ratio >= RIGID_MEASURE_ADVICE_RATIO:
        # exact for the stiff filament's linear modes, the theta step leaves a flexible one a
        # dt-dependent remainder, which a scene of static observables need not carry
        advice = [f"L/lp = {ratio:.3g}: a flexible filament, whose theta step samples the "
                  "model's equilibrium only up to a remainder that depends on dt (free, "
                  "L/lp = 4, tau_c/100, kick 0.40: Var R -6.7 %; docs/reproduction.md "
                  "section 5a)"]
    if not advice:
        return "theta", None
    from ..kernels import MODE_FAST

    try:
        exact = build_filament(point).measure_code == MODE_FAST
    except ParameterError:
        exact = False
    # the note's claim, without its measurements and advice (check prints them in full)
    return ("equilibrium", advice[0].split(" (")[0]) if exact else ("theta", None)


def _thermalized_rotations_avoided(point: ScenePoint):
    """Why ``auto`` runs the Metropolis step for a point that asks for dynamics, or None.

    Where the theta step's default rotational drag (``fluid.rotational_drag = 'auto'``)
    would thermalize the rotations (rms thermal shear angle per element above
    :data:`~polyfem.dynamics.drag.THERMALIZE_ABOVE_SHEAR_ANGLE`: chi = 6 microtubules), it
    does so with a relaxation time of 10 x dt, a friction that changes with dt, and the
    short-lag dynamics with it. The Metropolis step keeps the physical (Rayleigh) drag and
    samples the exact equilibrium; it is taken where its chain proposal applies and accepts
    most proposals: free, grafted or hinged ends (hinged: the chain proposal projected
    onto the hinged states, docs/model.md 10.5), a stiff filament (L/lp below
    :data:`RIGID_MEASURE_ADVICE_RATIO`), a constant step, a built-in linear law."""
    v, ph = point.values, point.physics
    angle = _rotations_thermalized(point)
    if (angle is None or v["run"]["schedule"] != "constant"
            or v["boundary"]["kind"] not in ("free", "grafted", "hinged")
            or v["filament"]["length"] / ph["persistence_length"] >= RIGID_MEASURE_ADVICE_RATIO
            or float(v["fluid"].get("shear_damping_time", 0.0) or 0.0) != 0.0):
        return None
    from ..kernels import MODE_FAST

    try:
        if build_filament(point).measure_code != MODE_FAST:
            return None
    except ParameterError:
        return None
    return (f"rms thermal shear angle {angle:.2g} rad per element: the theta step's default "
            "drag would thermalize the rotations with a relaxation time of 10 x dt, a "
            "friction that changes with dt, and the Metropolis step keeps the physical "
            "(Rayleigh) drag at an exact equilibrium (grafted chi = 6, L = 10 um, N = 20, "
            "MSD at 0.01 tau_c from tau_c/1000 to tau_c/2000: +23 % with the theta step, "
            "-0.2 +- 2.8 % with this one; docs/model.md section 6)")


def step_advice(point: ScenePoint) -> list:
    """One-line notes (possibly none) on a 2-D Brownian point whose theta step cannot sample
    the model's equilibrium, each naming the keys of a setting that does:

    * the plain theta step (no Fixman force) on a flexible filament (L/lp >=
      :data:`RIGID_MEASURE_ADVICE_RATIO`) samples the rigid-constraint measure;
    * shear-soft elements (12 EI/(k_sGA l0^2) >= :data:`SHEAR_ADVICE_PHI`) whose shear
      channel has no discrete-FDT correction;
    * a step whose rms thermal displacement sqrt(2 kT dt/(zeta l0)) exceeds
      :data:`KICK_ADVICE` element lengths, on elements whose thermal rotation exceeds
      :data:`~polyfem.dynamics.drag.KICK_ANGLE_ADVICE` rad (a stiff filament's theta step
      stays exact at large kicks);
    * an end-to-end MSD (free, hinged ends) whose axial stretch relaxes faster than dt
      without the axial correction (its sampled share depends on dt)."""
    v, ph = point.values, point.physics
    if point.dimension != 2 or ph["mode"] != "brownian" or v["run"]["integrator"] != "theta":
        return []
    notes = []
    ratio = v["filament"]["length"] / ph["persistence_length"]
    fixman = fixman_force_on(point)
    if ratio >= RIGID_MEASURE_ADVICE_RATIO and not fixman:
        notes.append(
            f"L/lp = {ratio:.3g}: the plain theta step freezes the axial and shear strains and "
            "samples the rigid-constraint measure, not the model's (free ends: <R^2> -0.4 % at "
            "L/lp = 0.6, -5 % at 4; hinged: midpoint <y^2> -13 % at 0.6; grafted: tip <y^2> "
            "+3.9 % at L/lp = 2, N = 5; docs/model.md section 10.4); "
            + ("the Fixman force is not validated for grafted ends (with the physical "
               "rotational drag it overshoots to -4.5 % there; with fluid.rotational_drag = "
               f"{10.0 * ph['drag_coefficient'] * ph['element_length'] ** 2 / 12.0:.3g} pN s, "
               "10 x the element's end-over-end drag, it measured +0.2 +- 0.4 % at L = 2 lp, "
               "N = 5, tau_c/1000, but that drag slows the element-scale dynamics; docs/model.md "
               "section 10.4); use run.integrator = 'metropolis' (exact at any dt), or "
               "'equilibrium' (exact draws, no dynamics) for equilibrium observables"
               if v["boundary"]["kind"] == "grafted" else
               "run.fixman_correction = 'auto' (the default) adds the Fixman force where the "
               "drag is lumped and isotropic, the rotational drag physical and the shear "
               "stiff, or use run.integrator = 'metropolis' (exact at any dt)"))
    dt, l0 = point.seconds["run.dt"], ph["element_length"]
    phi = 12.0 * ph["bending_stiffness"] / (ph["shear_stiffness"] * l0 ** 2)
    if (phi >= SHEAR_ADVICE_PHI and "shear" not in v["run"]["equilibrium_correction"]
            and v["run"]["equilibrium_correction"] != "all" and not fixman):
        notes.append(
            f"shear-soft elements (12 EI/(k_sGA l0^2) = {phi:.3g}): with run.equilibrium_correction "
            f"= {v['run']['equilibrium_correction']!r} the shear channel's discrete noise is "
            "uncorrected and the equilibrium depends on dt (chi = 6, tau_c/10: tip <y^2> -9.5 %; "
            "chi = 3, L/lp = 1e-3: <kappa^2> -8 % at tau/1000; docs/chi3_curvature_bias.md); "
            "run.equilibrium_correction = 'all' (the default) measured +0.25 +- 0.24 % at chi = "
            "6, tau_c/10 (Rayleigh rotations), and run.integrator = 'metropolis' is exact at any "
            "dt")
    corrected = {"bending": (), "none": (), "bending+shear": (),
                 "all": ("axial",)}[v["run"]["equilibrium_correction"]]
    if ("end_to_end_msd" in v["observe"] and v["boundary"]["kind"] in ("free", "hinged")
            and "axial" not in corrected):
        length, ea = v["filament"]["length"], ph["axial_stiffness"]
        tau_axial = ph["drag_coefficient"] * length ** 2 / (math.pi ** 2 * ea)
        plateau = length ** 4 / (90.0 * ph["persistence_length"] ** 2)
        share = 2.0 * ph["kT"] * length / ea / plateau
        if dt > tau_axial and share >= STRETCH_ADVICE_SHARE:
            notes.append(
                f"observe.end_to_end_msd: the axial stretch (2 kT L/EA, {100 * share:.2g} % of "
                f"the MSD plateau) relaxes in {tau_axial:.2g} s, faster than run.dt = {dt:.3g} s; "
                f"with run.equilibrium_correction = {v['run']['equilibrium_correction']!r} the "
                "theta step samples a dt-dependent share of it, so the MSD at lags <= 0.1 "
                "tau_c depends on dt (free, L = 10 um: -5.5 % at 0.1 tau_c from tau_c/10^4 to "
                "tau_c/300, docs/reproduction.md section 6a); run.equilibrium_correction = "
                "'all' (the default) samples all of it at any dt")
    from ..dynamics.drag import KICK_ANGLE_ADVICE, element_thermal_angle, thermal_kick

    shear_angle = _rotations_thermalized(point)
    if "end_to_end_msd" in v["observe"] and shear_angle is not None:
        notes.append(
            f"observe.end_to_end_msd: fluid.rotational_drag = 'auto' thermalizes the rotations "
            f"here (rms thermal shear angle {shear_angle:.2g} rad per element) with a "
            "relaxation time of 10 x the largest step, a friction that changes with dt, so the "
            "MSD at lags up to ~100 steps depends on dt (grafted chi = 6, L = 10 um: +23 % at "
            "0.01 tau_c from tau_c/1000 to tau_c/2000; docs/model.md section 6); for free, "
            "grafted or hinged stiff filaments at a constant step run.integrator = 'auto' takes the "
            "Metropolis step with the physical drag instead; here take run.integrator = "
            "'metropolis' or a named fluid.rotational_drag, and check the MSD at two steps")

    kick = thermal_kick(ph["kT"], dt, ph["drag_coefficient"], l0)
    angle = element_thermal_angle(ph["kT"], l0, ph["bending_stiffness"], ph["shear_stiffness"])
    if kick > KICK_ADVICE and angle > KICK_ANGLE_ADVICE:
        notes.append(
            f"run.dt = {dt:.3g} s moves a node by {kick:.3g} element lengths per step (rms), and "
            f"an element turns by {angle:.2g} rad thermally: the "
            "theta step's equilibrium and time correlations then depend on dt (measured against "
            "the exact chain, 8 realizations, N = 10: hinged L/lp = 2.4 at 0.70: <R^2> -2.5 %, "
            "Var R +18 %, MSD(0.01 tau_c) +22 % against tau_c/1000; already at 0.40, free "
            "L/lp = 4: Var R -6.7 %, MSD(0.01 tau_c) +12 %; at 10 or more element lengths <R^2> "
            "-71 %; docs/reproduction.md section 5a, docs/benchmarks.md); use run.dt <= "
            f"{dt * (0.2 / kick) ** 2:.3g} s (0.2 element lengths) or, for equilibrium "
            "observables, run.integrator = 'metropolis'")
    return notes


def build_filament(point: ScenePoint):
    """The :class:`~polyfem.beam.Filament` of a point (section, material,
    boundary, strain measure and, if asked, the Abaqus shear compensation)."""
    from ..beam import Filament, abaqus_shear_factor

    if point.dimension != 2:
        raise ParameterError("filament.dimension: build_filament builds the 2-D model; use "
                             "polyfem.scene.builders3d.build_rod3d for 3")
    v = point.values
    section = point.section()
    factor = None
    if v["section"]["abaqus_shear_compensation"]:
        factor = abaqus_shear_factor(point.physics["element_length"], section)
    return Filament(v["filament"]["length"], v["filament"]["elements"], point.material(),
                    section=section, boundary=v["boundary"]["kind"],
                    strain_measure=v["filament"]["strain_measure"],
                    shear_stiffness_factor=factor)


def _largest_dt(point: ScenePoint) -> float:
    s = point.seconds
    if point.values["run"]["schedule"] == "paper":
        return max(s["run.largest_dt"], s["run.equilibration_dt"], s["run.dt"])
    return max(s["run.dt"], s["run.equilibration_dt"] or 0.0)


def build_drag(point: ScenePoint, filament):
    """The :class:`~polyfem.dynamics.drag.Drag` of a point (``default_drag`` policy)."""
    from ..dynamics.drag import ROTATIONAL_TIME_PER_STEP, Drag, default_drag

    fluid = point.values["fluid"]
    zeta = point.physics["drag_coefficient"]
    rot = fluid["rotational_drag"]
    largest = _largest_dt(point)
    extra = dict(kind=fluid["drag_matrix"], anisotropic=fluid["friction"] == "anisotropic",
                 parallel_ratio=fluid["parallel_drag_ratio"])
    run = point.values["run"]
    if rot == "auto" and (run.get("integrator", "theta") != "theta"
                          or fixman_force_on(point)):
        # the exact-equilibrium steps need no friction tuned to dt: the physical one
        rot = "rayleigh"
    if rot == "thermalized":
        return Drag(zeta, rotational="thermalized",
                    rotational_time=ROTATIONAL_TIME_PER_STEP * largest, **extra)
    return default_drag(filament, fluid["kT"], largest, coefficient=zeta,
                        viscosity=fluid["viscosity"], rotational=rot, **extra)


def build_schedule(point: ScenePoint):
    """Constant or paper schedule with the point's resolved times (s)."""
    from ..dynamics.schedule import ConstantSchedule, PaperSchedule

    s = point.seconds
    if point.values["run"]["schedule"] == "paper":
        return PaperSchedule(point.tau_c, s["run.duration"], s["run.equilibration"],
                             s["run.equilibration_dt"], s["run.dt"], s["run.largest_dt"],
                             point.values["run"]["steps_per_decade"])
    dt = s["run.dt"]
    return ConstantSchedule(dt, point.steps() * dt, s["run.equilibration"],
                            s["run.equilibration_dt"] or 0.0)


def build_observables(point: ScenePoint, classes=None) -> list:
    """Only the observables the scene asks for. ``classes``: the (tip, end-to-end,
    end-to-end MSD, shape) observable classes (default: the 2-D ones)."""
    if classes is None:
        from ..observables import EndToEnd, EndToEndMSD, Shape, TipPosition
        classes = (TipPosition, EndToEnd, EndToEndMSD, Shape)
    tip, end_to_end, msd, shape = classes
    obs = point.values["observe"]
    s = point.seconds
    out = []
    if "tip" in obs:
        out.append(tip(every=s["observe.tip.every"]))
    if "end_to_end" in obs:
        out.append(end_to_end(every=s["observe.end_to_end.every"]))
    if "end_to_end_msd" in obs:
        m = obs["end_to_end_msd"]
        out.append(msd(every=s["observe.end_to_end_msd.every"], estimator=m["estimator"],
                       points_per_level=m["points_per_level"], coarsening=m["coarsening"],
                       max_lag=s["observe.end_to_end_msd.max_lag"]))
    if "shape" in obs:
        out.append(shape(every=s["observe.shape.every"]))
    return out


def _load_vector(point: ScenePoint, filament):
    from ..static import tip_load_vector

    fx, fy = point.values["loads"]["tip_force"]
    m = point.values["loads"]["tip_moment"]
    if fx == 0 and fy == 0 and m == 0:
        return None
    return tip_load_vector(filament, (fx, fy), m)


def build_simulation(point: ScenePoint):
    """The :class:`~polyfem.simulation.Simulation` of a Brownian point."""
    from ..dynamics.integrator import EquilibriumSampler, MetropolisAdjusted, ThetaMethod
    from ..dynamics.model import BrownianFilament
    from ..simulation import Simulation

    if point.physics["mode"] != "brownian":
        raise ParameterError(f"run.mode: build_simulation needs 'brownian'; got "
                             f"{point.physics['mode']!r} (use build_static)")
    filament = build_filament(point)
    drag = build_drag(point, filament)
    channels = {"bending": ("bending",), "none": (), "bending+shear": ("shear", "bending"),
                "all": ("axial", "shear", "bending")}[point.values["run"]["equilibrium_correction"]]
    if point.values["run"]["integrator"] == "metropolis":
        integrator = MetropolisAdjusted(chosen_by=getattr(point, "integrator_reason", None))
    elif point.values["run"]["integrator"] == "equilibrium":
        integrator = EquilibriumSampler(chosen_by=getattr(point, "integrator_reason", None))
    else:
        integrator = ThetaMethod(theta=point.values["run"]["theta"],
                                 equilibrium_correction=channels,
                                 fixman_correction=fixman_force_on(point))
    model = BrownianFilament(filament, drag, point.values["fluid"]["kT"], integrator,
                             loads=_load_vector(point, filament))
    for advice in step_advice(point):
        logging.getLogger("polyfem").warning(advice)
    schedule = build_schedule(point)
    for dt in sorted({seg.dt for seg in schedule.segments()}):
        model.check_stability(dt)  # refused here, before any work (one line, exit 2)
    if isinstance(integrator, MetropolisAdjusted):
        refuse_or_warn(metropolis_pilot_advice(point, model, point.values["run"]["initial"]))
    return Simulation(model, schedule, build_observables(point),
                      initial=point.values["run"]["initial"])


#: Metropolis steps of the pilot that every Metropolis point takes before a run
PILOT_STEPS = 50
#: pilot acceptance below which the run is refused (none of the pilot's steps moved)
PILOT_REFUSE = 1.0 / PILOT_STEPS
#: pilot acceptance below which `check` and `run` warn (rejections slow the dynamics)
PILOT_WARN = 0.5

#: what is known of each proposal's acceptance (the pilot's line cites it)
_PILOT_KNOWN = {
    "Newton": ("its acceptance falls steeply with L/lp and dt (hinged microtubule in 2-D, "
               "N = 20: 0.08 at tau_c/100, 0.51 at tau_c/1000; hinged 3-D rod, L/lp = 1, "
               "N = 10: 0.00 at 1e-4 tau_c, 0.10 at 1e-5 tau_c; docs/model.md section 10.1, "
               "docs/model3d.md section 3)"),
    "hinged chain": ("its acceptance falls with L/lp and N (2-D hinged, Rayleigh rotational "
                     "drag: L/lp = 0.002, N = 40: 0.99-1.00; L/lp = 2, N = 40: 0.83 at "
                     "tau_1/10, 0.43 at tau_1/1000; L/lp = 10, N = 40: 0.46 and 0.24; "
                     "docs/model.md section 10.5)"),
    "chain": ("its acceptance falls with L/lp, with N and with shear softness (2-D free, "
              "Rayleigh rotational drag, L/lp = 10, N = 40: 0.61 at tau_1/10, 0.12 at "
              "tau_1/1000; L/lp = 0.6, N = 40: 0.94 and 0.73; docs/model.md section 10.1, "
              "'Anchor'), and it depends on the state (a strongly bent state can reject "
              "for many steps)"),
}


#: the pilot line's name of each proposal a 2-D model runs (``BrownianFilament.proposal_used``)
_PILOT_NAMES = {"chain": "chain", "hinged-manifold": "hinged chain", "newton": "Newton"}


def pilot_advice(point: ScenePoint, steps: int, accepted: float, failures=None,
                 proposal: str = "Newton", known: str = None, second=None):
    """None, or (refuse, one line) from a pilot of ``steps`` Metropolis steps (seed 0, from
    the run's initial state) at the point's dt that accepted the fraction ``accepted``
    (``failures``: the fraction without a factorisable step matrix or Newton root, where
    known) with the ``proposal`` ('Newton': the node-coordinate step; 'chain': the free and
    grafted steps; 'hinged chain': the 2-D hinged step): refused where none was accepted
    (the records would repeat the initial state), a warning where the acceptance is below
    :data:`PILOT_WARN` (a rejected step is a step without motion, so the dynamics are slowed
    in proportion). ``known``: what is known of this proposal's acceptance (default
    :data:`_PILOT_KNOWN`; docs/model.md section 10.1, docs/model3d.md section 3).
    ``second``: the acceptance of a second pilot of ``steps`` steps from another equilibrium
    state (seed 1), taken where the first accepted none (the acceptance depends on the
    state): the point is refused only if neither moved, else warned about with both numbers."""
    if accepted >= PILOT_WARN:
        return None
    dt, tau = point.seconds["run.dt"], point.tau_c
    ratio = point.values["filament"]["length"] / point.physics["persistence_length"]
    what = (f"run.dt = {dt:.3g} s ({dt / tau:.2g} tau_c): a pilot of {steps} Metropolis "
            f"steps of the {proposal} proposal ({point.values['boundary']['kind']} ends, L/lp = "
            f"{ratio:.3g}, N = {point.values['filament']['elements']}) from an equilibrium "
            f"state accepted {accepted:.2f} of them"
            + (f" ({failures:.2f} without a factorisable step matrix or Newton root)"
               if failures is not None else "")
            + (f", and {second:.2f} of {steps} more from a second equilibrium state"
               if second is not None else ""))
    known = "; " + (known or _PILOT_KNOWN[proposal])
    if accepted < PILOT_REFUSE and (second is None or second < PILOT_REFUSE):
        return True, (what + ": the run would record its initial state over and over" + known
                      + "; lower run.dt, or for static observables use run.integrator = "
                      "'equilibrium' (exact draws; without observe.end_to_end_msd)")
    return False, (what + ": rejected steps do not move, so the dynamics run slow in "
                   "proportion" + known + "; lower run.dt for time correlations (equilibrium "
                   "observables are exact at any acceptance)")


def metropolis_pilot_advice(point: ScenePoint, model, initial: str):
    """:func:`pilot_advice` for a 2-D Metropolis point (the chain or the Newton proposal):
    :data:`PILOT_STEPS` steps of ``model`` at the collection dt from a realization of
    seed 0 started as the run starts (``initial``), and as many from seed 1 where the
    first accepted none."""
    import numpy as np

    def pilot(seed):
        r = model.new_realization(np.random.SeedSequence(seed), initial=initial, index=0)
        model.advance([r], PILOT_STEPS, point.seconds["run.dt"])
        return r.statistics

    st = pilot(0)
    second = pilot(1).acceptance_rate if st.acceptance_rate < PILOT_REFUSE else None
    return pilot_advice(point, st.steps, st.acceptance_rate,
                        proposal=_PILOT_NAMES[model.proposal_used], second=second)


def refuse_or_warn(advice) -> None:
    if advice is not None:
        refuse, text = advice
        if refuse:
            raise ParameterError(text)
        logging.getLogger("polyfem").warning(text)


def build_static(point: ScenePoint) -> StaticTask:
    """The static solve of a point (``run.mode = "static"``) as a task."""
    v = point.values
    return StaticTask(build_filament(point), v["loads"]["tip_force"], v["loads"]["tip_moment"],
                      v["run"]["load_steps"])


def build_task(point: ScenePoint):
    """:func:`build_simulation` or :func:`build_static`, by ``run.mode`` (their 3-D
    versions in :mod:`polyfem.scene.builders3d` with ``filament.dimension = 3``)."""
    if point.dimension == 3:
        from .builders3d import build_simulation3d, build_static3d

        return build_static3d(point) if point.physics["mode"] == "static" else \
            build_simulation3d(point)
    return build_static(point) if point.physics["mode"] == "static" else build_simulation(point)
