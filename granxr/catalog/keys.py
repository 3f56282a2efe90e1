"""Run keys: how the catalog names a run, and the re-keying of a catalog written under another
rule.

The run key (:func:`run_key`) names the run in the catalog. It hashes the
physics, the scene *as the chosen simulator uses it* (the rule, exactly):

Contract::

    run_key(scene, simulator=None) -> str     # 16 hex digits (KEY_LENGTH)
    keyed(scene, simulator=None) -> dict      # what the key hashes
    unread(scene, simulator=None) -> [str]    # the fields it sets that the run ignores, and why
    key_rule() -> (rule, sections per simulator)   # what the names in runs/ depend on
    keys_file_current(cat) -> bool; write_keys_file(cat)   # .keys.json

The sections a simulator reads come from :mod:`granxr.plugins` here, above the scene: the scene
itself knows nothing of the simulators. Re-keying a catalog: :mod:`granxr.catalog.rekey`.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import uuid
from typing import TYPE_CHECKING, Any

from granxr import plugins
from granxr.scene import PRESENCE_SECTIONS, PROTOCOL_FIELDS, Scene, parse_source, source_identity

if TYPE_CHECKING:
    from granxr.catalog.core import Catalog

log = logging.getLogger(__name__)

#: the rule of the names in runs/: bumped when it changes (stores are then renamed, never deleted)
KEY_SCHEME = 2
KEYS_FILE = ".keys.json"


def _simulator_sections(simulator: Any) -> tuple[str, frozenset[str]]:
    """(name, sections) of a simulator given as a name, a class or an instance."""
    if isinstance(simulator, str):
        cls = plugins.simulator_class(simulator)
        return simulator, (cls or plugins.Simulator).sections
    return str(simulator.name), frozenset(simulator.sections)


def keyed(scene: Scene, simulator: Any = None) -> dict[str, Any]:
    """What the run key hashes (rule in the module docstring): the scene as ``simulator`` (a
    name, class or instance; default ``scene.simulator``) uses it, defaults omitted."""
    name, sections = _simulator_sections(scene.simulator if simulator is None else simulator)
    data = scene.model_dump(mode="json", exclude_defaults=True)
    out: dict[str, Any] = {"seed": scene.seed, "simulator": name}
    for section, fields in data.items():
        if not isinstance(fields, dict) or section not in sections:
            continue
        if section == "protocol":
            used = PROTOCOL_FIELDS[scene.protocol.kind]
            fields = {k: v for k, v in fields.items() if k in used}
        if section == "initial" and "from" in fields:  # the state's identity, not its path; v2 unused
            fields = {"from": source_identity(parse_source(fields["from"]))}
        if fields or section in PRESENCE_SECTIONS:
            out[section] = fields
    return out


class UnusedFieldWarning(UserWarning):
    """A scene sets a field its run does not read (the run key leaves it out)."""


def unread(scene: Scene, simulator: Any = None) -> list[str]:
    """One line per field or section ``scene`` sets that its run by ``simulator`` does not read,
    saying why: the very fields :func:`keyed` leaves out of the key."""
    name, sections = _simulator_sections(scene.simulator if simulator is None else simulator)
    out = []
    for section in sorted(scene.model_fields_set):
        value = getattr(scene, section, None)
        if value is None or not hasattr(value, "model_dump"):
            continue
        chosen = set(value.model_dump(exclude_defaults=True))  # a default changes nothing
        if section not in sections:
            out.append(f"[{section}] is ignored: simulator {name!r} does not read it")
        elif section == "protocol":
            used = PROTOCOL_FIELDS[scene.protocol.kind]
            out += [f"protocol.{f} is ignored: protocol.kind = {scene.protocol.kind!r} reads only "
                    f"{', '.join(sorted(used))}" for f in sorted(chosen - used)]
        elif section == "initial" and scene.initial.from_ is not None and "v2" in chosen:
            out.append("initial.v2 is ignored: the run starts from the velocities of initial.from")
    return out


#: hex digits of a run key
KEY_LENGTH = 16


def run_key(scene: Scene, simulator: Any = None) -> str:
    """The 16-hex-digit run key of ``scene`` run by ``simulator`` (a name, class or instance;
    default ``scene.simulator``, resolved through :mod:`granxr.plugins`; an unknown simulator
    reads the :class:`granxr.plugins.Simulator` default sections)."""
    text = json.dumps(keyed(scene, simulator), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:KEY_LENGTH]


def key_rule() -> tuple[dict[str, Any], dict[str, list[str]]]:
    """What the names in runs/ depend on: (the key scheme, the default sections and the
    protocol fields each protocol reads; the sections each installed simulator reads)."""
    rule = {"key_scheme": KEY_SCHEME, "default_sections": sorted(plugins.Simulator.sections),
            "protocol_fields": {k: sorted(v) for k, v in PROTOCOL_FIELDS.items()}}
    return rule, {name: sorted(cls.sections) for name, cls in plugins.list_simulators(warn=False).items()}

def read_keys_file(cat: Catalog) -> dict[str, Any]:
    try:
        data = json.loads((cat.root / KEYS_FILE).read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}

def write_keys_file(cat: Catalog) -> None:
    """Record the key rule the names follow; simulators recorded by another installation
    (not installed here) are kept, so environments with other plugins share a catalog."""
    rule, sims = key_rule()
    old = read_keys_file(cat)
    if all(old.get(k) == v for k, v in rule.items()) and isinstance(old.get("simulators"), dict):
        sims = {**old["simulators"], **sims}
    tmp = cat.root / f"{KEYS_FILE}.{uuid.uuid4().hex[:8]}"
    tmp.write_text(json.dumps({**rule, "simulators": sims}, sort_keys=True, indent=1))
    os.replace(tmp, cat.root / KEYS_FILE)

def keys_file_current(cat: Catalog) -> bool:
    """The names follow the current rule for every simulator installed here."""
    rule, sims = key_rule()
    old = read_keys_file(cat)
    recorded = old.get("simulators")
    if not isinstance(recorded, dict) or any(old.get(k) != v for k, v in rule.items()):
        return False
    return all(recorded.get(name, rule["default_sections"]) == sections
               for name, sections in sims.items())
