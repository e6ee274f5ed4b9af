"""The key reference of docs/scenes.md, generated from the schema."""
from __future__ import annotations

from .. import units
from .schema import KEYS, MATERIAL_PARAMETER_DEFAULTS, Key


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
    from ..material import available_materials

    lines = []
    current = None
    last_material = [k.path for k in KEYS if k.table == "material"][-1]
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
        if key.kind == "boolean-or-choice":
            allowed = "true, false, " + ", ".join(f"'{c}'" for c in key.choices)
        doc = key.doc.replace("<", "&lt;").replace(">", "&gt;")
        if key.dimensions != (2, 3):
            doc = f"**{key.dimensions[0]}-D only.** " + doc
        lines.append(f"| `{key.name}` | {key.kind} | {key.unit or '-'} | {_default_text(key)} | "
                     f"{allowed or '-'} | {'yes' if key.sweep else 'no'} | {doc} |")
        if key.path == last_material:
            lines += ["", "Parameters of the built-in material plugins (validated by the plugin; "
                      "any of them may be a sweep list; a required `E` or `E1` defaults to the "
                      f"seed paper's {units.MICROTUBULE_YOUNG_MODULUS:g} pN/um^2):", ""]
            for name, cls in available_materials().items():
                if not cls.__module__.startswith("polyfem_materials"):
                    continue
                lines.append(f"* `{name}`:")
                for pname, spec in cls.parameters.items():
                    rng = spec.range_text()
                    default = (f"{spec.default:g}" if spec.default is not None else
                               (f"{MATERIAL_PARAMETER_DEFAULTS[pname]:g} (scene default)"
                                if pname in MATERIAL_PARAMETER_DEFAULTS else "see note"))
                    lines.append(f"  * `{pname}` ({spec.unit or '-'}, {rng}, default {default}): "
                                 f"{spec.description}")
            lines += ["", "Note: `transversely-isotropic` and `shear-softening` need exactly one of "
                      "`chi` and `G12`; every built-in plugin takes exactly one of its Young's "
                      "modulus (`E` or `E1`), `persistence_length` and `bending_rigidity`.", ""]
    return "\n".join(lines).strip() + "\n"
