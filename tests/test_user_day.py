"""A user's day (issue 24): a field the run does not read is named with the reason, in one line,
on the command line and in Python."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import granxr
from granxr.catalog.keys import UnusedFieldWarning, unread
from granxr.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "catalog" / "scenes" / "quickstart.toml"


def test_unread_fields_say_why():
    s = Scene.from_toml(QUICK)
    assert unread(s) == []
    why = unread(s.with_overrides({"protocol.trajectories": 10, "time_step.contact_time": 0.001}))
    assert why == ["protocol.trajectories is ignored: protocol.kind = 'stationary' reads only kind",
                   "[time_step] is ignored: simulator 'event-driven' does not read it"]
    assert unread(s.with_overrides({"time_step.contact_time": 0.001}), "time-step") == []


def test_the_cli_warns_in_one_line(tmp_path):
    over = {"run.duration": 1.0, "run.equilibrate": 0.0}
    args = [a for k, v in over.items() for a in ("--set", f"{k}={v}")]
    out = subprocess.run([sys.executable, "-m", "granxr.cli", "run", str(QUICK), "--set", "protocol.trajectories=10",
                          *args, "--catalog", str(tmp_path), "-q"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stderr.strip().splitlines() == [
        "granxr: warning: protocol.trajectories is ignored: protocol.kind = 'stationary' reads only kind"]
    s = Scene.from_toml(QUICK).with_overrides({**over, "protocol.trajectories": 10})
    with pytest.warns(UnusedFieldWarning, match="protocol.trajectories is ignored"):
        ds = granxr.simulate(s, catalog=tmp_path)  # the same run (the key leaves the field out)
    assert ds.attrs["key"] == Scene.from_toml(QUICK).with_overrides(over).key


def test_a_sweep_is_a_named_thing(tmp_path):
    """The README's order: a single run, then a sweep whose grid holds a run of the same box;
    the sweep opens by its name, on its grid's own dims, with only its own runs."""
    scenes = tmp_path / "scenes"
    scenes.mkdir()
    base = QUICK.read_text().replace("duration = 20.0", "duration = 1.0").replace("equilibrate = 5.0",
                                                                                   "equilibrate = 0.0")
    (scenes / "tiny.toml").write_text(base.replace('name = "quickstart"', 'name = "tiny"').replace("seed = 1", "seed = 2"))
    (tmp_path / "single.toml").write_text(base)                     # L = 20, periodic, another seed
    (tmp_path / "walls.toml").write_text('scene = "scenes/tiny.toml"\n[grid]\n"boundary.kind" = ["periodic", '
                                         '"reflecting"]\n"system.box" = [16.0, 20.0]\n')
    cat = tmp_path / "cat"
    for args in (["run", "single.toml"], ["sweep", "walls.toml", "--workers", "1"]):
        out = subprocess.run([sys.executable, "-m", "granxr.cli", *args, "--catalog", str(cat), "-q"],
                             cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
    assert "cat.open_sweep('walls')" in out.stdout
    c = granxr.Catalog(cat)
    assert c.sweeps() == ["walls"] and len(c.index) == 5
    sw = c.open_sweep("walls")
    assert sw.gran.msd().dims[:2] == ("boundary.kind", "system.box")
    assert list(sw["system.box"].values) == [16.0, 20.0] and sw.attrs["seed"] == 2  # not the single run
    narrow = c.open_sweep("walls", **{"system.box": [20.0]})
    assert narrow.sizes["system.box"] == 1 and narrow.sizes["boundary.kind"] == 2
    # by fields: the dotted names and the index columns are one vocabulary
    by_fields = c.open_sweep(**{"boundary.kind": ["periodic", "reflecting"]}, box=16.0)
    assert by_fields.sizes["boundary.kind"] == 2
    idx = c.index  # and the index's columns
    assert list(idx["system.box"]) == list(idx["box"]) and list(idx[["boundary.kind", "seed"]].columns) == [
        "boundary", "seed"]
    with pytest.raises(ValueError, match="no sweep 'wals' in the catalog; sweeps: walls"):
        c.open_sweep("wals")
    with pytest.raises(ValueError, match="can never match: allowed periodic, reflecting, channel, circle"):
        c.search(**{"boundary.kind": "reflectin"})
    out = subprocess.run([sys.executable, "-m", "granxr.cli", "catalog", "list", "--catalog", str(cat), "--json",
                          "--where", "boundary.kind=reflecting", "--where", "system.box=15..17",
                          "--where", "run.energy_ledger=False", "--where", "tracer.radius=none"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    import json

    rows = json.loads(out.stdout)
    assert [(r["boundary"], r["box"]) for r in rows] == [("reflecting", 16.0)]
    out = subprocess.run([sys.executable, "-m", "granxr.cli", "catalog", "list", "--catalog", str(cat),
                          "--where", "run.energy_ledger=maybe"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stderr.strip().splitlines() == [
        "granxr: error: run.energy_ledger = 'maybe' can never match: run.energy_ledger is true or false"]


def _cli(*args, cat):
    return subprocess.run([sys.executable, "-m", "granxr.cli", *args, "--catalog", str(cat)],
                          capture_output=True, text=True, timeout=300)


def test_notes_tags_and_a_deep_verify_name_the_broken_chunk(tmp_path):
    s = Scene.from_toml(QUICK).with_overrides({"run.duration": 2.0, "run.equilibrate": 0.0})
    key = granxr.simulate(s, catalog=tmp_path).attrs["key"]
    out = _cli("catalog", "note", key[:6], "drifts after t = 1", "--tag", "check", "--tag", "paper", cat=tmp_path)
    assert out.returncode == 0 and "1 note(s), tags: check, paper" in out.stdout, out.stderr
    c = granxr.Catalog(tmp_path)
    assert list(c.search(tags="paper")["key"]) == [key] and len(c.search(tags="pape")) == 0
    assert list(c.search(notes="DRIFTS")["key"]) == [key]
    assert c.open(key).attrs["tags"] == ["check", "paper"]
    out = _cli("catalog", "verify", "--deep", cat=tmp_path)
    assert out.returncode == 0 and "0 problem(s)" in out.stdout, out.stdout + out.stderr
    # truncate one chunk file of the positions: found by the deep check, with run and variable
    chunk = max((p for p in (c.path_of(key) / "position").rglob("*") if p.is_file() and p.name != "zarr.json"),
                key=lambda p: p.stat().st_size)
    chunk.write_bytes(chunk.read_bytes()[: chunk.stat().st_size // 2])
    out = _cli("catalog", "verify", cat=tmp_path)
    assert out.returncode == 0  # the shallow check reads no chunk
    out = _cli("catalog", "verify", "--deep", cat=tmp_path)
    assert out.returncode == 1 and f"{key} variable 'position' chunk" in out.stdout, out.stdout
    assert "1 problem(s)" in out.stdout
    # and at compute time, where an analysis reads it: the run, the variable and the block
    from granxr.catalog.store import ChunkError

    with pytest.raises(ChunkError, match=rf"run {key} variable 'position' \(time 0:\d+, particle 0:\d+"):
        granxr.Catalog(tmp_path).open(key).gran.msd().compute()


def test_the_listing_fits_the_terminal(tmp_path):
    import os

    for seed, box in ((1, 16.0), (2, 20.0)):
        s = Scene.from_toml(QUICK).with_overrides({"run.duration": 1.0, "run.equilibrate": 0.0, "seed": seed,
                                                   "system.box": box, "initial.v2": 1.0 + seed})
        granxr.simulate(s, catalog=tmp_path)
    env = {**os.environ, "COLUMNS": "60"}  # not a terminal: only --width fits the table
    run = lambda *a: subprocess.run([sys.executable, "-m", "granxr.cli", "catalog", "list", "--catalog", str(tmp_path),
                                     *a], capture_output=True, text=True, timeout=120, env=env)
    assert "more column(s)" not in run().stdout
    out = run("--width", "60")
    assert out.returncode == 0, out.stderr
    table = [ln for ln in out.stdout.splitlines() if not ln.startswith("(")]
    assert max(map(len, table)) <= 60 and table[0].split()[:3] == ["key", "name", "status"]
    assert "more column(s)" in out.stdout and "NaN" not in out.stdout
    narrow = run("--columns", "system.box,initial.v2").stdout.splitlines()
    assert narrow[0].split() == ["key", "box", "v2"] and len(narrow) == 3
    wide = run("--all").stdout.splitlines()
    assert len(wide[0]) > 200 and "more column" not in "\n".join(wide)
