"""The numba pieces both engines' kernels share: the box (minimum image, wrap, cell images), cell
lists, heating kicks, frame records and the NaN fill after an exit; and the parameter records
the kernels take.

Records (``collections.namedtuple``; numba specialises a kernel on the *types* of their fields,
so a field that is ``None`` for an absent effect compiles that effect's code away)

``Space(box, cell, nc, periodic_x, periodic_y, walls)``
    the square box [0, box)², its nc × nc grid of cells of side ``cell``, per axis ``True``
    (periodic) or ``None`` (not periodic), and the ``walls``: a geometry record of
    :mod:`granxr.boundary_kernels` (its methods give contact times, gaps, normals) or ``None``;
    the numba side of :class:`granxr.boundary.Boundary` (``kernel_axes``, ``kernel_walls``),
    built by :func:`space`.
``Law(normal_restitution, tangential_restitution, friction, contact_duration)``
    the fields of the scene's ``[collisions]`` section by name, ``None`` where the effect is
    absent (:meth:`granxr.scene.Collisions.kernel_law`; a rough law's friction ``None`` is no
    Coulomb cap), built by :func:`law`.
``Heat(kick_std, interval, zero_momentum, seed)``
    Gaussian velocity kicks of standard deviation ``kick_std`` per component at the absolute times
    k · ``interval`` (k = 1, 2, …), the mean kick removed with equal weight per particle if
    ``zero_momentum``; random numbers keyed by (``seed``, k, particle id). A kernel gets ``None``
    instead of a ``Heat`` when the scene has no heating.
``Frames(position, velocity, image, spin, collisions, particle_collisions)``
    the output buffers of k frames of m particles: (k, m, 2), (k, m, 2), (k, m or 0, 2) int64,
    (k, m or 0), (k,) int64, (k, m) int64 (image only with a periodic axis, spin only for rough
    disks), from :func:`frames`.
``Ledger(ptype, energy, frames)``
    the energy ledger (``run.energy_ledger``): ``ptype`` (N,) int64 the type of each particle by
    its original id, ``energy`` (3, T) the cumulative energy gained per type [in collisions (pair
    and wall), from heating kicks] and a kernel's own running row (the time-step kernel: the
    current kinetic energy), ``frames`` (k, 2, T) the first two rows at each recorded frame. A kernel
    gets ``None`` instead when the scene has no ledger: none of its arithmetic is compiled in.
``Stats(ptype, sums)``
    per-collision statistics (``run.collision_stats``, event-driven pair collisions): ``ptype``
    (N,) int64 the type of each particle by its original id, ``sums`` (3, T) per type the sums
    over its pair collisions of Δv·v (v the velocity before the collision, Δv its change), of
    v² before it, and the number of collisions. ``None`` instead when the scene does not ask.
``FrameRow(position, image, velocity, spin, particle_collisions)``
    one frame of m particles as a kernel assembles it before :func:`store_frame`: (m, 2),
    (m, 2) int64 image counts before wrapping, (m, 2), (m,), (m,) int64; from :func:`frame_row`.

Helpers that prune an absent effect take the ``None``-able field as an *argument* (numba prunes
``x is None`` on arguments; on a record's field inside a kernel the branch would be typed, not
pruned): :func:`value`, and the box's :func:`granxr.boundary_kernels.min_image`, ``wrap``, ``cell_image``
(re-exported here). They take scalars only
(array arguments are reference-counted on every call), so LLVM inlines them for free. The
array-taking helpers (:func:`kick`, :func:`store_frame`, :func:`nan_fill`, :func:`count_sort`,
:func:`neighbour_cells`) run once per kick, frame, rebuild or check, never per event.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from granxr._numba_cache import ensure_fresh
from granxr.boundary_kernels import cell_image, min_image, wrap, wrap_periodic  # the box, per axis
from granxr.scene import Collisions
from granxr.simulators._random import JIT, JitOptions, gauss_pair_h, kick_hash
from numba import njit

# both kernels import this module first: numba cache files compiled from older versions of the
# modules they inline (this one, boundary_kernels, _random, multitau) go before any is loaded
ensure_fresh()

__all__ = ["JIT", "JitOptions", "Space", "Law", "Heat", "Frames", "FrameRow", "cell_image", "min_image",
           "wrap", "wrap_periodic"]

Space = namedtuple("Space", ["box", "cell", "nc", "periodic_x", "periodic_y", "walls"])
#: the collision law, field by field the scene's ``[collisions]`` (``Collisions.kernel_law``)
LAW_FIELDS: tuple[str, ...] = tuple(Collisions.model_fields)
Law = namedtuple("Law", LAW_FIELDS)  # type: ignore[misc]  # (fields from the scene model)
Heat = namedtuple("Heat", ["kick_std", "interval", "zero_momentum", "seed"])
Frames = namedtuple("Frames", ["position", "velocity", "image", "spin", "collisions",
                               "particle_collisions"])
FrameRow = namedtuple("FrameRow", ["position", "image", "velocity", "spin", "particle_collisions"])
Ledger = namedtuple("Ledger", ["ptype", "energy", "frames"])
Stats = namedtuple("Stats", ["ptype", "sums"])


def stats(ptype: np.ndarray, n_types: int) -> Stats:
    """Per-collision statistics, zero (see the module docstring)."""
    return Stats(np.ascontiguousarray(ptype, dtype=np.int64), np.zeros((3, n_types)))


def ledger(ptype: np.ndarray, n_types: int) -> Ledger:
    """An engine's energy ledger, zero, without frames (see the module docstring)."""
    return Ledger(np.ascontiguousarray(ptype, dtype=np.int64), np.zeros((3, n_types)), np.zeros((0, 2, n_types)))


def ledger_for(lg: Ledger | None, k: int) -> Ledger | None:
    """The engine's ledger ``lg`` (its running energies) with a buffer for a call's k frames."""
    return None if lg is None else Ledger(lg.ptype, lg.energy, np.zeros((k,) + lg.frames.shape[1:]))


def ledger_from(lg: Ledger | None, start: int) -> Ledger | None:
    """The ledger's frame buffer from frame ``start`` on (a view)."""
    return None if lg is None else Ledger(lg.ptype, lg.energy, lg.frames[start:])


def space(boundary, cell: float, nc: int) -> Space:
    """The kernels' ``Space`` of a :class:`granxr.boundary.Boundary` and its cell grid."""
    px, py = boundary.kernel_axes
    return Space(float(boundary.box), float(cell), int(nc), px, py, boundary.kernel_walls)


def law(fields: dict) -> Law:
    """The kernels' ``Law`` from ``Collisions.kernel_law()``-style fields (missing ones absent)."""
    return Law(*(None if fields.get(f) is None else float(fields[f]) for f in LAW_FIELDS))


def heat(kick_std: float, interval: float, zero_momentum: bool, seed: int) -> Heat:
    return Heat(float(kick_std), float(interval), bool(zero_momentum), int(seed) & 0x7FFFFFFFFFFFFFFF)


def frames(k: int, m: int, images: bool, rough: bool) -> Frames:
    """Empty output buffers for k frames of m particles (see the module docstring)."""
    return Frames(np.empty((k, m, 2)), np.empty((k, m, 2)), np.zeros((k, m if images else 0, 2), np.int64),
                  np.empty((k, m if rough else 0)), np.empty(k, np.int64), np.empty((k, m), np.int64))


def frames_from(fr: Frames, start: int) -> Frames:
    """The buffers from frame ``start`` on (views)."""
    return Frames(*(a[start:] for a in fr))


# ---------------------------------------------------------------------- scalar helpers
@njit(**JIT)
def value(x, default):
    """``x``, or ``default`` where the record's field is ``None`` (an absent effect)."""
    if x is None:
        return default
    return x


@njit(**JIT)
def cell_of(x, w, nc):
    """The cell coordinate of x (clamped into [0, nc))."""
    return min(max(int(math.floor(x / w)), 0), nc - 1)


# ---------------------------------------------------------------------- array helpers
@njit(**JIT)
def neighbour_cells(cx, cy, space, out):
    """The cells of the 3 x 3 neighbourhood of cell (cx, cy) that exist (walled axes end at the
    edge, periodic ones wrap), row by row from below, as indices cy * nc + cx into ``out`` (9,);
    returns how many."""
    nc = space.nc
    m = 0
    for ddy in range(-1, 2):
        ny_, _s, oky = cell_image(cy + ddy, nc, space.box, space.periodic_y)
        if not oky:
            continue
        for ddx in range(-1, 2):
            nx_, _s, okx = cell_image(cx + ddx, nc, space.box, space.periodic_x)
            if okx:
                out[m] = ny_ * nc + nx_
                m += 1
    return m


@njit(**JIT)
def count_sort(cell, start, order):
    """Counting sort of particles by cell: ``cell`` (N,) cell index → ``start`` (ncell + 1,) first
    sorted position of each cell, ``order`` (N,) sorted position → particle (ascending within a
    cell)."""
    n = cell.shape[0]
    ncell = start.shape[0] - 1
    start[:] = 0
    for i in range(n):
        start[np.uintp(cell[i] + 1)] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    for i in range(n):  # ascending: start[c] ends at the first position of cell c + 1
        c = np.uintp(cell[i])
        k = start[c]
        order[np.uintp(k)] = i
        start[c] = k + 1
    for c in range(ncell, 0, -1):
        start[c] = start[c - 1]
    start[0] = 0


@njit(**JIT)
def kick(vel, ids, ht, kk):
    """Heating kick number ``kk`` of the velocities ``vel`` (N, 2) (a view): a Gaussian of standard
    deviation ``ht.kick_std`` per component keyed by (seed, kk, ``ids[q]``), then the mean kick
    removed with equal weight per particle if ``ht.zero_momentum`` (the paper's acceleration noise
    does not depend on the mass)."""
    n = vel.shape[0]
    std = ht.kick_std
    hk = kick_hash(ht.seed, kk)  # once per kick
    mx = 0.0
    my = 0.0
    mt_ = 0.0
    for q in range(n):
        uq = np.uintp(q)
        gx_, gy_ = gauss_pair_h(hk, ids[uq])
        vel[uq, 0] += std * gx_
        vel[uq, 1] += std * gy_
        mx += gx_
        my += gy_
        mt_ += 1.0
    if ht.zero_momentum:
        mx = std * mx / mt_
        my = std * my / mt_
        for q in range(n):
            uq = np.uintp(q)
            vel[uq, 0] -= mx
            vel[uq, 1] -= my


@njit(**JIT)
def add_kinetic(vel, mass, ids, ptype, out, sign):
    """out[type] += sign · ½ m v² of every particle (translational; ``ids``: internal index ->
    original id, for ``ptype``)."""
    for q in range(vel.shape[0]):
        uq = np.uintp(q)
        out[ptype[ids[uq]]] += sign * 0.5 * mass[uq] * (vel[uq, 0] * vel[uq, 0] + vel[uq, 1] * vel[uq, 1])


@njit(**JIT)
def frame_row(m):
    """An empty ``FrameRow`` of m particles."""
    return FrameRow(np.empty((m, 2)), np.zeros((m, 2), np.int64), np.empty((m, 2)), np.empty(m),
                    np.empty(m, np.int64))


@njit(**JIT)
def store_frame(fr, f, row, coll, L, periodic_x, periodic_y):
    """Write frame ``f`` of the ``Frames`` ``fr`` from the ``FrameRow`` ``row``: positions moved into
    the box along periodic axes with their image counts (stored if ``fr.image`` has columns),
    velocities, spins (stored if ``fr.spin`` has columns), per-particle collision counts and the
    total ``coll``."""
    xy, img, vel, spin, pc = row
    m = xy.shape[0]
    images = fr.image.shape[1] > 0
    rough = fr.spin.shape[1] > 0
    for q in range(m):
        uq = np.uintp(q)
        x, ix = wrap(xy[uq, 0], img[uq, 0], L, periodic_x)
        y, iy = wrap(xy[uq, 1], img[uq, 1], L, periodic_y)
        if images:
            fr.image[f, uq, 0] = ix
            fr.image[f, uq, 1] = iy
        fr.position[f, uq, 0] = x
        fr.position[f, uq, 1] = y
        fr.velocity[f, uq, 0] = vel[uq, 0]
        fr.velocity[f, uq, 1] = vel[uq, 1]
        if rough:
            fr.spin[f, uq] = spin[uq]
        fr.particle_collisions[f, uq] = pc[uq]
    fr.collisions[f] = coll


@njit(**JIT)
def nan_fill(fr, f):
    """Frames ``f`` … k − 1 after the followed particle left: NaN, counters and images −1."""
    k = fr.position.shape[0]
    m = fr.position.shape[1]
    images = fr.image.shape[1] > 0
    rough = fr.spin.shape[1] > 0
    for r in range(f, k):
        for q in range(m):
            fr.position[r, q, 0] = np.nan
            fr.position[r, q, 1] = np.nan
            fr.velocity[r, q, 0] = np.nan
            fr.velocity[r, q, 1] = np.nan
            if images:
                fr.image[r, q, 0] = -1
                fr.image[r, q, 1] = -1
            if rough:
                fr.spin[r, q] = np.nan
            fr.particle_collisions[r, q] = -1
        fr.collisions[r] = -1
