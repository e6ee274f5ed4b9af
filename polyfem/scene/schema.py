"""The scene schema: every allowed key with its type, unit, default, range and doc.

``docs/scenes.md`` is generated from :data:`KEYS`
(:func:`polyfem.scene.reference.keys_markdown`). Units: um, s, pN; kBT in
pN um; moduli pN/um^2; viscosity and drag per length pN s/um^2.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

from .. import units
from ..errors import interval_text

#: Marker included in the canonical serialisation (changes invalidate old hashes).
SCENE_FORMAT = "polyfem-scene/1"

#: Required plugin parameters that a scene fills in when omitted: the seed
#: paper's Young's modulus (pN/um^2) for plugins naming it E or E1.
MATERIAL_PARAMETER_DEFAULTS = {"E": units.MICROTUBULE_YOUNG_MODULUS,
                               "E1": units.MICROTUBULE_YOUNG_MODULUS}

#: Scene keys of [material] that replace the plugin's Young's modulus (E or E1).
MODULUS_ALTERNATIVES = ("persistence_length", "bending_rigidity")


_MISSING = object()


@dataclass(frozen=True)
class Key:
    """One allowed scene key.

    Attributes
    ----------
    path : str
        Dotted path, e.g. ``"filament.length"``.
    kind : str
        ``"number"``, ``"integer"``, ``"string"``, ``"boolean"``, ``"choice"``,
        ``"time"``, ``"pair"`` (two numbers), ``"number-or-choice"``,
        ``"integer-or-choice"``.
    default
        The value used when the key is absent (None: "not set", documented in
        ``default_doc``).
    doc : str
        What the key means.
    unit : str
        Unit of a number or time.
    low, high, low_open, high_open
        Range of numbers (and times, in s once resolved).
    choices : tuple
        Allowed strings.
    sweep : bool
        A list of values is a sweep (cartesian product over all swept keys).
    hashed : bool
        Part of the canonical scene hash (False only for keys that change how
        or how many realizations are run, never what one computes).
    default_doc : str
        The default as documented, where it depends on other keys.
    dimensions : tuple
        The values of ``filament.dimension`` the key applies to: (2, 3), (2,) for the
        plane model only or (3,) for the 3-D rod only; a key given for the other
        dimension is refused.
    """

    path: str
    kind: str
    default: Any
    doc: str
    unit: str = ""
    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    sweep: bool = True
    hashed: bool = True
    default_doc: str = ""
    dimensions: tuple = (2, 3)

    @property
    def table(self) -> str:
        return self.path.rsplit(".", 1)[0] if "." in self.path else ""

    @property
    def name(self) -> str:
        return self.path.rsplit(".", 1)[-1]

    def range_text(self) -> str:
        """The allowed values, for the documentation."""
        if self.kind == "choice":
            return _choices(self)
        parts = [_range_phrase(self, unit=False)] if (self.low is not None or self.high is not None) else []
        parts += [repr(c) for c in self.choices]
        return " or ".join(parts)


_K = Key
_POS = dict(low=0.0, low_open=True)
_NONNEG = dict(low=0.0)

#: Every allowed key, table by table (material plugin parameters come from
#: the plugin and are validated by it; see docs/scenes.md).
KEYS: Tuple[Key, ...] = (
    _K("title", "string", "polyfem scene", "Free text shown in summaries and reports.",
       sweep=False, hashed=False),
    # [filament]
    _K("filament.dimension", "integer", 2,
       "2 (the plane Timoshenko/Reissner beam, docs/model.md) or 3 (the geometrically exact "
       "Simo-Reissner rod with torsion and two bending planes, polyfem.rod3d, docs/model3d.md). "
       "A sweep [2, 3] runs the scene once per dimension (each validated as its own scene; the "
       "other swept keys must take the same values in both).",
       low=2, high=3, sweep=True),
    _K("filament.length", "number", 10.0, "Contour length L.", "um", **_POS),
    _K("filament.elements", "integer", 20, "Number of two-node elements N (the seed paper: 20).",
       low=2, high=100000),
    _K("filament.strain_measure", "choice", "reissner",
       "Element strains: 'reissner' (geometrically exact, default) or 'chord' (Crisfield's "
       "chord frame; a documented negative control, docs/model.md section 1).",
       choices=("reissner", "chord"), dimensions=(2,)),
    # [section]
    _K("section.shape", "choice", "hollow-circle",
       "Cross-section shape; 'rectangle' (width along y, height along z) has two different "
       "bending planes in 3-D (the 2-D model sees its in-plane I = height width^3/12).",
       choices=("hollow-circle", "circle", "rectangle")),
    _K("section.outer_radius", "number", units.MICROTUBULE_OUTER_RADIUS,
       "Outer radius r_o (the radius of a 'circle'; not allowed for 'rectangle').", "um",
       **_POS),
    _K("section.inner_radius", "number", None,
       "Inner radius r_i of a 'hollow-circle' (not allowed for 'circle').", "um",
       low=0.0, default_doc=f"{units.MICROTUBULE_INNER_RADIUS} for 'hollow-circle'"),
    _K("section.width", "number", None, "Width of a 'rectangle' along E2 (y), required with "
       "that shape.", "um", **_POS, default_doc="none (required for 'rectangle')"),
    _K("section.height", "number", None, "Height of a 'rectangle' along E3 (z), required with "
       "that shape.", "um", **_POS, default_doc="none (required for 'rectangle')"),
    _K("section.shear_coefficient", "number", None,
       "Shear correction factor k_s; default Cowper's value for the shape and Poisson ratio "
       "(0.58238 for the microtubule tube at nu = 0.3, THEORY.md section 4).", "",
       low=0.0, high=1.0, low_open=True, default_doc="Cowper"),
    _K("section.abaqus_shear_compensation", "boolean", False,
       "Multiply k_sGA of every element by Abaqus's slenderness factor "
       "f_p = 1/(1 + 0.25 l0^2 A/(12 I)) (polyfem.beam.abaqus_shear_factor). An emulation "
       "of that solver's default, to test the hypothesis of THEORY.md section 3.1 for the "
       "seed paper's chi = 6 result; not physics. For the whole emulation also set "
       "section.shear_coefficient = 0.53, Abaqus's shear factor of a PIPE section.",
       dimensions=(2,)),
    # [material]
    _K("material.model", "string", "isotropic",
       "Material plugin name (`polyfem materials` lists them with their parameters); the "
       "plugin's parameters follow in the same table.", sweep=True),
    _K("material.persistence_length", "number", None,
       "Instead of the plugin's Young's modulus (E or E1): the persistence length "
       "lp = EI/kT at fluid.kT; E = lp kT / I of the section. Give exactly one of E (E1), "
       "persistence_length and bending_rigidity.", "um", **_POS,
       default_doc="none (E given, or its default)"),
    _K("material.bending_rigidity", "number", None,
       "Instead of the plugin's Young's modulus (E or E1): the bending rigidity EI; "
       "E = EI / I of the section.", "pN um^2", **_POS,
       default_doc="none (E given, or its default)"),
    # [fluid]
    _K("fluid.viscosity", "number", units.WATER_VISCOSITY, "Solvent viscosity eta.",
       "pN s/um^2", **_POS),
    _K("fluid.kT", "number", units.KBT_PAPER, "Thermal energy kBT.", "pN um", **_POS),
    _K("fluid.drag", "number-or-choice", "slender-body",
       "Translational drag per unit length zeta: 'slender-body' = 4 pi eta/ln(L/d) "
       "(seed paper, THEORY.md section 5) or a number.", "pN s/um^2",
       choices=("slender-body",), **_POS),
    _K("fluid.drag_matrix", "choice", "lumped",
       "Quadrature of the drag (mass) form: 'lumped' (diagonal) or 'consistent'.",
       choices=("lumped", "consistent"), dimensions=(2,)),
    _K("fluid.rotational_drag", "number-or-choice", "auto",
       "Rotational drag per unit length: 'auto' (with run.integrator 'theta': thermalized "
       "rotations when the rms thermal shear angle per element exceeds 0.03 rad, else "
       "'rayleigh'; with 'metropolis' or 'equilibrium': 'rayleigh'), 'rayleigh' (zeta I/A, the "
       "seed paper's), 'none', 'thermalized' (relaxation time 10 x the largest step; "
       "docs/model.md section 6) or a number. In 3-D: 'auto' (the spin drag 4 pi eta r^2 of "
       "the section about every axis, docs/model3d.md section 3), 'element' (zeta l0^2/12, the "
       "end-over-end drag of an element: resolves the rotations of a free filament, higher "
       "acceptance) or a number > 0.", "pN s",
       choices=("auto", "rayleigh", "none", "thermalized", "element"), **_NONNEG),
    _K("fluid.friction", "choice", "isotropic",
       "'isotropic' (zeta along and across the filament, the seed paper) or 'anisotropic' "
       "(Cyron & Wall 2010: zeta across, parallel_drag_ratio x zeta along the local tangent; "
       "needs drag_matrix = 'lumped'; leaves the equilibrium unchanged). In 3-D the tangent "
       "is each node's section director R(q_i) E1 (docs/model3d.md section 3.1).",
       choices=("isotropic", "anisotropic"), dimensions=(2, 3)),
    _K("fluid.parallel_drag_ratio", "number", 0.5,
       "Anisotropic friction: zeta_parallel / zeta_perpendicular (slender body: 1/2).", "",
       low=0.0, low_open=True, dimensions=(2, 3)),
    # [boundary]
    _K("boundary.kind", "choice", "grafted",
       "Boundary conditions: 'free', 'hinged' (both ends held in y, THEORY.md section 1) or "
       "'grafted' (node 0 clamped). In 3-D 'hinged' is a ball joint at node 0 (x, y, z held) "
       "and node N held in y and z, every rotation free (polyfem.rod3d 'hinged-twist-free'; "
       "exact oracle: the free chain weighted by 1/R^2, docs/model3d.md section 4.1).",
       choices=("free", "hinged", "grafted")),
    # [loads]
    _K("loads.tip_force", "vector", (0.0, 0.0),
       "Dead tip force [Fx, Fy] (2-D) or [Fx, Fy, Fz] (3-D).", "pN",
       default_doc="[0, 0] (2-D), [0, 0, 0] (3-D)"),
    _K("loads.tip_moment", "number-or-vector", 0.0,
       "Dead tip moment: M (2-D, positive bends toward +y) or the vector [Mx, My, Mz] (3-D; "
       "Mx is the torque about the filament axis x, Mz bends toward +y, My toward -z). Static "
       "mode only in 3-D (a dead moment has no potential energy).", "pN um",
       default_doc="0 (2-D), [0, 0, 0] (3-D)"),
    # [run]
    _K("run.mode", "choice", "brownian",
       "'brownian' (Brownian dynamics, measures [observe]) or 'static' (one static "
       "equilibrium under [loads]; needs grafted ends).", choices=("static", "brownian"),
       sweep=False),
    _K("run.integrator", "choice", None,
       "'auto' (2-D: 'theta', except that a scene of static observables only (no MSD), "
       "without loads, of a flexible filament (L/lp >= 0.5) or one whose theta step `check` "
       "flags as not sampling the model's equilibrium (a thermal kick above 0.5 element "
       "lengths on elements that turn by more than 0.03 rad thermally, ...) gets "
       "'equilibrium' where that is exact, and a scene with an MSD of a stiff shear-soft "
       "filament (free, grafted or hinged, rms thermal shear angle above 0.03 rad, rotational drag "
       "'auto') gets 'metropolis' with the physical drag instead of the theta step's "
       "dt-dependent thermalized rotations; the summary's step line says which ran and why), "
       "'theta' (2-D only: the one-step theta method, run.theta) or 'metropolis' (the "
       "Metropolis-adjusted backward-Euler step: the exact equilibrium of the discretised "
       "model at any dt; rejections slow the dynamics, docs/model.md section 10) or "
       "'equilibrium' (independent exact draws of the discretised model's equilibrium, no "
       "dynamics: free or grafted ends; hinged ends by an independence-Metropolis chain; linear "
       "law, static observables only). In 3-D 'auto' is 'metropolis', except that a "
       "scene of static observables only (no MSD), without a tip force and with run.proposal "
       "at its default, of a flexible filament (L/lp >= 0.5, where the Metropolis step "
       "accepts few proposals) gets 'equilibrium'; "
       "'metropolis' is polyfem.rod3d's Metropolis-adjusted step (run.proposal) and "
       "'equilibrium' draws the exact 3-D chain (polyfem.rod3d.equilibrium; hinged ends by "
       "an independence-Metropolis chain on the 1/R^2 weight).",
       choices=("auto", "theta", "metropolis", "equilibrium"),
       default_doc="'auto'"),
    _K("run.proposal", "choice", "auto",
       "3-D 'metropolis' only: 'chain' (the linear backward-Euler increment along the chain "
       "coordinates, no Newton solve; free and grafted ends), 'hinged-manifold' (the same "
       "increment on the hinged states in chain coordinates, projected back onto them; "
       "hinged ends), 'hinged-chain' (the same increment along the hinged chart; hinged "
       "ends; lower acceptance), 'newton' (the implicit equation in node coordinates; any "
       "ends; low acceptance for stiff filaments) or 'auto' ('chain' for free and grafted "
       "ends, 'hinged-manifold' for hinged; docs/model3d.md sections 3.3-3.4).",
       choices=("auto", "chain", "hinged-chain", "hinged-manifold", "newton"),
       dimensions=(3,)),
    _K("run.theta", "number", 1.0,
       "theta in [0.5, 1]; 1 is backward Euler (default; 0.5 leaves the stiff axial modes "
       "undamped, THEORY.md section 6).", low=0.5, high=1.0, dimensions=(2,)),
    _K("run.schedule", "choice", "constant",
       "'constant' (one dt while collecting) or 'paper' (the seed paper's variable steps: "
       "finest dt growing tenfold per decade up to largest_dt).",
       choices=("constant", "paper"), sweep=False),
    _K("run.dt", "time", None, "Time step while collecting (the finest step with the 'paper' "
       "schedule).", "s", **_POS, default_doc="'tau/1000' (constant), '1e-5 tau' (paper)"),
    _K("run.duration", "time", "30 tau",
       "Collection time per realization (after equilibration), rounded to whole steps.", "s",
       **_POS),
    _K("run.equilibration", "time", None, "Equilibration time before collecting.", "s",
       **_NONNEG, default_doc="'5 tau' (constant), '1 tau' (paper)"),
    _K("run.equilibration_dt", "time", None, "Time step during equilibration.", "s", **_POS,
       default_doc="run.dt (constant), 'tau/100' (paper)"),
    _K("run.largest_dt", "time", None, "'paper' schedule only: the step stops growing here.",
       "s", **_POS, default_doc="'tau/100' (paper)"),
    _K("run.steps_per_decade", "integer", None, "'paper' schedule only: steps per decade of "
       "collection time.", low=1, high=10 ** 7, default_doc="90 (paper)"),
    _K("run.equilibrium_correction", "choice", "all",
       "Strain channels whose discrete-FDT correction is on (docs/model.md section 5): 'all' "
       "(default: every linear mode of the axial, shear and bending strains has its exact "
       "equilibrium at any dt, so the axial stretch and the shear are sampled whatever modes "
       "the step resolves), 'bending+shear', 'bending' (the default before 2026-12-22: axial "
       "stretch cooled by 1/(1 + lambda dt/2), shear likewise), or 'none' (plain "
       "fluctuation-dissipation noise; with rotational_drag = 'rayleigh' this is the seed "
       "paper's 'rotations damped, not thermalized').",
       choices=("bending", "none", "bending+shear", "all"),
       dimensions=(2,)),
    _K("run.fixman_correction", "boolean-or-choice", "auto",
       "'theta' only: add the Fixman force -(kBT/2) grad ln det Z of the axial and shear "
       "strains that the implicit step freezes, so that it samples the flexible Boltzmann "
       "distribution of the discretised model, not the rigid-constraint one (docs/THEORY.md "
       "section 10, docs/model.md section 10.4). true needs fluid.drag_matrix = 'lumped', "
       "isotropic friction, a physical rotational drag ('auto' then means 'rayleigh') and "
       "thermal shear angles <= 0.03 rad per element. 'auto': on where those hold, the ends "
       "are free or hinged (grafted ends: not yet validated) and L/lp >= 0.02 (below, the "
       "bias it removes is estimated under 0.1 % and it would double the cost of a step), "
       "off elsewhere; the summary's step line says which ran.",
       choices=("auto",), dimensions=(2,)),
    _K("run.initial", "choice", "equilibrium",
       "Initial state: 'equilibrium' (a draw from the discrete model's equilibrium; exact for "
       "free and grafted ends, linearised for hinged; in 3-D the exact chain) or 'straight' "
       "(the seed paper).",
       choices=("equilibrium", "straight")),
    _K("run.tau_convention", "choice", "exact",
       "tau_c used for 'tau' in time expressions: 'exact' (lowest exact mode, with the "
       "Timoshenko correction) or 'paper' (the seed paper's q_1*, swapped for hinged and free "
       "ends, THEORY.md section 1).", choices=("exact", "paper")),
    _K("run.load_steps", "integer", 10, "Static mode: initial number of load increments.",
       low=1, high=100000),
    # [ensemble]
    _K("ensemble.realizations", "integer", 10,
       "Number of realizations (the cap when target_relative_error is given).",
       low=1, high=1000000, sweep=False, hashed=False),
    _K("ensemble.seed", "integer", 0, "Root seed of every random stream.",
       low=0, high=2 ** 63 - 1, sweep=False),
    _K("ensemble.workers", "integer-or-choice", "auto",
       "Worker processes: 'auto' = all cores available to the process or a number.",
       low=1, high=4096, choices=("auto",), sweep=False, hashed=False),
    _K("ensemble.executor", "choice", "processes",
       "'serial', 'processes' or 'dask' (a local dask cluster, or the cluster at "
       "ensemble.scheduler).", choices=("serial", "processes", "dask"), sweep=False,
       hashed=False),
    _K("ensemble.scheduler", "string", None, "Dask scheduler address, e.g. "
       "'tcp://host:8786' (executor 'dask').", sweep=False, hashed=False,
       default_doc="none (local cluster)"),
    _K("ensemble.target_relative_error", "number", None,
       "Stop when the relative standard error of the stop_on quantity reaches this "
       "(realizations is then the cap).", low=0.0, high=1.0, low_open=True, high_open=True,
       sweep=False, hashed=False, default_doc="none (run all realizations)"),
    _K("ensemble.max_estimated_time", "number", 3600.0,
       "`polyfem run` refuses a scene whose estimated wall time (printed by `polyfem check`; "
       "polyfem.cost) is above this, unless given --yes.", "s", **_POS, sweep=False,
       hashed=False),
    _K("ensemble.min_realizations", "integer", 10,
       "With target_relative_error: realizations before the rule is first evaluated "
       "(capped at realizations).", low=2, high=1000000, sweep=False, hashed=False),
    _K("ensemble.stop_on", "choice", "auto",
       "Quantity of target_relative_error: 'tip' (<y^2> of the tip, equivalently lp to first "
       "order), 'end_to_end' (Var R) or 'end_to_end_msd' (the MSD plateau, lags >= 2 tau_c); "
       "'auto' takes the first observed of these.",
       choices=("auto", "tip", "end_to_end", "end_to_end_msd"), sweep=False, hashed=False),
    # [observe.*] (a table's presence switches the observable on)
    _K("observe.tip.every", "time", 0.0, "Tip (x, y) sampling interval (0: every step); in 3-D "
       "the tip (x, y, z) and its twist angle about the first node's tangent.", "s",
       **_NONNEG, sweep=False),
    _K("observe.end_to_end.every", "time", 0.0,
       "End-to-end distance R sampling interval (0: every step); in 3-D also the vector "
       "(Rx, Ry, Rz).", "s", **_NONNEG, sweep=False),
    _K("observe.end_to_end_msd.every", "time", 0.0,
       "Sampling interval of R for the MSD (0: every step).", "s", **_NONNEG, sweep=False),
    _K("observe.end_to_end_msd.estimator", "choice", "auto",
       "'multi-tau' (time-origin averaged, needs the constant schedule), 'single-origin' (the "
       "seed paper's <[R(t) - R(0)]^2>) or 'auto' (multi-tau for constant, single-origin for "
       "paper).", choices=("auto", "multi-tau", "single-origin"), sweep=False),
    _K("observe.end_to_end_msd.max_lag", "time", 0.0, "Largest lag kept (0: all).", "s",
       **_NONNEG, sweep=False),
    _K("observe.end_to_end_msd.points_per_level", "integer", 16,
       "Multi-tau: lags per level.", low=2, high=4096, sweep=False),
    _K("observe.end_to_end_msd.coarsening", "integer", 2, "Multi-tau: coarsening factor.",
       low=2, high=64, sweep=False),
    _K("observe.shape.every", "time", "tau/10", "Full configurations sampling interval "
       "(0: every step).", "s", **_NONNEG, sweep=False),
)

_BY_PATH: Dict[str, Key] = {k.path: k for k in KEYS}
TABLES = ("filament", "section", "material", "fluid", "boundary", "loads", "run", "ensemble",
          "observe")
OBSERVABLE_NAMES = ("tip", "end_to_end", "end_to_end_msd", "shape")
_TIME_KEYS = tuple(k.path for k in KEYS if k.kind == "time")
_PAPER_ONLY = ("run.largest_dt", "run.steps_per_decade")
#: 3-D defaults that differ from the 2-D ones (filled in by the validation)
_DEFAULTS_3D = {"run.integrator": "auto", "loads.tip_force": [0.0, 0.0, 0.0],
                "loads.tip_moment": [0.0, 0.0, 0.0]}
_SCHEDULE_DEFAULTS = {
    "constant": {"run.dt": "tau/1000", "run.equilibration": "5 tau"},
    "paper": {"run.dt": "1e-5 tau", "run.equilibration": "1 tau",
              "run.equilibration_dt": "tau/100", "run.largest_dt": "tau/100",
              "run.steps_per_decade": 90},
}


def _keys_in(table: str) -> List[Key]:
    return [k for k in KEYS if k.table == table]


def _range_phrase(key: Key, unit: bool = True) -> str:
    """'(0, inf) um' or '[2, 100000]'."""
    fmt = (lambda v: str(int(v))) if key.kind.startswith("integer") else (lambda v: f"{v:g}")
    suffix = f" {key.unit}" if unit and key.unit and not key.kind.startswith("integer") else ""
    return interval_text(key.low, key.high, low_open=key.low_open, high_open=key.high_open,
                         fmt=fmt) + suffix


def _choices(key: Key) -> str:
    return ", ".join(repr(c) for c in key.choices)
