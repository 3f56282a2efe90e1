"""The user documents generated from the code stay in step with it."""

from __future__ import annotations

from pathlib import Path

from granxr.reference import _section_model, scene_reference
from granxr.scene import Scene

ROOT = Path(__file__).resolve().parents[1]


def test_the_scene_reference_page_is_the_model():
    page = (ROOT / "docs" / "scene.md").read_text()
    assert page == scene_reference(), "docs/scene.md is stale: python -m granxr.reference > docs/scene.md"


def test_every_scene_field_has_a_meaning_and_units():
    models = [Scene] + [_section_model(i) for n, i in Scene.model_fields.items()
                        if any(hasattr(a, "model_fields") for a in (getattr(i.annotation, "__args__", None)
                                                                     or (i.annotation,)))]
    missing = [f"{m.__name__}.{n}" for m in models for n, f in m.model_fields.items()
               if not any(hasattr(a, "model_fields") for a in (getattr(f.annotation, "__args__", None)
                                                               or (f.annotation,)))
               and not (f.description and isinstance(f.json_schema_extra, dict) and "units" in f.json_schema_extra)]
    assert not missing, f"fields without description or units: {missing}"
    assert len(models) == 11  # Scene and its ten sections
