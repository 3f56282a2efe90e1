"""Initial states shared by all simulators.

:func:`initial_state` turns a :class:`~granxr.scene.Scene` and its seed into arrays:

- ``radius, mass, inertia`` (N,), ``species`` (N,) "s"/"b" (the tracer, if any, is particle 0),
- ``position`` (N, 2): random non-overlapping placement in [0, L)² (walls: centres R from the
  walls), by random sequential insertion on a cell grid, falling back to a jittered triangular
  lattice when insertion cannot reach the density (RSA saturates near φ ≈ 0.547 in 2D),
- ``velocity`` (N, 2): Maxwellian with the bath's requested ⟨v²⟩ (exactly, over bath disks) and
  the tracer's ⟨v_s²⟩ (default equipartition m_s⟨v_s²⟩ = m_b⟨v_b²⟩; a requested value is kept
  exactly), then total linear momentum and angular momentum about the centre of mass set to zero
  (the paper does this) by a rigid shift and rotation of the bath velocities,
- ``spin`` (N,) or None: only for rough disks; Gaussian with I⟨w²⟩ = T_b, total spin momentum 0.

The same scene and seed give bit-identical arrays (numpy ``Generator(PCG64(seed))``; the
momentum and energy sums are exactly rounded, :mod:`granxr.exact`: the same on every machine).

A saved state (``initial.from``, :func:`granxr.scene.parse_source`) replaces the random
placement and the Maxwellian: :func:`load_source` reads the frame (a frame of a stationary run
of the catalog; a GSD file's frame, :func:`granxr.io.read_gsd`; a LAMMPS data file,
:func:`granxr.io.read_lammps_data` with types 1 → "b", 2 → "s" as granxr writes them and the
scene's boundary, which a data file does not state) and :func:`initial_state` uses it as is:

- ``position`` from the source, wrapped into [0, L) along the scene's periodic axes (the wraps
  are added to the images); along walls as saved (the engines refuse a centre beyond a wall);
- ``velocity`` from the source, bit for bit: no momentum zeroing, no rescaling, ``initial.v2``
  ignored (the time-step engine stores half-step velocities: a disk in contact at the saved
  instant starts with its velocity plus the half-step force kick F dt / 2m, the others exactly);
- ``spin`` from the source for rough disks; a rough scene whose source has no spin starts with
  zero spin (logged, and the run's attrs say ``initial_spin``); a smooth scene drops the spin;
- ``image`` (N, 2) int: the source's images (periodic axes of the scene; 0 along walls, 0 when
  the source has none), the images the run's recorded ``image`` starts from (the stationary
  protocol adds them to the engine's counts, which start at 0), so that the unwrapped positions
  of a continued trajectory continue the source's (an MSD is unaffected either way);
- ``radius``, ``mass``, ``inertia``, ``species`` are the scene's: the source must agree (N, box,
  each radius and mass within 1e-12 relative, 1e-6 for float32 sources such as GSD; species,
  the tracer particle 0), else a one-line ``ValueError`` naming ``initial.from``, the field and
  both values.

:func:`resolve_source` rewrites ``initial.from`` into the form a run is keyed and stored by (the
full run key and the exact frame time; a file's frame index and sha256 pin).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from granxr.boundary import Boundary, make_boundary
from granxr.boundary_kernels import admissible, min_image
from granxr.exact import mean_square, solve3, xsum
from granxr.scene import Scene, Source, file_digest, gsd_frames

log = logging.getLogger(__name__)

#: how close a source's radii, masses and box must be to the scene's (relative): float64 sources,
#: and float32 ones (GSD stores diameters and masses as float32)
MATCH_RTOL = 1e-12
MATCH_RTOL_FLOAT32 = 1e-6
#: a frame time ``T`` of ``KEY@T`` matches a stored time within this (relative)
TIME_RTOL = 1e-9


@dataclass
class InitialState:
    position: np.ndarray
    velocity: np.ndarray
    radius: np.ndarray
    mass: np.ndarray
    inertia: np.ndarray
    species: np.ndarray
    spin: np.ndarray | None
    boundary: Boundary
    #: (N, 2) int64: the periodic images the run's recorded images start from (a saved state's),
    #: or None (0)
    image: np.ndarray | None = None
    #: run attrs describing where the state came from (``initial_from``, ...)
    notes: dict[str, Any] = field(default_factory=dict)


@dataclass
class SavedState:
    """One frame of a saved state (:func:`load_source`): arrays in the source's particle order."""

    position: np.ndarray          # (N, 2) float64
    velocity: np.ndarray          # (N, 2) float64
    spin: np.ndarray | None       # (N,) or None
    image: np.ndarray | None      # (N, 2) int64 or None
    radius: np.ndarray            # (N,)
    mass: np.ndarray              # (N,)
    species: np.ndarray           # (N,) str
    box: float
    time: float
    label: str                    # how messages name it
    float32: bool = False         # stored at float32 precision (GSD)


@numba.njit(cache=True)
def _insert(pos, radius, placed, order, candidates, lo, hi, box, px, py, walls, head, nxt, ncell, cell):
    """Random sequential insertion: try ``candidates`` (K, 2) in [0,1)² for the disks in ``order``.

    ``lo``/``hi`` (N, 2): the box around the admissible centres per disk and axis; ``px``/``py``:
    the axis is periodic (True) or not (None), ``Boundary.kernel_axes``; ``walls`` the walls'
    geometry record (``Boundary.kernel_walls``: a centre it finds inadmissible is rejected). ``pos`` (N, 2) holds accepted
    centres; ``placed`` counts how many of ``order`` are done;
    ``head``/``nxt`` form a cell linked list (cell size ``cell`` ≥ largest contact distance).
    Returns the new ``placed``.
    """
    n_order = order.shape[0]
    k = 0
    while placed < n_order and k < candidates.shape[0]:
        i = order[placed]
        ri = radius[i]
        x = lo[i, 0] + candidates[k, 0] * (hi[i, 0] - lo[i, 0])
        y = lo[i, 1] + candidates[k, 1] * (hi[i, 1] - lo[i, 1])
        k += 1
        if not admissible(walls, x, y, ri):
            continue
        cx = int(x / cell) % ncell
        cy = int(y / cell) % ncell
        ok = True
        for dx in range(-1, 2):
            if not ok:
                break
            for dy in range(-1, 2):
                ax = cx + dx
                ay = cy + dy
                if px is not None:
                    ax %= ncell
                elif ax < 0 or ax >= ncell:
                    continue
                if py is not None:
                    ay %= ncell
                elif ay < 0 or ay >= ncell:
                    continue
                j = head[ax * ncell + ay]
                while j >= 0:
                    ddx = x - pos[j, 0]
                    ddy = y - pos[j, 1]
                    ddx = min_image(ddx, box, px)
                    ddy = min_image(ddy, box, py)
                    s = ri + radius[j]
                    if ddx * ddx + ddy * ddy < s * s * (1.0 + 1e-9):
                        ok = False
                        break
                    j = nxt[j]
                if not ok:
                    break
        if ok:
            pos[i, 0] = x
            pos[i, 1] = y
            c = cx * ncell + cy
            nxt[i] = head[c]
            head[c] = i
            placed += 1
    return placed


def place_disks(radius: np.ndarray, boundary: Boundary, rng: np.random.Generator,
                fixed: dict[int, tuple[float, float]] | None = None) -> np.ndarray:
    """Non-overlapping centres (N, 2) for disks of ``radius`` (N,) inside ``boundary``.

    ``fixed`` pins some disks (index → centre), e.g. a tracer at the centre. Large disks are
    inserted first. Falls back to :func:`lattice_disks` when insertion stalls.
    """
    n = radius.shape[0]
    box = boundary.box
    periodic = boundary.records_images
    lo, hi = _admissible(boundary, radius)
    # cells: a large tracer is checked against bath disks through a coarser grid when needed
    cell_min = 2 * radius.max()
    ncell = max(1, int(box / cell_min))
    if ncell < 3:
        ncell = 1 if not periodic else ncell
    cell = box / ncell
    if ncell < 3:  # too few cells to look only at neighbours: one cell, brute force
        ncell, cell = 1, box
    pos = np.full((n, 2), np.nan)
    head = np.full(ncell * ncell, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    fixed = fixed or {}
    for i, (x, y) in fixed.items():
        pos[i] = (x, y)
        c = (int(x / cell) % ncell) * ncell + int(y / cell) % ncell
        nxt[i] = head[c]
        head[c] = i
    free = np.array([i for i in np.argsort(-radius, kind="stable") if i not in fixed], np.int64)
    placed = 0
    stalls = 0
    while placed < free.size:
        batch = max(1024, 4 * (free.size - placed))
        before = placed
        placed = _insert(pos, radius, placed, free, rng.random((batch, 2)), lo, hi, box,
                         *boundary.kernel_axes, boundary.kernel_walls, head, nxt,
                         ncell, cell)
        accepted = placed - before
        stalls = stalls + 1 if accepted < max(1, 0.002 * (free.size - placed)) else 0
        if stalls >= 3 and placed < free.size:
            return lattice_disks(radius, boundary, rng, fixed)
    return pos


def _admissible(boundary: Boundary, radius: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) (N, 2): where the centre of each disk may lie, per axis."""
    lo = np.empty((radius.shape[0], 2))
    hi = np.empty((radius.shape[0], 2))
    for i in range(radius.shape[0]):
        lo[i], hi[i] = boundary.admissible_centre(radius[i])
    return lo, hi


def lattice_disks(radius: np.ndarray, boundary: Boundary, rng: np.random.Generator,
                  fixed: dict[int, tuple[float, float]] | None = None) -> np.ndarray:
    """Jittered triangular lattice of equal bath disks; large or fixed disks first, lattice
    sites they would overlap are dropped. Raises ``ValueError`` if the disks do not fit."""
    n = radius.shape[0]
    box = boundary.box
    fixed = dict(fixed or {})
    big = [i for i in range(n) if radius[i] > radius.min() * (1 + 1e-12) and i not in fixed]
    # big disks (the tracer) go at random admissible spots first, the lattice fills the rest
    for i in big:
        lo, hi = boundary.admissible_centre(radius[i])
        while True:
            c = lo + rng.random(2) * (hi - lo)
            if boundary.admissible(c, radius[i]):
                break
        fixed[i] = tuple(c)
    rest = np.array([i for i in range(n) if i not in fixed], np.int64)
    r = radius[rest].max() if rest.size else 0.0
    lo, hi = boundary.admissible_centre(r)
    px, py = boundary.periodic
    span = np.where(boundary.axes, box, hi - lo)
    target = rest.size
    while True:
        best = None
        root = int(np.sqrt(target))
        for nx in range(max(1, root // 2), 4 * root + 8):
            ny = int(np.ceil(target / nx))
            if py and ny % 2:  # a periodic triangular lattice needs an even number of rows
                ny += 1
            dx = span[0] / nx if px else (span[0] / (nx - 0.5) if nx > 1 else 2 * span[0])
            dy = span[1] / ny if py else (span[1] / (ny - 1) if ny > 1 else 2 * span[1])
            gap = min(dx, np.hypot(dx / 2, dy), 2 * dy) if ny > 1 else dx
            if best is None or gap > best[0]:
                best = (gap, nx, ny, dx, dy)
        assert best is not None  # the range of nx above is never empty
        gap, nx, ny, dx, dy = best
        jy, jx = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
        sites = np.stack([(jx + 0.5 * (jy % 2)) * dx, jy * dy], axis=-1).reshape(-1, 2)
        sites = boundary.wrap(sites + lo)  # lo = 0 along periodic axes
        keep = boundary.admissible(sites, r)
        for i, c in fixed.items():
            d = boundary.displacement(sites, np.asarray(c))
            keep &= np.hypot(d[:, 0], d[:, 1]) >= radius[i] + r
        sites = sites[keep]
        if gap < 2 * r:
            raise ValueError(f"system.packing_fraction: cannot place {n} disks in the {boundary.kind} box of side "
                             f"{box:g} (a lattice's spacing {gap:.4g} < 2R = {2 * r:g}): lower "
                             f"system.packing_fraction or system.n_particles")
        if len(sites) >= rest.size:
            break
        target += max(1, rest.size - len(sites))
    sites = sites[np.sort(rng.permutation(len(sites))[: rest.size])]
    jitter = 0.5 * (gap - 2 * r) * (1 - 1e-6)
    if jitter > 0:
        ang = rng.random(len(sites)) * 2 * np.pi
        rad = rng.random(len(sites)) * jitter
        cand = sites + np.stack([rad * np.cos(ang), rad * np.sin(ang)], -1)
        ok = True
        for i, c in fixed.items():
            d = boundary.displacement(cand, np.asarray(c))
            ok = ok and bool(np.all(np.hypot(d[:, 0], d[:, 1]) >= radius[i] + r))
        inside = boundary.admissible(cand, r)
        if ok:
            sites = np.where(np.asarray(inside)[..., None], boundary.wrap(cand), sites)
    pos = np.empty((n, 2))
    pos[rest] = sites
    for i, c in fixed.items():
        pos[i] = c
    return pos


def zero_momenta(position, velocity, mass, free):
    """Shift and rotate the velocities of particles ``free`` (bool mask) rigidly so that the total
    momentum and the angular momentum about the centre of mass vanish (exactly, 3×3 solve).

    The positions are taken as they lie in the box, whatever the boundary (the paper zeroes both
    in its periodic and its walled boxes)."""
    # exactly rounded sums (granxr.exact): the same bits on every machine and particle order
    c = xsum(mass[:, None] * position, axis=0) / xsum(mass)
    r = position - c
    mf = mass[free]
    rf = r[free]
    # unknowns a (2) and ω: v_f' = v_f − a − ω ẑ×r_f, ẑ×r = (−y, x)
    P = xsum(mass[:, None] * velocity, axis=0)
    L = xsum(mass * (r[:, 0] * velocity[:, 1] - r[:, 1] * velocity[:, 0]))
    M = xsum(mf)
    Sx, Sy = xsum(mf * rf[:, 0]), xsum(mf * rf[:, 1])
    I = xsum(mf * (rf[:, 0] * rf[:, 0] + rf[:, 1] * rf[:, 1]))
    A = [[M, 0.0, -Sy], [0.0, M, Sx], [-Sy, Sx, I]]
    a0, a1, w = solve3(A, [P[0], P[1], L])
    out = velocity.copy()
    out[free, 0] -= a0 - w * rf[:, 1]
    out[free, 1] -= a1 + w * rf[:, 0]
    return out


def initial_state(scene: Scene, rng: np.random.Generator | None = None, *, catalog=None) -> InitialState:
    """Build the initial arrays for ``scene`` (see module docstring); a saved state
    (``initial.from``) is read from ``catalog`` (a run reference; a :class:`~granxr.catalog.Catalog`,
    a folder, or None for the default catalog) or from its file."""
    if rng is None:
        rng = np.random.default_rng(scene.seed)
    boundary = make_boundary(scene.boundary.kind, scene.system.box)
    nb = scene.n_particles
    tracer = scene.tracer
    has_tracer = tracer is not None
    n = nb + int(has_tracer)
    radius = np.full(n, scene.system.radius)
    species = np.full(n, "b", dtype="<U1")
    if tracer is not None:
        radius[0] = tracer.radius
        species[0] = "s"
    mass = np.array([scene.mass_of(r) for r in radius])
    inertia = np.array([scene.inertia_of(r) for r in radius])
    if scene.initial.from_ is not None:
        return _saved_state(scene, load_source(scene, catalog), boundary, radius, mass, inertia, species)
    fixed = None
    if has_tracer and scene.protocol.kind == "escape":
        fixed = {0: (scene.system.box / 2, scene.system.box / 2)}
    position = place_disks(radius, boundary, rng, fixed)

    bath = species == "b"
    v2_bath = scene.initial.v2
    mb = scene.mass_of(scene.system.radius)
    v2 = np.full(n, v2_bath)
    tracer_fixed = tracer is not None and tracer.v2 is not None
    if tracer is not None:
        v2[0] = tracer.v2 if tracer.v2 is not None else v2_bath * mb / mass[0]
    velocity = rng.standard_normal((n, 2)) * np.sqrt(v2 / 2)[:, None]
    free = bath.copy() if tracer_fixed else np.ones(n, bool)
    if tracer_fixed:  # the requested ⟨v_s²⟩ holds exactly: |v_s|² = v2
        speed = np.hypot(*velocity[0])
        velocity[0] *= np.sqrt(v2[0]) / speed if speed > 0 else 0.0
    if free.sum() >= 3:
        for _ in range(60):
            velocity = zero_momenta(position, velocity, mass, free)
            scale = np.sqrt(v2_bath / mean_square(velocity[bath]))
            velocity[free] *= scale
            if abs(scale - 1) < 1e-15:
                break
        velocity = zero_momenta(position, velocity, mass, free)
    spin = None
    if scene.collisions is not None and scene.collisions.rough:
        T = 0.5 * mb * v2_bath
        spin = rng.standard_normal(n) * np.sqrt(T / inertia)
        if n > 1:
            spin -= xsum(inertia * spin) / xsum(inertia)
    return InitialState(position, velocity, radius, mass, inertia, species, spin, boundary)


# ---------------------------------------------------------------------- saved states
def _source(scene: Scene) -> Source:
    src = scene.initial.source
    if src is None:
        raise ValueError("the scene has no initial.from")
    return src


def _frame_index(times: np.ndarray, want: float | None, label: str) -> int:
    """The index of the stored time ``want`` (None: the last) within TIME_RTOL, else ValueError
    listing the nearest stored times."""
    if times.size == 0:
        raise ValueError(f"initial.from: {label} has no frames")
    if want is None:
        return int(times.size - 1)
    i = int(np.argmin(np.abs(times - want)))
    if times[i] == want or abs(times[i] - want) <= TIME_RTOL * max(abs(want), abs(times[i])):
        return i
    near = np.sort(np.argsort(np.abs(times - want), kind="stable")[:3])
    raise ValueError(f"initial.from: {label} has no frame at time {want!r} (within {TIME_RTOL:g} "
                     f"relative); nearest: {', '.join(repr(float(times[k])) for k in near)} "
                     f"(frames {float(times[0])!r} ... {float(times[-1])!r})")


def _open_run(key: str, catalog):
    from granxr.catalog import open_catalog

    cat = open_catalog(catalog)
    try:
        ds = cat.open(key)
    except KeyError:
        raise ValueError(f"initial.from: no complete run {key!r} in catalog {cat.root}") from None
    if ds.attrs.get("protocol") != "stationary" or "position" not in ds or "velocity" not in ds:
        raise ValueError(f"initial.from: run {key} is not a stationary run with recorded particles "
                         f"(protocol {ds.attrs.get('protocol')!r}); a saved state is a frame of every disk")
    return cat, ds


def _gsd(path: str):
    from granxr.io import read_gsd

    try:
        return read_gsd(path)
    except OSError as exc:
        raise ValueError(f"initial.from: cannot read GSD file {path}: {exc}") from None


#: LAMMPS atom types -> species (granxr writes the bath as type 1, a tracer as type 2)
LAMMPS_SPECIES = {1: "b", 2: "s"}


def _lammps(path: str, boundary: str):
    from granxr.io import read_lammps_data

    try:  # a data file does not state its boundary: the scene's
        return read_lammps_data(path, species=LAMMPS_SPECIES, boundary=boundary)
    except OSError as exc:
        raise ValueError(f"initial.from: cannot read LAMMPS data file {path}: {exc}") from None


def resolve_source(scene: Scene, catalog=None) -> Scene:
    """``scene`` with ``initial.from`` in the form it is keyed and stored by (unchanged without
    it, the same object when nothing changes):

    * ``KEY@T`` / ``KEY@last``, KEY a unique prefix of a complete run's key in ``catalog``: the
      full key and the exact stored time of the frame (``repr`` of the float);
    * a GSD file: ``PATH.gsd@K#sha256:<16 hex>`` (the last frame's index when none is given);
    * a LAMMPS data file: ``PATH#sha256:<16 hex>``.

    A file whose content differs from its pin, a key no run or several runs start with, a time
    with no frame: ValueError naming ``initial.from``."""
    src = scene.initial.source
    if src is None:
        return scene
    if src.kind == "run":
        assert src.key is not None
        from granxr.catalog import open_catalog

        cat = open_catalog(catalog)
        key = src.key if len(src.key) == 16 else _resolve_prefix(cat, src.key)
        _, ds = _open_run(key, cat)
        times = np.asarray(ds["time"].values, dtype=np.float64)
        t = float(times[_frame_index(times, src.time, f"run {key}")])
        value = f"{key}@{t!r}"
    else:
        assert src.path is not None
        digest = file_digest(src.path)
        if src.digest is not None and src.digest != digest:
            raise ValueError(f"initial.from: {src.path} has sha256 {digest}..., the scene pins "
                             f"{src.digest} (the file changed since the scene was resolved)")
        if src.kind == "gsd":
            frames = gsd_frames(src.path)
            frame = frames - 1 if src.frame is None else src.frame
            if not 0 <= frame < frames:
                raise ValueError(f"initial.from: {src.path} has {frames} frames (0 ... {frames - 1}), "
                                 f"asked for frame {frame}")
            value = f"{src.path}@{frame}#sha256:{digest}"
        else:
            value = f"{src.path}#sha256:{digest}"
    if value == scene.initial.from_:
        return scene
    log.debug("initial.from %r resolved to %r", scene.initial.from_, value)
    return scene.with_overrides({"initial.from": value})


def _resolve_prefix(cat, prefix: str) -> str:
    try:
        return cat.resolve(prefix)
    except ValueError as exc:
        raise ValueError(f"initial.from: {exc}") from None


def load_source(scene: Scene, catalog=None) -> SavedState:
    """The frame ``initial.from`` names (module docstring), read from ``catalog`` (run
    references) or the file; a pinned file whose content changed is refused."""
    src = _source(scene)
    if src.kind == "run":
        assert src.key is not None
        from granxr.catalog import open_catalog

        cat = open_catalog(catalog)
        key = src.key if len(src.key) == 16 else _resolve_prefix(cat, src.key)
        _, ds = _open_run(key, cat)
        label = f"run {key}"
        float32 = False
    else:
        assert src.path is not None
        if src.digest is not None and file_digest(src.path) != src.digest:
            raise ValueError(f"initial.from: {src.path} no longer has sha256 {src.digest}... (the file "
                             f"changed since the scene was resolved)")
        ds = _gsd(src.path) if src.kind == "gsd" else _lammps(src.path, scene.boundary.kind)
        label = src.path
        float32 = src.kind == "gsd"
    times = np.asarray(ds["time"].values, dtype=np.float64)
    if src.kind == "run":
        k = _frame_index(times, src.time, label)
    elif src.kind == "gsd":
        k = times.size - 1 if src.frame is None else src.frame
        if not 0 <= k < times.size:
            raise ValueError(f"initial.from: {label} has {times.size} frames (0 ... {times.size - 1}), "
                             f"asked for frame {k}")
    else:
        k = times.size - 1
    frame = ds.isel(time=k)

    def values(name: str, dtype) -> np.ndarray | None:
        return np.array(frame[name].values, dtype=dtype) if name in frame else None

    species = (np.array([str(x) for x in ds["species"].values]) if "species" in ds.coords
               else np.full(ds.sizes["particle"], "b"))
    position, velocity = values("position", np.float64), values("velocity", np.float64)
    if position is None or velocity is None:
        raise ValueError(f"initial.from: {label} has no position and velocity")
    return SavedState(position=position, velocity=velocity, spin=values("spin", np.float64),
                      image=values("image", np.int64), radius=np.asarray(ds["radius"].values, np.float64),
                      mass=np.asarray(ds["mass"].values, np.float64), species=species,
                      box=float(ds.attrs.get("box", math.nan)), time=float(times[k]),
                      label=label + (f" frame {k}" if src.kind == "gsd" else f" at t = {float(times[k])!r}"
                                     if src.kind == "run" else ""), float32=float32)


def _mismatch(saved: SavedState, what: str, a: Any, b: Any, field_: str) -> ValueError:
    return ValueError(f"initial.from: {what} is {a!r} in the source ({saved.label}), {b!r} in the "
                      f"scene ({field_})")


def _check_agrees(scene: Scene, saved: SavedState, radius, mass, species) -> None:
    n = radius.shape[0]
    if saved.position.shape != (n, 2):
        raise _mismatch(saved, "the number of disks", int(saved.position.shape[0]), n,
                        "system.n_particles" + (" + the tracer" if scene.tracer is not None else ""))
    rtol = MATCH_RTOL_FLOAT32 if saved.float32 else MATCH_RTOL
    L = scene.system.box
    if not abs(saved.box - L) <= rtol * L:
        raise _mismatch(saved, "the box", saved.box, L, "system.box")
    for name, theirs, ours, field_ in (("radius", saved.radius, radius, "system.radius / tracer.radius"),
                                       ("mass", saved.mass, mass, "system.mass, system.density")):
        bad = np.flatnonzero(~(np.abs(theirs - ours) <= rtol * np.abs(ours)))
        if bad.size:
            i = int(bad[0])
            raise _mismatch(saved, f"the {name} of particle {i}", float(theirs[i]), float(ours[i]), field_)
    bad = np.flatnonzero(saved.species != species)
    if bad.size:
        i = int(bad[0])
        raise _mismatch(saved, f"the species of particle {i}", str(saved.species[i]), str(species[i]),
                        "[tracer]: the tracer is particle 0, species 's'")


def _saved_state(scene: Scene, saved: SavedState, boundary: Boundary, radius, mass, inertia,
                 species) -> InitialState:
    """The InitialState of a saved frame (module docstring)."""
    _check_agrees(scene, saved, radius, mass, species)
    L = boundary.box
    axes = boundary.axes[None, :]
    pos = saved.position.copy()
    if not np.all(np.isfinite(pos)) or not np.all(np.isfinite(saved.velocity)):
        raise ValueError(f"initial.from: {saved.label} has non-finite positions or velocities")
    # along periodic axes into [0, L): a position inside stays bit for bit, a wrap counts as an image
    outside = axes & ~((pos >= 0) & (pos < L))
    shift = np.where(outside, np.floor(pos / L), 0.0)
    pos = np.where(outside, pos - shift * L, pos)
    over = outside & (pos >= L)    # round-off of the subtraction
    pos[over] -= L
    shift[over] += 1
    under = outside & (pos < 0)
    up = pos + L
    wrap = under & (up < L)        # -tiny + L rounds to L: the disk sits at 0, no wrap
    pos = np.where(wrap, up, np.where(under, 0.0, pos))
    shift[wrap] -= 1
    image = None
    if boundary.records_images:
        image = shift.astype(np.int64)
        if saved.image is not None:
            image = image + np.where(axes, saved.image, 0)
    notes: dict[str, Any] = {"initial_from": scene.initial.from_, "initial_from_time": saved.time}
    spin = None
    if scene.collisions is not None and scene.collisions.rough:
        if saved.spin is not None:
            spin = saved.spin.copy()
        else:
            spin = np.zeros(radius.shape[0])
            notes["initial_spin"] = "zero: the saved state has no spin"
            log.info("initial.from %s: the saved state has no spin, the rough disks start with zero spin",
                     scene.initial.from_)
    log.debug("initial state from %s", saved.label)
    return InitialState(pos, saved.velocity.copy(), radius, mass, inertia, species, spin, boundary,
                        image=image, notes=notes)


def reinsert(position: np.ndarray, radius: np.ndarray, boundary: Boundary, movers: np.ndarray,
             rng: np.random.Generator, max_batches: int = 200) -> np.ndarray:
    """Move disks ``movers`` (indices) to random spots that overlap no other disk.

    Used by the escape protocol to clear the centre for the tracer. Returns new positions (N, 2);
    raises ``ValueError`` if no room is found.
    """
    n = radius.shape[0]
    pos = position.copy()
    movers = np.asarray(movers, np.int64)
    if movers.size == 0:
        return pos
    box = boundary.box
    cell_min = 2 * radius.max()
    ncell = max(1, int(box / cell_min))
    if ncell < 3:
        ncell = 1
    cell = box / ncell
    head = np.full(ncell * ncell, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    moving = np.zeros(n, bool)
    moving[movers] = True
    for i in np.flatnonzero(~moving):
        c = (int(pos[i, 0] / cell) % ncell) * ncell + int(pos[i, 1] / cell) % ncell
        nxt[i] = head[c]
        head[c] = i
    lo, hi = _admissible(boundary, radius)
    placed = 0
    for _ in range(max_batches):
        placed = _insert(pos, radius, placed, movers, rng.random((1024, 2)), lo, hi, box,
                         *boundary.kernel_axes, boundary.kernel_walls, head, nxt,
                         ncell, cell)
        if placed == movers.size:
            return pos
    raise ValueError(f"no room to reinsert {movers.size - placed} disks")
