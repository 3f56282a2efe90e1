"""What the readers and writers of :mod:`granxr.io` share.

* :class:`MissingExtra` / :func:`need`: an optional package that is not installed becomes one
  line naming the extra to install (the CLI prints it and exits 2);
* :func:`stationary` checks that a dataset holds every disk at every frame;
* :func:`frames_dataset` builds a stationary ``granxr.trajectory/1`` dataset from plain arrays
  (positions (T, N, 2) in [0, L), images (T, N, 2) or None, velocities (T, N, 2), spins (T, N)
  or None, radius/mass/species (N,)) together with the ``scene`` that states what the file
  states (box, N, radii, boundary, sampling) and the real packing fraction Σ πR²/L²;
* :func:`inertia_of` is the moment of inertia per disk (N,) of a dataset, from its scene's
  mass rule (``sphere``: 2/5 m R², ``disk``: 1/2 m R²) or its ``inertia_factor`` attr;
* :func:`check_dt` refuses a timestep that is not a finite number > 0; :func:`images_from_jumps`
  rebuilds image counts from the jumps of wrapped positions;
* :func:`frame_at` finds the frame at a time; :func:`timestep_of` gives a run's timesteps for formats that count them (LAMMPS, GSD);
* :func:`import_dataset` registers a dataset as a run of a catalog.
"""

from __future__ import annotations

import hashlib
import importlib
import json
from typing import Any

import numpy as np
import xarray as xr

from granxr.schema import SCHEMA, attrs_for
from granxr.units import CONVENTIONS

#: the extra that installs each optional package
EXTRAS = {"gsd": "io", "ase": "io", "MDAnalysis": "io"}


class MissingExtra(RuntimeError):
    """An optional package is not installed (the message names what to install)."""


def need(module: str, what: str):
    """``importlib.import_module(module)``, or :class:`MissingExtra` naming the extra."""
    top = module.split(".")[0]
    try:
        return importlib.import_module(module)
    except ImportError:
        extra = EXTRAS.get(top, "io")
        raise MissingExtra(f"{what} needs the {top} package: pip install 'granxr[{extra}]' "
                           f"(or pip install {top})") from None


def stationary(ds: xr.Dataset) -> xr.Dataset:
    if ds.attrs.get("protocol") != "stationary" or "position" not in ds:
        raise ValueError("only stationary runs (every disk at every frame) can be exported as trajectories")
    return ds


def species_of(ds: xr.Dataset) -> list[str]:
    """The species label per disk (N,), "b" where the dataset has none."""
    if "species" in ds.coords or "species" in ds:
        return [str(s) for s in np.asarray(ds["species"].values)]
    return ["b"] * ds.sizes["particle"]


def inertia_of(ds: xr.Dataset) -> np.ndarray:
    """I per disk (N,): q m R² with q from the scene's mass rule or the ``inertia_factor`` attr."""
    q = ds.attrs.get("inertia_factor")
    if q is None:
        scene = json.loads(ds.attrs.get("scene", "{}") or "{}")
        q = 0.5 if scene.get("system", {}).get("mass") == "disk" else 0.4
    return float(q) * ds["mass"].values * ds["radius"].values ** 2


def check_dt(dt: float | None) -> float | None:
    """A reader's ``dt`` (the run's timestep), None or a finite number > 0, else ValueError."""
    if dt is None:
        return None
    try:
        value = float(dt)
    except (TypeError, ValueError):
        raise ValueError(f"dt: the run's timestep, a number > 0, got {dt!r}") from None
    if not (np.isfinite(value) and value > 0):
        raise ValueError(f"dt: the run's timestep must be a finite number > 0, got {dt!r}")
    return value


def positive(values: np.ndarray, name: str, source: str, labels: np.ndarray | None = None,
             label: str = "particle") -> None:
    """ValueError naming the first of ``values`` (N,) that is not a finite number > 0, by its
    ``label`` (``labels[k]``, default the index k), and how many more there are."""
    bad = np.flatnonzero(~(np.isfinite(values) & (values > 0)))
    if bad.size:
        k = int(bad[0])
        who = labels[k] if labels is not None else k
        raise ValueError(f"{source}: {name}: every disk's {name} must be a finite number > 0; "
                         f"{label} {who} has {float(values[k])!r}"
                         + (f" ({bad.size - 1} more)" if bad.size > 1 else ""))


def images_from_jumps(position: np.ndarray, axes: np.ndarray, box: float) -> np.ndarray:
    """Image counts (T, N, 2), 0 at frame 0, rebuilt from wrapped positions (T, N, 2) in [0, L):
    a jump of more than L/2 between two frames along a periodic axis (``axes`` (2,) bool) is a
    crossing (exact when no disk moves L/2 between two frames)."""
    jump = -np.round(np.diff(position, axis=0) / box).astype(np.int64)
    img = np.concatenate([np.zeros((1,) + position.shape[1:], np.int64), np.cumsum(jump, axis=0)])
    return np.where(axes, img, 0)


def packing_fraction(radius: np.ndarray, box: float) -> float:
    return float(np.sum(np.pi * np.asarray(radius, dtype=np.float64) ** 2) / box**2)


def frames_dataset(*, name: str, simulator: str, box: float, kind: str, time: np.ndarray,
                   position: np.ndarray, image: np.ndarray | None, velocity: np.ndarray,
                   radius: np.ndarray, mass: np.ndarray, species: np.ndarray,
                   spin: np.ndarray | None = None, coords: dict[str, Any] | None = None,
                   attrs: dict[str, Any] | None = None, seed: int = 0, from_zero: bool = True) -> xr.Dataset:
    """A stationary granxr dataset from arrays (shapes in the module docstring); ``time`` is
    shifted to start at 0 (``from_zero``); ``attrs`` are added to the required ones. ``seed`` is the scene's
    seed: readers pass one drawn from the file's bytes (:func:`file_seed`), so two files of the
    same box, N and sampling get two run keys."""
    from granxr import __version__

    T, n = position.shape[:2]
    source = str((attrs or {}).get("source", name))
    radius, mass = np.asarray(radius, np.float64), np.asarray(mass, np.float64)
    positive(radius, "radius", source)
    positive(mass, "mass", source)
    if not (np.isfinite(box) and box > 0):
        raise ValueError(f"{source}: box: the side must be a finite number > 0, got {box!r}")
    for what, values in (("position", position), ("velocity", velocity)):
        bad = ~np.isfinite(values).all(axis=(-2, -1))
        if bad.any():
            raise ValueError(f"{source}: {what}: not finite (NaN or inf) in frame {int(np.flatnonzero(bad)[0])}")
    time = np.asarray(time, dtype=np.float64)
    if T > 1 and not (np.diff(time) > 0).all():
        k = int(np.flatnonzero(np.diff(time) <= 0)[0]) + 1
        raise ValueError(f"{source}: time: frame {k} is at {time[k]:g}, not after frame {k - 1} ({time[k - 1]:g}): "
                         f"the frames' times must increase")
    sample = float(np.median(np.diff(time))) if T > 1 else 1.0
    species = np.asarray(species, dtype=object)
    tracer = np.flatnonzero(species == "s")
    bath = np.flatnonzero(species != "s") if tracer.size == 1 else np.arange(n)
    system: dict[str, Any] = {"box": float(box), "n_particles": int(bath.size),
                              "radius": float(np.median(radius[bath])) if bath.size else float(radius[0])}
    scene: dict[str, Any] = {"name": name, "seed": int(seed), "simulator": simulator, "system": system,
                             "boundary": {"kind": kind},
                             "run": {"equilibrate": 0.0, "duration": float(time[-1] - time[0]) or sample,
                                     "sample_every": sample}}
    if tracer.size == 1:
        scene["tracer"] = {"radius": float(radius[tracer[0]])}
    data = {
        "position": xr.Variable(("time", "particle", "spatial"), position, attrs=attrs_for("position")),
        "velocity": xr.Variable(("time", "particle", "spatial"), velocity, attrs=attrs_for("velocity")),
        "radius": xr.Variable(("particle",), np.asarray(radius, np.float64), attrs=attrs_for("radius")),
        "mass": xr.Variable(("particle",), np.asarray(mass, np.float64), attrs=attrs_for("mass")),
        "collisions": xr.Variable(("time",), np.full(T, -1, np.int64),
                                  attrs={**attrs_for("collisions"), "comment": "unknown (not in the file): -1"}),
    }
    if image is not None:
        data["image"] = xr.Variable(("time", "particle", "spatial"), image.astype(np.int32), attrs=attrs_for("image"))
    if spin is not None:
        data["spin"] = xr.Variable(("time", "particle"), spin, attrs=attrs_for("spin"))
    all_coords = {
        "time": xr.Variable(("time",), time - time[0] if from_zero else time, attrs=attrs_for("time")),
        "particle": xr.Variable(("particle",), np.arange(n, dtype=np.int64), attrs=attrs_for("particle")),
        "spatial": xr.Variable(("spatial",), np.array(["x", "y"], dtype=object), attrs=attrs_for("spatial")),
        "species": xr.Variable(("particle",), species, attrs=attrs_for("species")),
        **(coords or {}),
    }
    out = {"schema": SCHEMA, "scene": json.dumps(scene, sort_keys=True), "simulator": simulator,
           "simulator_version": "unknown", "granxr_version": __version__, "seed": int(seed),
           "protocol": "stationary", "boundary": kind, "box": float(box), "wall_time_s": float("nan"),
           "packing_fraction": packing_fraction(radius, box),
           "Conventions": CONVENTIONS, "units_system": "reduced", **(attrs or {})}
    return xr.Dataset(data, coords=all_coords, attrs=out)


def timestep_of(ds: xr.Dataset, dt: float | None = None) -> tuple[np.ndarray, float]:
    """(timesteps (T,) int64, dt): ``dt`` given, else the time-step engine's own step (from its
    scene), else a thousandth of the sampling interval (event-driven runs have no timestep);
    timestep = round(time / dt)."""
    time = np.asarray(ds["time"].values, dtype=np.float64)
    if dt is None:
        scene = json.loads(ds.attrs.get("scene", "{}") or "{}")
        if ds.attrs.get("simulator") == "time-step":
            from granxr.scene import TimeStep

            ts = TimeStep(**(scene.get("time_step") or {}))
            dt = ts.contact_time / ts.steps_per_contact
        else:
            gaps = np.diff(time)
            dt = (float(np.median(gaps)) if gaps.size else 1.0) / 1000.0
    return np.round(time / dt).astype(np.int64), float(dt)


def frame_at(ds: xr.Dataset, time: float) -> int:
    """The index of the frame at ``time`` (within a millionth of the sampling interval), or a
    one-line error naming the nearest times."""
    times = np.asarray(ds["time"].values, dtype=np.float64)
    gap = float(np.median(np.diff(times))) if times.size > 1 else 1.0
    k = int(np.argmin(np.abs(times - time)))
    if abs(times[k] - time) > 1e-6 * gap:
        near = ", ".join(f"{t:.10g}" for t in times[max(0, k - 1):k + 2])
        raise ValueError(f"time {time:g}: no frame at that time (nearest: {near})")
    return k


def _imported(name: str):
    """The stand-in simulator of an imported run (name from the file, version ``imported``)."""
    from granxr.plugins import Simulator

    return type("Imported", (Simulator,), {"name": name, "version": "imported",
                                           "description": "a trajectory imported from another code"})()


#: the attrs of an imported dataset that its run keeps
KEPT_ATTRS = ("source", "source_sha256", "first_timestep", "velocity_source", "time_unit", "length_unit",
              "mass_unit", "packing_fraction", "inertia_factor", "species_map", "not_per_frame")


def import_dataset(ds: xr.Dataset, catalog=None) -> str:
    """Register a stationary dataset as a run of ``catalog``: its ``scene`` attrs (what the file
    states) become the run's scene and key, its ``simulator`` attr the simulator's name with
    version ``imported``; the frames are written like a simulated run's (atomically, chunked for
    the analyses). A run of the same key already complete is kept (nothing written). Returns
    the key."""
    from granxr.catalog import open_catalog
    from granxr.scene import Scene

    ds = stationary(ds)
    scene = Scene.model_validate_json(ds.attrs["scene"])
    cat = open_catalog(catalog)
    if cat.is_complete(scene.key):
        return scene.key
    writer = cat.writer(scene, _imported(str(ds.attrs.get("simulator", "imported"))))
    with writer:
        static = {k: ds[k].values for k in ("particle", "spatial", "species", "radius", "mass")}
        writer.write_static(**static)
        frame = {k: ds[k].values for k in ("time", "position", "velocity", "collisions", "image", "spin") if k in ds}
        writer.append("time", **frame)
        writer.attrs.update({k: v for k, v in ds.attrs.items() if k in KEPT_ATTRS})
    return scene.key


def file_sha256(path) -> str:
    """The sha256 of a file's bytes (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_seed(sha256: str) -> int:
    """A scene seed (< 2**63) from a file's sha256: its first 15 hex digits."""
    return int(sha256[:15], 16)
