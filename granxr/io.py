"""Trajectories in and out: other codes' files as granxr datasets, granxr runs as their files.

:func:`read_lammps_dump` (path, *, dt=None, radius=None, mass=None) -> Dataset
    a LAMMPS text dump (``dump custom``/``dump atom``: ``ITEM: TIMESTEP``, ``NUMBER OF ATOMS``,
    ``BOX BOUNDS`` with its boundary flags, ``ATOMS`` with named columns in any order) as a
    stationary dataset in the granxr schema (``granxr.trajectory/1``), ready for ``ds.gran``:

    * positions from ``x y``, scaled ``xs ys``, unwrapped ``xu yu`` or ``xsu ysu``, moved into
      [0, L) (the box's low corner becomes 0); ``image`` (time, particle, spatial) from
      ``ix iy`` when dumped, from the unwrapped columns, or reconstructed from jumps of more than
      half the box between frames along periodic axes (exact when no disk moves L/2 between two
      frames);
    * velocities from ``vx vy``, else central differences of the unwrapped path (attrs
      ``velocity_source`` says which);
    * ``radius`` from a ``radius`` or ``diameter`` column, else the ``radius`` argument (one value
      or one per atom id); ``mass`` from a ``mass`` column, else the ``mass`` argument (default 1);
    * time = timestep x ``dt`` (without ``dt``: in timesteps, ``attrs["time_unit"] = "timestep"``);
    * atoms sorted by ``id`` in every frame (``particle`` = id order), ``type`` kept as
      ``lammps_type``;
    * the boundary from the flags of the x and y lines (``p`` periodic, ``f``/``s``/``m`` walls):
      pp pp periodic, walls on both axes reflecting, pp on x only channel; the box must be square
      in x and y (2D: the z line, if any, is ignored).

    ``collisions`` (not in a dump) is −1 ("unknown"). The attrs hold a ``scene`` built from what
    the dump states (box, N, radius, boundary, sampling) with ``simulator = "lammps"``.
:func:`write_gsd` (ds, path) / :func:`read_gsd` (path) -> Dataset
    HOOMD-blue's GSD format (the ``gsd`` package, ``pip install granxr[io]``): one frame per time,
    ``configuration.box`` = [L, L, 0, 0, 0, 0] with ``dimensions = 2``, positions shifted to the
    box centred at 0 (HOOMD's convention), z = 0, ``image``, ``velocity``, ``diameter`` = 2 R,
    ``mass``, types ``b``/``s`` for bath and tracer; the exact times in ``log/granxr/time``, the
    dataset's attrs as JSON in ``log/granxr/attrs`` (frame 0), so :func:`read_gsd` gives the
    dataset back (positions and velocities as float32, GSD's precision).
:func:`import_dataset` (ds, catalog) -> key
    a stationary dataset from elsewhere (e.g. :func:`read_lammps_dump`) registered as a run of
    the catalog: its ``scene`` attrs (what the file states) become the run's scene and key, its
    ``simulator`` attr the simulator's name with version ``imported``; the frames are written
    like a simulated run's (atomically, chunked for the analyses).
:func:`write_extxyz` (ds, path)
    extended XYZ (OVITO, ASE): per frame the cell (``Lattice``), ``pbc`` per axis (walls: F),
    ``Time``, and columns ``species pos velo radius`` (z = 0).

Errors name what is missing or inconsistent (ValueError).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import xarray as xr

from granxr.boundary import BOUNDARIES
from granxr.schema import SCHEMA, attrs_for
from granxr.units import CONVENTIONS

__all__ = ["read_lammps_dump", "write_gsd", "read_gsd", "write_extxyz", "import_dataset"]

_POSITION_COLUMNS = (("xu", "yu", False, True), ("xsu", "ysu", True, True), ("x", "y", False, False),
                     ("xs", "ys", True, False))


def _frames(path: Path):
    """(timestep, bounds (3, 2+), flags [str], columns [str], rows (n, k) float) per frame."""
    with open(path) as f:
        lines = f.read().split("\n")
    i, n_lines = 0, len(lines)
    while i < n_lines:
        if not lines[i].strip():
            i += 1
            continue
        if not lines[i].startswith("ITEM: TIMESTEP"):
            raise ValueError(f"{path}: line {i + 1}: expected 'ITEM: TIMESTEP', got {lines[i][:40]!r}")
        step = int(float(lines[i + 1].split()[0]))
        if not lines[i + 2].startswith("ITEM: NUMBER OF ATOMS"):
            raise ValueError(f"{path}: line {i + 3}: expected 'ITEM: NUMBER OF ATOMS'")
        n = int(lines[i + 3])
        head = lines[i + 4].split()
        if head[:3] != ["ITEM:", "BOX", "BOUNDS"]:
            raise ValueError(f"{path}: line {i + 5}: expected 'ITEM: BOX BOUNDS'")
        flags = [h for h in head[3:] if h not in ("xy", "xz", "yz")]
        bounds = np.array([[float(v) for v in lines[i + 5 + k].split()] for k in range(3)])
        cols = lines[i + 8].split()
        if cols[:2] != ["ITEM:", "ATOMS"]:
            raise ValueError(f"{path}: line {i + 9}: expected 'ITEM: ATOMS'")
        rows = np.loadtxt(lines[i + 9:i + 9 + n], ndmin=2) if n else np.zeros((0, len(cols) - 2))
        yield step, bounds, flags, cols[2:], rows
        i += 9 + n


def read_lammps_dump(path, *, dt: float | None = None, radius=None, mass=None) -> xr.Dataset:
    """A LAMMPS text dump as a granxr dataset (see the module docstring)."""
    path = Path(path)
    frames = list(_frames(path))
    if not frames:
        raise ValueError(f"{path}: no frames")
    step0, b0, flags, cols, rows0 = frames[0]
    if "id" not in cols:
        raise ValueError(f"{path}: the dump has no 'id' column (columns: {' '.join(cols)})")
    lo, hi = b0[:2, 0], b0[:2, 1]
    L = float(hi[0] - lo[0])
    if not math.isclose(L, float(hi[1] - lo[1]), rel_tol=1e-9):
        raise ValueError(f"{path}: the box is {hi[0] - lo[0]:g} x {hi[1] - lo[1]:g}; granxr boxes are square")
    periodic = tuple(f.startswith("p") for f in (flags + ["pp", "pp"])[:2])
    kinds = [k for k, cls in BOUNDARIES.items() if cls.periodic == periodic]
    if not kinds:
        raise ValueError(f"{path}: boundary flags {' '.join(flags[:2])} (x, y) match no granxr boundary kind "
                         f"({', '.join(f'{k} {cls.periodic}' for k, cls in BOUNDARIES.items())})")
    kind = kinds[0]
    try:
        cx, cy, scaled, unwrapped = next(c for c in _POSITION_COLUMNS if c[0] in cols and c[1] in cols)
    except StopIteration:
        raise ValueError(f"{path}: no position columns (x y, xs ys, xu yu or xsu ysu) in: {' '.join(cols)}") from None
    n = rows0.shape[0]
    T = len(frames)
    col = {c: k for k, c in enumerate(cols)}
    steps = np.empty(T, np.int64)
    raw = np.empty((T, n, 2))
    img = np.zeros((T, n, 2), np.int64)
    vel = np.full((T, n, 2), np.nan)
    has_img = "ix" in cols and "iy" in cols
    has_vel = "vx" in cols and "vy" in cols
    ids = types = None
    per_atom: dict[str, np.ndarray] = {}
    for t, (step, b, _, c2, rows) in enumerate(frames):
        if c2 != cols or rows.shape[0] != n:
            raise ValueError(f"{path}: frame {t} (timestep {step}) changes the columns or the number of atoms")
        order = np.argsort(rows[:, col["id"]], kind="stable")
        rows = rows[order]
        if ids is None:
            ids = rows[:, col["id"]].astype(np.int64)
            types = rows[:, col["type"]].astype(np.int64) if "type" in col else None
            for name in ("radius", "diameter", "mass"):
                if name in col:
                    per_atom[name] = rows[:, col[name]].copy()
        elif not np.array_equal(rows[:, col["id"]].astype(np.int64), ids):
            raise ValueError(f"{path}: frame {t} (timestep {step}) has other atom ids")
        steps[t] = step
        xy = rows[:, [col[cx], col[cy]]]
        if scaled:
            xy = xy * L
        else:
            xy = xy - b[:2, 0]
        raw[t] = xy
        if has_img:
            img[t] = rows[:, [col["ix"], col["iy"]]].astype(np.int64)
        if has_vel:
            vel[t] = rows[:, [col["vx"], col["vy"]]]
    axes = np.array(periodic)
    if unwrapped:
        img = np.where(axes, np.floor(raw / L), 0).astype(np.int64)
        pos = raw - img * L
    else:
        pos = np.where(axes, np.mod(raw, L), raw)
        if not has_img and T > 1 and axes.any():  # jumps of more than L/2 are crossings
            jump = -np.round(np.diff(pos, axis=0) / L).astype(np.int64)
            img = np.concatenate([np.zeros((1, n, 2), np.int64), np.cumsum(jump, axis=0)])
            img = np.where(axes, img, 0)
    time = steps.astype(np.float64) * (1.0 if dt is None else float(dt))
    velocity_source = "dump (vx vy)"
    if not has_vel:
        if T < 2:
            raise ValueError(f"{path}: no velocity columns (vx vy) and one frame: velocities unknown")
        velocity_source = "central differences of the unwrapped positions"
        vel = np.gradient(pos + img * L, time, axis=0)
    if "radius" in per_atom:
        rad = per_atom["radius"]
    elif "diameter" in per_atom:
        rad = per_atom["diameter"] / 2
    elif radius is not None:
        rad = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,)).copy()
    else:
        raise ValueError(f"{path}: no radius or diameter column; pass radius= (--radius: one value or one per atom)")
    if "mass" in per_atom:
        m = per_atom["mass"]
    else:
        m = np.broadcast_to(np.asarray(1.0 if mass is None else mass, dtype=np.float64), (n,)).copy()
    species = np.full(n, "b", dtype=object)
    sample = float(np.median(np.diff(time))) if T > 1 else 1.0
    scene = {"name": path.stem, "seed": 0, "simulator": "lammps",
             "system": {"box": L, "n_particles": int(n), "radius": float(np.median(rad))},
             "boundary": {"kind": kind},
             "run": {"equilibrate": 0.0, "duration": float(time[-1] - time[0]) or sample,
                     "sample_every": sample}}
    data = {
        "position": xr.Variable(("time", "particle", "spatial"), pos, attrs=attrs_for("position")),
        "velocity": xr.Variable(("time", "particle", "spatial"), vel, attrs=attrs_for("velocity")),
        "radius": xr.Variable(("particle",), rad, attrs=attrs_for("radius")),
        "mass": xr.Variable(("particle",), m, attrs=attrs_for("mass")),
        "collisions": xr.Variable(("time",), np.full(T, -1, np.int64),
                                  attrs={**attrs_for("collisions"), "comment": "unknown (not in a LAMMPS dump): -1"}),
    }
    if axes.any():
        data["image"] = xr.Variable(("time", "particle", "spatial"), img.astype(np.int32), attrs=attrs_for("image"))
    coords = {
        "time": xr.Variable(("time",), time - time[0], attrs=attrs_for("time")),
        "particle": xr.Variable(("particle",), np.arange(n, dtype=np.int64), attrs=attrs_for("particle")),
        "spatial": xr.Variable(("spatial",), np.array(["x", "y"], dtype=object), attrs=attrs_for("spatial")),
        "species": xr.Variable(("particle",), species, attrs=attrs_for("species")),
        "lammps_id": xr.Variable(("particle",), ids),
    }
    if types is not None:
        coords["lammps_type"] = xr.Variable(("particle",), types)
    from granxr import __version__

    attrs = {"schema": SCHEMA, "scene": json.dumps(scene, sort_keys=True), "simulator": "lammps",
             "simulator_version": "unknown", "granxr_version": __version__, "seed": 0,
             "protocol": "stationary", "boundary": kind, "box": L, "wall_time_s": float("nan"),
             "source": str(path), "first_timestep": int(steps[0]), "velocity_source": velocity_source,
             "Conventions": CONVENTIONS, "units_system": "reduced",
             "length_unit": "the dump's length unit (LAMMPS dumps do not record their units style)",
             "time_unit": "one timestep" if dt is None else "the dump's time unit (timestep x dt)",
             "mass_unit": ("the dump's mass unit" if "mass" in per_atom or mass is not None
                           else "one disk mass (the dump has no mass column)")}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def _stationary(ds: xr.Dataset) -> xr.Dataset:
    if ds.attrs.get("protocol") != "stationary" or "position" not in ds:
        raise ValueError("only stationary runs (every disk at every frame) can be exported as trajectories")
    return ds


def write_gsd(ds: xr.Dataset, path) -> Path:
    """A stationary run as a HOOMD GSD trajectory (see the module docstring)."""
    try:
        import gsd.hoomd
    except ImportError:
        raise ImportError("GSD files need the gsd package: pip install gsd (or granxr[io])") from None
    ds = _stationary(ds)
    L = float(ds.attrs["box"])
    species = [str(s) for s in ds["species"].values] if "species" in ds.coords else ["b"] * ds.sizes["particle"]
    types = sorted(set(species), key=lambda t: (t != "b", t))
    typeid = np.array([types.index(s) for s in species], np.uint32)
    diameter = (2 * ds["radius"].values).astype(np.float32)
    mass = ds["mass"].values.astype(np.float32)
    path = Path(path)
    with gsd.hoomd.open(str(path), "w") as f:
        for k in range(ds.sizes["time"]):
            fr = gsd.hoomd.Frame()
            fr.configuration.step = k
            fr.configuration.dimensions = 2
            fr.configuration.box = [L, L, 0.0, 0.0, 0.0, 0.0]
            n = ds.sizes["particle"]
            fr.particles.N = n
            fr.particles.types = types
            fr.particles.typeid = typeid
            pos = np.zeros((n, 3), np.float32)
            pos[:, :2] = ds["position"].values[k] - L / 2
            fr.particles.position = pos
            vel = np.zeros((n, 3), np.float32)
            vel[:, :2] = ds["velocity"].values[k]
            fr.particles.velocity = vel
            if "image" in ds:
                img = np.zeros((n, 3), np.int32)
                img[:, :2] = ds["image"].values[k]
                fr.particles.image = img
            fr.particles.diameter = diameter
            fr.particles.mass = mass
            fr.log["granxr/time"] = np.array([float(ds["time"].values[k])])
            if k == 0:
                fr.log["granxr/attrs"] = np.frombuffer(json.dumps(ds.attrs, default=str).encode(), np.uint8)
            f.append(fr)
    return path


def read_gsd(path) -> xr.Dataset:
    """A GSD trajectory written by :func:`write_gsd` (or any 2D HOOMD one: its box must be
    square; without granxr's log the boundary is periodic and time is the step) as a dataset."""
    import gsd.hoomd

    path = Path(path)
    with gsd.hoomd.open(str(path), "r") as f:
        frames = list(f)
    if not frames:
        raise ValueError(f"{path}: no frames")
    f0 = frames[0]
    L = float(f0.configuration.box[0])
    if not math.isclose(L, float(f0.configuration.box[1]), rel_tol=1e-6):
        raise ValueError(f"{path}: the box is not square in x and y")
    attrs = json.loads(bytes(f0.log["granxr/attrs"]).decode()) if "granxr/attrs" in f0.log else {
        "schema": SCHEMA, "scene": "{}", "simulator": "hoomd", "simulator_version": "unknown",
        "granxr_version": "unknown", "seed": 0, "protocol": "stationary", "boundary": "periodic",
        "box": L, "wall_time_s": float("nan"), "Conventions": CONVENTIONS, "units_system": "reduced",
        "length_unit": "the file's length unit", "time_unit": "the file's time unit (or one step)",
        "mass_unit": "the file's mass unit"}
    T, n = len(frames), int(f0.particles.N)
    pos = np.stack([fr.particles.position[:, :2] for fr in frames]).astype(np.float64) + L / 2
    vel = np.stack([fr.particles.velocity[:, :2] for fr in frames]).astype(np.float64)
    img = np.stack([fr.particles.image[:, :2] for fr in frames]).astype(np.int32)
    time = np.array([float(fr.log["granxr/time"][0]) if "granxr/time" in fr.log else float(fr.configuration.step)
                     for fr in frames])
    types = list(f0.particles.types)
    species = np.array([types[i] for i in f0.particles.typeid], dtype=object)
    data = {
        "position": xr.Variable(("time", "particle", "spatial"), pos, attrs=attrs_for("position")),
        "velocity": xr.Variable(("time", "particle", "spatial"), vel, attrs=attrs_for("velocity")),
        "radius": xr.Variable(("particle",), f0.particles.diameter.astype(np.float64) / 2, attrs=attrs_for("radius")),
        "mass": xr.Variable(("particle",), f0.particles.mass.astype(np.float64), attrs=attrs_for("mass")),
        "collisions": xr.Variable(("time",), np.full(T, -1, np.int64), attrs=attrs_for("collisions")),
    }
    from granxr.boundary import make_boundary

    if make_boundary(str(attrs["boundary"]), L).records_images:
        data["image"] = xr.Variable(("time", "particle", "spatial"), img, attrs=attrs_for("image"))
    coords = {
        "time": xr.Variable(("time",), time, attrs=attrs_for("time")),
        "particle": xr.Variable(("particle",), np.arange(n, dtype=np.int64), attrs=attrs_for("particle")),
        "spatial": xr.Variable(("spatial",), np.array(["x", "y"], dtype=object), attrs=attrs_for("spatial")),
        "species": xr.Variable(("particle",), species, attrs=attrs_for("species")),
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def write_extxyz(ds: xr.Dataset, path) -> Path:
    """A stationary run as extended XYZ (see the module docstring)."""
    from granxr.boundary import make_boundary

    ds = _stationary(ds)
    L = float(ds.attrs["box"])
    pbc = " ".join("T" if p else "F" for p in make_boundary(ds.attrs["boundary"], L).periodic) + " F"
    species = [str(s) for s in ds["species"].values] if "species" in ds.coords else ["b"] * ds.sizes["particle"]
    r = ds["radius"].values
    path = Path(path)
    with open(path, "w") as f:
        for k in range(ds.sizes["time"]):
            x, v = ds["position"].values[k], ds["velocity"].values[k]
            f.write(f"{len(r)}\n")
            f.write(f'Lattice="{L!r} 0 0 0 {L!r} 0 0 0 0" Properties=species:S:1:pos:R:3:velo:R:3:radius:R:1 '
                    f'Time={float(ds["time"].values[k])!r} pbc="{pbc}"\n')
            for q in range(len(r)):
                f.write(f"{species[q]} {float(x[q, 0])!r} {float(x[q, 1])!r} 0.0 {float(v[q, 0])!r} "
                        f"{float(v[q, 1])!r} 0.0 {float(r[q])!r}\n")
    return path


def _imported(name: str):
    """The stand-in simulator of an imported run (name from the file, version ``imported``)."""
    from granxr.plugins import Simulator

    return type("Imported", (Simulator,), {"name": name, "version": "imported",
                                           "description": "a trajectory imported from another code"})()


def import_dataset(ds: xr.Dataset, catalog=None) -> str:
    """Register a stationary dataset as a run of ``catalog`` (see the module docstring); returns
    its key. A run of the same key already complete is kept (nothing written)."""
    from granxr.catalog import open_catalog
    from granxr.scene import Scene

    ds = _stationary(ds)
    scene = Scene.model_validate_json(ds.attrs["scene"])
    cat = open_catalog(catalog)
    if cat.is_complete(scene.key):
        return scene.key
    writer = cat.writer(scene, _imported(str(ds.attrs.get("simulator", "imported"))))
    with writer:
        static = {k: ds[k].values for k in ("particle", "spatial", "species", "radius", "mass")}
        writer.write_static(**static)
        frame = {k: ds[k].values for k in ("time", "position", "velocity", "collisions", "image") if k in ds}
        writer.append("time", **frame)
        writer.attrs.update({k: v for k, v in ds.attrs.items()
                             if k in ("source", "first_timestep", "velocity_source", "time_unit")})
    return scene.key
