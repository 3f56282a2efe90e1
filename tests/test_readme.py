"""The README's examples run as written: its CLI block in bash, then its Python block, in a
fresh folder that holds only the shipped scenes and sweeps (`catalog/scenes`, `catalog/sweeps`),
so that the default catalog `./catalog` starts empty; the Python block as an interactive session
runs it (`python -c`). Each command must succeed and print no
traceback."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _block(after: str, lang: str) -> str:
    """The first fenced ``lang`` block after the line starting with ``after``."""
    text = (ROOT / "README.md").read_text()
    m = re.search(rf"^{re.escape(after)}.*?^```{lang}\n(.*?)^```", text, re.S | re.M)
    assert m, f"README has no {lang} block after {after!r}"
    return m.group(1)


@pytest.fixture
def fresh(tmp_path):
    for part in ("scenes", "sweeps"):
        shutil.copytree(ROOT / "catalog" / part, tmp_path / "catalog" / part)
    env = {k: v for k, v in os.environ.items() if k != "GRANXR_CATALOG"}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"  # this granxr
    return tmp_path, env


def _ok(out: subprocess.CompletedProcess, what: str) -> None:
    assert out.returncode == 0, f"{what} failed ({out.returncode}):\n{out.stdout[-3000:]}\n{out.stderr[-3000:]}"
    assert "Traceback" not in out.stderr, out.stderr[-3000:]


@pytest.mark.slow
def test_the_readme_cli_then_python_blocks_run_as_written(fresh):
    cwd, env = fresh
    cli = _block("CLI", "bash")
    assert "granxr sweep catalog/sweeps/boundaries.toml" in cli
    out = subprocess.run(["bash", "-euo", "pipefail", "-c", cli], cwd=cwd, env=env, capture_output=True,
                         text=True, timeout=900)
    _ok(out, "the README's CLI block")
    assert "1 note(s), tags: check" in out.stdout and "0 problem(s)" in out.stdout
    assert re.search(r"imported run\.dump: \d+ disks", out.stdout) and "removed " in out.stdout

    py = _block("Python", "python")
    # as typed into an interactive session (a notebook, `python -c`): its workers import no main file
    out = subprocess.run([sys.executable, "-c", py], cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    _ok(out, "the README's Python block")

    import granxr

    cat = granxr.Catalog(cwd / "catalog")
    sweep = cat.open_sweep("boundaries")
    assert dict(sweep.sizes)["boundary.kind"] == 2 and dict(sweep.sizes)["system.box"] == 5
    assert len(cat.broken) == 0 and not list((cwd / "catalog" / ".tmp").glob("*"))
