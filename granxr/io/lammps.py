"""LAMMPS text dumps and data files, in and out.

:func:`read_lammps_dump` (path, *, dt=None, time_unit=None, radius=None, mass=None, species=None) -> Dataset
    a LAMMPS text dump (``dump custom``/``dump atom``: an optional ``ITEM: TIME``, then
    ``ITEM: TIMESTEP``, ``NUMBER OF ATOMS``, ``BOX BOUNDS`` with its boundary flags, ``ATOMS``
    with named columns in any order) as a stationary ``granxr.trajectory/1`` dataset (T frames,
    N disks):

    * positions (T, N, 2) from ``x y``, scaled ``xs ys``, unwrapped ``xu yu`` or ``xsu ysu``,
      with the box's low corner at 0, put into [0, L) along periodic axes; ``image`` (T, N, 2)
      such that ``position + image * L`` is the unwrapped path exactly as LAMMPS states it:
      ``x + ix * L`` with ``ix iy`` dumped (LAMMPS re-wraps atoms only when it rebuilds its
      neighbour lists, so a dump holds atoms outside [lo, hi) whose flags are not yet updated:
      they keep their place on the unwrapped path), the unwrapped columns themselves, or images
      reconstructed from jumps of more than L/2 between frames (exact when no disk moves L/2
      between two frames);
    * time: ``ITEM: TIME`` when dumped (``dump_modify time yes``), else timestep x ``dt`` (a
      ``dt`` given with a dumped time must agree with it: a ValueError names the first frame
      where it does not);
      without either, times are timesteps only if the caller says so (``time_unit="timestep"``)
      and velocities then come from central differences of the unwrapped path (the dumped
      ``vx vy`` are in the dump's time unit, which the dump does not state);
    * velocities (T, N, 2) from ``vx vy``, else central differences (attrs ``velocity_source``);
      ``spin`` (T, N) from ``omegaz`` when dumped;
    * ``radius`` from ``radius``/``diameter`` columns, else the ``radius`` argument; ``mass``
      from a ``mass`` column, else the ``mass`` argument (default 1); either argument is one
      value, a mapping LAMMPS type -> value, or one value per atom in id order;
    * ``species``: ``type1``, ``type2``, ... from the ``type`` column, or ``species`` (a mapping
      type -> name; ``"s"`` marks the tracer, ``"b"`` bath disks); ``b`` without a type column;
    * particles in id order, a single tracer (species ``s``) first; ``lammps_id`` and
      ``lammps_type`` kept as coordinates;
    * the boundary from the flags of the x and y lines (``p`` periodic, ``f``/``s``/``m`` walls):
      pp pp periodic, walls on both axes reflecting, pp on x only channel;
    * attrs ``packing_fraction`` = Σ πR²/L² from the real radii, ``source``, ``source_sha256``.

    Refused, in one line naming the file, the frame and the field: a triclinic box, a box that
    is not square or changes, 3D data (``z`` that varies or ``vz`` not zero), a changing number
    of atoms or columns, other or repeated atom ids, velocities without a time scale, a
    truncated frame, a header value or a row that is not numbers, a ``dt`` that is not > 0, a
    radius or mass that is not > 0.
:func:`write_lammps_dump` (ds, path, *, dt=None, time=False) -> Path
    a stationary run as a ``dump custom`` text file that LAMMPS ``rerun``/``read_dump`` and
    MDAnalysis read: ``id type x y z ix iy iz vx vy vz radius mass`` (+ ``omegaz`` with spin),
    timestep = round(time / dt) (:func:`granxr.io._common.timestep_of`: the time-step engine's
    own step, else a thousandth of the sampling interval; read back with that ``dt``). With
    ``time=True`` each frame also holds ``ITEM: TIME`` (LAMMPS's ``dump_modify time yes``:
    LAMMPS and :func:`read_lammps_dump` read it, MDAnalysis does not).
:func:`write_lammps_data` (ds, path, *, frame=-1) -> Path
    one frame as a LAMMPS data file for ``atom_style sphere`` in a 2D box (z from -0.5 to 0.5):
    ``Atoms # sphere`` (id type diameter density x y z ix iy iz; density = m / (4/3 π R³), the
    rule of LAMMPS's ``read_data`` for spheres) and ``Velocities`` (id vx vy vz wx wy wz, spin
    as wz), so that a granxr state continues in LAMMPS with the same kinetic energy.
:func:`read_lammps_data` (path, *, species=None, radius=None, boundary="periodic") -> Dataset
    a data file (``atom_style sphere``, or ``atomic`` with ``Masses`` and ``radius``) as a
    one-frame dataset (a data file does not state its boundary: ``boundary`` does):
    positions, images, velocities (zero where the file has no ``Velocities``: attrs
    ``velocity_source`` says so), radius, mass, spin (``wz``) for spheres. The atom style is
    the comment after ``Atoms`` (``Atoms # sphere``, as LAMMPS ``write_data`` writes it); without
    one, only a column count that one LAMMPS style alone has says it (5: atomic). Sections it
    does not need (``Bonds``, ``Pair Coeffs``, ``Bond Coeffs``, ...) are skipped by their header.

    Refused, in one line naming the file, the line and the field: a style comment naming
    another style; no style comment and a column count that several styles have (7 or 10:
    sphere, full, ellipsoid, ...; 8: atomic with images, line, tri, ...); a column count the
    style does not have; a row that is not numbers, not finite, or not as long as the first; a
    capitalised line that is no LAMMPS section; repeated atom ids; an ``N atoms`` that is not an
    integer > 0; a type without a mass in ``Masses`` (atomic); ``Velocities`` with other ids;
    3D data (``z`` that varies, ``vz``, ``wx`` or ``wy`` not zero); a triclinic or non-square
    box; a radius or mass that is not > 0 (the atom id is named).

Species -> LAMMPS types when writing (:func:`type_map`): ``b`` is type 1, the other names
follow in sorted order (``s`` is 2 in a tracer run); ``type<k>`` names keep their number.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr

from granxr.boundary import BOUNDARIES, make_boundary
from granxr.io._common import (check_dt, file_seed, file_sha256, frames_dataset, images_from_jumps, positive,
                               species_of, stationary, timestep_of)

__all__ = ["read_lammps_dump", "write_lammps_dump", "read_lammps_data", "write_lammps_data", "type_map"]

_POSITION_COLUMNS = (("xu", "yu", False, True), ("xsu", "ysu", True, True), ("x", "y", False, False),
                     ("xs", "ys", True, False))
_Z_COLUMNS = ("z", "zu", "zs", "zsu")


def is_dump(path) -> bool:
    """A LAMMPS text dump (its first line is an ``ITEM:``), not a data file."""
    with open(path) as f:
        for line in f:
            if line.strip():
                return line.startswith("ITEM:")
    return False


class _Frame:
    __slots__ = ("index", "line", "time", "step", "bounds", "flags", "columns", "rows")

    def __init__(self, index, line, time, step, bounds, flags, columns, rows):
        self.index, self.line, self.time, self.step = index, line, time, step
        self.bounds, self.flags, self.columns, self.rows = bounds, flags, columns, rows

    def where(self, path) -> str:
        return f"{path}: frame {self.index} (timestep {self.step})"


def _number_rows(path, lines: list[str], start: int, n: int, k: int, where: str) -> np.ndarray:
    """``n`` rows of ``k`` numbers from ``lines[start:]``, or a one-line error naming the line."""
    block = lines[start:start + n]
    if len(block) < n or (n and not block[-1].strip()):
        got = sum(1 for b in block if b.strip())
        raise ValueError(f"{where}: truncated: {got} of {n} atom rows")
    try:
        flat = np.array(" ".join(block).split(), dtype=np.float64)
    except ValueError:
        flat = None
    if flat is None or flat.size != n * k:
        for j, row in enumerate(block):
            parts = row.split()
            if len(parts) != k:
                raise ValueError(f"{where}: line {start + j + 1}: {len(parts)} values, the ATOMS line names {k}")
            try:
                [float(p) for p in parts]
            except ValueError:
                raise ValueError(f"{where}: line {start + j + 1}: not a number: {row.strip()[:60]!r}") from None
    assert flat is not None
    return flat.reshape(n, k)


def _header(lines: list[str], i: int, where: str, item: str) -> str:
    """Line ``i`` (0-based), or the error that the file ends before ``item``."""
    if i >= len(lines) or (i == len(lines) - 1 and not lines[i].strip()):
        raise ValueError(f"{where}: truncated header: the file ends before {item}")
    return lines[i]


def _header_numbers(lines: list[str], i: int, k: int, cast, where: str, item: str) -> list:
    """The first ``k`` values of line ``i`` as ``cast`` (int or float), or a one-line error
    naming the line and the item."""
    text = _header(lines, i, where, item)
    parts = text.split()[:k]
    try:
        values = [float(p) for p in parts]
        if len(values) < k or not all(math.isfinite(v) and (cast is float or v.is_integer()) for v in values):
            raise ValueError
        return [cast(v) for v in values]
    except ValueError:
        what = "an integer" if cast is int and k == 1 else f"{k} numbers" if k > 1 else "a number"
        raise ValueError(f"{where}: line {i + 1}: {item}: expected {what}, got {text.strip()[:40]!r}") from None


def _dump_frames(path: Path):
    """The frames of a dump, each a :class:`_Frame` (bounds (3, 2), rows (n, k) float)."""
    with open(path) as f:
        lines = f.read().split("\n")
    i, n_lines, index = 0, len(lines), 0
    while i < n_lines:
        if not lines[i].strip():
            i += 1
            continue
        start, time = i, None
        where = f"{path}: frame {index}"
        if lines[i].startswith("ITEM: TIME") and not lines[i].startswith("ITEM: TIMESTEP"):
            time = _header_numbers(lines, i + 1, 1, float, where, "the time after 'ITEM: TIME'")[0]
            i += 2
        if not _header(lines, i, where, "'ITEM: TIMESTEP'").startswith("ITEM: TIMESTEP"):
            raise ValueError(f"{path}: line {i + 1}: expected 'ITEM: TIMESTEP', got {lines[i][:40]!r}")
        step = _header_numbers(lines, i + 1, 1, int, where, "TIMESTEP")[0]
        where = f"{path}: frame {index} (timestep {step})"
        if not _header(lines, i + 2, where, "'ITEM: NUMBER OF ATOMS'").startswith("ITEM: NUMBER OF ATOMS"):
            raise ValueError(f"{where}: line {i + 3}: expected 'ITEM: NUMBER OF ATOMS'")
        n = _header_numbers(lines, i + 3, 1, int, where, "NUMBER OF ATOMS")[0]
        if n < 0:
            raise ValueError(f"{where}: line {i + 4}: NUMBER OF ATOMS: {n} < 0")
        head = _header(lines, i + 4, where, "'ITEM: BOX BOUNDS'").split()
        if head[:3] != ["ITEM:", "BOX", "BOUNDS"]:
            raise ValueError(f"{where}: line {i + 5}: expected 'ITEM: BOX BOUNDS'")
        if any(h in ("xy", "xz", "yz") for h in head[3:]):
            raise ValueError(f"{where}: BOX BOUNDS {' '.join(head[3:])}: a triclinic box; granxr boxes are square")
        bounds = np.array([_header_numbers(lines, i + 5 + k, 2, float, where, f"BOX BOUNDS ({'xyz'[k]}lo {'xyz'[k]}hi)")
                           for k in range(3)])
        cols = _header(lines, i + 8, where, "'ITEM: ATOMS'").split()
        if cols[:2] != ["ITEM:", "ATOMS"]:
            raise ValueError(f"{where}: line {i + 9}: expected 'ITEM: ATOMS'")
        rows = _number_rows(path, lines, i + 9, n, len(cols) - 2, where)
        yield _Frame(index, start + 1, time, step, bounds, head[3:], cols[2:], rows)
        i += 9 + n
        index += 1


def _per_atom(value, name: str, types: np.ndarray | None, n: int, path) -> np.ndarray:
    """One value, a mapping LAMMPS type -> value, or N values in id order, as (N,) float."""
    if isinstance(value, dict):
        if types is None:
            raise ValueError(f"{path}: {name} given per type, but the dump has no 'type' column")
        table = {int(k): float(v) for k, v in value.items()}
        missing = sorted(set(types.tolist()) - set(table))
        if missing:
            raise ValueError(f"{path}: {name} per type has no value for type {missing[0]} (given: {sorted(table)})")
        return np.array([table[int(t)] for t in types])
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{path}: {name}: {arr.size} values for {n} atoms")
    return arr.copy()


def _species(types: np.ndarray | None, species, path) -> tuple[np.ndarray, dict[int, str]]:
    if types is None:
        if species:
            raise ValueError(f"{path}: species given per type, but the dump has no 'type' column")
        return np.full(0, "b", dtype=object), {}
    if species:
        table = {int(k): str(v) for k, v in species.items()}
        missing = sorted(set(types.tolist()) - set(table))
        if missing:
            given = ", ".join(f"{k}={v}" for k, v in sorted(table.items()))
            raise ValueError(f"{path}: type {missing[0]} is not in the species map ({given})")
    else:
        table = {int(t): f"type{int(t)}" for t in np.unique(types)}
    return np.array([table[int(t)] for t in types], dtype=object), table


def _boundary_kind(flags: list[str], path) -> tuple[str, tuple[bool, bool]]:
    periodic = tuple(f.startswith("p") for f in (flags + ["pp", "pp"])[:2])
    kinds = [k for k, cls in BOUNDARIES.items() if cls.periodic == periodic]
    if not kinds:
        raise ValueError(f"{path}: boundary flags {' '.join(flags[:2])} (x, y) match no granxr boundary kind "
                         f"({', '.join(f'{k} {cls.periodic}' for k, cls in BOUNDARIES.items())})")
    return kinds[0], (bool(periodic[0]), bool(periodic[1]))


def wrap(raw: np.ndarray, image: np.ndarray, L: float, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Positions put into [0, L) along periodic ``axes`` (2,) with the images that keep
    ``position + image * L`` on the path ``raw + image * L`` (raw, image: (..., 2))."""
    shift = np.where(axes, np.floor(raw / L), 0.0)
    pos = raw - shift * L
    img = image + shift.astype(np.int64)
    over = axes & (pos >= L)  # rounding at the upper face
    pos, img = np.where(over, pos - L, pos), np.where(over, img + 1, img)
    under = axes & (pos < 0)
    pos, img = np.where(under, pos + L, pos), np.where(under, img - 1, img)
    return pos, img


def read_lammps_dump(path, *, dt: float | None = None, time_unit: str | None = None, radius=None, mass=None,
                     species: dict | None = None) -> xr.Dataset:
    """A LAMMPS text dump as a granxr dataset (see the module docstring)."""
    path = Path(path)
    if time_unit not in (None, "timestep"):
        raise ValueError(f"time_unit: 'timestep' or None (with dt or ITEM: TIME), got {time_unit!r}")
    dt = check_dt(dt)
    frames = list(_dump_frames(path))
    if not frames:
        raise ValueError(f"{path}: no frames")
    f0 = frames[0]
    cols, n = f0.columns, f0.rows.shape[0]
    col = {c: k for k, c in enumerate(cols)}
    if "id" not in col:
        raise ValueError(f"{path}: the dump has no 'id' column (columns: {' '.join(cols)})")
    lo, hi = f0.bounds[:2, 0], f0.bounds[:2, 1]
    L = float(hi[0] - lo[0])
    if not math.isclose(L, float(hi[1] - lo[1]), rel_tol=1e-9):
        raise ValueError(f"{f0.where(path)}: BOX BOUNDS: the box is {hi[0] - lo[0]:g} x {hi[1] - lo[1]:g}; "
                         f"granxr boxes are square")
    kind, periodic = _boundary_kind(f0.flags, path)
    try:
        cx, cy, scaled, unwrapped = next(c for c in _POSITION_COLUMNS if c[0] in col and c[1] in col)
    except StopIteration:
        raise ValueError(f"{path}: no position columns (x y, xs ys, xu yu or xsu ysu) in: {' '.join(cols)}") from None
    has_img = "ix" in col and "iy" in col and not unwrapped
    has_vel = "vx" in col and "vy" in col
    timed = all(fr.time is not None for fr in frames)
    if dt is None and not timed and time_unit is None:
        if has_vel:
            raise ValueError(f"{path}: velocities (vx vy) are in the dump's time unit, but the dump gives "
                             f"timesteps only: pass dt (--dt, the run's timestep), or time_unit='timestep' "
                             f"(--time-unit timestep: time in timesteps, velocities from the positions)")
    in_steps = dt is None and not timed
    T = len(frames)
    steps = np.empty(T, np.int64)
    raw = np.empty((T, n, 2))
    img = np.zeros((T, n, 2), np.int64)
    vel = np.full((T, n, 2), np.nan)
    spin = np.empty((T, n)) if "omegaz" in col else None
    zcol = next((c for c in _Z_COLUMNS if c in col), None)
    z0 = None
    ids = types = None
    per_atom: dict[str, np.ndarray] = {}
    for t, fr in enumerate(frames):
        where = fr.where(path)
        if fr.columns != cols:
            raise ValueError(f"{where}: ITEM: ATOMS {' '.join(fr.columns)}: other columns than frame 0's")
        if fr.rows.shape[0] != n:
            raise ValueError(f"{where}: NUMBER OF ATOMS {fr.rows.shape[0]}, frame 0 has {n}: granxr runs keep N fixed")
        if not np.allclose(fr.bounds[:2], f0.bounds[:2], rtol=1e-12, atol=1e-12 * L):
            raise ValueError(f"{where}: BOX BOUNDS change ({fr.bounds[0, 1] - fr.bounds[0, 0]:.12g} against "
                             f"{L:.12g} at frame 0): granxr boxes are fixed")
        rows = fr.rows[np.argsort(fr.rows[:, col["id"]], kind="stable")]
        if ids is None:
            ids = rows[:, col["id"]].astype(np.int64)
            twice = ids[1:][np.diff(ids) == 0]
            if twice.size:
                raise ValueError(f"{where}: id: atom id {int(twice[0])} appears more than once")
            types = rows[:, col["type"]].astype(np.int64) if "type" in col else None
            per_atom = {k: rows[:, col[k]].copy() for k in ("radius", "diameter", "mass") if k in col}
        elif not np.array_equal(rows[:, col["id"]].astype(np.int64), ids):
            raise ValueError(f"{where}: id: other atom ids than frame 0's")
        if zcol is not None:
            z = rows[:, col[zcol]]
            z0 = float(z[0]) if z0 is None else z0
            if np.ptp(np.append(z, z0)) > 1e-9 * L:
                raise ValueError(f"{where}: {zcol}: z varies (from {z.min():g} to {z.max():g}): 3D data; "
                                 f"granxr reads 2D dumps (LAMMPS dimension 2)")
        if "vz" in col:
            vz = np.abs(rows[:, col["vz"]])
            if vz.max(initial=0.0) > 0.0:
                raise ValueError(f"{where}: vz: atoms move along z (|vz| up to {vz.max():g}): 3D data; "
                                 f"granxr reads 2D dumps (LAMMPS dimension 2)")
        steps[t] = fr.step
        xy = rows[:, [col[cx], col[cy]]]
        raw[t] = xy * L if scaled else xy - fr.bounds[:2, 0]
        if has_img:
            img[t] = rows[:, [col["ix"], col["iy"]]].astype(np.int64)
        if has_vel:
            vel[t] = rows[:, [col["vx"], col["vy"]]]
        if spin is not None:
            spin[t] = rows[:, col["omegaz"]]
    axes = np.array(periodic)
    img = np.where(axes, img, 0)
    pos, img = wrap(raw, img, L, axes)
    if not unwrapped and not has_img and T > 1 and axes.any():  # jumps of more than L/2 are crossings
        img = images_from_jumps(pos, axes, L)
    if timed and dt is not None:  # both state the time: they must agree
        stated = np.array([fr.time for fr in frames], dtype=np.float64)
        by_dt = (steps - steps[0]) * dt
        off = ~np.isclose(stated - stated[0], by_dt, rtol=1e-6, atol=1e-9 * max(abs(by_dt[-1]), dt))
        if off.any():
            k = int(np.argmax(off))  # the first frame where they disagree
            raise ValueError(f"{frames[k].where(path)}: ITEM: TIME {stated[k]:.9g} disagrees with timestep x dt "
                             f"({steps[k] - steps[0]} steps x {dt:g} after frame 0 at time {stated[0]:.9g}): the dump states its "
                             f"time, so leave out dt (--dt), or give the run's real timestep")
    if timed:
        time = np.array([fr.time for fr in frames], dtype=np.float64)
        time_label = "the dump's time unit (ITEM: TIME)"
    else:
        time = steps.astype(np.float64) * (1.0 if in_steps else float(dt))  # type: ignore[arg-type]
        time_label = "one timestep" if in_steps else "the dump's time unit (timestep x dt)"
    velocity_source = "dump (vx vy)"
    if not has_vel or in_steps:
        if T < 2:
            raise ValueError(f"{path}: one frame and no usable velocities (vx vy with a time scale)")
        velocity_source = "central differences of the unwrapped positions"
        vel = np.gradient(pos + img * L, time, axis=0)
    assert ids is not None
    if "radius" in per_atom:
        rad = per_atom["radius"]
    elif "diameter" in per_atom:
        rad = per_atom["diameter"] / 2
    elif radius is not None:
        rad = _per_atom(radius, "radius", types, n, path)
    else:
        raise ValueError(f"{path}: no radius or diameter column; pass radius= (--radius: one value, or "
                         f"TYPE=R,... per type)")
    m = per_atom["mass"] if "mass" in per_atom else _per_atom(1.0 if mass is None else mass, "mass", types, n, path)
    positive(rad, "radius", str(path), ids, "atom id")
    positive(m, "mass", str(path), ids, "atom id")
    names, table = _species(types, species, path)
    if types is None:
        names = np.full(n, "b", dtype=object)
    order = np.argsort(names != "s", kind="stable") if np.count_nonzero(names == "s") == 1 else np.arange(n)
    sha = file_sha256(path)
    coords: dict[str, Any] = {"lammps_id": xr.Variable(("particle",), ids[order])}
    if types is not None:
        coords["lammps_type"] = xr.Variable(("particle",), types[order])
    attrs = {"source": str(path), "source_sha256": sha, "first_timestep": int(steps[0]),
             "velocity_source": velocity_source, "time_unit": time_label,
             "length_unit": "the dump's length unit (LAMMPS dumps do not record their units style)",
             "mass_unit": ("the dump's mass unit" if "mass" in per_atom or mass is not None
                           else "one disk mass (the dump has no mass column)"),
             "species_map": json.dumps({str(k): v for k, v in table.items()})}
    if dt is not None:
        attrs["lammps_dt"] = float(dt)
    return frames_dataset(
        name=path.stem, simulator="lammps", box=L, kind=kind, time=time, position=pos[:, order],
        image=img[:, order] if axes.any() else None, velocity=vel[:, order], radius=rad[order], mass=m[order],
        species=names[order], spin=None if spin is None else spin[:, order], coords=coords, attrs=attrs,
        seed=file_seed(sha))


# ----------------------------------------------------------------------------- writing
def type_map(species: list[str]) -> dict[str, int]:
    """Species name -> LAMMPS type (1-based): ``type<k>`` keeps k, ``b`` is 1, the rest in
    sorted order after the numbers taken."""
    names = sorted(set(species), key=lambda s: (s != "b", s))
    out: dict[str, int] = {}
    for s in names:
        m = re.fullmatch(r"type(\d+)", s)
        if m:
            out[s] = int(m.group(1))
    free = (k for k in range(1, len(names) + len(out) + 2) if k not in out.values())
    for s in names:
        if s not in out:
            out[s] = next(free)
    return out


def _bounds_flags(ds: xr.Dataset) -> tuple[float, str]:
    L = float(ds.attrs["box"])
    periodic = make_boundary(str(ds.attrs["boundary"]), L).periodic
    return L, " ".join("pp" if p else "ff" for p in periodic) + " pp"


def write_lammps_dump(ds: xr.Dataset, path, *, dt: float | None = None, time: bool = False) -> Path:
    """A stationary run as a LAMMPS text dump (see the module docstring)."""
    ds = stationary(ds)
    L, flags = _bounds_flags(ds)
    species = species_of(ds)
    types = type_map(species)
    typ = np.array([types[s] for s in species], np.int64)
    n = len(species)
    ids = np.arange(1, n + 1)
    steps, _ = timestep_of(ds, dt)
    r, m = ds["radius"].values, ds["mass"].values
    img_all = ds["image"].values if "image" in ds else None
    spin_all = ds["spin"].values if "spin" in ds else None
    header_cols = "id type x y z ix iy iz vx vy vz radius mass" + (" omegaz" if spin_all is not None else "")
    path = Path(path)
    zeros = np.zeros(n)
    izeros = np.zeros(n, np.int64)
    with open(path, "w") as f:
        for k in range(ds.sizes["time"]):
            x, v = ds["position"].values[k], ds["velocity"].values[k]
            img = img_all[k] if img_all is not None else np.zeros((n, 2), np.int64)
            if time:
                f.write(f"ITEM: TIME\n{float(ds['time'].values[k])!r}\n")
            f.write(f"ITEM: TIMESTEP\n{int(steps[k])}\nITEM: NUMBER OF ATOMS\n{n}\n"
                    f"ITEM: BOX BOUNDS {flags}\n0 {L!r}\n0 {L!r}\n-0.5 0.5\nITEM: ATOMS {header_cols}\n")
            table = [ids, typ, x[:, 0], x[:, 1], zeros, img[:, 0], img[:, 1], izeros, v[:, 0], v[:, 1], zeros, r, m]
            fmt = ["%d", "%d", "%.17g", "%.17g", "%g", "%d", "%d", "%d", "%.17g", "%.17g", "%g", "%.17g", "%.17g"]
            if spin_all is not None:
                table.append(spin_all[k])
                fmt.append("%.17g")
            np.savetxt(f, np.column_stack(table), fmt=fmt)
    return path


#: LAMMPS's read_data for atom_style sphere: mass = density x 4/3 π R³
_SPHERE_VOLUME = 4.0 / 3.0 * math.pi


def write_lammps_data(ds: xr.Dataset, path, *, frame: int = -1) -> Path:
    """One frame of a stationary run as a LAMMPS data file (see the module docstring)."""
    ds = stationary(ds)
    L = float(ds.attrs["box"])
    species = species_of(ds)
    types = type_map(species)
    k = int(frame) % ds.sizes["time"]
    x, v = ds["position"].values[k], ds["velocity"].values[k]
    img = ds["image"].values[k] if "image" in ds else np.zeros_like(x, dtype=np.int64)
    w = ds["spin"].values[k] if "spin" in ds else np.zeros(len(species))
    r, m = ds["radius"].values, ds["mass"].values
    rho = m / (_SPHERE_VOLUME * r**3)
    path = Path(path)
    t = float(ds["time"].values[k])
    with open(path, "w") as f:
        f.write(f"LAMMPS data file from granxr (run {ds.attrs.get('simulator', '?')}, time {t!r}, frame {k})\n\n")
        f.write(f"{len(species)} atoms\n{max(types.values())} atom types\n\n")
        f.write(f"0 {L!r} xlo xhi\n0 {L!r} ylo yhi\n-0.5 0.5 zlo zhi\n\nAtoms # sphere\n\n")
        for q, s in enumerate(species):
            f.write(f"{q + 1} {types[s]} {2 * float(r[q])!r} {float(rho[q])!r} {float(x[q, 0])!r} "
                    f"{float(x[q, 1])!r} 0 {int(img[q, 0])} {int(img[q, 1])} 0\n")
        f.write("\nVelocities\n\n")
        for q in range(len(species)):
            f.write(f"{q + 1} {float(v[q, 0])!r} {float(v[q, 1])!r} 0 0 0 {float(w[q])!r}\n")
    return path


#: the section headers of a LAMMPS data file (read_data); the reader reads Atoms, Velocities
#: and (atom_style atomic) Masses, and skips the others by their header
_DATA_SECTIONS = frozenset((
    "Atoms", "Velocities", "Masses", "Ellipsoids", "Lines", "Triangles", "Bodies", "Bonds", "Angles", "Dihedrals",
    "Impropers", "Pair Coeffs", "PairIJ Coeffs", "Bond Coeffs", "Angle Coeffs", "Dihedral Coeffs", "Improper Coeffs",
    "BondBond Coeffs", "BondAngle Coeffs", "MiddleBondTorsion Coeffs", "EndBondTorsion Coeffs", "AngleTorsion Coeffs",
    "AngleAngleTorsion Coeffs", "BondBond13 Coeffs", "AngleAngle Coeffs", "Atom Type Labels", "Bond Type Labels",
    "Angle Type Labels", "Dihedral Type Labels", "Improper Type Labels"))
#: the Atoms columns (without the optional image flags ix iy iz) of the styles granxr reads
_DATA_STYLES = {"sphere": ("id", "type", "diameter", "density", "x", "y", "z"), "atomic": ("id", "type", "x", "y", "z")}
#: the Velocities columns of those styles
_DATA_VELOCITIES = {"sphere": ("id", "vx", "vy", "vz", "wx", "wy", "wz"), "atomic": ("id", "vx", "vy", "vz")}
#: Atoms columns (without image flags) of other LAMMPS atom styles: a count that several styles
#: have does not say which style the file is
_OTHER_STYLES = {"charge": 6, "bond": 6, "angle": 6, "molecular": 6, "dpd": 6, "full": 7, "ellipsoid": 7,
                 "peri": 7, "body": 7, "line": 8, "tri": 8, "electron": 8, "dipole": 9, "spin": 9}
_SECTION_LIKE = re.compile(r"[A-Z][A-Za-z0-9]*( +[A-Za-z][A-Za-z0-9/]*)*")


class _Section:
    __slots__ = ("name", "line", "style", "rows")

    def __init__(self, name: str, line: int, style: str | None):
        self.name, self.line, self.style = name, line, style
        self.rows: list[tuple[int, str]] = []  # (line number, text without its comment)


def _data_sections(path: Path) -> tuple[list[tuple[int, str]], dict[str, _Section]]:
    """(header lines, section name -> :class:`_Section`) of a LAMMPS data file, with 1-based line
    numbers; comments are stripped, the style comment of a section's title (``Atoms # sphere``)
    is kept as its ``style``. A line that looks like a section header but is none is refused."""
    head: list[tuple[int, str]] = []
    sections: dict[str, _Section] = {}
    current: _Section | None = None
    with open(path) as f:
        lines = f.read().split("\n")
    for k, line in enumerate(lines[1:], start=2):  # the first line is a title
        text, _, comment = line.partition("#")
        text = " ".join(text.split())
        if not text:
            continue
        if text in _DATA_SECTIONS:
            if text in sections:
                raise ValueError(f"{path}: line {k}: {text}: a second {text} section "
                                 f"(the first is at line {sections[text].line})")
            style = comment.split()[0] if comment.split() else None
            current = sections[text] = _Section(text, k, style)
        elif _SECTION_LIKE.fullmatch(text):
            raise ValueError(f"{path}: line {k}: {text[:40]!r}: not a section of a LAMMPS data file (read_data "
                             f"knows Atoms, Velocities, Masses, Bonds, ..., Pair Coeffs, Bond Coeffs, ...)")
        elif current is None:
            head.append((k, text))
        else:
            current.rows.append((k, text))
    return head, sections


def _data_rows(path: Path, section: _Section, columns: tuple[str, ...], k: int) -> np.ndarray:
    """The rows of ``section`` as (n, k) floats, every row ``k`` numbers named by ``columns``
    (k long), or a one-line error naming the line and the column."""
    parts = [text.split() for _, text in section.rows]
    for (line, _), p in zip(section.rows, parts):
        if len(p) != k:
            raise ValueError(f"{path}: line {line}: {section.name}: {len(p)} values, the first row "
                             f"(line {section.rows[0][0]}) has {k}")
    try:
        rows = np.array(parts, dtype=np.float64).reshape(len(parts), k)
    except ValueError:
        for (line, text), p in zip(section.rows, parts):
            for c, v in enumerate(p):
                try:
                    float(v)
                except ValueError:
                    raise ValueError(f"{path}: line {line}: {section.name}: {columns[c]}: not a number: "
                                     f"{v[:20]!r} in {text[:60]!r}") from None
        raise
    bad = np.argwhere(~np.isfinite(rows))
    if bad.size:
        r, c = bad[0]
        raise ValueError(f"{path}: line {section.rows[r][0]}: {section.name}: {columns[c]}: "
                         f"{section.rows[r][1].split()[c]!r} is not a finite number "
                         f"({'atom id' if columns[0] == 'id' else columns[0]} {section.rows[r][1].split()[0]})")
    for c, name in enumerate(columns):
        if name in ("id", "type", "ix", "iy", "iz"):
            odd = np.flatnonzero(rows[:, c] != np.round(rows[:, c]))
            if odd.size:
                raise ValueError(f"{path}: line {section.rows[odd[0]][0]}: {section.name}: {name}: "
                                 f"{section.rows[odd[0]][1].split()[c]!r} is not an integer")
    return rows


def _atom_style(path: Path, atoms: _Section, k: int) -> str:
    """The atom style of the Atoms section with ``k`` columns: its style comment (``Atoms #
    sphere``, as LAMMPS write_data writes it), else the one style that has k columns."""
    where = f"{path}: line {atoms.line}: Atoms"
    if atoms.style is not None:
        style = atoms.style
        if style not in _DATA_STYLES:
            raise ValueError(f"{where} # {style}: granxr reads atom_style sphere or atomic, not {style}")
        base = len(_DATA_STYLES[style])
        if k not in (base, base + 3):
            raise ValueError(f"{path}: line {atoms.rows[0][0]}: Atoms: {k} columns, atom_style {style} has "
                             f"{base} or {base + 3} (with image flags)")
        return style
    counts = {s: len(c) for s, c in _DATA_STYLES.items()} | _OTHER_STYLES
    having = [s for s, b in counts.items() if k in (b, b + 3)]
    if len(having) == 1 and having[0] in _DATA_STYLES:
        return having[0]
    if any(s in _DATA_STYLES for s in having):
        raise ValueError(f"{where}: no style comment, and {k} columns fit atom_style {', '.join(having)}: "
                         f"add '# sphere' (or '# atomic') after 'Atoms' to say which")
    raise ValueError(f"{where}: {k} columns" + (f", as in atom_style {', '.join(having)}" if having else "")
                     + ": granxr reads atom_style sphere (7 or 10 columns) or atomic (5 or 8)")


def _data_header(path: Path, head: list[tuple[int, str]]) -> tuple[int, dict[str, tuple[float, float]]]:
    """(N atoms, axis -> (lo, hi)) from the header lines, or a one-line error naming the line."""
    box: dict[str, tuple[float, float]] = {}
    n = n_line = None
    for k, line in head:
        parts = line.split()
        if parts[-1:] == ["atoms"] and len(parts) == 2:
            if not re.fullmatch(r"[+-]?\d+", parts[0]):
                raise ValueError(f"{path}: line {k}: atoms: expected an integer, got {line[:40]!r}")
            n, n_line = int(parts[0]), k
        elif len(parts) == 4 and parts[2:] in (["xlo", "xhi"], ["ylo", "yhi"], ["zlo", "zhi"]):
            axis = parts[2][0]
            try:
                lo, hi = float(parts[0]), float(parts[1])
            except ValueError:
                lo = hi = math.nan
            if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
                raise ValueError(f"{path}: line {k}: {axis}lo {axis}hi: expected two finite numbers lo < hi, "
                                 f"got {line[:40]!r}")
            box[axis] = (lo, hi)
        elif (parts[-3:] == ["xy", "xz", "yz"] or parts[-1] in ("avec", "bvec", "cvec")
              or parts[-2:] == ["abc", "origin"]):
            raise ValueError(f"{path}: line {k}: {line[:40]}: a triclinic box; granxr boxes are square")
    if n is None:
        raise ValueError(f"{path}: the header gives no 'N atoms' line")
    if n <= 0:
        raise ValueError(f"{path}: line {n_line}: atoms: {n} atoms: no atoms to read")
    for axis in "xy":
        if axis not in box:
            raise ValueError(f"{path}: the header gives no '{axis}lo {axis}hi' line")
    return n, box


def read_lammps_data(path, *, species: dict | None = None, radius=None, boundary: str = "periodic") -> xr.Dataset:
    """A LAMMPS data file as a one-frame granxr dataset (see the module docstring)."""
    path = Path(path)
    if boundary not in BOUNDARIES:
        raise ValueError(f"boundary: one of {', '.join(BOUNDARIES)}, got {boundary!r}")
    head, sections = _data_sections(path)
    n, box = _data_header(path, head)
    L = box["x"][1] - box["x"][0]
    if not math.isclose(L, box["y"][1] - box["y"][0], rel_tol=1e-9):
        raise ValueError(f"{path}: the box is {L:g} x {box['y'][1] - box['y'][0]:g}; granxr boxes are square")
    atoms = sections.get("Atoms")
    if atoms is None:
        raise ValueError(f"{path}: no Atoms section")
    if len(atoms.rows) != n:
        raise ValueError(f"{path}: line {atoms.line}: Atoms: {len(atoms.rows)} rows for {n} atoms")
    k = len(atoms.rows[0][1].split())
    style = _atom_style(path, atoms, k)
    base = _DATA_STYLES[style]
    has_img = k == len(base) + 3
    rows = _data_rows(path, atoms, base + (("ix", "iy", "iz") if has_img else ()), k)
    line_of = np.array([line for line, _ in atoms.rows])
    order = np.argsort(rows[:, 0], kind="stable")
    rows, line_of = rows[order], line_of[order]
    ids, types = rows[:, 0].astype(np.int64), rows[:, 1].astype(np.int64)
    twice = np.flatnonzero(np.diff(ids) == 0)
    if twice.size:
        j = int(twice[0])
        raise ValueError(f"{path}: line {line_of[j + 1]}: Atoms: id: atom id {ids[j]} appears more than once "
                         f"(also at line {line_of[j]})")
    xyz = base.index("x")
    z = rows[:, xyz + 2]
    off = np.flatnonzero(np.abs(z - z[0]) > 1e-9 * L)
    if off.size:
        j = int(off[0])
        raise ValueError(f"{path}: line {line_of[j]}: Atoms: z: z varies ({z[0]:g} for atom id {ids[0]}, {z[j]:g} "
                         f"for atom id {ids[j]}): 3D data; granxr reads 2D data files (LAMMPS dimension 2)")
    if style == "sphere":
        radius = rows[:, 2] / 2
        mass = np.where(radius > 0, rows[:, 3] * _SPHERE_VOLUME * radius**3, rows[:, 3])
    else:
        msec = sections.get("Masses")
        if msec is None or not msec.rows:
            raise ValueError(f"{path}: atom_style atomic without a Masses section")
        mrows = _data_rows(path, msec, ("type", "mass"), 2)
        masses: dict[int, float] = {}
        for (line, _), (t, m) in zip(msec.rows, mrows):
            if int(t) in masses:
                raise ValueError(f"{path}: line {line}: Masses: type: type {int(t)} appears more than once")
            masses[int(t)] = float(m)
        missing = sorted(set(types.tolist()) - set(masses))
        if missing:
            j = int(np.flatnonzero(types == missing[0])[0])
            raise ValueError(f"{path}: line {line_of[j]}: Atoms: type: type {missing[0]} has no mass in Masses "
                             f"(line {msec.line}: types {', '.join(map(str, sorted(masses)))})")
        mass = np.array([masses[int(t)] for t in types])
        if radius is None:
            raise ValueError(f"{path}: atom_style atomic has no radii: pass radius= (one value or TYPE=R per type)")
        radius = _per_atom(radius, "radius", types, n, path)
    positive(radius, "radius", str(path), ids, "atom id")
    positive(mass, "mass", str(path), ids, "atom id")
    vel = np.zeros((n, 2))
    spin = None
    velocity_source = "none in the file: zero"
    vsec = sections.get("Velocities")
    if vsec is not None:
        vcols = _DATA_VELOCITIES[style]
        if not vsec.rows:
            raise ValueError(f"{path}: line {vsec.line}: Velocities: no rows for {n} atoms")
        kv = len(vsec.rows[0][1].split())
        if kv != len(vcols):
            raise ValueError(f"{path}: line {vsec.rows[0][0]}: Velocities: {kv} columns, atom_style {style} has "
                             f"{len(vcols)} ({' '.join(vcols)})")
        vrows = _data_rows(path, vsec, vcols, kv)
        vline = np.array([line for line, _ in vsec.rows])
        vorder = np.argsort(vrows[:, 0], kind="stable")
        vrows, vline = vrows[vorder], vline[vorder]
        vids = vrows[:, 0].astype(np.int64)
        if vids.shape != ids.shape or not np.array_equal(vids, ids):
            extra = np.setdiff1d(vids, ids)
            twice = vids[1:][np.diff(vids) == 0]
            lacking = np.setdiff1d(ids, vids)
            what = (f"atom id {extra[0]} is not in Atoms" if extra.size else
                    f"atom id {twice[0]} appears more than once" if twice.size else
                    f"atom id {lacking[0]} has no row")
            raise ValueError(f"{path}: line {vsec.line}: Velocities: id: {what}: other atom ids than the "
                             f"Atoms section's")
        for c, name in enumerate(vcols):
            if name in ("vz", "wx", "wy"):
                moving = np.flatnonzero(vrows[:, c] != 0)
                if moving.size:
                    j = int(moving[0])
                    how = "moves along z" if name == "vz" else "rotates out of the plane"
                    raise ValueError(f"{path}: line {vline[j]}: Velocities: {name}: atom id {vids[j]} {how} "
                                     f"({name} = {vrows[j, c]:g}): 3D data; granxr reads 2D data files "
                                     f"(LAMMPS dimension 2)")
        vel = vrows[:, 1:3]
        velocity_source = "data file (Velocities)"
        if style == "sphere":
            spin = vrows[:, 6][None]
    raw = rows[:, xyz:xyz + 2] - np.array([box["x"][0], box["y"][0]])
    img = rows[:, len(base):len(base) + 2].astype(np.int64) if has_img else np.zeros((n, 2), np.int64)
    axes = np.array(BOUNDARIES[boundary].periodic)
    pos, img = wrap(raw, np.where(axes, img, 0), L, axes)
    names, table = _species(types, species, path)
    order = np.argsort(names != "s", kind="stable") if np.count_nonzero(names == "s") == 1 else np.arange(n)
    sha = file_sha256(path)
    attrs = {"source": str(path), "source_sha256": sha, "velocity_source": velocity_source,
             "time_unit": "the file's time unit", "length_unit": "the file's length unit",
             "mass_unit": "the file's mass unit", "inertia_factor": 0.4,
             "species_map": json.dumps({str(k): v for k, v in table.items()})}
    coords = {"lammps_id": xr.Variable(("particle",), ids[order]),
              "lammps_type": xr.Variable(("particle",), types[order])}
    return frames_dataset(
        name=path.stem, simulator="lammps", box=L, kind=boundary, time=np.zeros(1),
        position=pos[None, order], image=img[None, order], velocity=vel[None, order], radius=radius[order],
        mass=mass[order], species=names[order], spin=None if spin is None else spin[:, order], coords=coords,
        attrs=attrs, seed=file_seed(sha))
