"""The parsed scene: :class:`Scene`, :func:`load_scene`, :func:`parse_scene` and
:func:`load_stored_scene` (the scene a results file was run with)."""
from __future__ import annotations

import copy
import itertools
import json
import os
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Tuple

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from ..errors import ParameterError
from .overrides import _OVERRIDE_MARKER, _apply_overrides, _override_comment
from .points import ScenePoint
from .schema import _BY_PATH, KEYS, SCENE_FORMAT
from .validation import _validate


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

    def __init__(self, text: str, source: str, data: dict, sweep: List[Tuple[str, list]],
                 by_dimension: Optional[Dict[int, Tuple[dict, list]]] = None):
        self.text = text
        self.source = source
        self.data = data
        self.sweep = sweep
        self.by_dimension = by_dimension
        if by_dimension is None:
            combos = itertools.product(*[values for _, values in sweep]) if sweep else [()]
            self.points = [ScenePoint(self, k, dict(zip([p for p, _ in sweep], combo)))
                           for k, combo in enumerate(combos)]
        else:
            # one validated scene per dimension (filament.dimension is the outermost key)
            self.points = []
            for d, (base, rest) in by_dimension.items():
                combos = itertools.product(*[values for _, values in rest]) if rest else [()]
                for combo in combos:
                    params = {"filament.dimension": d, **dict(zip([p for p, _ in rest], combo))}
                    self.points.append(ScenePoint(self, len(self.points), params, base=base))
        # where 'auto' ran its default step at every point of a dimension (theta in 2-D,
        # Metropolis in 3-D), the scene says so and keeps the hash it had before 'auto'
        datas = ([(self.data, self.data["filament"]["dimension"])] if by_dimension is None
                 else [(self.data, 2)] + [(b, d) for d, (b, _) in by_dimension.items()])
        for d, dim in datas:
            if d["run"].get("integrator") == "auto" and not any(
                    p.integrator_reason for p in self.points if p.dimension == dim):
                d["run"]["integrator"] = "theta" if dim == 2 else "metropolis"
        from ..store import sha256_hex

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
        if self.by_dimension is not None:
            # a sweep over the dimension: each dimension's own canonical scene
            body = {"format": SCENE_FORMAT, "scene_by_dimension": {
                str(d): _canonical_data(dd, hashed_only) for d, (dd, _) in
                self.by_dimension.items()}}
        else:
            body = {"format": SCENE_FORMAT, "scene": _canonical_data(self.data, hashed_only)}
        return json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)

    def to_dict(self) -> dict:
        """The canonical scene as a nested dict (a copy)."""
        return copy.deepcopy(self.data)

    def __repr__(self):
        return f"<Scene {self.title!r} from {self.source}: {len(self.points)} point(s)>"


def _canonical_data(data: dict, hashed_only: bool) -> dict:
    """A copy of the canonical scene ``data``; ``hashed_only`` drops the keys that do not
    change what a realization computes."""
    data = copy.deepcopy(data)
    if hashed_only:
        for key in KEYS:
            if not key.hashed:
                node = data
                parts = key.path.split(".")
                for p in parts[:-1]:
                    node = node.get(p, {})
                node.pop(parts[-1], None)
    _drop_unused_dimension_keys(data)
    return data


def _drop_unused_dimension_keys(data: dict) -> None:
    """A 2-D scene hashes as before filament.dimension existed: the dimension (2) and
    the unset rectangle sizes are left out of its canonical form."""
    if data.get("filament", {}).get("dimension") == 2:
        data["filament"].pop("dimension", None)
        for name in ("width", "height"):
            if data.get("section", {}).get(name, 0) is None:
                data["section"].pop(name)


def default_scene_path() -> Path:
    """The built-in default scene, ``polyfem/scenes/default.toml``."""
    return Path(__file__).parent.parent / "scenes" / "default.toml"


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
    data, sweeps, by_dimension = _validate(raw)
    stored_text = text + (_override_comment(overrides) if overrides else "")
    return Scene(stored_text, source, data, _ordered_sweep(sweeps),
                 by_dimension={d: (dd, _ordered_sweep(sd)) for d, (dd, sd) in
                               by_dimension.items()} if by_dimension else None)


def _ordered_sweep(sweeps: dict) -> List[Tuple[str, list]]:
    """The swept keys in schema order, then the plugin's material parameters."""
    sweep = [(k.path, sweeps[k.path]) for k in KEYS if k.path in sweeps]
    sweep += [(p, v) for p, v in sweeps.items() if p.startswith("material.") and p not in
              _BY_PATH]
    return sweep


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
