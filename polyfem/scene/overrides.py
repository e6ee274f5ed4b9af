"""Overrides (``polyfem run --set KEY=VALUE``) applied on top of a scene's TOML tree,
and the comment block that records them in the stored scene text."""
from __future__ import annotations

import copy
import json
from typing import Any, Mapping, Optional, Tuple

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from ..errors import ParameterError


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
