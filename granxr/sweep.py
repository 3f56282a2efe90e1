"""Sweeps: a grid of scenes run in parallel on ``dask.distributed``.

A sweep file (TOML) names a base scene, a grid of dotted overrides (the Cartesian product is run)
and optional fixed overrides::

    name = "boundaries"                    # optional: the file's stem
    scene = "periodic-L60.toml"            # relative to the sweep file
    [grid]
    "boundary.kind" = ["periodic", "reflecting"]
    "system.box" = [20.0, 30.0, 40.0, 50.0, 60.0]
    [set]
    "run.duration" = 50.0

:func:`expand` validates every scene before anything runs (one bad combination names its field);
:func:`record` notes the sweep's name and grid in each of its runs, so that
``Catalog.open_sweep("boundaries")`` opens it with the grid's dims;
:func:`run_sweep` skips runs already complete in the catalog, prints the dask dashboard's address,
warms the numba cache once in this
process (concurrent compiles into one cache directory can race), then maps the rest over a
``LocalCluster`` (:func:`granxr.cluster.local_cluster`: one single-threaded worker process per
core of the CPU affinity by default) or an existing scheduler, with a progress bar. Each run is
written atomically by its worker. Runs are matched by key (:func:`granxr.scene.run_key`: scenes
that differ only by name, by ignored sections or by defaults written out are one run); a catalog
of an older key scheme is re-keyed before anything is checked (:meth:`Catalog.reindex`).
"""

from __future__ import annotations

import itertools
import logging
import time
import tomllib
import warnings
from pathlib import Path

from granxr.catalog import open_catalog, run_key
from granxr.catalog.keys import UnusedFieldWarning
from granxr.scene import Scene

log = logging.getLogger(__name__)


def expand(path: str | Path) -> list[Scene]:
    """The validated scenes of a sweep file (grid order: last key fastest)."""
    path = Path(path)
    try:
        spec = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"cannot read sweep file {path}: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: not valid TOML: {exc}") from None
    unknown = set(spec) - {"scene", "grid", "set", "name"}
    if unknown:
        raise ValueError(f"{path}: unknown sweep key(s) {', '.join(sorted(unknown))} (allowed: name, scene, grid, set)")
    if "scene" not in spec:
        raise ValueError(f"{path}: a sweep needs scene = \"BASE.toml\"")
    base = Scene.from_toml((path.parent / spec["scene"]).resolve())
    fixed = dict(spec.get("set", {}))
    grid = spec.get("grid", {})
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise ValueError(f"{path}: grid.{k} must be a non-empty list")
    scenes = []
    for combo in itertools.product(*grid.values()):
        over = dict(fixed)
        over.update(zip(grid, combo))
        scenes.append(base.with_overrides(over) if over else base)
    return scenes


def sweep_name(path: str | Path) -> str:
    """The sweep's name: its file's ``name``, else the file's stem (``boundaries``)."""
    name = tomllib.loads(Path(path).read_text()).get("name", Path(path).stem)
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{path}: name must be a non-empty string")
    return name.strip()


def grid_axes(path: str | Path) -> dict[str, list]:
    """The sweep file's grid: dotted field → its values, in the file's order."""
    return dict(tomllib.loads(Path(path).read_text()).get("grid", {}))


def record(cat, name: str, axes: dict[str, list], scenes: list[Scene], values: list[dict]) -> None:
    """Note in each run's attrs (``sweeps``) that it belongs to sweep ``name``, with the grid
    (``axes``) and its own place in it: :meth:`Catalog.open_sweep` then opens it by name."""
    for s, here in zip(scenes, values):
        path = cat.path_of(run_key(s))
        sweeps = dict(cat._read_attrs(path).get("sweeps") or {})
        entry = {"axes": axes, "values": here}
        if sweeps.get(name) != entry:
            sweeps[name] = entry
            cat._set_attrs(path, sweeps=sweeps)


def grid_values(path: str | Path, scene: Scene) -> dict[str, object]:
    """The values of the sweep file's grid fields (dotted names) in one of its scenes."""
    grid = tomllib.loads(Path(path).read_text()).get("grid", {})
    data = scene.model_dump(mode="json")
    out: dict[str, object] = {}
    for dotted in grid:
        node: object = data
        for part in dotted.split("."):
            node = node.get(part) if isinstance(node, dict) else None
        out[dotted] = node
    return out


def _run_one(scene_json: str, root: str) -> str:
    import granxr

    scene = Scene.model_validate_json(scene_json)
    granxr.simulate(scene, catalog=root)
    return run_key(scene)


def _warm(scenes: list[Scene]) -> None:
    """Compile each distinct kernel variant once here, on a tiny copy of one of its scenes."""
    import tempfile

    import granxr

    seen: set[tuple] = set()
    for s in scenes:
        sig = (s.simulator, s.effects, s.protocol.kind)
        if sig in seen:
            continue
        seen.add(sig)
        box = max(8.0 * 2 * max(s.system.radius, s.tracer.radius if s.tracer else 0), 4.0)
        over = {"system.box": box, "run.equilibrate": 0.0, "run.duration": s.run.sample_every,
                "protocol.trajectories": 1, "initial.from": None}
        cs = s.correlators
        if cs is not None and cs.bulk_follow is not None:  # one sample's follow in the small box
            every = cs.every if cs.every is not None else s.run.sample_every
            over.update({"run.duration": max(every, s.run.sample_every), "correlators.bulk_follow": every,
                         "correlators.bulk_region": box / 4, "correlators.bulk_origin_every": None})
        tiny = s.with_overrides(over)
        with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
            warnings.simplefilter("ignore", UnusedFieldWarning)  # the tiny copy's own settings
            granxr.simulate(tiny, catalog=tmp)


def run_sweep(scenes: list[Scene], catalog=None, scheduler: str | None = None, n_workers: int | None = None,
              progress: bool = True) -> list[str]:
    """Run the scenes not yet complete in ``catalog``; return every scene's key (input order)."""
    from dask.distributed import Client, as_completed

    from granxr.cluster import local_cluster
    from granxr.plugins import get_simulator

    cat = open_catalog(catalog)
    if any(s.initial.from_ is not None for s in scenes):  # saved states: keyed as they are stored
        from granxr.initial import resolve_source

        scenes = [resolve_source(s, cat) for s in scenes]
    sims = {run_key(s): get_simulator(s.simulator, s) for s in scenes}  # refuse unsupported scenes first
    todo = [s for s in {run_key(s): s for s in scenes}.values() if not cat.is_current(run_key(s), sims[run_key(s)])]
    keys = [run_key(s) for s in scenes]
    log.info("sweep: %d scenes, %d already complete in %s", len(keys), len(set(keys)) - len(todo), cat.root)
    if not todo:
        return keys
    _warm(todo)
    root = str(Path(cat.root).resolve())
    if scheduler is None:
        client = local_cluster(n_workers, dashboard=True)
    else:
        client = Client(scheduler)
    try:
        link = client.dashboard_link
    except Exception:  # noqa: BLE001 - a scheduler without a dashboard
        link = None
    log.info("sweep: %d runs to compute on %s%s", len(todo), client.scheduler.address,
             f"; dask dashboard: {link}" if link else "")
    futures: list = []
    bar = None
    try:
        futures = [client.submit(_run_one, s.to_json(), root, key=f"granxr-run-{run_key(s)}", pure=False)
                   for s in todo]
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=len(futures), desc="sweep", unit="run")
        with _CtrlC() as ctrl_c:
            runs = as_completed(futures)
            while not runs.is_empty():
                ctrl_c.check()
                if not runs.has_ready():
                    time.sleep(POLL_S)
                    continue
                for fut in runs.next_batch(block=False):
                    log.debug("sweep: %s complete", fut.result())  # re-raises a worker's error here
                    if bar is not None:
                        bar.update()
    except KeyboardInterrupt:
        _stop_quietly(client, bar)
        _clean_unfinished(cat, todo)
        raise
    finally:
        if bar is not None:
            bar.close()
        client.close()  # and the LocalCluster it owns
    return keys


#: how often (s) the sweep's main loop looks for a Ctrl-C between finished runs
POLL_S = 0.2


class _CtrlC:
    """Ctrl-C while the sweep waits for its runs: the handler only notes it, and the waiting loop
    raises KeyboardInterrupt at its next look (:meth:`check`). A KeyboardInterrupt raised by the
    default handler can land in a finalizer that the interpreter runs in the main thread (a
    dask future's ``__del__``), which swallows it, and the sweep would go on to its end."""

    def __init__(self):
        import threading

        self.hit = threading.Event()
        self._old = None

    def __enter__(self):
        import signal
        import threading

        if threading.current_thread() is threading.main_thread():
            self._old = signal.signal(signal.SIGINT, lambda signum, frame: self.hit.set())
        return self

    def __exit__(self, *exc):
        import signal

        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
        return False

    def check(self) -> None:
        if self.hit.is_set():
            raise KeyboardInterrupt


def _stop_quietly(client, bar) -> None:
    """Ctrl-C: close the cluster (its workers, which ignore Ctrl-C, end with it, and the runs
    they were writing with them) without the shutdown's log lines."""
    _quiet_logs()
    if bar is not None:
        bar.disable = True
    try:
        client.run(_quiet_logs)  # the workers too: their tasks end as they close
    except Exception:  # noqa: BLE001 - a worker that is already gone says nothing either
        pass
    client.close()  # the runs in flight end with their workers: nothing is cancelled one by one


def _quiet_logs() -> None:
    """No log lines from dask's shutdown in this process."""
    import logging

    for name in ["distributed", "tornado", "asyncio", *logging.root.manager.loggerDict]:
        if name.split(".")[0] in ("distributed", "tornado", "asyncio"):
            logging.getLogger(name).setLevel(logging.CRITICAL + 1)


def _clean_unfinished(cat, scenes: list[Scene]) -> None:
    """Remove the temporary stores the interrupted runs left (their workers were stopped
    mid-write): only those of this sweep's runs, never another process's."""
    import shutil

    for s in scenes:
        for tmp in cat.tmp_dir.glob(f"{run_key(s)}-*.zarr"):
            shutil.rmtree(tmp, ignore_errors=True)
