"""The layers import downwards only: the simulators never import the analyses (the theory both
need is granxr.theory, below both), and no module outside the analyses imports their private
modules."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def imported(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return names


def test_simulators_import_no_analyses():
    bad = {str(p.relative_to(ROOT)): sorted(n for n in imported(p) if n.startswith("granxr.analyses"))
           for p in (ROOT / "simulators").rglob("*.py")}
    assert {k: v for k, v in bad.items() if v} == {}


def test_no_private_analysis_module_is_imported_from_outside():
    outside = list((ROOT / "granxr").rglob("*.py")) + list((ROOT / "simulators").rglob("*.py"))
    bad = {str(p.relative_to(ROOT)): sorted(n for n in imported(p) if n.startswith("granxr.analyses._"))
           for p in outside}
    assert {k: v for k, v in bad.items() if v} == {}


def test_nothing_below_the_study_imports_it():
    below = [p for d in ("granxr", "simulators", "analyses") for p in (ROOT / d).rglob("*.py")]
    bad = {str(p.relative_to(ROOT)): sorted(n for n in imported(p) if n.startswith("granxr.study"))
           for p in below if p.name != "cli.py"}  # the command line runs the study
    assert {k: v for k, v in bad.items() if v} == {}


def test_the_theory_keeps_its_analyses_name():
    import granxr.analyses.theory as old
    from granxr import theory

    assert old is theory and theory.chi_henderson(0.0) == 1.0


def test_the_scene_is_below_the_plugins_and_the_catalog():
    # the run key (granxr.catalog.keys) asks the plugins for their sections: the scene never
    # imports the plugins, and only its Scene.key convenience reaches the catalog (at call time)
    scene = ROOT / "granxr" / "scene.py"
    assert not {n for n in imported(scene) if n.startswith("granxr.plugins")}
    top = ast.parse(scene.read_text()).body
    top_level = {n.module for n in top if isinstance(n, ast.ImportFrom) and n.module}
    assert not {n for n in top_level if n.startswith(("granxr.catalog", "granxr.plugins"))}
    plugins = ast.parse((ROOT / "granxr" / "plugins.py").read_text()).body
    runtime = {n.module for n in plugins if isinstance(n, ast.ImportFrom) and n.module}
    assert not {n for n in runtime if n.startswith("granxr.catalog")}
