"""The scene reference, generated from the scene's pydantic model (``docs/scene.md``).

:func:`scene_reference` returns Markdown with one table per TOML section: every field's type,
default, allowed range (from the model's constraints), units, the simulators and protocols that
read it, and its meaning (the field's description). ``python -m granxr.reference > docs/scene.md``
regenerates the page; a test fails when the model and the page differ.
"""

from __future__ import annotations

import typing
from typing import Any

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from granxr.boundary import BOUNDARIES
from granxr.scene import PHYSICS_SECTIONS, PROTOCOL_FIELDS, Scene

_OPS = {"gt": ">", "ge": "≥", "lt": "<", "le": "≤"}


def _type(annotation: Any) -> str:
    args = typing.get_args(annotation)
    if typing.get_origin(annotation) is typing.Literal:
        return " \\| ".join(f'"{a}"' for a in args)
    names = [getattr(a, "__name__", str(a)) for a in (args or (annotation,))]
    return " or ".join("absent" if n == "NoneType" else n for n in names)


def _allowed(info: FieldInfo, section: str, name: str) -> str:
    if (section, name) == ("boundary", "kind"):
        return ", ".join(BOUNDARIES)
    parts = []
    for m in info.metadata:
        for attr, op in _OPS.items():
            v = getattr(m, attr, None)
            if v is not None:
                parts.append(f"{op} {v:g}" if isinstance(v, float) else f"{op} {v}")
    return ", ".join(parts) or "—"


def _default(info: FieldInfo) -> str:
    if info.is_required():
        return "required"
    d = info.get_default(call_default_factory=True)
    if d is None:
        return "absent"
    if isinstance(d, str):
        return f'"{d}"'
    return str(d).lower() if isinstance(d, bool) else f"{d:g}" if isinstance(d, float) else str(d)


def _users(section: str, name: str) -> str:
    from granxr.plugins import list_simulators

    sims = [n for n, cls in sorted(list_simulators().items()) if section == "" or section in cls.sections]
    who = "all simulators" if section in PHYSICS_SECTIONS or section == "" else ", ".join(sims)
    if (section, name) == ("", "name"):
        who = "nobody (a label)"
    if section == "protocol":
        kinds = [k for k, fields in PROTOCOL_FIELDS.items() if name in fields]
        who += f"; {', '.join(kinds)} runs"
    return who


def _rows(model: type[BaseModel], section: str) -> list[str]:
    rows = []
    for name, info in model.model_fields.items():
        if any(hasattr(a, "model_fields") for a in typing.get_args(info.annotation) or (info.annotation,)):
            continue  # a section, documented on its own
        units = (info.json_schema_extra or {}).get("units", "") if isinstance(info.json_schema_extra, dict) else ""
        desc = " ".join((info.description or "").split()).replace("|", "\\|")
        rows.append(f"| `{info.alias or name}` | {_type(info.annotation)} | {_default(info)} | {_allowed(info, section, name)} "
                    f"| {units} | {_users(section, name)} | {desc} |")
    return rows


def _section_model(info: FieldInfo) -> type[BaseModel]:
    ann = info.annotation
    for a in typing.get_args(ann) or (ann,):
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
    raise TypeError(f"not a section: {ann}")


def scene_reference() -> str:
    head = ["# Scene reference", "",
            "Every field of a scene TOML file (`granxr.Scene`), generated from the model by "
            "`python -m granxr.reference > docs/scene.md`. A section left out means its physics is "
            "absent (no `[collisions]`: elastic smooth disks; no `[heating]`, no `[tracer]`: none). "
            "Units: lengths in the scene's length unit (with `system.radius = 0.5`, bath diameters, "
            "as in the paper), times in the unit the scene's speeds set (`initial.v2` is in "
            "length²/time²), masses from `system.density`.", "",
            "A field the chosen simulator or protocol does not read is not part of the run key; "
            "neither is a field written with its default value.", ""]
    cols = ["| field | type | default | allowed | units | read by | meaning |", "|---|---|---|---|---|---|---|"]
    out = head + ["## top level", ""] + cols + _rows(Scene, "") + [""]
    for name, info in Scene.model_fields.items():
        try:
            model = _section_model(info)
        except TypeError:
            continue
        optional = "optional section" if not info.is_required() else "required section"
        out += [f"## [{name}]", "", f"{optional}.", ""] + cols + _rows(model, name) + [""]
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover
    print(scene_reference(), end="")
