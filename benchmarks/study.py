"""What the study costs, part by part: runs, collisions, CPU seconds and storage (not a test).

    python benchmarks/study.py --catalog PATH [--scale full] [--summary PATH/summary.json] [--docs]

Reads the catalog a ``granxr paper --scale SCALE --catalog PATH`` job filled: for every part of
:func:`granxr.study.paper.paper_scenes` (the second-stage heated parts with the kick strength
in ``--summary``, the job's ``summary.json``), the runs' own attributes: the pair collisions
(``collisions_total``, equilibration included), the engine's CPU seconds (``cpu_time_s``) and the
store's bytes on disk (every file of its Zarr directory). Parts missing from the catalog are
listed as missing. With ``--summary`` the job's wall time is printed too.

``--docs`` writes the table into docs/benchmarks.md (section ``study``, ``benchmarks/_docs.py``).
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import zarr

from granxr.study.paper import paper_scenes


def store_bytes(path: Path) -> int:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file())


def part_costs(catalog: Path, scale: str, eta0_sq: float | None):
    rows = []
    for part, scenes in paper_scenes(scale, eta0_sq).items():
        n = coll = cpu = size = 0.0
        missing = 0
        for s in scenes:
            store = catalog / "runs" / f"{s.key}.zarr"
            if not store.is_dir():
                missing += 1
                continue
            a = zarr.open_group(str(store), mode="r").attrs
            n += 1
            coll += float(a.get("collisions_total", 0))
            cpu += float(a.get("cpu_time_s", 0.0))
            size += store_bytes(store)
        rows.append((part, len(scenes), int(n), missing, coll, cpu, size))
    return rows


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--catalog", required=True)
    ap.add_argument("--scale", default="full")
    ap.add_argument("--summary", default=None, help="the job's summary.json (kick strength, wall time)")
    ap.add_argument("--docs", action="store_true")
    args = ap.parse_args(argv)
    summary = json.loads(Path(args.summary).read_text()) if args.summary else {}
    heated = summary.get("heated_tracers") or []
    eta0 = heated[0]["eta0_sq"] if heated else None
    rows = part_costs(Path(args.catalog), args.scale, eta0)
    tot = [sum(r[i] for r in rows) for i in range(4, 7)]
    header = ["part", "runs", "found", "collisions", "CPU s", "CPU s / run", "collisions / CPU s", "MB on disk",
              "MB / run"]
    body = []
    for part, k, n, miss, coll, cpu, size in rows + [("all", sum(r[1] for r in rows), sum(r[2] for r in rows),
                                                       0, *tot)]:
        body.append([part, k, n if not miss else f"{n} ({miss} missing)", f"{coll:.3g}", f"{cpu:.0f}",
                     f"{cpu / n:.2f}" if n else "-", f"{coll / cpu / 1e6:.2f} M" if cpu else "-",
                     f"{size / 1e6:.1f}", f"{size / n / 1e6:.2f}" if n else "-"])
    widths = [max(len(str(x)) for x in col) for col in zip(header, *body)]
    for line in [header] + body:
        print("  ".join(str(x).rjust(w) for x, w in zip(line, widths)))
    wall = summary.get("wall_time_s") or {}
    note = ""
    if wall:
        runs = summary.get("runs", {})
        note = (f"The job's wall time on this catalog: {float(wall['total']) / 60:.1f} min, of it "
                f"{float(wall['simulations']) / 60:.1f} min simulating ({runs.get('computed', '?')} runs computed, "
                f"{runs.get('reused', '?')} reused from the catalog).")
        print(note)
    if args.docs:
        import _docs

        text = _docs.table(header, body) + ("\n\n" + note if note else "")
        _docs.write_section("study", _docs.command_line(), text)
        print(f"wrote the section 'study' of {os.path.relpath(_docs.DOCS)}")


if __name__ == "__main__":
    main()
