"""Command line: ``granxr run | sweep | paper | catalog | import | export | simulators``.

::

    granxr run SCENE.toml [--simulator NAME] [--catalog DIR] [--set section.field=VALUE ...]
    granxr continue KEY --duration T [--simulator NAME] [--catalog DIR]
    granxr sweep SWEEP.toml [--catalog DIR] [--scheduler ADDRESS] [--workers N] [--dry-run]
    granxr paper [--scale tiny|quick|full] [--catalog DIR] [--out DIR] [--workers N] [--no-figures]
    granxr catalog list [--catalog DIR]
    granxr catalog show KEY [--catalog DIR]
    granxr catalog reindex [--catalog DIR]
    granxr catalog clean [--catalog DIR]
    granxr import lammps|gsd FILE [--dt DT] [--time-unit timestep] [--radius R|TYPE=R,...]
                  [--mass M|TYPE=M,...] [--species TYPE=NAME,...] [--catalog DIR]
    granxr export KEY --format gsd|extxyz|lammps-dump|lammps-data [--time T] [--out FILE] [--catalog DIR]
    granxr simulators

Every command takes ``-v/--verbose`` (log each step on stderr) and ``-q/--quiet`` (results and
errors only: no progress bars, no log below WARNING); by default the ``granxr`` logger's INFO
records (a sweep's plan and dashboard, stores moved aside, re-keying) go to stderr.

``catalog list`` prints one line per run (its ``status``: current, outdated = made by another
version than the installed simulator's, unknown = simulator not installed), then the superseded
stores kept in ``outdated/`` and the broken ones. ``catalog reindex`` renames the stores whose
name is not their key (a catalog of an older key scheme; every command that reads a catalog does
it once automatically) and prints what it moved; it never deletes a store. It also rebuilds the
catalog's index (``index.sqlite``) from the stores, with a progress bar for many stores: every
read already sees stores added, removed or whose ``zarr.json`` changed, ``reindex`` also those
edited by hand in other ways (a chunk file deleted or replaced).

A bad scene, option or value exits with status 2 and one line on stderr (no traceback); an
interrupted run exits 130 and leaves nothing complete in the catalog.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

log = logging.getLogger(__name__)

EXIT_USAGE = 2
EXIT_INTERRUPT = 130


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, no usage dump
        raise _UsageError(f"{self.prog}: {message}")


class _UsageError(Exception):
    pass


def _parser() -> argparse.ArgumentParser:
    talk = _Parser(add_help=False)  # accepted before or after the command
    loud = talk.add_mutually_exclusive_group()
    loud.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                      help="log each step on stderr (logging DEBUG)")
    loud.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                      help="only results and errors: no progress bars, no log below WARNING")
    p = _Parser(prog="granxr", description="Simulate and analyse 2D granular gases into a Zarr catalog.",
                parents=[talk])
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    r = sub.add_parser("run", parents=[talk], help="run one scene (or reuse its complete run) into the catalog")
    r.add_argument("scene", help="scene TOML file")
    r.add_argument("--simulator", help="simulator plugin (default: the scene's, event-driven)")
    r.add_argument("--catalog", help="catalog folder (default: $GRANXR_CATALOG or ./catalog)")
    r.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="override a scene field, e.g. --set boundary.kind=reflecting (repeatable)")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")

    cn = sub.add_parser("continue", parents=[talk], help="continue a stationary run from its last frame "
                        "(a new run: initial.from = KEY@last)")
    cn.add_argument("key", help="the run's key, a unique prefix of it, or latest (the run created last)")
    cn.add_argument("--duration", type=float, required=True, help="time to record after the run's last frame")
    cn.add_argument("--simulator", help="simulator plugin (default: the run's)")
    cn.add_argument("--catalog", help="catalog folder (default: $GRANXR_CATALOG or ./catalog)")
    cn.add_argument("--no-progress", action="store_true", help="no progress bar")

    w = sub.add_parser("sweep", parents=[talk], help="run a grid of scenes on dask.distributed (skips complete runs)")
    w.add_argument("sweep", help="sweep TOML file (base scene, [grid], [set])")
    w.add_argument("--catalog", help="catalog folder (default: $GRANXR_CATALOG or ./catalog)")
    w.add_argument("--scheduler", metavar="ADDRESS", help="existing dask scheduler (default: a LocalCluster)")
    w.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: cores)")
    w.add_argument("--dry-run", action="store_true", help="list the scenes and whether they are complete")

    pp = sub.add_parser("paper", parents=[talk], help="the paper's study: simulate, analyse, compare with theory, draw figures")
    pp.add_argument("--scale", choices=["tiny", "quick", "full"], default="quick",
                    help="tiny: seconds (tests); quick: 2-3 min on 2 cores (default); full: the paper's sizes")
    pp.add_argument("--catalog", help="catalog folder (default: $GRANXR_CATALOG or ./catalog)")
    pp.add_argument("--out", help="folder for summary.json, summary.txt and figures (default: CATALOG/paper/SCALE)")
    pp.add_argument("--workers", type=int, default=None, help="LocalCluster worker processes (default: cores)")
    pp.add_argument("--no-figures", action="store_true", help="skip the PNG figures")

    c = sub.add_parser("catalog", parents=[talk], help="browse the catalog")
    csub = c.add_subparsers(dest="action", required=True, parser_class=_Parser)
    for name, text in (("list", "one line per complete run (and outdated and broken stores)"),
                       ("show", "attributes and variables of one run"),
                       ("reindex", "rename stores of an older key scheme to their key (deletes nothing) "
                                   "and rebuild the index from the stores"),
                       ("clean", "delete leftovers of interrupted runs"),
                       ("rm", "delete complete runs (each a key or a unique prefix; all resolved before any goes)"),
                       ("note", "add a note and/or tags to a run (shown and searchable: --where tags=NAME, "
                                "--where notes=TEXT)"),
                       ("verify", "check every store; --deep reads every chunk of every run back")):
        a = csub.add_parser(name, help=text, parents=[talk])
        if name == "show":
            a.add_argument("key", help="a run's key, a unique prefix of it, or latest (the run created last)")
        if name == "rm":
            a.add_argument("keys", nargs="+", metavar="KEY", help="a run's key, a unique prefix of it, or latest (the run created last)")
        if name == "note":
            a.add_argument("key", help="a run's key, a unique prefix of it, or latest (the run created last)")
            a.add_argument("text", nargs="?", help="the note (free text)")
            a.add_argument("--tag", action="append", default=[], help="a tag to add (repeatable)")
        if name == "verify":
            a.add_argument("--deep", action="store_true", help="read every chunk of every complete run")
        if name == "list":
            a.add_argument("--where", action="append", default=[], metavar="FIELD=VALUE",
                           help="only runs whose field equals VALUE: a scene's name or an index column, e.g. "
                                "--where boundary.kind=reflecting --where system.box=20..40 (a range), "
                                "--where tracer.radius=none (repeatable)")
            fmt = a.add_mutually_exclusive_group()
            fmt.add_argument("--json", action="store_true", help="the listed rows as JSON records")
            fmt.add_argument("--csv", action="store_true", help="the listed rows as CSV")
            cols = a.add_mutually_exclusive_group()
            cols.add_argument("--columns", metavar="A,B,…",
                              help="these columns (a scene's dotted names or index columns), after the key")
            cols.add_argument("--all", action="store_true", help="every column of the index, however wide")
            a.add_argument("--width", type=int, help="fit the table to this many characters (default: the "
                                                     "terminal's width; no limit into a pipe)")
            a.add_argument("--verify", action="store_true",
                           help="check every store's zarr.json for edits made by hand (always done "
                                "up to 20000 stores)")
        a.add_argument("--catalog", help="catalog folder (default: $GRANXR_CATALOG or ./catalog)")

    im = sub.add_parser("import", parents=[talk], help="register another code's trajectory as a run (granxr.io)")
    im.add_argument("format", choices=["lammps", "gsd"], help="the file's format")
    im.add_argument("path", help="the file: a LAMMPS text dump or data file, or a GSD trajectory")
    im.add_argument("--dt", type=float, default=None,
                    help="time per timestep (needed for velocities when the file counts timesteps only)")
    im.add_argument("--time-unit", choices=["timestep"], default=None,
                    help="keep time in timesteps (velocities then come from the positions)")
    im.add_argument("--radius", default=None, help="disk radius without a radius column: R, or TYPE=R,... per type")
    im.add_argument("--mass", default=None, help="disk mass without a mass column: M, or TYPE=M,... (default 1)")
    im.add_argument("--species", default=None, help="LAMMPS types as species: TYPE=NAME,... (s: tracer, b: bath; "
                                                     "default type1, type2, ...)")
    im.add_argument("--catalog", help="catalog folder (default: $GRANXR_CATALOG or ./catalog)")
    ex = sub.add_parser("export", parents=[talk], help="write a run as another code's trajectory file (granxr.io)")
    ex.add_argument("key", help="a run's key, a unique prefix of it, or latest (the run created last)")
    ex.add_argument("--format", choices=list(_EXPORTS), required=True)
    ex.add_argument("--time", type=float, default=None,
                    help="only the frame at this time (lammps-data: default the last frame)")
    ex.add_argument("--out", help="output file (default: KEY.gsd / .xyz / .dump / .data)")
    ex.add_argument("--catalog", help="catalog folder (default: $GRANXR_CATALOG or ./catalog)")
    sub.add_parser("simulators", parents=[talk], help="list the simulator plugins and what they support")
    return p


def _version() -> str:
    from granxr import __version__

    return f"granxr {__version__}"


def _pairs(items: list[str], option: str, expected: str, read) -> dict:
    """``OPTION FIELD=VALUE`` items → {field: read(field, value text)}; ValueError naming the item."""
    out = {}
    for item in items:
        field, eq, value = item.partition("=")
        if not eq or not field.strip():
            raise ValueError(f"{option} {item!r}: expected {expected}")
        out[field.strip()] = read(field.strip(), value)
    return out


def _overrides(items: list[str]) -> dict:
    """``--set SECTION.FIELD=VALUE``: TOML scalar values."""
    from granxr.scene import parse_value

    return _pairs(items, "--set", "SECTION.FIELD=VALUE", lambda _, v: parse_value(v.strip()))


def _where(items: list[str]) -> dict:
    """``--where FIELD=VALUE`` (a scene's dotted name or an index column), read by the field's type."""
    from granxr.catalog import fields

    return _pairs(items, "--where", "FIELD=VALUE, e.g. boundary.kind=reflecting", fields.parse)


def _cmd_run(args) -> int:
    import granxr
    from granxr.scene import Scene

    from granxr.plugins import get_simulator
    from granxr.catalog.keys import run_key

    scene = Scene.from_toml(args.scene)
    if args.overrides:
        scene = scene.with_overrides(_overrides(args.overrides))
    if args.simulator is not None:
        scene = scene.with_overrides({"simulator": args.simulator})
    if scene.initial.from_ is not None:  # a key prefix / @last / a file: keyed as it is stored
        from granxr.initial import resolve_source

        scene = resolve_source(scene, args.catalog)
    sim = get_simulator(scene.simulator, scene)
    reused = granxr.open_catalog(args.catalog).is_current(run_key(scene, sim), sim)
    ds = granxr.simulate(scene, catalog=args.catalog, progress=not args.no_progress and _progress(args))
    _done()
    a = ds.attrs
    print(f"{a['key']}  {a['simulator']}  {scene.name}: {a['protocol']} {a['boundary']} L={a['box']:g} "
          f"N={a.get('n_particles', '?')}  collisions={a.get('collisions_total', '?')}  "
          f"wall {a['wall_time_s']:.2f} s" + (f"  Z={a['Z']:.4f}" if "Z" in a else ""))
    when = str(a.get("created", "?"))[:10]
    print(f"  reused {a['key'][:8]}… (computed {when}, {a['wall_time_s']:.2f} s)" if reused
          else f"  computed {a['key'][:8]}… in {a['wall_time_s']:.2f} s")
    print(f"  -> {granxr.open_catalog(args.catalog).path_of(a['key'])}")
    return 0


def _cmd_continue(args) -> int:
    import granxr

    if not args.duration > 0:
        raise ValueError(f"--duration must be > 0, got {args.duration}")
    ds = granxr.continue_run(args.key, args.duration, catalog=args.catalog, simulator=args.simulator,
                             progress=not args.no_progress and _progress(args))
    _done()
    a = ds.attrs
    print(f"{a['key']}  continues {a.get('initial_from', '?')} for {args.duration:g}: "
          f"{a['simulator']} N={a.get('n_particles', '?')}  wall {a['wall_time_s']:.2f} s")
    print(f"  -> {granxr.open_catalog(args.catalog).path_of(a['key'])}")
    return 0


def _cmd_sweep(args) -> int:
    import granxr
    from granxr.catalog.keys import run_key
    from granxr.sweep import expand, grid_axes, grid_values, record, run_sweep, sweep_name

    scenes = expand(args.sweep)
    cat = granxr.open_catalog(args.catalog)
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    if args.dry_run:
        from granxr.plugins import get_simulator

        for s in scenes:
            state = ("complete" if cat.is_current(run_key(s), get_simulator(s.simulator, s)) else
                     "outdated" if cat.is_complete(run_key(s)) else "to run  ")
            values = "  ".join(f"{k}={v}" for k, v in grid_values(args.sweep, s).items())
            print(f"{run_key(s)}  {state}  {s.name}  {values}")
        return 0
    keys = run_sweep(scenes, catalog=cat, scheduler=args.scheduler, n_workers=args.workers,
                     progress=_progress(args))
    name = sweep_name(args.sweep)
    record(cat, name, grid_axes(args.sweep), scenes, [grid_values(args.sweep, s) for s in scenes])
    _done()
    print(f"{len(keys)} runs complete in {cat.root}: cat.open_sweep({name!r})")
    return 0


def _cmd_paper(args) -> int:
    from granxr.study.paper import run_paper

    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    summary = run_paper(args.scale, catalog=args.catalog, out=args.out, n_workers=args.workers,
                        draw=not args.no_figures, progress=_progress(args))
    _done()
    print(summary["report"])
    for path in summary.get("figures", []):
        print(f"figure: {path}")
    return 0


def _cmd_catalog(args) -> int:
    from pathlib import Path

    from granxr import _listing

    root = Path(args.catalog) if args.catalog is not None else _listing.default_root()
    width = _terminal_width(args) if args.action == "list" and not (args.all or args.columns) else None
    plain = args.action == "list" and not (args.where or args.json or args.csv or args.verify or args.all
                                           or args.columns or width)
    if plain:  # a large catalog as it was listed last, if nothing it depends on changed
        text = _listing.cached(root)
        if text is not None:
            log.debug("listed %s from %s", root, _listing.CACHE_FILE)
            print(text, end="")
            return 0
    import granxr

    cat = granxr.Catalog(root, verify=True if getattr(args, "verify", False) else None)
    if args.action == "list":
        snap = cat._runs_now()  # one read of the catalog for the runs and the broken stores
        index = cat._index_of(snap)
        df = cat._search(index, None, _where(args.where)) if args.where else index
        if args.json:
            print(df.to_json(orient="records", indent=1))
            return 0
        if args.csv:
            print(df.to_csv(index=False), end="")
            return 0
        text = _list_text(cat, snap, df, bool(args.where), columns=args.columns, every=args.all, width=width)
        print(text, end="")
        if plain:
            cat._save_listing(snap, text, _list_sources())
    elif args.action == "show":
        ds = cat.open(cat.resolve(args.key))
        attrs = dict(ds.attrs)
        attrs["scene"] = json.loads(attrs["scene"])
        print(json.dumps(attrs, indent=2, default=str))
        print(ds)
    elif args.action == "reindex":
        moves = cat.reindex()
        for m in moves:
            print(f"{m['store']} -> {m['key']}  {m['action']}: {m['path']}")
        print(f"{sum(m['action'] == 'renamed' for m in moves)} store(s) re-keyed, "
              f"{sum(m['action'] != 'renamed' for m in moves)} kept in {cat.outdated_dir}")
        snap = cat._runs_now()
        if cat._listing_cacheable(snap):  # the next `catalog list` of a large catalog is quick
            cat._save_listing(snap, _list_text(cat, snap, cat._index_of(snap), False), _list_sources())
    elif args.action == "note":
        got = cat.note(args.key, args.text, args.tag)
        print(f"{cat.resolve(args.key)}: {len(got['notes'])} note(s), tags: {', '.join(got['tags']) or 'none'}")
    elif args.action == "verify":
        bad = cat.check(deep=args.deep)
        for _, r in bad.iterrows():
            where = f" variable {r['variable']!r} chunk {r['chunk']}" if r["variable"] is not None else ""
            print(f"{r['key']}{where}: {r['error']}")
        n = len(cat.index)
        print(f"{n} complete run(s){' read back chunk by chunk' if args.deep else ''}: {len(bad)} problem(s)")
        return 1 if len(bad) else 0
    elif args.action == "rm":
        keys = list(dict.fromkeys(cat.resolve(k) for k in args.keys))  # every name checked first
        for key in keys:
            cat.remove(key)
            print(f"removed {key}")
    else:
        print(f"removed {cat.clean()} leftover(s) of interrupted runs")
    return 0


#: export format -> (granxr.io writer, file suffix)
_EXPORTS = {"gsd": ("write_gsd", "gsd"), "extxyz": ("write_extxyz", "xyz"),
            "lammps-dump": ("write_lammps_dump", "dump"), "lammps-data": ("write_lammps_data", "data")}


def _typed(text: str | None, option: str, cast=float):
    """``--radius 0.5`` -> 0.5; ``--species 1=b,2=s`` -> {1: "b", 2: "s"}; None stays None."""
    def value(v: str):
        try:
            return cast(v)
        except ValueError:
            raise ValueError(f"{option} {text!r}: {v!r} is not a number; expected VALUE or TYPE=VALUE,... "
                             f"with integer LAMMPS types") from None

    if text is None or "=" not in text:
        return None if text is None else value(text)
    out = {}
    for item in text.split(","):
        k, eq, v = item.partition("=")
        if not eq or not k.strip().isdigit():
            raise ValueError(f"{option} {text!r}: expected TYPE=VALUE,... with integer LAMMPS types")
        out[int(k)] = value(v.strip())
    return out


def _cmd_import(args) -> int:
    from granxr import io

    species = _typed(args.species, "--species", str)
    if species is not None and not isinstance(species, dict):
        raise ValueError(f"--species {args.species!r}: expected TYPE=NAME,...")
    if args.format == "gsd":
        ds = io.read_gsd(args.path, dt=args.dt, time_unit=args.time_unit)
    elif io.lammps.is_dump(args.path):
        ds = io.read_lammps_dump(args.path, dt=args.dt, time_unit=args.time_unit, species=species,
                                 radius=_typed(args.radius, "--radius"), mass=_typed(args.mass, "--mass"))
    else:
        ds = io.read_lammps_data(args.path, species=species, radius=_typed(args.radius, "--radius"))
    key = io.import_dataset(ds, args.catalog)
    print(f"{key}  imported {args.path}: {ds.sizes['particle']} disks, {ds.sizes['time']} frames, "
          f"{ds.attrs['boundary']} box {ds.attrs['box']:g}, phi {ds.attrs.get('packing_fraction', float('nan')):.4g}")
    return 0


def _cmd_export(args) -> int:
    import granxr
    from granxr import io

    cat = granxr.open_catalog(args.catalog)
    key = cat.resolve(args.key)
    writer, suffix = _EXPORTS[args.format]
    ds = cat.open(key)
    if args.time is not None:
        ds = ds.isel(time=[io.frame_at(ds, args.time)])
    out = args.out or f"{key}.{suffix}"
    getattr(io, writer)(ds.load(), out)
    print(out)
    return 0


def _cmd_simulators(args) -> int:
    from granxr.plugins import list_simulators

    for name, cls in list_simulators().items():
        print(f"{name}: {cls.description}")
        print(f"  effects:   {', '.join(sorted(cls.supports))}")
        print(f"  protocols: {', '.join(sorted(cls.protocols))}")
    return 0


def _terminal_width(args) -> int | None:
    """The width a listing is fitted to: ``--width``, else the terminal's when it goes to one;
    None (every column) into a pipe or a file."""
    import shutil

    if args.width is not None:
        if args.width < 20:
            raise ValueError(f"--width must be >= 20, got {args.width}")
        return int(args.width)
    if not sys.stdout.isatty():
        return None
    return shutil.get_terminal_size(fallback=(100, 24)).columns or None


def _list_text(cat, snap, df, where: bool, columns: str | None = None, every: bool = False,
               width: int | None = None) -> str:
    """What ``catalog list`` prints: the runs of ``df`` (rows of the index of ``snap``) in the
    columns that vary (``columns``: these, ``every``: all), as many as fit in ``width``, then
    the stores kept in outdated/ and the broken stores of ``snap``."""
    from granxr.catalog import display_columns, fields

    if not len(df):
        lines = [f"(no complete runs in {cat.root}" + (" matching --where" if where else "") + ")"]
    else:
        if every:
            cols = list(df.columns)
        elif columns:
            cols = ["key"] + [c for c in (fields.column_of(n.strip(), df.columns) for n in columns.split(",")
                                          if n.strip()) if c != "key"]
        else:
            cols = display_columns(df)
        dropped: list[str] = []
        while width and len(cols) > 3 and len(_table(df[cols].head(50)).split("\n", 1)[0]) > width:
            dropped.insert(0, cols.pop(-2 if cols[-1] == "wall_time_s" else -1))
        lines = [_table(df[cols])]
        if dropped:
            lines.append(f"({len(dropped)} more column(s): {', '.join(dropped)}; --columns A,B or --all)")
    for _, row in cat.outdated.iterrows():
        lines.append(f"{row['status'].upper()} {row['key']}  {row['simulator'] or '?'} "
                     f"v{row['simulator_version'] or '?'}  {row['name'] or '?'}: {row['path']}")
    for _, row in cat._broken_of(snap).iterrows():
        lines.append(f"BROKEN {row['key']}: {row['reason']}")
    return "\n".join(lines) + "\n"


def _list_sources() -> list[str]:
    """The source files ``catalog list`` formats with (this one and the catalog package's)."""
    from pathlib import Path

    import granxr.catalog

    return [__file__] + sorted(str(p) for p in Path(granxr.catalog.__file__).parent.glob("*.py"))


def _table(df) -> str:
    """The rows as right-aligned text columns, floats as ``%g``, built column-wise with each
    distinct value formatted once (floats told apart by their bits: -0.0 is not 0.0), so that
    10⁵ runs print in a fraction of a second."""
    import numpy as np
    import pandas as pd

    cols, widths = [], []
    for name in df.columns:
        column = df[name].to_numpy()
        if column.dtype.kind == "f":
            column = column.astype(np.float64)
            codes, bits = pd.factorize(column.view(np.int64))
            text = ["-" if v != v else "%g" % v for v in np.asarray(bits).view(np.float64).tolist()]
        else:
            codes, uniques = pd.factorize(column, use_na_sentinel=False)
            text = ["-" if v is None or (isinstance(v, float) and v != v) else str(v)
                    for v in np.asarray(uniques, dtype=object).tolist()]
        cols.append(np.array(text, dtype=object)[codes].tolist())
        widths.append(max([len(str(name))] + [len(t) for t in text]))
    row = " ".join(f"{{:>{w}}}" for w in widths).format
    return "\n".join([row(*df.columns)] + [row(*r) for r in zip(*cols)])


def _configure_logging(args) -> None:
    """The "granxr" logger on stderr: INFO (what a command did), DEBUG with --verbose, WARNING
    with --quiet. Replaces the handler of an earlier call (main() run twice in one process)."""
    level = logging.DEBUG if getattr(args, "verbose", False) else \
        logging.WARNING if getattr(args, "quiet", False) else logging.INFO
    logger = logging.getLogger("granxr")
    for h in [h for h in logger.handlers if getattr(h, "_granxr_cli", False)]:
        logger.removeHandler(h)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter("granxr: %(message)s"))
    handler._granxr_cli = True  # type: ignore[attr-defined]
    logger.addHandler(handler)
    logger.setLevel(level)


def _progress(args) -> bool:
    """Progress bars: on a terminal, unless --quiet."""
    return sys.stderr.isatty() and not getattr(args, "quiet", False)


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    print(f"granxr: warning: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    import warnings

    warnings.showwarning = _one_line_warning
    try:
        args = _parser().parse_args(argv)
        _configure_logging(args)
        return {"run": _cmd_run, "continue": _cmd_continue, "sweep": _cmd_sweep, "paper": _cmd_paper, "catalog": _cmd_catalog,
                "import": _cmd_import, "export": _cmd_export, "simulators": _cmd_simulators}[args.command](args)
    except _UsageError as exc:
        print(f"granxr: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("granxr: interrupted; no unfinished run was added to the catalog (complete ones are kept)",
              file=sys.stderr)
        return EXIT_INTERRUPT
    except BrokenPipeError:  # the reader closed the pipe (`granxr catalog list --json | head`): quiet
        _quiet_stdout()
        return 0
    except (ValueError, KeyError, OSError, RuntimeError) as exc:
        from granxr.scene import describe_error

        if isinstance(exc, ValueError):
            msg = describe_error(exc)
        elif isinstance(exc, KeyError) and len(exc.args) == 1 and isinstance(exc.args[0], str):
            msg = exc.args[0]  # str(KeyError) quotes its message
        else:
            msg = str(exc)
        print(f"granxr: error: {' '.join(msg.split())}", file=sys.stderr)
        return EXIT_USAGE


def _done() -> None:
    """The work is committed: a Ctrl-C from now on is ignored, so the command reports what it
    did and exits 0."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush of what is still
    buffered for the closed pipe raises nothing."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
