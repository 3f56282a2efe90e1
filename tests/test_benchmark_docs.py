"""docs/benchmarks.md is written by the benchmark scripts (benchmarks/_docs.py): the section
writer replaces exactly its block, and every table of the page lies in a block that a script
with ``--docs`` writes."""
from __future__ import annotations

import ast
import importlib.util
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "benchmarks"
PAGE = ROOT / "docs" / "benchmarks.md"
MARKER = re.compile(r"^<!-- (begin|end) (\S+) -->[ \t]*$")


def _load_docs():
    spec = importlib.util.spec_from_file_location("_benchmark_docs", BENCH / "_docs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


D = _load_docs()

BEFORE = ("# Title\r\n\r\nsome text | with a bar\n\n<!-- begin one -->\nold table\n| a | b |\n"
          "<!-- end one -->\n\nbetween  \n<!-- begin two -->\nkeep me\n<!-- end two -->\ntail without newline")


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "page.md"
    p.write_bytes(text.encode())
    return p


def test_replaces_exactly_its_block(tmp_path):
    p = _write(tmp_path, BEFORE)
    body = D.table(["x", "y"], [(1, 2.5), ("a|b", "")])
    D.write_section("one", "python benchmarks/one.py --docs", body, path=p)
    after = p.read_bytes().decode()
    head, rest = BEFORE.split("<!-- begin one -->\n", 1)
    _, tail = rest.split("<!-- end one -->", 1)
    assert after.startswith(head + "<!-- begin one -->\n")
    assert after.endswith("<!-- end one -->" + tail)  # the rest byte for byte, \r\n included
    inner = after[len(head + "<!-- begin one -->\n"):-len("<!-- end one -->" + tail)]
    assert "old table" not in inner
    assert "`python benchmarks/one.py --docs`" in inner
    assert re.search(r"\b\d{4}-\d{2}-\d{2} \(UTC\)", inner)
    assert f"{D.os.cpu_count()} cores" in inner and "Python 3." in inner and "numba" in inner
    assert D.revision() in inner  # the commit measured ("" outside a git checkout)
    assert inner.endswith("| x | y |\n|---|---|\n| 1 | 2.5 |\n| a\\|b |  |\n")


def test_adds_a_missing_section_at_the_end(tmp_path):
    p = _write(tmp_path, BEFORE)
    D.write_section("three:part", "python benchmarks/three.py --docs", "body", path=p)
    after = p.read_bytes().decode()
    assert after.startswith(BEFORE + "\n\n<!-- begin three:part -->\n")
    assert after.endswith("\nbody\n<!-- end three:part -->\n")
    new = tmp_path / "new" / "page.md"  # no file yet
    D.write_section("a", "cmd", "b", path=new)
    assert new.read_text().startswith("<!-- begin a -->\n")


def test_idempotent(tmp_path):
    p = _write(tmp_path, BEFORE)
    D.write_section("two", "cmd --docs", "| t |\n|---|\n| 1 |\n", path=p)
    once = p.read_bytes()
    D.write_section("two", "cmd --docs", "| t |\n|---|\n| 1 |\n", path=p)
    assert p.read_bytes() == once
    D.write_section("one", "cmd --docs", "other", path=p)
    D.write_section("one", "cmd --docs", "other", path=p)
    assert p.read_bytes().decode().count("<!-- begin one -->") == 1


def test_refuses_a_broken_block(tmp_path):
    p = _write(tmp_path, "<!-- begin one -->\nno end\n")
    with pytest.raises(ValueError):
        D.write_section("one", "cmd", "body", path=p)
    p = _write(tmp_path, "<!-- begin one -->\n<!-- end one -->\n<!-- begin one -->\n<!-- end one -->\n")
    with pytest.raises(ValueError):
        D.write_section("one", "cmd", "body", path=p)
    assert p.read_text().count("begin one") == 2  # left as it was


def test_command_line_names_the_script_and_the_granxr_variables():
    cmd = D.command_line([str(BENCH / "event_driven.py"), "--docs"],
                         {"GRANXR_BENCH_CPU": "1", "HOME": "/root"})
    assert cmd == "GRANXR_BENCH_CPU=1 python benchmarks/event_driven.py --docs"
    cmd = D.command_line([str(BENCH / "catalog.py"), "--existing", "/scratch/big/catalog", "--dir",
                          str(BENCH.parent / "catalog"), "--docs"], {})
    assert cmd == "python benchmarks/catalog.py --existing PATH --dir " + shlex.quote(str(BENCH.parent / "catalog")) + " --docs"


def _sections(lines):
    """[(name, first line, last line)] of the page's marked blocks (checked well nested)."""
    out, open_ = [], None
    for i, line in enumerate(lines):
        m = MARKER.match(line)
        if not m:
            continue
        kind, name = m.groups()
        if kind == "begin":
            assert open_ is None, f"line {i + 1}: section {name} begins inside {open_[0]}"
            open_ = (name, i)
        else:
            assert open_ is not None and open_[0] == name, f"line {i + 1}: end of {name} not opened"
            out.append((open_[0], open_[1], i))
            open_ = None
    assert open_ is None, f"section {open_[0]} not closed"
    return out


def _accepts_docs(script: Path) -> bool:
    """Whether the script's argparse has a ``--docs`` option (read from its source)."""
    for node in ast.walk(ast.parse(script.read_text())):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                and node.func.attr == "add_argument"
                and any(isinstance(a, ast.Constant) and a.value == "--docs" for a in node.args)):
            return True
    return False


def test_every_section_of_the_page_names_a_script_with_docs():
    lines = PAGE.read_text().splitlines()
    sections = _sections(lines)
    names = [s[0] for s in sections]
    assert names and len(names) == len(set(names)), names
    for name in names:
        script = BENCH / f"{name.split(':')[0]}.py"
        assert script.is_file(), f"section {name}: no {script.relative_to(ROOT)}"
        assert _accepts_docs(script), f"{script.relative_to(ROOT)} has no --docs option"


def test_every_table_of_the_page_lies_in_a_section():
    lines = PAGE.read_text().splitlines()
    inside = set()
    for _, a, b in _sections(lines):
        inside.update(range(a, b + 1))
    stray = [i + 1 for i, line in enumerate(lines) if line.lstrip().startswith("|") and i not in inside]
    assert not stray, f"docs/benchmarks.md: table lines outside a marked section: {stray}"
