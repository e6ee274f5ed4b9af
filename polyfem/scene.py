"""Scenes: one physical setup plus what to measure, as a validated TOML description.

Describe, build, run. A scene file (TOML) describes a filament, its section,
material, fluid and boundary conditions, optional deterministic loads, how to
run it (static solve or Brownian dynamics) and what to observe. This module

* holds the schema: one table of allowed keys (:data:`KEYS`), each with its
  type, unit, default, range or choices and a doc string; ``docs/scenes.md``
  is generated from it (:func:`keys_markdown`, kept in sync by a test);
* parses and validates a scene (:func:`load_scene`): unknown keys, wrong
  types and out-of-range values are rejected before any work, each message
  naming the key's path, the reason and the valid choices, e.g.
  ``observe.tip.every: expected a time ('tau/1000', '2e-4' s or a number); got 'fast'``;
* resolves time expressions against the longest relaxation time tau_c of each
  point (``"tau/1000"``, ``"30 tau"``, ``"3e-4"`` and plain numbers, which are
  seconds);
* expands sweeps: any scalar parameter given as a list runs the cartesian
  product of all lists, each point a fully resolved scene (:class:`ScenePoint`);
* serialises the scene canonically (JSON) and hashes it (SHA-256) so a results
  file refuses to mix different scenes;
* builds what a point needs: :func:`build_filament`, :func:`build_simulation`
  (Brownian mode) and :func:`build_static` (static mode), or :func:`build_task`
  for either. Only the observables the scene asks for are built.

Units: um, s, pN; kBT in pN um; moduli pN/um^2; viscosity and drag per length
pN s/um^2. Defaults are the seed paper's (:mod:`polyfem.units`, THEORY.md
section 5).

tau_c (THEORY.md section 1) is ``theory.longest_relaxation_time(boundary, L,
EI, zeta, shear_stiffness=k_sGA, convention=run.tau_convention)``:
``"exact"`` (default) uses the exact lowest wavenumber (with the quasi-static
Timoshenko correction, which matters only for shear-soft filaments);
``"paper"`` uses the seed paper's q_1*, which THEORY.md section 1 shows is
swapped for hinged and free ends (tau_c 5.06x too short for hinged, 5.14x too
long for free ends; grafted agrees). Both values are kept in every point.
"""
from __future__ import annotations

import copy
import itertools
import json
import math
import os
import re
from dataclasses import dataclass
from numbers import Integral, Real
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from . import units
from .errors import ParameterError

__all__ = [
    "Key", "KEYS", "Time", "parse_time", "Scene", "ScenePoint", "load_scene", "parse_scene",
    "load_stored_scene",
    "default_scene_path", "build_filament", "build_drag", "build_schedule",
    "build_observables", "build_simulation", "build_static", "build_task", "StaticTask",
    "keys_markdown", "SCENE_FORMAT",
]

#: Marker included in the canonical serialisation (changes invalidate old hashes).
SCENE_FORMAT = "polyfem-scene/1"

#: Required plugin parameters that a scene fills in when omitted: the seed
#: paper's Young's modulus (pN/um^2) for plugins naming it E or E1.
MATERIAL_PARAMETER_DEFAULTS = {"E": units.MICROTUBULE_YOUNG_MODULUS,
                               "E1": units.MICROTUBULE_YOUNG_MODULUS}


# ---------------------------------------------------------------------------
# time expressions
# ---------------------------------------------------------------------------
_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_TAU = re.compile(rf"^\s*(?:(?P<a>{_NUM})\s*\*?\s*)?tau(?:_c)?\s*(?:/\s*(?P<b>{_NUM}))?\s*$")
_SECONDS = re.compile(rf"^\s*(?P<a>{_NUM})\s*(?:s)?\s*$")
TIME_HINT = "a time ('tau/1000', '30 tau', '2e-4' s or a number of seconds)"


@dataclass(frozen=True)
class Time:
    """A time given in seconds (``unit="s"``) or in multiples of tau_c (``unit="tau"``)."""

    value: float
    unit: str = "s"

    def seconds(self, tau_c: float) -> float:
        """The time in s, with tau_c in s."""
        return self.value * tau_c if self.unit == "tau" else self.value

    def canonical(self):
        """Seconds as a float, or ``"<m> tau"`` (the form stored in the canonical scene)."""
        return float(self.value) if self.unit == "s" else f"{float(self.value)!r} tau"

    def __str__(self):
        return f"{self.value:g} s" if self.unit == "s" else f"{self.value:g} tau"


def parse_time(value, path: str = "time") -> Time:
    """Parse a time expression.

    Numbers are seconds; strings are ``"3e-4"`` or ``"3e-4 s"`` (seconds),
    ``"tau"``, ``"30 tau"``, ``"30*tau"``, ``"tau/1000"`` or ``"2 tau/1000"``
    (multiples of tau_c; ``tau_c`` is accepted for ``tau``).

    >>> parse_time("tau/1000")
    Time(value=0.001, unit='tau')
    >>> parse_time("30 tau").seconds(0.1)
    3.0
    >>> parse_time(2e-4)
    Time(value=0.0002, unit='s')
    >>> parse_time("fast", "observe.tip.every")
    Traceback (most recent call last):
    ...
    polyfem.errors.ParameterError: observe.tip.every: expected a time ('tau/1000', '30 tau', '2e-4' s or a number of seconds); got 'fast'
    """
    if isinstance(value, Time):
        return value
    if isinstance(value, Real) and not isinstance(value, bool):
        v = float(value)
        if math.isfinite(v):
            return Time(v, "s")
    elif isinstance(value, str):
        m = _TAU.match(value)
        if m:
            a = float(m.group("a")) if m.group("a") else 1.0
            b = float(m.group("b")) if m.group("b") else 1.0
            if b != 0 and math.isfinite(a / b):
                return Time(a / b, "tau")
        m = _SECONDS.match(value)
        if m and math.isfinite(float(m.group("a"))):
            return Time(float(m.group("a")), "s")
    raise ParameterError(f"{path}: expected {TIME_HINT}; got {value!r}")


# ---------------------------------------------------------------------------
# the schema
# ---------------------------------------------------------------------------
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
    _K("filament.length", "number", 10.0, "Contour length L.", "um", **_POS),
    _K("filament.elements", "integer", 20, "Number of two-node elements N (the seed paper: 20).",
       low=2, high=100000),
    _K("filament.strain_measure", "choice", "reissner",
       "Element strains: 'reissner' (geometrically exact, default) or 'chord' (Crisfield's "
       "chord frame; a documented negative control, docs/model.md section 1).",
       choices=("reissner", "chord")),
    # [section]
    _K("section.shape", "choice", "hollow-circle", "Cross-section shape.",
       choices=("hollow-circle", "circle")),
    _K("section.outer_radius", "number", units.MICROTUBULE_OUTER_RADIUS,
       "Outer radius r_o (the radius of a 'circle').", "um", **_POS),
    _K("section.inner_radius", "number", None,
       "Inner radius r_i of a 'hollow-circle' (not allowed for 'circle').", "um",
       low=0.0, default_doc=f"{units.MICROTUBULE_INNER_RADIUS} for 'hollow-circle'"),
    _K("section.shear_coefficient", "number", None,
       "Shear correction factor k_s; default Cowper's value for the shape and Poisson ratio "
       "(0.58238 for the microtubule tube at nu = 0.3, THEORY.md section 4).", "",
       low=0.0, high=1.0, low_open=True, default_doc="Cowper"),
    _K("section.abaqus_shear_compensation", "boolean", False,
       "Multiply k_sGA of every element by Abaqus's slenderness factor "
       "f_p = 1/(1 + 0.25 l0^2 A/(12 I)) (polyfem.beam.abaqus_shear_factor). An emulation "
       "of that solver's default, to test the hypothesis of THEORY.md section 3.1 for the "
       "seed paper's chi = 6 result; not physics. For the whole emulation also set "
       "section.shear_coefficient = 0.53, Abaqus's shear factor of a PIPE section."),
    # [material]
    _K("material.model", "string", "isotropic",
       "Material plugin name (`polyfem materials` lists them with their parameters); the "
       "plugin's parameters follow in the same table.", sweep=True),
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
       choices=("lumped", "consistent")),
    _K("fluid.rotational_drag", "number-or-choice", "auto",
       "Rotational drag per unit length: 'auto' (thermalized rotations when the rms thermal "
       "shear angle per element exceeds 0.03 rad, else 'rayleigh'), 'rayleigh' (zeta I/A, the "
       "seed paper's), 'none', 'thermalized' (relaxation time 10 x the largest step; "
       "docs/model.md section 6) or a number.", "pN s",
       choices=("auto", "rayleigh", "none", "thermalized"), **_NONNEG),
    _K("fluid.friction", "choice", "isotropic",
       "'isotropic' (zeta along and across the filament, the seed paper) or 'anisotropic' "
       "(Cyron & Wall 2010: zeta across, parallel_drag_ratio x zeta along the local tangent; "
       "needs drag_matrix = 'lumped'; leaves the equilibrium unchanged).",
       choices=("isotropic", "anisotropic")),
    _K("fluid.parallel_drag_ratio", "number", 0.5,
       "Anisotropic friction: zeta_parallel / zeta_perpendicular (slender body: 1/2).", "",
       low=0.0, low_open=True),
    # [boundary]
    _K("boundary.kind", "choice", "grafted",
       "Boundary conditions: 'free', 'hinged' (both ends held in y, THEORY.md section 1) or "
       "'grafted' (node 0 clamped).", choices=("free", "hinged", "grafted")),
    # [loads]
    _K("loads.tip_force", "pair", (0.0, 0.0), "Dead tip force [Fx, Fy].", "pN"),
    _K("loads.tip_moment", "number", 0.0, "Dead tip moment M (positive bends toward +y).",
       "pN um"),
    # [run]
    _K("run.mode", "choice", "brownian",
       "'brownian' (Brownian dynamics, measures [observe]) or 'static' (one static "
       "equilibrium under [loads]; needs grafted ends).", choices=("static", "brownian"),
       sweep=False),
    _K("run.integrator", "choice", "theta", "Time integrator (the one-step theta method).",
       choices=("theta",)),
    _K("run.theta", "number", 1.0,
       "theta in [0.5, 1]; 1 is backward Euler (default; 0.5 leaves the stiff axial modes "
       "undamped, THEORY.md section 6).", low=0.5, high=1.0),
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
    _K("run.equilibrium_correction", "choice", "bending",
       "Strain channels whose discrete-FDT correction is on (docs/model.md section 5): "
       "'bending' (default: exact equilibrium of every bending mode at any dt), 'none' (plain "
       "fluctuation-dissipation noise; with rotational_drag = 'rayleigh' this is the seed "
       "paper's 'rotations damped, not thermalized'), 'bending+shear', or 'all' (exact for the "
       "linear regime only).", choices=("bending", "none", "bending+shear", "all")),
    _K("run.initial", "choice", "equilibrium",
       "Initial state: 'equilibrium' (a draw from the discrete model's equilibrium; exact for "
       "free and grafted ends, linearised for hinged) or 'straight' (the seed paper).",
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
    _K("ensemble.min_realizations", "integer", 10,
       "With target_relative_error: realizations before the rule is first evaluated "
       "(capped at realizations).", low=2, high=1000000, sweep=False, hashed=False),
    _K("ensemble.stop_on", "choice", "auto",
       "Quantity of target_relative_error: 'tip' (<y^2> of the tip, equivalently lp to first "
       "order), 'end_to_end' (Var R) or 'end_to_end_msd' (the MSD plateau, lags >= 2 tau_c); "
       "'auto' takes the first observed of these.",
       choices=("auto", "tip", "end_to_end", "end_to_end_msd"), sweep=False, hashed=False),
    # [observe.*] (a table's presence switches the observable on)
    _K("observe.tip.every", "time", 0.0, "Tip (x, y) sampling interval (0: every step).", "s",
       **_NONNEG, sweep=False),
    _K("observe.end_to_end.every", "time", 0.0,
       "End-to-end distance R sampling interval (0: every step).", "s", **_NONNEG, sweep=False),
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
_SCHEDULE_DEFAULTS = {
    "constant": {"run.dt": "tau/1000", "run.equilibration": "5 tau"},
    "paper": {"run.dt": "1e-5 tau", "run.equilibration": "1 tau",
              "run.equilibration_dt": "tau/100", "run.largest_dt": "tau/100",
              "run.steps_per_decade": 90},
}


def _keys_in(table: str) -> List[Key]:
    return [k for k in KEYS if k.table == table]


# ---------------------------------------------------------------------------
# validation of single values
# ---------------------------------------------------------------------------
def _got(value) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return repr(value)


def _number_ok(key: Key, v: float) -> bool:
    if not math.isfinite(v):
        return False
    if key.low is not None and (v <= key.low if key.low_open else v < key.low):
        return False
    if key.high is not None and (v >= key.high if key.high_open else v > key.high):
        return False
    return True


def _range_phrase(key: Key, unit: bool = True) -> str:
    """'(0, inf) um' or '[2, 100000]'."""
    lo = "(" if (key.low is None or key.low_open) else "["
    hi = ")" if (key.high is None or key.high_open) else "]"
    fmt = (lambda v: str(int(v))) if key.kind.startswith("integer") else (lambda v: f"{v:g}")
    lo_v = "-inf" if key.low is None else fmt(key.low)
    hi_v = "inf" if key.high is None else fmt(key.high)
    suffix = f" {key.unit}" if unit and key.unit and not key.kind.startswith("integer") else ""
    return f"{lo}{lo_v}, {hi_v}{hi}{suffix}"


def _choices(key: Key) -> str:
    return ", ".join(repr(c) for c in key.choices)


def _expected(key: Key) -> str:
    """What a value of ``key`` must be, for messages."""
    alt = f" or one of {_choices(key)}" if key.choices else ""
    return {"string": "a string", "boolean": "true or false", "time": TIME_HINT,
            "pair": f"two numbers [x, y] ({key.unit})", "choice": f"one of {_choices(key)}",
            "integer": f"an integer in {_range_phrase(key)}",
            "integer-or-choice": f"an integer in {_range_phrase(key)}{alt}",
            }.get(key.kind, f"a number in {_range_phrase(key)}{alt}")


def _check_value(key: Key, value, path: Optional[str] = None):
    """Validate one (non-sweep) value of ``key``; return its canonical form."""
    path = path or key.path
    kind = key.kind
    if kind == "time":
        t = parse_time(value, path)
        if t.value < 0 or (key.low_open and t.value == 0):
            bound = "> 0" if key.low_open else ">= 0"
            raise ParameterError(f"{path}: expected a time {bound}; got {value!r}")
        return t.canonical()
    real = isinstance(value, Real) and not isinstance(value, bool)
    if kind == "string":
        ok = isinstance(value, str)
    elif kind == "boolean":
        ok = isinstance(value, bool)
    elif kind == "pair":
        ok = (isinstance(value, (list, tuple)) and len(value) == 2
              and all(isinstance(v, Real) and not isinstance(v, bool)
                      and math.isfinite(float(v)) for v in value))
        if ok:
            return [float(value[0]), float(value[1])]
    elif isinstance(value, str) and key.choices:       # "choice" and "...-or-choice"
        ok = value in key.choices
    elif kind.startswith("integer"):
        ok = real and isinstance(value, Integral) and _number_ok(key, float(value))
        if ok:
            return int(value)
    elif kind.startswith("number"):
        ok = real and _number_ok(key, float(value))
        if ok:
            return float(value)
    else:
        ok = False
    if not ok:
        got = repr(value) if kind == "pair" and isinstance(value, list) else _got(value)
        raise ParameterError(f"{path}: expected {_expected(key)}; got {got}")
    return value


def _is_sweep(key: Key, value) -> bool:
    if not isinstance(value, list):
        return False
    if key.kind == "pair":
        return bool(value) and all(isinstance(v, (list, tuple)) for v in value)
    return True


def _check_entry(key: Key, value, path: str, errors: List[str], sweeps: Dict[str, list]):
    """Validate a value (or a sweep list); returns the canonical value (lists for sweeps)."""
    if _is_sweep(key, value):
        if not key.sweep:
            errors.append(f"{path}: expected {_expected(key)}; got a list (this key cannot be "
                          "swept)")
            return None
        if not value:
            errors.append(f"{path}: a sweep needs at least one value; got []")
            return None
        out = []
        for i, v in enumerate(value):
            try:
                out.append(_check_value(key, v, f"{path}[{i}]"))
            except ParameterError as exc:
                errors.append(str(exc))
                return None
        if len({json.dumps(v) for v in out}) != len(out):
            errors.append(f"{path}: sweep values must be distinct; got {value!r}")
            return None
        sweeps[path] = out
        return out
    try:
        return _check_value(key, value, path)
    except ParameterError as exc:
        errors.append(str(exc))
        return None


# ---------------------------------------------------------------------------
# overrides
# ---------------------------------------------------------------------------
def _apply_overrides(raw: dict, overrides: Optional[Mapping[str, Any]]) -> dict:
    """Set ``{"run.duration": "20 tau", ...}`` on the raw TOML tree (None deletes a key)."""
    if not overrides:
        return raw
    raw = copy.deepcopy(raw)
    for path, value in overrides.items():
        if not isinstance(path, str) or not path or any(not p for p in path.split(".")):
            raise ParameterError(f"override keys must be dotted key paths such as "
                                 f"'run.duration'; got {path!r}")
        parts = path.split(".")
        node = raw
        for p in parts[:-1]:
            nxt = node.get(p)
            if nxt is None:
                if value is None:
                    break
                nxt = node[p] = {}
            if not isinstance(nxt, dict):
                raise ParameterError(f"override {path!r}: {p!r} is not a table in the scene")
            node = nxt
        else:
            if value is None:
                node.pop(parts[-1], None)
            else:
                node[parts[-1]] = copy.deepcopy(value)
    return raw


_OVERRIDE_MARKER = "# --- overrides applied on top of the scene above (polyfem) ---"


def _override_comment(overrides: Mapping[str, Any]) -> str:
    lines = ["", _OVERRIDE_MARKER]
    for path, value in overrides.items():
        lines.append(f"# {path} = {json.dumps(value)}")
    return "\n".join(lines) + "\n"


def load_stored_scene(text: str, source: str = "<results file>") -> "Scene":
    """The scene a results file was run with, from its stored ``scene_text``.

    The stored text is the scene file verbatim plus, after ``polyfem run
    --set``, a closing comment block listing the overrides (one JSON value per
    line); they are applied again here, so the scene (and its hash) is the one
    that ran: ``load_stored_scene(store.scene_text).hash == store.scene_hash``.
    """
    head, marker, tail = text.partition("\n" + _OVERRIDE_MARKER)
    if not marker:
        return parse_scene(text, source)
    overrides = {}
    for line in tail.splitlines():
        line = line.strip()
        if line.startswith("# ") and " = " in line:
            path, value = line[2:].split(" = ", 1)
            overrides[path] = json.loads(value)
    return parse_scene(head, source, overrides)


def parse_override(text: str) -> Tuple[str, Any]:
    """``"run.duration=20 tau"`` or ``'filament.length=[5, 10]'`` -> (path, value).

    The value is read as a TOML value (numbers, strings in quotes, lists,
    booleans); anything that is not valid TOML is taken as a string.

    >>> parse_override("filament.length=[5, 10]")
    ('filament.length', [5, 10])
    >>> parse_override("run.duration=20 tau")
    ('run.duration', '20 tau')
    """
    if "=" not in text:
        raise ParameterError(f"--set expects KEY=VALUE (e.g. run.duration='20 tau'); got {text!r}")
    path, value = text.split("=", 1)
    path = path.strip()
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return path, parsed


# ---------------------------------------------------------------------------
# the parsed scene
# ---------------------------------------------------------------------------
class ScenePoint:
    """One fully resolved parameter combination of a scene.

    Attributes
    ----------
    index : int
        Position in the sweep (0 without a sweep).
    parameters : dict
        The swept values of this point, ``{"filament.length": 5.0, ...}`` (``{}``).
    values : dict
        The nested scene with the sweep values substituted (times as given,
        canonical form).
    seconds : dict
        Every time key resolved to s, ``{"run.dt": 7.8e-5, ...}`` (None where
        not used).
    tau_c : float
        Relaxation time (s) of ``run.tau_convention``; ``tau_exact`` and
        ``tau_paper`` are both kept.
    physics : dict
        Plain physical parameters (what :mod:`polyfem.compare` needs):
        ``boundary``, ``length`` (um), ``elements``, ``bending_stiffness``
        (pN um^2), ``shear_stiffness`` (pN, the one simulated, times
        ``shear_stiffness_factor``), ``shear_stiffness_physical`` (pN),
        ``axial_stiffness`` (pN), ``kT`` (pN um), ``drag_coefficient``
        (pN s/um^2), ``area`` (um^2), ``second_moment`` (um^4), ...
    """

    def __init__(self, scene: "Scene", index: int, parameters: Dict[str, Any]):
        self.scene = scene
        self.index = index
        self.parameters = dict(parameters)
        self.values = _substitute(scene.data, parameters)
        self._resolve()

    # -- access ------------------------------------------------------------------
    def get(self, path: str, default=None):
        """The (canonical) value at a dotted path, e.g. ``point.get("filament.length")``."""
        node = self.values
        for p in path.split("."):
            if not isinstance(node, dict) or p not in node:
                return default
            node = node[p]
        return node

    @property
    def label(self) -> str:
        """``"filament.length=5, material.chi=0"`` (empty without a sweep)."""
        return ", ".join(f"{k}={_fmt_param(v)}" for k, v in self.parameters.items())

    @property
    def observables(self) -> List[str]:
        """Names of the observed quantities, in schema order."""
        obs = self.values.get("observe", {})
        return [n for n in OBSERVABLE_NAMES if n in obs]

    def material(self):
        """The material plugin instance of this point."""
        from .material import get_material

        model = self.values["material"]["model"]
        cls = get_material(model)
        # with a sweep over models the table holds the union of their parameters
        params = {k: v for k, v in self.values["material"].items()
                  if k in cls.parameters and v is not None}
        return cls(**params)

    def section(self):
        """The cross-section of this point."""
        from .section import make_section

        s = self.values["section"]
        kw = {"outer_radius": s["outer_radius"], "shear_coefficient": s["shear_coefficient"]}
        if s["shape"] == "hollow-circle":
            kw["inner_radius"] = s["inner_radius"]
        return make_section(s["shape"], **kw)

    def __repr__(self):
        return f"<ScenePoint {self.index}: {self.label or 'no sweep'}; tau_c = {self.tau_c:.4g} s>"

    # -- resolution ------------------------------------------------------------
    def _where(self) -> str:
        return f" (sweep point {self.index}: {self.label})" if self.parameters else ""

    def _resolve(self):
        from .dynamics.drag import slender_body_drag
        from . import theory

        v = self.values
        where = self._where()
        try:
            section = self.section()
        except ParameterError as exc:
            raise ParameterError(_prefixed("section", str(exc)) + where) from None
        try:
            material = self.material()
        except ParameterError as exc:
            raise ParameterError(_prefixed("material", str(exc)) + where) from None
        ea, kga, ei = material.section_stiffnesses(section)
        length = v["filament"]["length"]
        elements = v["filament"]["elements"]
        l0 = length / elements
        factor = 1.0
        if v["section"]["abaqus_shear_compensation"]:
            factor = float(theory.abaqus_slenderness_factor(l0, section.area,
                                                            section.second_moment))
        fluid = v["fluid"]
        if fluid["drag"] == "slender-body":
            try:
                zeta = slender_body_drag(fluid["viscosity"], length, section.diameter)
            except ParameterError as exc:
                raise ParameterError(f"fluid.drag: {exc}{where}") from None
        else:
            zeta = float(fluid["drag"])
        kind = v["boundary"]["kind"]
        kT = fluid["kT"]
        tau_exact = theory.longest_relaxation_time(kind, length, ei, zeta,
                                                   shear_stiffness=kga * factor)
        tau_paper = theory.longest_relaxation_time(kind, length, ei, zeta, convention="paper")
        self.tau_exact = float(tau_exact)
        self.tau_paper = float(tau_paper)
        self.tau_c = self.tau_exact if v["run"]["tau_convention"] == "exact" else self.tau_paper
        self.physics = {
            "mode": v["run"]["mode"],
            "boundary": kind,
            "length": float(length),
            "elements": int(elements),
            "element_length": float(l0),
            "strain_measure": v["filament"]["strain_measure"],
            "bending_stiffness": float(ei),
            "shear_stiffness": float(kga * factor),
            "shear_stiffness_physical": float(kga),
            "shear_stiffness_factor": factor,
            "shear_correction_factor": float(section.shear_correction_factor(
                material.poisson_ratio)),
            "abaqus_shear_compensation": bool(v["section"]["abaqus_shear_compensation"]),
            "axial_stiffness": float(ea),
            "young_modulus": float(material.young_modulus),
            "shear_modulus": float(material.shear_modulus),
            "area": float(section.area),
            "second_moment": float(section.second_moment),
            "diameter": float(section.diameter),
            "kT": float(kT),
            "persistence_length": float(ei / kT),
            "drag_coefficient": float(zeta),
            "tip_force": list(v["loads"]["tip_force"]),
            "tip_moment": float(v["loads"]["tip_moment"]),
            "tau_c": self.tau_c,
            "tau_exact": self.tau_exact,
            "tau_paper": self.tau_paper,
            "tau_convention": v["run"]["tau_convention"],
            "observables": self.observables,
        }
        self.seconds = {}
        for path in _TIME_KEYS:
            val = self.get(path)
            self.seconds[path] = None if val is None else parse_time(val, path).seconds(self.tau_c)
        self._check_times(where)

    def _check_times(self, where):
        s = self.seconds
        if self.physics["mode"] != "brownian":
            return
        dt, duration = s["run.dt"], s["run.duration"]
        if dt > duration:
            raise ParameterError(f"run.dt: must not exceed run.duration ({duration:.4g} s); got "
                                 f"{dt:.4g} s{where}")
        steps = duration / dt
        if steps > 1e11:
            raise ParameterError(f"run.duration: {steps:.3g} steps of run.dt per realization is "
                                 f"more than 1e11; use a larger dt or a shorter duration{where}")
        for path in ("observe.tip.every", "observe.end_to_end.every",
                     "observe.end_to_end_msd.every", "observe.shape.every",
                     "observe.end_to_end_msd.max_lag"):
            t = s.get(path)
            if t is not None and t > duration:
                raise ParameterError(f"{path}: must not exceed run.duration ({duration:.4g} s); "
                                     f"got {t:.4g} s{where}")

    def steps(self) -> int:
        """Collection steps per realization (run.duration rounded to whole steps of
        run.dt; the paper schedule's growing steps are counted)."""
        if self.values["run"]["schedule"] == "paper":
            return sum(seg.steps for seg in build_schedule(self).segments() if seg.collect)
        return max(1, int(round(self.seconds["run.duration"] / self.seconds["run.dt"])))


def _fmt_param(v) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "[" + ", ".join(_fmt_param(x) for x in v) + "]"
    return str(v)


def _prefixed(table: str, message: str) -> str:
    """Put a key path in front of a plugin's message: 'material.E: must be ...'."""
    m = re.match(rf"^({table}\.[A-Za-z_][\w\-]*) (.*)$", message)
    if m:
        return f"{m.group(1)}: {m.group(2)}"
    if message.startswith(f"{table} "):
        message = message[len(table) + 1:]
    return f"{table}: {message}"


def _substitute(data: dict, parameters: Mapping[str, Any]) -> dict:
    out = copy.deepcopy(data)
    for path, value in parameters.items():
        node = out
        parts = path.split(".")
        for p in parts[:-1]:
            node = node[p]
        node[parts[-1]] = copy.deepcopy(value)
    return out


class Scene:
    """A validated scene: canonical data, sweep and resolved points.

    Obtain with :func:`load_scene` (a path) or :func:`parse_scene` (text).

    Attributes
    ----------
    text : str
        The scene text as stored with the results (verbatim, plus a comment
        block listing any overrides).
    source : str
        Where it came from (a path or ``"<string>"``).
    data : dict
        The nested canonical scene: every key with its value or default,
        numbers as floats, times in canonical form (seconds as floats or
        ``"<m> tau"``), sweep keys as lists.
    sweep : list of (path, values)
        The swept keys in schema order; the points are their cartesian product
        (first key outermost).
    points : list of ScenePoint
    hash : str
        SHA-256 of :meth:`canonical_json` (the keys that change what a
        realization computes).
    """

    def __init__(self, text: str, source: str, data: dict, sweep: List[Tuple[str, list]]):
        self.text = text
        self.source = source
        self.data = data
        self.sweep = sweep
        combos = itertools.product(*[values for _, values in sweep]) if sweep else [()]
        self.points = [ScenePoint(self, k, dict(zip([p for p, _ in sweep], combo)))
                       for k, combo in enumerate(combos)]
        from .store import sha256_hex

        self.hash = sha256_hex(self.canonical_json())

    @property
    def is_sweep(self) -> bool:
        return bool(self.sweep)

    @property
    def title(self) -> str:
        return self.data["title"]

    @property
    def mode(self) -> str:
        return self.data["run"]["mode"]

    def canonical_json(self, hashed_only: bool = True) -> str:
        """Canonical JSON (sorted keys, no spaces); ``hashed_only`` drops the
        keys that do not change what a realization computes (title, ensemble
        size, executor, workers, stopping rule)."""
        data = copy.deepcopy(self.data)
        if hashed_only:
            for key in KEYS:
                if not key.hashed:
                    node = data
                    parts = key.path.split(".")
                    for p in parts[:-1]:
                        node = node.get(p, {})
                    node.pop(parts[-1], None)
        body = {"format": SCENE_FORMAT, "scene": data}
        return json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)

    def to_dict(self) -> dict:
        """The canonical scene as a nested dict (a copy)."""
        return copy.deepcopy(self.data)

    def __repr__(self):
        return f"<Scene {self.title!r} from {self.source}: {len(self.points)} point(s)>"


def default_scene_path() -> Path:
    """The built-in default scene, ``polyfem/scenes/default.toml``."""
    return Path(__file__).with_name("scenes") / "default.toml"


def load_scene(scene, overrides: Optional[Mapping[str, Any]] = None) -> Scene:
    """Read and validate a scene.

    Parameters
    ----------
    scene : path-like, str or Scene
        A path to a TOML file, TOML text (a string containing a newline or
        an ``=``), or an already loaded scene (returned as is without overrides).
    overrides : dict, optional
        ``{"dotted.key": value}`` applied on top of the file before
        validation (None as a value deletes the key), e.g.
        ``{"ensemble.realizations": 4, "run.duration": "20 tau"}``. They are
        recorded as a comment block in :attr:`Scene.text`.

    Raises
    ------
    ParameterError
        Invalid TOML, unknown keys, wrong types, out-of-range values, bad
        material parameters, bad time expressions; every problem found is
        listed, each with its key path.
    """
    if isinstance(scene, Scene):
        if overrides:
            return parse_scene(scene.text, scene.source, overrides)
        return scene
    if isinstance(scene, os.PathLike) or (isinstance(scene, str) and "\n" not in scene
                                          and "=" not in scene):
        path = Path(scene)
        if not path.is_file():
            raise ParameterError(f"scene file {str(path)!r} does not exist")
        return parse_scene(path.read_text(encoding="utf-8"), str(path), overrides)
    if isinstance(scene, str):
        return parse_scene(scene, "<string>", overrides)
    raise ParameterError(f"scene must be a path, TOML text or a Scene; got {type(scene).__name__}")


def parse_scene(text: str, source: str = "<string>",
                overrides: Optional[Mapping[str, Any]] = None) -> Scene:
    """Validate scene ``text`` (TOML); see :func:`load_scene`."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{source}: not valid TOML: {exc}") from None
    raw = _apply_overrides(raw, overrides)
    data, sweeps = _validate(raw)
    stored_text = text + (_override_comment(overrides) if overrides else "")
    sweep = [(k.path, sweeps[k.path]) for k in KEYS if k.path in sweeps]
    sweep += [(p, v) for p, v in sweeps.items() if p.startswith("material.") and p not in
              _BY_PATH]
    return Scene(stored_text, source, data, sweep)


def _validate(raw: dict) -> Tuple[dict, Dict[str, list]]:
    errors: List[str] = []
    sweeps: Dict[str, list] = {}
    data: Dict[str, Any] = {}
    top_known = ["title"] + list(TABLES)
    for name, value in raw.items():
        if name not in top_known:
            errors.append(f"{name}: unknown key; valid top-level keys and tables: "
                          f"{', '.join(top_known)}")
        elif name != "title" and not isinstance(value, dict):
            errors.append(f"{name}: expected a table ([{name}]); got {_got(value)}")
    data["title"] = _check_entry(_BY_PATH["title"], raw.get("title", _BY_PATH["title"].default),
                                 "title", errors, sweeps)
    for table in TABLES:
        given = raw.get(table, {})
        if not isinstance(given, dict):
            continue
        if table == "material":
            data[table] = _validate_material(given, errors, sweeps)
        elif table == "observe":
            data[table] = _validate_observe(given, errors, sweeps)
        else:
            data[table] = _validate_table(table, given, errors, sweeps)
    if not errors:
        _cross_checks(data, raw, errors)
    if errors:
        raise ParameterError("; ".join(errors))
    return data, sweeps


def _validate_table(table: str, given: dict, errors, sweeps) -> dict:
    keys = {k.name: k for k in _keys_in(table)}
    out = {}
    for name, value in given.items():
        if name not in keys:
            errors.append(f"{table}.{name}: unknown key; valid keys in [{table}]: "
                          f"{', '.join(keys)}")
    for name, key in keys.items():
        if name in given:
            out[name] = _check_entry(key, given[name], key.path, errors, sweeps)
        else:
            d = key.default
            out[name] = list(d) if isinstance(d, tuple) else (
                parse_time(d).canonical() if key.kind == "time" and d is not None else d)
    return out


def _validate_material(given: dict, errors, sweeps) -> dict:
    from .material import available_materials, get_material

    key = _BY_PATH["material.model"]
    model = _check_entry(key, given.get("model", key.default), "material.model", errors, sweeps)
    models = model if isinstance(model, list) else [model]
    out: Dict[str, Any] = {"model": model}
    classes = []
    for m in models:
        if m is None:
            return out
        try:
            classes.append(get_material(m))
        except ParameterError:
            errors.append(f"material.model: expected one of "
                          f"{', '.join(repr(k) for k in available_materials())}; got {m!r}")
            return out
    allowed = {}
    for cls in classes:
        allowed.update(cls.parameters)
    for name, value in given.items():
        if name == "model":
            continue
        path = f"material.{name}"
        if name not in allowed:
            errors.append(f"{path}: unknown key for material {models[0]!r}; valid: model, "
                          f"{', '.join(allowed)}")
            continue
        if isinstance(value, list):
            if not value:
                errors.append(f"{path}: a sweep needs at least one value; got []")
                continue
            vals = []
            for i, v in enumerate(value):
                if isinstance(v, bool) or not isinstance(v, Real):
                    errors.append(f"{path}[{i}]: expected a number ({allowed[name].unit or '-'}); "
                                  f"got {_got(v)}")
                    break
                vals.append(float(v))
            else:
                if len(set(vals)) != len(vals):
                    errors.append(f"{path}: sweep values must be distinct; got {value!r}")
                    continue
                sweeps[path] = vals
                out[name] = vals
            continue
        if isinstance(value, bool) or not isinstance(value, Real):
            errors.append(f"{path}: expected a number ({allowed[name].unit or '-'}); got "
                          f"{_got(value)}")
            continue
        out[name] = float(value)
    # plugin defaults (and the scene's E/E1 default), so explicit defaults hash equally
    for cls in classes:
        for name, spec in cls.parameters.items():
            if name in out:
                continue
            if spec.default is not None:
                out[name] = float(spec.default)
            elif name in MATERIAL_PARAMETER_DEFAULTS:
                out[name] = float(MATERIAL_PARAMETER_DEFAULTS[name])
            else:
                out[name] = None
    return out


def _validate_observe(given: dict, errors, sweeps) -> dict:
    out = {}
    for name, value in given.items():
        if name not in OBSERVABLE_NAMES:
            errors.append(f"observe.{name}: unknown observable; valid: "
                          f"{', '.join(OBSERVABLE_NAMES)}")
            continue
        if not isinstance(value, dict):
            errors.append(f"observe.{name}: expected a table (e.g. {name} = {{}}); got "
                          f"{_got(value)}")
            continue
        out[name] = _validate_table(f"observe.{name}", value, errors, sweeps)
    return {n: out[n] for n in OBSERVABLE_NAMES if n in out}


def _cross_checks(data: dict, raw: dict, errors: List[str]):
    run = data["run"]
    sched = run["schedule"]
    given_run = raw.get("run", {}) if isinstance(raw.get("run"), dict) else {}
    for path in _PAPER_ONLY:
        name = path.split(".")[1]
        if sched != "paper" and name in given_run:
            errors.append(f"{path}: only used with run.schedule = 'paper'; got run.schedule = "
                          f"{sched!r}")
    for path, default in _SCHEDULE_DEFAULTS[sched].items():
        name = path.split(".")[1]
        if run.get(name) is None:
            run[name] = parse_time(default).canonical() if isinstance(default, str) else default
    if sched == "constant" and run["equilibration_dt"] is None:
        run["equilibration_dt"] = run["dt"]
    sec = data["section"]
    given_sec = raw.get("section", {}) if isinstance(raw.get("section"), dict) else {}
    if sec["shape"] == "circle" and "inner_radius" in given_sec:
        errors.append("section.inner_radius: not used with section.shape = 'circle' (give "
                      "outer_radius only)")
    if sec["shape"] == "hollow-circle" and sec["inner_radius"] is None:
        sec["inner_radius"] = units.MICROTUBULE_INNER_RADIUS
    if sec["shape"] == "circle":
        sec["inner_radius"] = None
    mode = run["mode"]
    obs = data["observe"]
    if mode == "brownian" and not obs:
        errors.append("observe: nothing to measure; add at least one of [observe.tip], "
                      "[observe.end_to_end], [observe.end_to_end_msd], [observe.shape]")
    if mode == "static":
        if obs:
            errors.append("observe: run.mode = 'static' measures the static tip pose; remove "
                          f"the [observe] tables ({', '.join(obs)})")
        kinds = data["boundary"]["kind"]
        for kind in (kinds if isinstance(kinds, list) else [kinds]):
            if kind != "grafted":
                errors.append(f"boundary.kind: run.mode = 'static' needs 'grafted' ends (a "
                              f"{kind!r} filament has a rigid-body mode and no static "
                              "equilibrium); got " + repr(kind))
    msd = obs.get("end_to_end_msd")
    if msd is not None:
        if msd["estimator"] == "auto":
            msd["estimator"] = "multi-tau" if sched == "constant" else "single-origin"
        elif msd["estimator"] == "multi-tau" and sched == "paper":
            errors.append("observe.end_to_end_msd.estimator: 'multi-tau' needs a constant step "
                          "during collection (run.schedule = 'constant'); use 'single-origin' "
                          "with the paper schedule")
    fluid = data["fluid"]
    frictions = fluid["friction"] if isinstance(fluid["friction"], list) else [fluid["friction"]]
    matrices = fluid["drag_matrix"] if isinstance(fluid["drag_matrix"], list) else [
        fluid["drag_matrix"]]
    if "anisotropic" in frictions and "consistent" in matrices:
        errors.append("fluid.drag_matrix: anisotropic friction needs 'lumped'; got 'consistent'")
    ens = data["ensemble"]
    if ens["scheduler"] is not None and ens["executor"] != "dask":
        errors.append(f"ensemble.scheduler: only used with ensemble.executor = 'dask'; got "
                      f"executor {ens['executor']!r}")
    if ens["executor"] == "serial" and ens["workers"] not in ("auto", 1):
        errors.append(f"ensemble.workers: must be 1 or 'auto' with executor 'serial'; got "
                      f"{ens['workers']!r}")
    stop_on = ens["stop_on"]
    if stop_on != "auto" and stop_on not in obs:
        errors.append(f"ensemble.stop_on: {stop_on!r} is not observed; observed: "
                      f"{', '.join(obs) or 'nothing'}")
    if ens["target_relative_error"] is not None and mode == "brownian" and stop_on == "auto" \
            and not any(n in obs for n in ("tip", "end_to_end", "end_to_end_msd")):
        errors.append("ensemble.target_relative_error: needs one of [observe.tip], "
                      "[observe.end_to_end] or [observe.end_to_end_msd] to measure")


# ---------------------------------------------------------------------------
# builders (describe -> build)
# ---------------------------------------------------------------------------
def build_filament(point: ScenePoint):
    """The :class:`~polyfem.beam.Filament` of a point (section, material,
    boundary, strain measure and, if asked, the Abaqus shear compensation)."""
    from .beam import Filament, abaqus_shear_factor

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
    from .dynamics.drag import ROTATIONAL_TIME_PER_STEP, Drag, default_drag

    fluid = point.values["fluid"]
    zeta = point.physics["drag_coefficient"]
    rot = fluid["rotational_drag"]
    largest = _largest_dt(point)
    extra = dict(kind=fluid["drag_matrix"], anisotropic=fluid["friction"] == "anisotropic",
                 parallel_ratio=fluid["parallel_drag_ratio"])
    if rot == "thermalized":
        return Drag(zeta, rotational="thermalized",
                    rotational_time=ROTATIONAL_TIME_PER_STEP * largest, **extra)
    return default_drag(filament, fluid["kT"], largest, coefficient=zeta,
                        viscosity=fluid["viscosity"], rotational=rot, **extra)


def build_schedule(point: ScenePoint):
    """Constant or paper schedule with the point's resolved times (s)."""
    from .dynamics.schedule import ConstantSchedule, PaperSchedule

    s = point.seconds
    if point.values["run"]["schedule"] == "paper":
        return PaperSchedule(point.tau_c, s["run.duration"], s["run.equilibration"],
                             s["run.equilibration_dt"], s["run.dt"], s["run.largest_dt"],
                             point.values["run"]["steps_per_decade"])
    dt = s["run.dt"]
    return ConstantSchedule(dt, point.steps() * dt, s["run.equilibration"],
                            s["run.equilibration_dt"] or 0.0)


def build_observables(point: ScenePoint) -> list:
    """Only the observables the scene asks for."""
    from .observables import EndToEnd, EndToEndMSD, Shape, TipPosition

    obs = point.values["observe"]
    s = point.seconds
    out = []
    if "tip" in obs:
        out.append(TipPosition(every=s["observe.tip.every"]))
    if "end_to_end" in obs:
        out.append(EndToEnd(every=s["observe.end_to_end.every"]))
    if "end_to_end_msd" in obs:
        m = obs["end_to_end_msd"]
        out.append(EndToEndMSD(every=s["observe.end_to_end_msd.every"], estimator=m["estimator"],
                               points_per_level=m["points_per_level"],
                               coarsening=m["coarsening"],
                               max_lag=s["observe.end_to_end_msd.max_lag"]))
    if "shape" in obs:
        out.append(Shape(every=s["observe.shape.every"]))
    return out


def _load_vector(point: ScenePoint, filament):
    from .static import tip_load_vector

    fx, fy = point.values["loads"]["tip_force"]
    m = point.values["loads"]["tip_moment"]
    if fx == 0 and fy == 0 and m == 0:
        return None
    return tip_load_vector(filament, (fx, fy), m)


def build_simulation(point: ScenePoint):
    """The :class:`~polyfem.simulation.Simulation` of a Brownian point."""
    from .dynamics.integrator import ThetaMethod
    from .dynamics.model import BrownianFilament
    from .simulation import Simulation

    if point.physics["mode"] != "brownian":
        raise ParameterError(f"run.mode: build_simulation needs 'brownian'; got "
                             f"{point.physics['mode']!r} (use build_static)")
    filament = build_filament(point)
    drag = build_drag(point, filament)
    channels = {"bending": ("bending",), "none": (), "bending+shear": ("shear", "bending"),
                "all": ("axial", "shear", "bending")}[point.values["run"]["equilibrium_correction"]]
    model = BrownianFilament(filament, drag, point.values["fluid"]["kT"],
                             ThetaMethod(theta=point.values["run"]["theta"],
                                         equilibrium_correction=channels),
                             loads=_load_vector(point, filament))
    return Simulation(model, build_schedule(point), build_observables(point),
                      initial=point.values["run"]["initial"])


class StaticTask:
    """The static solve of a point as an ensemble task (one "realization").

    ``run(index, seed)`` ignores the seed and returns ``static.tip_x``,
    ``static.tip_y`` (um), ``static.tip_rotation`` (rad), ``static.state``
    (all DOFs), ``static.load_steps`` and ``static.newton_iterations``.
    """

    def __init__(self, filament, tip_force, tip_moment, load_steps):
        self.filament = filament
        self.tip_force = tuple(float(f) for f in tip_force)
        self.tip_moment = float(tip_moment)
        self.load_steps = int(load_steps)

    def run(self, index, seed):
        from .static import solve_static

        res = solve_static(self.filament, tip_force=self.tip_force, tip_moment=self.tip_moment,
                           load_steps=self.load_steps)
        x, y = res.tip_position
        return {"static.tip_x": float(x), "static.tip_y": float(y),
                "static.tip_rotation": res.tip_rotation, "static.state": res.state,
                "static.load_steps": int(len(res.load_factors)),
                "static.newton_iterations": int(sum(res.iterations))}

    def summarize(self, results) -> dict:
        r = results[0]
        return {"static": {"tip_position": [float(r["static.tip_x"]), float(r["static.tip_y"])],
                           "tip_rotation": float(r["static.tip_rotation"]),
                           "load_steps": int(r["static.load_steps"]),
                           "newton_iterations": int(r["static.newton_iterations"])}}


def build_static(point: ScenePoint) -> StaticTask:
    """The static solve of a point (``run.mode = "static"``) as a task."""
    v = point.values
    return StaticTask(build_filament(point), v["loads"]["tip_force"], v["loads"]["tip_moment"],
                      v["run"]["load_steps"])


def build_task(point: ScenePoint):
    """:func:`build_simulation` or :func:`build_static`, by ``run.mode``."""
    return build_static(point) if point.physics["mode"] == "static" else build_simulation(point)


# ---------------------------------------------------------------------------
# documentation
# ---------------------------------------------------------------------------
def _default_text(key: Key) -> str:
    if key.default_doc:
        return key.default_doc
    d = key.default
    if d is None:
        return "none"
    if isinstance(d, bool):
        return "true" if d else "false"
    if isinstance(d, tuple):
        return "[" + ", ".join(f"{x:g}" for x in d) + "]"
    if isinstance(d, float):
        return f"{d:g}"
    if isinstance(d, str):
        return repr(d)
    return str(d)


def keys_markdown() -> str:
    """The key reference of docs/scenes.md, generated from :data:`KEYS` and the
    built-in material plugins (a test keeps the document in sync)."""
    from .material import available_materials

    lines = []
    current = None
    for key in KEYS:
        table = key.table or "(top level)"
        if table != current:
            current = table
            lines += ["", f"### `[{table}]`" if key.table else "### top level", "",
                      "| key | type | unit | default | allowed | sweep | description |",
                      "|---|---|---|---|---|---|---|"]
        allowed = key.range_text() or ("any" if key.kind in ("string",) else "")
        if key.kind == "time":
            allowed = (">= 0" if not key.low_open else "> 0") + " (time expression)"
        if key.kind == "boolean":
            allowed = "true, false"
        doc = key.doc.replace("<", "&lt;").replace(">", "&gt;")
        lines.append(f"| `{key.name}` | {key.kind} | {key.unit or '-'} | {_default_text(key)} | "
                     f"{allowed or '-'} | {'yes' if key.sweep else 'no'} | {doc} |")
        if key.path == "material.model":
            lines += ["", "Parameters of the built-in material plugins (validated by the plugin; "
                      "any of them may be a sweep list; a required `E` or `E1` defaults to the "
                      f"seed paper's {units.MICROTUBULE_YOUNG_MODULUS:g} pN/um^2):", ""]
            for name, cls in available_materials().items():
                if not cls.__module__.startswith("polyfem_materials"):
                    continue
                lines.append(f"* `{name}`:")
                for pname, spec in cls.parameters.items():
                    lo = "(" if (spec.low is None or spec.low_open) else "["
                    hi = ")" if (spec.high is None or spec.high_open) else "]"
                    rng = (f"{lo}{'-inf' if spec.low is None else f'{spec.low:g}'}, "
                           f"{'inf' if spec.high is None else f'{spec.high:g}'}{hi}")
                    default = (f"{spec.default:g}" if spec.default is not None else
                               (f"{MATERIAL_PARAMETER_DEFAULTS[pname]:g} (scene default)"
                                if pname in MATERIAL_PARAMETER_DEFAULTS else "see note"))
                    lines.append(f"  * `{pname}` ({spec.unit or '-'}, {rng}, default {default}): "
                                 f"{spec.description}")
            lines += ["", "Note: `transversely-isotropic` and `shear-softening` need exactly one of "
                      "`chi` and `G12`.", ""]
    return "\n".join(lines).strip() + "\n"
