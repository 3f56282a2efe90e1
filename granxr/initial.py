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
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from granxr.boundary import Boundary, make_boundary
from granxr.boundary_kernels import min_image
from granxr.exact import mean_square, solve3, xsum
from granxr.scene import Scene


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


@numba.njit(cache=True)
def _insert(pos, radius, placed, order, candidates, lo, hi, box, px, py, head, nxt, ncell, cell):
    """Random sequential insertion: try ``candidates`` (K, 2) in [0,1)² for the disks in ``order``.

    ``lo``/``hi`` (N, 2): the admissible centres per disk and axis; ``px``/``py``: the axis is
    periodic (True) or walled (None), ``Boundary.kernel_axes``. ``pos`` (N, 2) holds accepted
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
                         *boundary.kernel_axes, head, nxt, ncell, cell)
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
        fixed[i] = tuple(lo + rng.random(2) * (hi - lo))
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
        keep = np.ones(len(sites), bool)
        for i, c in fixed.items():
            d = boundary.displacement(sites, np.asarray(c))
            keep &= np.hypot(d[:, 0], d[:, 1]) >= radius[i] + r
        sites = sites[keep]
        if gap < 2 * r:
            raise ValueError(f"cannot place {n} disks in a box of side {box:g}: packing fraction too high")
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
        inside = np.all(boundary.axes | ((cand >= lo) & (cand <= hi)), axis=1)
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


def initial_state(scene: Scene, rng: np.random.Generator | None = None) -> InitialState:
    """Build the initial arrays for ``scene`` (see module docstring)."""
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
                         *boundary.kernel_axes, head, nxt, ncell, cell)
        if placed == movers.size:
            return pos
    raise ValueError(f"no room to reinsert {movers.size - placed} disks")
