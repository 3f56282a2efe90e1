"""CLI end to end in subprocesses: run with overrides into a catalog, list, show, simulators,
help on every command, catalog root resolution."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from granxr.catalog import Catalog, open_catalog

REPO = Path(__file__).resolve().parents[1]
QUICK = REPO / "catalog" / "scenes" / "quickstart.toml"
DUMP = REPO / "tests" / "data" / "lammps" / "periodic.dump"


def granxr(*args, env=None, cwd=None):
    return subprocess.run([sys.executable, "-m", "granxr.cli", *args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=600)


def test_run_list_show(tmp_path):
    cat = tmp_path / "cat"
    out = granxr("run", str(QUICK), "--catalog", str(cat), "--set", "run.duration=1.0",
                 "--set", "run.equilibrate=0.2", "--set", "seed=4", "--set", "system.box=12.0")
    assert out.returncode == 0, out.stderr
    key = out.stdout.split()[0]
    (row,) = Catalog(cat).index.itertuples()
    assert row.key == key and row.box == 12.0 and row.seed == 4 and row.duration == 1.0
    listing = granxr("catalog", "list", "--catalog", str(cat))
    assert listing.returncode == 0 and key in listing.stdout
    show = granxr("catalog", "show", key, "--catalog", str(cat))
    assert show.returncode == 0 and '"seed": 4' in show.stdout and "position" in show.stdout
    # a second run of the same scene reuses the complete run
    again = granxr("run", str(QUICK), "--catalog", str(cat), "--set", "run.duration=1.0",
                   "--set", "run.equilibrate=0.2", "--set", "seed=4", "--set", "system.box=12.0")
    assert again.returncode == 0 and again.stdout.split()[0] == key
    assert f"reused {key[:8]}" in again.stdout and "computed" in again.stdout
    assert f"computed {key[:8]}" in out.stdout and "reused" not in out.stdout
    assert len(Catalog(cat).index) == 1


def test_simulators_and_help():
    out = granxr("simulators")
    assert out.returncode == 0 and "event-driven" in out.stdout and "walls" in out.stdout
    for args in (["--help"], ["run", "--help"], ["catalog", "--help"], ["catalog", "list", "--help"],
                 ["catalog", "show", "--help"], ["catalog", "reindex", "--help"], ["simulators", "--help"]):
        h = granxr(*args)
        assert h.returncode == 0 and "usage" in h.stdout, args


@pytest.mark.parametrize("args,needle", [
    (["run", str(QUICK), "--set", "boundary.kind=helical"], "boundary.kind"),
    (["run", str(QUICK), "--set", "nosuchfield"], "SECTION.FIELD=VALUE"),
    (["run", str(QUICK), "--simulator", "nope"], "unknown simulator"),
    (["run", str(QUICK), "--set", "system.radius=-2"], "system.radius"),
    (["catalog", "show", "0000"], "no complete run"),
    (["frobnicate"], "invalid choice"),
    (["run", "NOT_UTF8"], "NOT_UTF8.toml: not a TOML scene file: byte 8 is not UTF-8"),
    (["import", "lammps", str(DUMP), "--dt", "0.005", "--radius", "1=0.5,2=abc"], "--radius '1=0.5,2=abc': 'abc' is not a number"),
    (["import", "lammps", str(DUMP), "--dt", "0", "--radius", "0.5"], "dt: the run's timestep must be a finite number > 0"),
    (["import", "lammps", str(DUMP), "--dt", "0.005", "--radius", "-0.5"], "radius: every disk's radius must be"),
])
def test_bad_input_one_line(tmp_path, args, needle):
    if "NOT_UTF8" in args:
        (tmp_path / "NOT_UTF8.toml").write_bytes(b'name = "\xff\xfe"\n')
        args = [str(tmp_path / "NOT_UTF8.toml") if a == "NOT_UTF8" else a for a in args]
    out = granxr(*args, "--catalog", str(tmp_path)) if args[0] != "frobnicate" else granxr(*args)
    assert out.returncode == 2
    err = out.stderr.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err


def test_catalog_root_resolution(tmp_path, monkeypatch):
    monkeypatch.delenv("GRANXR_CATALOG", raising=False)
    monkeypatch.chdir(tmp_path)
    assert open_catalog().root == Path("catalog")
    monkeypatch.setenv("GRANXR_CATALOG", str(tmp_path / "envcat"))
    assert open_catalog().root == tmp_path / "envcat"
    assert open_catalog(tmp_path / "arg").root == tmp_path / "arg"
    env = dict(os.environ, GRANXR_CATALOG=str(tmp_path / "envcat"))
    out = granxr("catalog", "list", env=env)
    assert out.returncode == 0 and "envcat" in out.stdout


def test_reindex_old_scheme_catalog_then_reuse_and_keep_outdated(tmp_path):
    cat = tmp_path / "cat"
    args = ["run", str(QUICK), "--catalog", str(cat), "--set", "run.duration=1.0",
            "--set", "run.equilibrate=0.2", "--set", "system.box=12.0"]
    out = granxr(*args)
    assert out.returncode == 0, out.stderr
    key = out.stdout.split()[0]
    # turn it into a store of the first key scheme (whole canonical scene hashed, name included)
    store = Catalog(cat).path_of(key)
    meta = json.loads((store / "zarr.json").read_text())
    old = hashlib.sha256(meta["attributes"]["scene"].encode()).hexdigest()[:16]
    assert old != key
    meta["attributes"]["key"] = old
    (store / "zarr.json").write_text(json.dumps(meta))
    os.rename(store, store.with_name(f"{old}.zarr"))
    (cat / ".keys.json").unlink()
    re = granxr("catalog", "reindex", "--catalog", str(cat))
    assert re.returncode == 0, re.stderr
    assert f"{old} -> {key}  renamed" in re.stdout and "1 store(s) re-keyed" in re.stdout
    mtime = os.path.getmtime(store / "zarr.json")
    # reused, under another name too: not recomputed
    again = granxr(*args, "--set", 'name="renamed"')
    assert again.returncode == 0 and again.stdout.split()[0] == key
    assert f"reused {key[:8]}" in again.stdout and "computed" in again.stdout
    assert f"computed {key[:8]}" in out.stdout and "reused" not in out.stdout
    assert os.path.getmtime(store / "zarr.json") == mtime
    attrs = json.loads((store / "zarr.json").read_text())["attributes"]
    assert attrs["wall_time_s"] == meta["attributes"]["wall_time_s"] and attrs["previous_key"] == old
    listing = granxr("catalog", "list", "--catalog", str(cat))
    assert listing.returncode == 0 and key in listing.stdout and "quickstart" in listing.stdout
    assert "current" in listing.stdout
    # a run of an older simulator version: listed as such, recomputed, the old store kept
    attrs["simulator_version"] = "0"
    meta["attributes"] = attrs
    (store / "zarr.json").write_text(json.dumps(meta))
    assert "outdated" in granxr("catalog", "list", "--catalog", str(cat)).stdout
    rerun = granxr(*args)
    assert rerun.returncode == 0 and rerun.stdout.split()[0] == key
    listing = granxr("catalog", "list", "--catalog", str(cat)).stdout
    kept = cat / "outdated" / f"{key}.v0.zarr"
    assert f"OUTDATED {key}  event-driven v0  quickstart: {kept}" in listing
    assert json.loads((kept / "zarr.json").read_text())["attributes"] == attrs
    assert len(Catalog(cat).index) == 1


def test_catalog_list_filters_formats_and_key_prefixes(tmp_path, capsys):
    from granxr.cli import main

    cat = tmp_path / "cat"
    base = ["run", str(QUICK), "--catalog", str(cat), "--no-progress", "--set", "run.duration=0.5",
            "--set", "run.equilibrate=0.0", "--set", "system.box=10.0"]
    for seed in (1, 2):
        for kind in ("periodic", "reflecting"):
            assert main([*base, "--set", f"seed={seed}", "--set", f"boundary.kind={kind}"]) == 0
    capsys.readouterr()
    # the listing shows what differs between the runs, not the fields they share
    assert main(["catalog", "list", "--catalog", str(cat)]) == 0
    header = capsys.readouterr().out.splitlines()[0].split()
    assert {"key", "name", "boundary", "seed"} <= set(header) and "box" not in header
    assert main(["catalog", "list", "--catalog", str(cat), "--where", "boundary=reflecting",
                 "--where", "seed=2", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 1 and rows[0]["boundary"] == "reflecting" and rows[0]["seed"] == 2
    assert main(["catalog", "list", "--catalog", str(cat), "--csv"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 5 and lines[0].startswith("key,")
    # `show` takes a unique prefix of a key, like git; an ambiguous or unknown one is one line
    key = rows[0]["key"]
    assert main(["catalog", "show", key[:6], "--catalog", str(cat)]) == 0
    assert f'"key": "{key}"' in capsys.readouterr().out
    assert main(["catalog", "show", "", "--catalog", str(cat)]) == 2
    assert main(["catalog", "show", "zzzz", "--catalog", str(cat)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 2 and "no complete run whose key starts with 'zzzz'" in err


def test_catalog_table_prints_every_value_aligned():
    """catalog list's table: one line a row, columns right-aligned, each cell reads back as its
    value (%g floats, -0.0 kept apart from 0.0, a missing value as "-", float32, text, integers)."""
    import numpy as np
    import pandas as pd

    from granxr.cli import _table

    df = pd.DataFrame({"key": ["a1", "b22", "c333", "d4", "e5"],
                       "x": [1.5, float("nan"), -0.0, 0.0, 1e-7],
                       "n": [1, 20, 300, 4, 5],
                       "f32": np.array([0.25, 2, 3, 4, 5], dtype=np.float32)})
    lines = _table(df).splitlines()
    assert len(lines) == len(df) + 1 and len({len(line) for line in lines}) == 1
    assert lines[0].split() == list(df.columns)
    cells = [line.split() for line in lines[1:]]
    assert [c[0] for c in cells] == list(df["key"])
    x = [float("nan") if c[1] == "-" else float(c[1]) for c in cells]
    assert x[0] == 1.5 and np.isnan(x[1]) and np.signbit(x[2]) and not np.signbit(x[3]) and x[4] == 1e-7
    assert [int(c[2]) for c in cells] == list(df["n"]) and [float(c[3]) for c in cells] == [0.25, 2, 3, 4, 5]


def test_verbose_quiet_and_the_library_log(tmp_path, caplog):
    """-v logs each step on stderr, -q only results and errors; INFO by default (a sweep's plan);
    the library logs to the "granxr" logger without configuring it."""
    import logging

    import granxr as gx

    cat = str(tmp_path / "cat")
    small = ["--set", "run.duration=0.5", "--set", "run.equilibrate=0.1", "--set", "system.box=10.0"]
    loud = granxr("run", str(QUICK), "--catalog", cat, *small, "-v")
    assert loud.returncode == 0 and "granxr: computing " in loud.stderr and "granxr: computed " in loud.stderr
    key = loud.stdout.split()[0]
    quiet = granxr("-q", "run", str(QUICK), "--catalog", cat, *small)
    assert quiet.returncode == 0 and quiet.stderr == "" and quiet.stdout.split()[0] == key
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scene = "{QUICK}"\n[grid]\nseed = [0]\n[set]\n"system.box" = 10.0\n'
                     '"run.duration" = 0.5\n"run.equilibrate" = 0.1\n')
    plain = granxr("sweep", str(sweep), "--catalog", cat)
    assert plain.returncode == 0 and "granxr: sweep: 1 scenes, 0 already complete" in plain.stderr
    assert "granxr: sweep: 1 runs to compute on tcp://" in plain.stderr and "dask dashboard: http" in plain.stderr
    assert granxr("sweep", str(sweep), "--catalog", cat, "--quiet").stderr == ""
    assert "granxr: sweep: 1 scenes, 1 already complete" in granxr("sweep", str(sweep), "--catalog", cat).stderr
    assert granxr("run", str(QUICK), "-v", "-q").returncode == 2       # one or the other

    assert any(isinstance(h, logging.NullHandler) for h in logging.getLogger("granxr").handlers)
    with caplog.at_level(logging.DEBUG, logger="granxr"):
        scene = gx.Scene.from_toml(QUICK).with_overrides({"run.duration": 0.5, "run.equilibrate": 0.1,
                                                           "system.box": 10.0})
        gx.simulate(scene, catalog=cat)
    assert any(r.name == "granxr" and r.getMessage().startswith(f"reused {key}") for r in caplog.records)


def test_a_closed_pipe_is_quiet_and_messages_keep_their_quotes(tmp_path):
    """`granxr catalog list --json | head`: the reader closes the pipe before granxr writes;
    granxr exits 0 with nothing on stderr. An error message that ends in a quoted name keeps
    its closing quote."""
    cat = tmp_path / "cat"
    assert granxr("run", str(QUICK), "--catalog", str(cat), "--set", "run.duration=0.5",
                  "--set", "run.equilibrate=0.1", "--set", "system.box=8.0").returncode == 0
    r, w = os.pipe()
    os.close(r)  # the reader is gone before granxr writes a byte
    with os.fdopen(w, "wb") as out:
        p = subprocess.run([sys.executable, "-m", "granxr.cli", "catalog", "list", "--json", "--catalog", str(cat)],
                           stdout=out, stderr=subprocess.PIPE, text=True, timeout=600)
    assert p.returncode == 0 and p.stderr == ""
    err = granxr("catalog", "show", "zz", "--catalog", str(cat)).stderr.strip()
    assert err.startswith("granxr: error:") and err.count("'") % 2 == 0, err


def test_catalog_rm_resolves_every_key_first_then_removes(tmp_path):
    """`granxr catalog rm KEY…`: unique prefixes; one unknown name removes nothing; then the runs
    go and the others stay."""
    cat = tmp_path / "cat"
    keys = []
    for seed in (1, 2, 3):
        out = granxr("run", str(QUICK), "--catalog", str(cat), "--set", "run.duration=0.5",
                     "--set", "run.equilibrate=0.1", "--set", "system.box=8.0", "--set", f"seed={seed}")
        assert out.returncode == 0, out.stderr
        keys.append(out.stdout.split()[0])
    bad = granxr("catalog", "rm", keys[0][:8], "zz", "--catalog", str(cat))
    assert bad.returncode == 2 and "zz" in bad.stderr and len(Catalog(cat).index) == 3
    ok = granxr("catalog", "rm", keys[0][:8], keys[1], "--catalog", str(cat))
    assert ok.returncode == 0 and ok.stdout.split() == ["removed", keys[0], "removed", keys[1]]
    assert list(Catalog(cat).index["key"]) == [keys[2]]
