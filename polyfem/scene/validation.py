"""Validation of a raw scene tree against the schema.

Unknown keys, wrong types and out-of-range values are collected, each message
naming the key's path, the reason and the valid choices, and raised together
as one :class:`~polyfem.errors.ParameterError` before any work.
"""
from __future__ import annotations

import copy
import json
import math
from numbers import Integral, Real
from typing import Any, Dict, List, Optional, Tuple

from .. import units
from ..errors import ParameterError
from .schema import (
    _BY_PATH,
    _DEFAULTS_3D,
    _PAPER_ONLY,
    _SCHEDULE_DEFAULTS,
    KEYS,
    MATERIAL_PARAMETER_DEFAULTS,
    MODULUS_ALTERNATIVES,
    OBSERVABLE_NAMES,
    TABLES,
    Key,
    _choices,
    _keys_in,
    _range_phrase,
)
from .times import TIME_HINT, parse_time


def _got(value) -> str:
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "a list"
    return repr(value)


def _number_ok(key: Key, v) -> bool:
    if isinstance(v, float) and not math.isfinite(v):
        return False
    if key.low is not None and (v <= key.low if key.low_open else v < key.low):
        return False
    if key.high is not None and (v >= key.high if key.high_open else v > key.high):
        return False
    return True


def _expected(key: Key) -> str:
    """What a value of ``key`` must be, for messages."""
    alt = f" or one of {_choices(key)}" if key.choices else ""
    return {"string": "a string", "boolean": "true or false", "time": TIME_HINT,
            "pair": f"two numbers [x, y] ({key.unit})", "choice": f"one of {_choices(key)}",
            "vector": f"two numbers [x, y] (2-D) or three [x, y, z] (3-D) ({key.unit})",
            "number-or-vector": f"a number (2-D) or three numbers [x, y, z] (3-D) ({key.unit})",
            "integer": f"an integer in {_range_phrase(key)}",
            "integer-or-choice": f"an integer in {_range_phrase(key)}{alt}",
            "boolean-or-choice": f"true or false{alt}",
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
    elif kind == "boolean" or (kind == "boolean-or-choice" and not isinstance(value, str)):
        ok = isinstance(value, bool)
    elif kind in ("pair", "vector") or (kind == "number-or-vector"
                                        and isinstance(value, (list, tuple))):
        sizes = {"pair": (2,), "vector": (2, 3), "number-or-vector": (3,)}[kind]
        ok = (isinstance(value, (list, tuple)) and len(value) in sizes
              and all(isinstance(v, Real) and not isinstance(v, bool)
                      and math.isfinite(float(v)) for v in value))
        if ok:
            return [float(v) for v in value]
    elif isinstance(value, str) and key.choices:       # "choice" and "...-or-choice"
        ok = value in key.choices
    elif kind.startswith("integer"):
        # compared as integers: float(2**63 - 1) rounds up past the documented maximum
        ok = real and isinstance(value, Integral) and _number_ok(key, int(value))
        if ok:
            return int(value)
    elif kind == "number-or-vector":
        ok = real and math.isfinite(float(value))
        if ok:
            return float(value)
    elif kind.startswith("number"):
        ok = real and _number_ok(key, float(value))
        if ok:
            return float(value)
    else:
        ok = False
    if not ok:
        got = repr(value) if kind in ("pair", "vector", "number-or-vector") and isinstance(
            value, list) else _got(value)
        raise ParameterError(f"{path}: expected {_expected(key)}; got {got}")
    return value


def _is_sweep(key: Key, value, dimension: int = 2) -> bool:
    if not isinstance(value, list):
        return False
    if key.kind in ("pair", "vector"):
        return bool(value) and all(isinstance(v, (list, tuple)) for v in value)
    if key.kind == "number-or-vector" and dimension == 3:
        # in 3-D a flat list is one vector; a sweep is a list of vectors
        return bool(value) and all(isinstance(v, (list, tuple)) for v in value)
    return True


def _check_entry(key: Key, value, path: str, errors: List[str], sweeps: Dict[str, list],
                 dimension: int = 2):
    """Validate a value (or a sweep list); returns the canonical value (lists for sweeps)."""
    if _is_sweep(key, value, dimension):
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


def _dimension_of(raw: dict) -> int:
    """filament.dimension as given (2 when absent or invalid: its own check reports it)."""
    fil = raw.get("filament")
    dim = fil.get("dimension", 2) if isinstance(fil, dict) else 2
    return dim if dim in (2, 3) and not isinstance(dim, bool) else 2


def _validate(raw: dict) -> Tuple[dict, Dict[str, list], Optional[Dict[int, tuple]]]:
    """The canonical scene, its sweeps, and for a sweep over ``filament.dimension`` the
    scene validated once per dimension ({d: (data_d, sweeps_d)}; None otherwise): keys,
    defaults and vector lengths depend on the dimension, so each dimension is its own
    scene, and the other swept keys must take the same values in every dimension."""
    fil = raw.get("filament")
    dims = fil.get("dimension") if isinstance(fil, dict) else None
    if not isinstance(dims, list):
        data, sweeps = _validate_one(raw)
        return data, sweeps, None
    if (not dims or any(isinstance(d, bool) or d not in (2, 3) for d in dims)
            or len(set(dims)) != len(dims)):
        raise ParameterError(f"filament.dimension: a sweep is a list of distinct values out of "
                             f"2 and 3, e.g. [2, 3]; got {dims!r}")
    by_dimension: Dict[int, tuple] = {}
    found: Dict[int, List[str]] = {}
    for d in dims:
        one = copy.deepcopy(raw)
        one["filament"]["dimension"] = d
        data, sweeps, found[d] = _checked(one)
        by_dimension[d] = (data, sweeps)
    if any(found.values()):
        # a problem of every dimension once; one of some dimensions named with them
        common = [e for e in found[dims[0]] if all(e in found[d] for d in dims)]
        errors = common + [f"with filament.dimension = {d}: {e}" for d in dims
                           for e in found[d] if e not in common]
        raise ParameterError("; ".join(errors))
    first = by_dimension[dims[0]][1]
    for d in dims[1:]:
        other = by_dimension[d][1]
        if list(other) != list(first) or any(other[k] != first[k] for k in first):
            raise ParameterError(
                "filament.dimension: in a sweep over the dimension the other swept keys must "
                f"take the same values in each dimension; {dims[0]}-D sweeps {first!r}, "
                f"{d}-D sweeps {other!r} (run one scene per dimension instead)")
    data = copy.deepcopy(by_dimension[dims[0]][0])
    data["filament"]["dimension"] = list(dims)
    sweeps = {"filament.dimension": list(dims), **first}
    return data, sweeps, by_dimension


def _validate_one(raw: dict) -> Tuple[dict, Dict[str, list]]:
    """The canonical scene and its sweeps for one dimension; every problem in one error."""
    data, sweeps, errors = _checked(raw)
    if errors:
        raise ParameterError("; ".join(errors))
    return data, sweeps


def _checked(raw: dict) -> Tuple[dict, Dict[str, list], List[str]]:
    errors: List[str] = []
    dimension = _dimension_of(raw)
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
            data[table] = _validate_table(table, given, errors, sweeps, dimension)
    if not errors:
        _dimension_checks(data, raw, errors)
    if not errors:
        _cross_checks(data, raw, errors)
    return data, sweeps, errors


def _validate_table(table: str, given: dict, errors, sweeps, dimension: int = 2) -> dict:
    keys = {k.name: k for k in _keys_in(table)}
    out = {}
    for name, value in given.items():
        if name not in keys:
            errors.append(f"{table}.{name}: unknown key; valid keys in [{table}]: "
                          f"{', '.join(keys)}")
    for name, key in keys.items():
        if name in given:
            out[name] = _check_entry(key, given[name], key.path, errors, sweeps, dimension)
        else:
            d = key.default
            out[name] = list(d) if isinstance(d, tuple) else (
                parse_time(d).canonical() if key.kind == "time" and d is not None else d)
    return out


def _validate_material(given: dict, errors, sweeps) -> dict:
    from ..material import available_materials, get_material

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
    modulus = next((n for n in MATERIAL_PARAMETER_DEFAULTS
                    if any(n in cls.parameters for cls in classes)), None)
    instead = [n for n in MODULUS_ALTERNATIVES if n in given]
    for name in instead:
        value = _check_entry(_BY_PATH[f"material.{name}"], given[name], f"material.{name}",
                             errors, sweeps)
        out[name] = value
    if instead:
        named = ([modulus] if modulus in given else []) + instead
        if modulus is None:
            errors.append(f"material.{instead[0]}: material {models[0]!r} has no Young's "
                          "modulus parameter (E or E1) that it could replace")
        elif len(named) > 1:
            errors.append(f"material: give exactly one of {modulus} (pN/um^2), "
                          "persistence_length (um) or bending_rigidity (pN um^2); got "
                          + " and ".join(named))
    for name, value in given.items():
        if name == "model" or name in MODULUS_ALTERNATIVES:
            continue
        path = f"material.{name}"
        if name not in allowed:
            valid = list(allowed) + (list(MODULUS_ALTERNATIVES) if modulus else [])
            errors.append(f"{path}: unknown key for material {models[0]!r}; valid: model, "
                          f"{', '.join(valid)}")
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
            if name == modulus and instead:
                out[name] = None  # from persistence_length or bending_rigidity, per point
            elif spec.default is not None:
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


#: what the 3-D rod (polyfem.rod3d) supports, named in the messages
BOUNDARIES_3D = ("free", "grafted", "hinged")
INTEGRATORS_3D = ("metropolis", "equilibrium")
ROTATIONAL_DRAG_3D = ("auto", "element")


def _each(value) -> list:
    return value if isinstance(value, list) else [value]


def _each_vector(value) -> list:
    """The vectors of a vector key: one, or those of a sweep (a list of lists)."""
    if isinstance(value, list) and value and isinstance(value[0], list):
        return value
    return [value]


def _dimension_checks(data: dict, raw: dict, errors: List[str]):
    """Keys and values that one dimension does not use; the 3-D defaults that differ."""
    dim = data["filament"]["dimension"]
    for key in KEYS:
        if dim in key.dimensions or "." not in key.path:
            continue
        given = raw.get(key.table)
        if isinstance(given, dict) and key.name in given:
            only = "/".join(f"{d}" for d in key.dimensions)
            errors.append(f"{key.path}: only used with filament.dimension = {only}; got "
                          f"filament.dimension = {dim} (remove it)")
        data[key.table].pop(key.name, None)
    run, fluid, loads = data["run"], data["fluid"], data["loads"]
    given_loads = raw.get("loads", {}) if isinstance(raw.get("loads"), dict) else {}
    if dim == 2:
        if run["integrator"] is None:
            # resolved per point (ScenePoint, builders.auto_integrator); the scene keeps
            # 'auto' only where some point resolves to another step than 'theta'
            run["integrator"] = "auto"
        if "element" in _each(fluid["rotational_drag"]):
            errors.append("fluid.rotational_drag: 'element' is for filament.dimension = 3; in "
                          "2-D one of 'auto', 'rayleigh', 'none', 'thermalized' or a number")
        if any(len(v) != 2 for v in _each_vector(loads["tip_force"])):
            errors.append(f"loads.tip_force: two numbers [Fx, Fy] with filament.dimension = 2 "
                          f"(three need filament.dimension = 3); got {given_loads.get('tip_force')!r}")
        if any(isinstance(v, list) for v in _each(loads["tip_moment"])):
            errors.append("loads.tip_moment: a number M with filament.dimension = 2 (a vector "
                          f"needs filament.dimension = 3); got {given_loads.get('tip_moment')!r}")
        elif "equilibrium" in _each(run["integrator"]) and run["mode"] == "brownian":
            # the sampler draws the unloaded chain's independent strains
            for key in ("tip_force", "tip_moment"):
                values = (_each_vector(loads[key]) if key == "tip_force"
                          else [[m] for m in _each(loads[key])])
                if any(isinstance(v, list) and any(f != 0 for f in v) for v in values):
                    errors.append(f"loads.{key}: run.integrator = 'equilibrium' draws the "
                                  "unloaded chain; remove the load or use 'metropolis' (exact "
                                  f"at any dt); got {given_loads.get(key)!r}")
        return
    for name, default in _DEFAULTS_3D.items():
        table, key = name.split(".")
        if key not in (raw.get(table) or {}):
            data[table][key] = copy.deepcopy(default)
    if all(f == "isotropic" for f in _each(fluid.get("friction", "isotropic"))):
        # isotropic 3-D friction is the one 3-D scenes had before these keys applied in
        # 3-D: leave both out, so that such scenes keep their canonical form and hash
        fluid.pop("friction", None)
        fluid.pop("parallel_drag_ratio", None)
    for kind in _each(data["boundary"]["kind"]):
        if kind not in BOUNDARIES_3D:
            errors.append(f"boundary.kind: filament.dimension = 3 supports "
                          f"{', '.join(map(repr, BOUNDARIES_3D))} ends; got {kind!r}")
    kinds = set(_each(data["boundary"]["kind"]))
    proposals = set(_each(run["proposal"]))
    if any(i in ("metropolis", "auto") for i in _each(run["integrator"])):
        if "hinged" in kinds and "chain" in proposals:
            errors.append("run.proposal: 'chain' needs free or grafted ends; hinged 3-D ends "
                          "are stepped by 'hinged-manifold' (or 'auto', which picks it), "
                          "'hinged-chain' or 'newton'")
        for hinged_only in ("hinged-chain", "hinged-manifold"):
            if kinds - {"hinged"} and hinged_only in proposals:
                errors.append(f"run.proposal: {hinged_only!r} needs hinged ends; free and "
                              "grafted 3-D ends are stepped by 'chain' (or 'auto', which "
                              "picks it) or 'newton'")
    # 'auto' (the 3-D default) is resolved per point (ScenePoint, builders3d.auto_integrator3d)
    for integ in _each(run["integrator"]):
        if integ not in INTEGRATORS_3D + ("auto",):
            errors.append(f"run.integrator: filament.dimension = 3 is stepped by "
                          f"{', '.join(map(repr, ('auto',) + INTEGRATORS_3D))}; got {integ!r}")
    if run["schedule"] != "constant":
        errors.append(f"run.schedule: filament.dimension = 3 needs 'constant'; got "
                      f"{run['schedule']!r}")
    for rot in _each(fluid["rotational_drag"]):
        if (isinstance(rot, str) and rot not in ROTATIONAL_DRAG_3D) or rot == 0:
            errors.append(f"fluid.rotational_drag: with filament.dimension = 3 one of "
                          f"{', '.join(map(repr, ROTATIONAL_DRAG_3D))} or a number > 0 pN s; got "
                          f"{rot!r}")
    if any(len(v) != 3 for v in _each_vector(loads["tip_force"])):
        errors.append("loads.tip_force: three numbers [Fx, Fy, Fz] with filament.dimension = 3; "
                      f"got {given_loads.get('tip_force')!r}")
    moments = loads["tip_moment"]
    if not isinstance(moments, list) or (moments and not isinstance(moments[0], list)
                                         and len(moments) != 3):
        errors.append("loads.tip_moment: three numbers [Mx, My, Mz] with filament.dimension = 3 "
                      f"(Mx the torque about the axis); got {given_loads.get('tip_moment')!r}")
    elif run["mode"] == "brownian" and any(any(m != 0 for m in v) for v in _each_vector(moments)):
        errors.append("loads.tip_moment: 3-D Brownian dynamics takes dead forces only (a dead "
                      "moment has no potential energy); use run.mode = 'static' or remove it")
    if "equilibrium" in _each(run["integrator"]) and run["mode"] == "brownian" and any(
            any(f != 0 for f in v) for v in _each_vector(loads["tip_force"])
            if isinstance(v, list)):
        errors.append("loads.tip_force: run.integrator = 'equilibrium' draws the unloaded 3-D "
                      "chain; remove the load or use 'metropolis'")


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
    if sec["shape"] == "rectangle":
        for name in ("outer_radius", "inner_radius"):
            if name in given_sec:
                errors.append(f"section.{name}: not used with section.shape = 'rectangle' (give "
                              "width and height)")
        for name in ("width", "height"):
            if sec[name] is None:
                errors.append(f"section.{name}: required with section.shape = 'rectangle' (um)")
        sec["outer_radius"] = None
    else:
        for name in ("width", "height"):
            if name in given_sec:
                errors.append(f"section.{name}: only used with section.shape = 'rectangle'; got "
                              f"{sec['shape']!r}")
    if sec["shape"] == "hollow-circle" and sec["inner_radius"] is None:
        sec["inner_radius"] = units.MICROTUBULE_INNER_RADIUS
    if sec["shape"] in ("circle", "rectangle"):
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
    if run.get("integrator") == "equilibrium":
        if "end_to_end_msd" in obs:
            errors.append("observe.end_to_end_msd: run.integrator = 'equilibrium' draws "
                          "independent states (no dynamics); remove the MSD or use 'theta' or "
                          "'metropolis'")
        kinds = data["boundary"]["kind"]
        for kind in (kinds if isinstance(kinds, list) else [kinds]):
            if kind not in ("free", "grafted", "hinged"):
                errors.append("boundary.kind: run.integrator = 'equilibrium' is exact for "
                              f"'free', 'grafted' or 'hinged' ends; got {kind!r} (use "
                              "'metropolis')")
    msd = obs.get("end_to_end_msd")
    if msd is not None:
        if msd["estimator"] == "auto":
            msd["estimator"] = "multi-tau" if sched == "constant" else "single-origin"
        elif msd["estimator"] == "multi-tau" and sched == "paper":
            errors.append("observe.end_to_end_msd.estimator: 'multi-tau' needs a constant step "
                          "during collection (run.schedule = 'constant'); use 'single-origin' "
                          "with the paper schedule")
    fluid = data["fluid"]
    frictions = _each(fluid.get("friction", "isotropic"))
    matrices = _each(fluid.get("drag_matrix", "lumped"))
    if any(f is True for f in _each(run.get("fixman_correction", "auto"))):
        if run.get("integrator") not in ("theta", "auto"):
            errors.append("run.fixman_correction: only for run.integrator = 'theta' (the other "
                          f"steps are exact without it); got {run.get('integrator')!r}")
        if "consistent" in matrices or "anisotropic" in frictions:
            errors.append("run.fixman_correction: needs fluid.drag_matrix = 'lumped' and "
                          "fluid.friction = 'isotropic' (a diagonal drag)")
        for rot in _each(fluid.get("rotational_drag", "auto")):
            if rot in ("none", "thermalized") or rot == 0:
                errors.append("run.fixman_correction: needs a physical rotational drag "
                              "('auto', 'rayleigh' or a number > 0 pN s): the shear strains "
                              f"must be frozen by the step; got {rot!r}")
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
