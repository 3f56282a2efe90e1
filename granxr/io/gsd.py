"""HOOMD-blue's GSD format, in and out (the ``gsd`` package: ``pip install 'granxr[io]'``).

:func:`write_gsd` (ds, path, *, dt=None) -> Path
    a stationary run (T frames, N disks), one GSD frame per time, as ``gsd.hoomd`` reads it:

    * ``configuration``: ``box`` = [L, L, 0, 0, 0, 0], ``dimensions`` = 2, ``step`` the real
      timestep (:func:`granxr.io._common.timestep_of`: the time-step engine's own step, else
      ``dt``, else a thousandth of the sampling interval);
    * ``particles``: ``position`` (N, 3) shifted to HOOMD's box centred at 0 with z = 0,
      ``image``, ``velocity``, ``diameter`` = 2R, ``mass``, ``typeid``/``types`` from the species
      (``b`` first); rough runs add ``moment_inertia`` (0, 0, I) and ``angmom`` (0, 0, 0, 2 I ω)
      with the identity ``orientation`` (HOOMD's quaternion angular momentum of a rotation
      about z);
    * ``log/granxr/time`` the exact time (float64), ``log/granxr/dt`` the step, and in frame 0
      ``log/granxr/attrs`` the dataset's attrs as JSON (so :func:`read_gsd` gives the run back).
:func:`read_gsd` (path, *, dt=None, time_unit=None) -> Dataset
    a 2D GSD trajectory as a stationary dataset: positions back into [0, L) with the images,
    velocities, radius = diameter/2, mass, species from the type names, ``spin`` from ``angmom``
    and ``moment_inertia`` when the file has them. Times from ``log/granxr/time``, else step x
    ``dt``; a file with neither (and no ``time_unit="timestep"``) is refused, like a file
    without velocities and one frame (with several, velocities come from central differences
    of the unwrapped path: attrs ``velocity_source``). The momenta (velocity, image, angmom)
    count as per frame only when one of them is stored after frame 0 (:func:`_momenta`); else
    velocities come from the path, images from jumps of more than L/2, no spin, and the attr
    ``not_per_frame`` names what was left. ``inertia_factor`` = I / (m R²) from the file.
    Refused in one line: a tilted box, a box that is not square, not > 0 or changes, 3D data
    (``dimensions`` 3 with z or v_z not zero), a changing N, types, diameters or masses that
    change, a typeid beyond the types, moments of inertia that are not one q m R², positions
    that are not finite, steps that do not increase.
    Positions and velocities are float32 in GSD.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import xarray as xr

from granxr.io._common import (check_dt, file_seed, file_sha256, frames_dataset, images_from_jumps, inertia_of,
                               need, species_of, stationary, timestep_of)
from granxr.io.lammps import wrap

__all__ = ["write_gsd", "read_gsd"]


def write_gsd(ds: xr.Dataset, path, *, dt: float | None = None) -> Path:
    """A stationary run as a HOOMD GSD trajectory (see the module docstring)."""
    hoomd = need("gsd.hoomd", "writing GSD")
    ds = stationary(ds)
    L = float(ds.attrs["box"])
    species = species_of(ds)
    types = sorted(set(species), key=lambda t: (t != "b", t))
    typeid = np.array([types.index(s) for s in species], np.uint32)
    diameter = (2 * ds["radius"].values).astype(np.float32)
    mass = ds["mass"].values.astype(np.float32)
    steps, step_dt = timestep_of(ds, dt)
    n = ds.sizes["particle"]
    spin = ds["spin"].values if "spin" in ds else None
    inertia = inertia_of(ds) if spin is not None else None
    path = Path(path)
    with hoomd.open(str(path), "w") as f:
        for k in range(ds.sizes["time"]):
            fr = hoomd.Frame()
            fr.configuration.step = int(steps[k])
            fr.configuration.dimensions = 2
            fr.configuration.box = [L, L, 0.0, 0.0, 0.0, 0.0]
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
            if spin is not None and inertia is not None:
                mi = np.zeros((n, 3), np.float32)
                mi[:, 2] = inertia
                fr.particles.moment_inertia = mi
                orient = np.zeros((n, 4), np.float32)
                orient[:, 0] = 1.0
                fr.particles.orientation = orient
                am = np.zeros((n, 4), np.float32)
                am[:, 3] = 2.0 * inertia * spin[k]
                fr.particles.angmom = am
            fr.log["granxr/time"] = np.array([float(ds["time"].values[k])])
            fr.log["granxr/dt"] = np.array([step_dt])
            if k == 0:
                fr.log["granxr/attrs"] = np.frombuffer(json.dumps(ds.attrs, default=str).encode(), np.uint8)
            f.append(fr)
    return path


#: HOOMD's ``momentum`` category: stored per frame or in frame 0 only, together
MOMENTA = ("velocity", "image", "angmom")


def _momenta(f, n_frames: int) -> tuple[dict[str, bool], list[str]]:
    """Which of :data:`MOMENTA` hold each frame's own values, and which are frame 0's only.

    GSD omits a chunk from a frame where it equals frame 0's (in frame 0: where it equals its
    default, e.g. zero velocities), and ``gsd.hoomd`` fills such a frame with frame 0's values.
    HOOMD's writer, by default, stores the momenta in frame 0 only, and the same filling then
    repeats the start for the whole trajectory. So the momenta are per frame when one of them is
    stored in a frame after the first (or the file has one frame); each is then read where it is
    stored anywhere (a velocity never stored is unknown, not zero)."""
    def stored(k: int, c: str) -> bool:
        return bool(f.file.chunk_exists(frame=k, name=f"particles/{c}"))

    later = n_frames == 1 or any(stored(k, c) for c in MOMENTA for k in range(1, n_frames))
    per_frame = {c: later and any(stored(k, c) for k in range(n_frames)) for c in MOMENTA}
    first_only = [] if later else [c for c in MOMENTA if stored(0, c)]
    return per_frame, first_only


def _static(frames, where, name: str) -> np.ndarray:
    """A per-particle property (``particles.<name>``) that must not change between frames."""
    v0 = np.asarray(getattr(frames[0].particles, name))
    for k, fr in enumerate(frames[1:], 1):
        if not np.array_equal(np.asarray(getattr(fr.particles, name)), v0):
            raise ValueError(f"{where(k, fr)}: particles.{name} changes from frame 0's: granxr disks keep "
                             f"their type, size and mass")
    return v0


def read_gsd(path, *, dt: float | None = None, time_unit: str | None = None) -> xr.Dataset:
    """A 2D GSD trajectory as a granxr dataset (see the module docstring)."""
    hoomd = need("gsd.hoomd", "reading GSD")
    path = Path(path)
    if time_unit not in (None, "timestep"):
        raise ValueError(f"time_unit: 'timestep' or None (with dt or log/granxr/time), got {time_unit!r}")
    dt = check_dt(dt)
    with hoomd.open(str(path), "r") as f:
        frames = list(f)
        if not frames:
            raise ValueError(f"{path}: no frames")
        T = len(frames)
        per_frame, only_first = _momenta(f, T)
        has_vel, has_img = per_frame["velocity"], per_frame["image"]
        has_angmom = per_frame["angmom"] and any(
            f.file.chunk_exists(frame=k, name="particles/moment_inertia") for k in range(T))

    def where(k, fr):
        return f"{path}: frame {k} (step {int(fr.configuration.step)})"

    f0 = frames[0]
    box = np.asarray(f0.configuration.box, dtype=np.float64)
    L = float(box[0])
    where0 = f"{path}: frame 0 (step {int(f0.configuration.step)})"
    if np.any(box[3:] != 0):
        raise ValueError(f"{where0}: configuration.box tilts {box[3:].tolist()}: a triclinic box; granxr boxes are square")
    if not math.isclose(L, float(box[1]), rel_tol=1e-6):
        raise ValueError(f"{where0}: configuration.box {box[0]:g} x {box[1]:g}: granxr boxes are square")
    n = int(f0.particles.N)
    if not (math.isfinite(L) and L > 0):
        raise ValueError(f"{where0}: configuration.box {box[0]:g} x {box[1]:g}: the box side must be > 0")
    for k, fr in enumerate(frames):
        if int(fr.particles.N) != n:
            raise ValueError(f"{where(k, fr)}: particles.N {int(fr.particles.N)}, frame 0 has {n}: granxr runs keep N fixed")
        if not np.allclose(np.asarray(fr.configuration.box, dtype=np.float64), box, rtol=1e-6):
            raise ValueError(f"{where(k, fr)}: configuration.box changes: granxr boxes are fixed")
        if np.abs(fr.particles.position[:, 2]).max(initial=0.0) > 0 or (
                has_vel and np.abs(fr.particles.velocity[:, 2]).max(initial=0.0) > 0):
            raise ValueError(f"{where(k, fr)}: particles.position/velocity: z or v_z not zero: 3D data; "
                             f"granxr reads 2D files")
    own = "granxr/attrs" in f0.log
    times = [fr.log.get("granxr/time") for fr in frames]
    steps = np.array([int(fr.configuration.step) for fr in frames], np.int64)
    if all(t is not None for t in times) and dt is None:
        time = np.array([float(t[0]) for t in times])
        time_label = "the file's time unit (log/granxr/time)"
    elif dt is not None or time_unit == "timestep" or not has_vel:
        time = steps.astype(np.float64) * (1.0 if dt is None else float(dt))
        time_label = "one step" if dt is None else "the file's time unit (step x dt)"
    else:
        raise ValueError(f"{path}: the file gives steps, not times, and its velocities are in its time unit: pass dt "
                         f"(the run's timestep), or time_unit='timestep' (velocities from the positions)")
    raw = np.stack([fr.particles.position[:, :2] for fr in frames]).astype(np.float64) + L / 2
    if not np.isfinite(raw).all():
        k = int(np.flatnonzero(~np.isfinite(raw).all(axis=(1, 2)))[0])
        raise ValueError(f"{where(k, frames[k])}: particles.position: not finite (NaN or inf)")
    attrs = json.loads(bytes(f0.log["granxr/attrs"]).decode()) if own else {}
    from granxr.boundary import make_boundary

    kind = str(attrs.get("boundary", "periodic"))
    axes = np.array(make_boundary(kind, L).periodic)
    if has_img:
        img = np.stack([fr.particles.image[:, :2] for fr in frames]).astype(np.int64)
        pos, img = wrap(raw, np.where(axes, img, 0), L, axes)
    else:  # frame 0's images (if any) and then the crossings: jumps of more than L/2
        img0 = np.asarray(f0.particles.image[:, :2], np.int64)[None]
        pos, img = wrap(raw, np.where(axes, np.broadcast_to(img0, raw.shape), 0), L, axes)
        img = img[:1] + images_from_jumps(pos, axes, L)
    if has_vel and (dt is not None or own or time_unit != "timestep"):
        vel = np.stack([fr.particles.velocity[:, :2] for fr in frames]).astype(np.float64)
        velocity_source = "file (particles/velocity)"
    elif len(frames) > 1:
        vel = np.gradient(pos + img * L, time, axis=0)
        velocity_source = "central differences of the unwrapped positions"
    else:
        raise ValueError(f"{path}: one frame and no particles/velocity: velocities unknown")
    spin = None
    mass = _static(frames, where, "mass").astype(np.float64)
    radius = _static(frames, where, "diameter").astype(np.float64) / 2
    typeid = _static(frames, where, "typeid")
    types = list(f0.particles.types)
    if typeid.size and int(typeid.max()) >= len(types):
        raise ValueError(f"{where0}: particles.typeid {int(typeid.max())}: the file names {len(types)} types")
    extra: dict = {}
    if only_first:
        extra["not_per_frame"] = (f"particles/{', particles/'.join(only_first)} stored in frame 0 only (HOOMD's "
                                  f"default dynamic quantities): not read as the trajectory's")
    I = _static(frames, where, "moment_inertia")[:, 2].astype(np.float64) if has_angmom else None
    if I is not None and not (I > 0).any():  # point particles: no rotation to read
        has_angmom = False
    if has_angmom:
        assert I is not None
        if not (I > 0).all():
            raise ValueError(f"{where0}: particles.moment_inertia: I_z is 0 for some disks and not for others")
        factor = I / (mass * radius**2)
        if not np.allclose(factor, factor[0], rtol=1e-5):
            raise ValueError(f"{where0}: particles.moment_inertia: I / (m R²) from {factor.min():.4g} to "
                             f"{factor.max():.4g}; granxr disks share one mass distribution (I = q m R², one q)")
        extra["inertia_factor"] = float(np.median(factor))
        spin = np.zeros((len(frames), n))
        for k, fr in enumerate(frames):
            q, p = np.asarray(fr.particles.orientation, np.float64), np.asarray(fr.particles.angmom, np.float64)
            lz = (q[:, 0] * p[:, 3] - q[:, 3] * p[:, 0] - q[:, 1] * p[:, 2] + q[:, 2] * p[:, 1]) / 2
            spin[k] = np.divide(lz, I, out=np.zeros(n), where=I > 0)
    species = np.array([types[i] for i in typeid], dtype=object)
    sha = file_sha256(path)
    extra.update({"source": str(path), "source_sha256": sha, "velocity_source": velocity_source,
                  "time_unit": time_label, "length_unit": "the file's length unit",
                  "mass_unit": "the file's mass unit", "first_timestep": int(steps[0])})
    ds = frames_dataset(name=path.stem, simulator="hoomd", box=L, kind=kind, time=time, position=pos,
                        image=img if axes.any() else None, velocity=vel, radius=radius,
                        mass=mass, species=species, spin=spin, attrs=extra,
                        seed=file_seed(sha), from_zero=not own)
    if own:  # a granxr file: the run as it was
        ds.attrs = attrs
    return ds
