"""Speed of the catalog's index with many runs (not a test).

    python benchmarks/catalog.py [--runs N] [--quick] [--dir DIR] [--keep] [--existing ROOT] [--docs]

Builds a catalog in a temporary folder (``--dir``: there; ``--keep``: left on disk): three small
real runs (``granxr.simulate``, event-driven, tiny periodic scenes of box 8, 9 and 10), then
stores made by hard-linking the chunk files of one of them under new keys, each with its own
``zarr.json`` whose attrs ``key``, ``scene`` and ``seed`` are rewritten (distinct seeds; the name
is the scene's run key, so nothing needs re-keying). At 2×10^4 stores, then at N (default 10^5;
``--quick``: 2×10^4 only), it prints wall times (``time.perf_counter``) of:

  * cold rebuild: ``Catalog.reindex()`` with no index on disk: every store read, progress bar
    on stderr;
  * ``index``, warm: a new ``Catalog`` object (index.sqlite and index.pkl on disk), best of 3,
    and again on the same object (its table in memory);
  * ``search(box=(8.5, 9.5))``, warm, new ``Catalog`` object;
  * ``index`` after one more real run was committed (the table patched, not rebuilt);
  * ``index`` with index.pkl deleted (the table assembled from index.sqlite);
  * ``index`` with ``verify=True`` (every store's zarr.json stat-ed, as reads do up to
    ``VERIFY_MAX_STORES`` stores);
  * ``granxr catalog list`` in a subprocess (output discarded): the first after a change (the
    table read and formatted, ``list.cache`` written), then warm (best of 5, from ``list.cache``),
    and ``--verify`` (never cached); and, for
    reference, the same interpreter starting and importing granxr, and importing only numpy,
    pandas and pydantic (what any granxr command imports), and one ``os.listdir`` of ``runs/``.

Targets at 10^5 runs: ``index`` and ``search``, warm, on a new ``Catalog`` object, and
``granxr catalog list``, warm, each under 1 s.

``--docs`` writes one table per catalog size measured into docs/benchmarks.md
(``benchmarks/_docs.py``): section ``catalog:N`` (``catalog:20000``, ``catalog:100000``).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import granxr
from granxr.catalog import INDEX_CACHE, INDEX_FILE, RACY_NS, Catalog
from granxr.plugins import get_simulator
from granxr.catalog.keys import run_key
from granxr.scene import Scene

T = TypeVar("T")
BOXES = (8.0, 9.0, 10.0)
SMALL = 20_000
TARGET_INDEX = 1.0  # s, index warm on a new Catalog object


def tiny(box: float, seed: int) -> Scene:
    return Scene.model_validate({
        "name": f"bench-L{box:g}", "seed": seed,
        "system": {"box": box, "packing_fraction": 0.2, "radius": 0.5},
        "boundary": {"kind": "periodic"},
        "run": {"equilibrate": 0.5, "duration": 1.0, "sample_every": 0.1}})


class Cloner:
    """Makes stores in ``runs/`` out of a real one: its folders made anew, its chunk files
    hard-linked, its zarr.json rewritten with another scene."""

    def __init__(self, cat: Catalog, template: Path):
        self.cat = cat
        self.meta = json.loads((template / "zarr.json").read_text())
        self.scene = Scene.model_validate_json(self.meta["attributes"]["scene"])
        self.sim = get_simulator(self.scene.simulator)
        self.dirs, self.files = [], []
        for d, subdirs, files in os.walk(template):
            rel = os.path.relpath(d, template)
            if rel != ".":
                self.dirs.append(rel)
            self.files += [(os.path.join(d, f), os.path.join(rel, f)) for f in files
                           if not (rel == "." and f == "zarr.json")]

    def clone(self, seed: int) -> str:
        scene = self.scene.with_overrides({"seed": seed})
        key = run_key(scene, self.sim)
        dest = self.cat.path_of(key)
        tmp = self.cat.tmp_dir / f"bench-{key}.zarr"  # built aside, renamed in: no half store in runs/
        tmp.mkdir(parents=True)
        for rel in self.dirs:
            os.mkdir(tmp / rel)
        for src, rel in self.files:
            os.link(src, tmp / rel)
        meta = dict(self.meta)
        meta["attributes"] = {**self.meta["attributes"], "key": key, "scene": scene.to_json(),
                              "seed": seed}
        (tmp / "zarr.json").write_text(json.dumps(meta, indent=2))
        os.rename(tmp, dest)
        return key


def timed(fn: Callable[[], T], repeat: int = 1) -> tuple[float, T]:
    """(best wall time of ``repeat`` calls, the last call's result)."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out  # repeat >= 1


def wall(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def drop_index(root: Path) -> None:
    for name in (INDEX_FILE, f"{INDEX_FILE}-wal", f"{INDEX_FILE}-shm", INDEX_CACHE):
        (root / name).unlink(missing_ok=True)


def measure(root: Path, n_runs: int, next_seed: int, rebuild: bool = True) -> list[tuple[str, str, str]]:
    """Prints the figures; returns them as table rows (figure, wall time, target)."""
    print(f"\n== {n_runs} runs in {root}", flush=True)
    rows = []

    def row(what: str, dt: float, extra: str = "", target: str = "") -> None:
        rows.append((what, f"{dt:.3f} s" + (f" ({extra})" if extra else ""), target))

    if not rebuild:
        rows.append(("cold rebuild (`reindex`, no index on disk, every store read)",
                     "not measured (`--existing`: a catalog built before)", ""))
    if rebuild:
        drop_index(root)
        dt, moves = timed(lambda: Catalog(root).reindex())
        assert moves == [], moves
        print(f"cold rebuild (Catalog.reindex, no index on disk, every store read): {dt:8.2f} s "
              f"({dt / n_runs * 1e6:.0f} µs a store)", flush=True)
        row("cold rebuild (`reindex`, no index on disk, every store read)", dt, f"{dt / n_runs * 1e6:.0f} µs a store")
    dt, idx = timed(lambda: Catalog(root).index, repeat=3)
    assert len(idx) == n_runs, (len(idx), n_runs)
    print(f"index, warm, new Catalog object (best of 3):                    {dt:8.3f} s")
    row("`index`, warm, new `Catalog` object (best of 3)", dt, target=f"< {TARGET_INDEX:g} s")
    cat = Catalog(root)
    cat.index
    dt, _ = timed(lambda: cat.index, repeat=3)
    print(f"index, warm, same Catalog object (best of 3):                   {dt:8.3f} s")
    row("`index`, warm, the same object (its table in memory; best of 3)", dt)
    dt, _ = timed(lambda: Catalog(root, verify=True).index, repeat=3)
    print(f"index, warm, new object, verify=True (a stat a store, best of 3): {dt:6.3f} s")
    row("`index`, warm, new object, `verify=True` (a stat a store; best of 3)", dt)
    dt, hits = timed(lambda: Catalog(root).search(box=(8.5, 9.5)), repeat=3)
    print(f"search(box=(8.5, 9.5)), warm, new Catalog object (best of 3):   {dt:8.3f} s "
          f"({len(hits)} rows)")
    row("`search(box=(8.5, 9.5))`, warm, new object (best of 3)", dt, f"{len(hits)} rows")
    granxr.simulate(tiny(BOXES[0], next_seed), catalog=root)
    dt, idx = timed(lambda: Catalog(root).index)
    assert len(idx) == n_runs + 1
    print(f"index after one more run committed (table patched):             {dt:8.3f} s")
    row("`index` after one more run committed (the table patched)", dt)
    (root / INDEX_CACHE).unlink()
    dt, idx = timed(lambda: Catalog(root).index)
    assert len(idx) == n_runs + 1
    print(f"index with index.pkl deleted (table from index.sqlite):         {dt:8.3f} s")
    row("`index` with index.pkl deleted (the table from index.sqlite)", dt)
    Catalog(root).remove(idx.index[idx["seed"] == next_seed][0])  # back to n_runs
    Catalog(root).index
    cli = [sys.executable, "-m", "granxr.cli", "catalog", "list", "--catalog", str(root)]
    dt = wall(cli)
    print(f"granxr catalog list, first after a change (formats; writes list.cache above 2e4): {dt:5.3f} s")
    row("`granxr catalog list`, first after a change (the table read and formatted; list.cache written above 2×10⁴ stores)", dt)
    dt = min(wall(cli) for _ in range(5))
    print(f"granxr catalog list, warm (subprocess wall time, best of 5):   {dt:8.3f} s")
    row("`granxr catalog list`, warm: a new process (best of 5; from list.cache above 2×10⁴ stores)",
        dt, target=f"< {TARGET_INDEX:g} s")
    dt = min(wall(cli + ["--verify"]) for _ in range(3))
    print(f"granxr catalog list --verify (best of 3):                      {dt:8.3f} s")
    row("`granxr catalog list --verify` (best of 3)", dt)
    dt = min(wall([sys.executable, "-c", "import granxr, granxr.cli"]) for _ in range(5))
    print(f"  reference: python starting and importing granxr (best of 5): {dt:8.3f} s")
    row("reference: Python starting and importing granxr (best of 5)", dt)
    dt = min(wall([sys.executable, "-c", "import numpy, pandas, pydantic"]) for _ in range(5))
    print(f"  reference: python importing numpy, pandas, pydantic (best of 5): {dt:5.3f} s")
    row("reference: Python importing numpy, pandas and pydantic only (best of 5)", dt)
    dt, _ = timed(lambda: os.listdir(root / "runs"), repeat=5)
    print(f"  reference: os.listdir of runs/ (best of 5):                   {dt:8.3f} s", flush=True)
    row("reference: one `os.listdir` of `runs/` (best of 5)", dt)
    return rows


def write_docs(n_runs: int, rows: list[tuple[str, str, str]], existing: bool) -> None:
    """Section ``catalog:N`` of docs/benchmarks.md: the figures of this run at ``n_runs`` runs."""
    from _docs import command_line, table, write_section

    how = ("a catalog built before, `--existing`" if existing else
           "3 real runs, the rest hard-linked copies with their own keys and seeds")
    body = (f"A catalog of {n_runs:,} runs ({how}); wall times:\n\n"
            + table(["", "wall time", "target"], rows))
    write_section(f"catalog:{n_runs}", command_line(), body)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100_000, help="the large catalog's runs (default 10^5)")
    ap.add_argument("--quick", action="store_true", help=f"only the catalog of {SMALL} runs")
    ap.add_argument("--dir", help="where to build the catalog (default: a temporary folder)")
    ap.add_argument("--keep", action="store_true", help="leave the catalog on disk")
    ap.add_argument("--existing", metavar="ROOT", help="only the warm figures, on a catalog built before "
                    "with --keep (no cold rebuild)")
    ap.add_argument("--docs", action="store_true", help="write the tables into docs/benchmarks.md")
    args = ap.parse_args()
    if args.existing:
        root = Path(args.existing)
        n = len(Catalog(root).index)
        rows = measure(root, n, next_seed=10**9, rebuild=False)
        if args.docs:
            write_docs(n, rows, existing=True)
        return
    sizes = [SMALL] if args.quick else sorted({min(SMALL, args.runs), args.runs})
    base = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="granxr-bench-"))
    root = base / "catalog"
    if root.exists():
        sys.exit(f"{root} exists: choose another --dir")
    try:
        t0 = time.perf_counter()
        for i, box in enumerate(BOXES):
            granxr.simulate(tiny(box, i), catalog=root)
        print(f"{len(BOXES)} real runs: {time.perf_counter() - t0:.1f} s (numba compilation included)")
        cat = Catalog(root)
        cloners = [Cloner(cat, p) for p in sorted(cat.runs_dir.glob("*.zarr"))]
        made, seed = len(cloners), 1000
        for n in sizes:
            t0 = time.perf_counter()
            while made < n:
                cloners[made % len(cloners)].clone(seed)
                made += 1
                seed += 1
            print(f"made stores up to {n}: {time.perf_counter() - t0:.1f} s", flush=True)
            time.sleep(RACY_NS / 1e9)  # the newest zarr.json files old enough to be trusted
            rows = measure(root, n, next_seed=seed)
            if args.docs:
                write_docs(n, rows, existing=False)
            seed += 1
    finally:
        if args.keep:
            print(f"catalog kept in {root}")
        else:
            shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
