"""Scenes: the inert, validated description of one simulation run.

A :class:`Scene` is a pydantic model loaded from TOML (:meth:`Scene.from_toml`) or a dict
(:meth:`Scene.model_validate`) and written back with :meth:`Scene.to_toml`; the round trip is
exact. Absent sections mean absent physics: :attr:`Scene.effects` is the frozen set of effects a
scene switches on, and simulators specialise on it.

The run key (:func:`granxr.catalog.keys.run_key`) names the run in the catalog; its rule is
stated there.

* the sha256 (first 16 hex digits) of the sorted, compact JSON of
  ``model_dump(mode="json", exclude_defaults=True)``, i.e. every field written with its default
  value hashes exactly like an omitted one (a new defaulted field never re-keys a catalog);
* ``seed`` and ``simulator`` always included; ``name`` never (renaming a scene reuses its run);
* only the sections the simulator reads (``Simulator.sections``: :data:`PHYSICS_SECTIONS` by
  default, ``time_step`` too for the time-step simulator), so ``[time_step]`` does not key an
  event-driven run;
* in ``[protocol]`` only the fields its kind reads (:data:`PROTOCOL_FIELDS`: ``trajectories``
  and ``decorrelate`` only for ``escape``);
* a section left empty by these rules is dropped, so it hashes like the absent section (an
  empty ``[collisions]`` is the absent one: elastic, smooth);
* ``initial.from`` (a saved state, :func:`parse_source`) is hashed as its identity
  (:func:`source_identity`): a run reference ``KEY@T`` as itself (the full 16-hex-digit key and
  the exact time of the frame: :func:`granxr.initial.resolve_source` writes both before a run is
  keyed, a prefix or ``@last`` cannot be keyed), a file as ``sha256:<first 16 hex digits of the
  file's sha256>`` (and ``@K``, the frame index, for GSD), never its path: moving the file keeps
  the key, editing it makes another; ``initial.v2`` is then not hashed (the saved velocities are
  used instead). Scenes without ``initial.from`` hash as before.

The simulator's version is *not* hashed: it is provenance (the run's attrs). The whole scene as
written, name included, is stored with the run (attrs ``scene``, :meth:`Scene.to_json`).

TOML layout (the contract; fields may be added, never renamed)::

    name, seed, simulator
    [system]     box, packing_fraction | n_particles, radius, mass ("sphere"|"disk"), density
    [initial]    v2, from ("KEY@T" | "KEY@last" | "PATH.gsd[@K]" | "PATH": a saved state)
    [tracer]     radius, v2 (optional; default equipartition m_s<v_s²> = m_b<v_b²>)
    [boundary]   kind ("periodic"|"reflecting"|"channel": periodic in x, walls in y)
    [collisions] normal_restitution, tangential_restitution, friction, contact_duration
    [heating]    eta0_sq, interval, zero_momentum
    [run]        equilibrate, duration, sample_every
    [protocol]   kind ("stationary"|"escape"), trajectories, decorrelate
    [time_step]  contact_time, steps_per_contact

``initial.from`` starts the run from a saved state instead of a random one (positions,
velocities and spins as saved, :func:`granxr.initial.initial_state`; ``initial.v2`` is ignored):

* ``KEY@T``: the frame at time ``T`` (the stored ``time`` coordinate) of the stationary run
  ``KEY`` of the catalog the run is simulated into; ``KEY@last``: its last frame. ``KEY`` is hex
  digits: a unique prefix is accepted here and resolved to the full key (and ``T`` to the exact
  stored time) by :func:`granxr.initial.resolve_source`, which ``granxr.simulate`` and ``granxr
  run`` call, so a stored scene always holds ``<16 hex digits>@<time>``;
* ``PATH.gsd`` (last frame) or ``PATH.gsd@K`` (frame index K): a GSD file
  (:func:`granxr.io.read_gsd`);
* any other ``PATH``: a LAMMPS data file (:func:`granxr.io.read_lammps_data`).

A value whose part before its last ``@`` has no ``/`` and no ``.`` is a run reference (write a
file name such as ``state@1`` as ``./state@1``). Paths are relative to the current directory. A
resolved file reference carries its content's digest, ``PATH[@K]#sha256:<16 hex>``: the key is
computed from the pin (the file need not exist to re-key a catalog), and a file whose content no
longer matches its pin is refused when the run starts.

Every invalid value raises ``ValueError`` (pydantic's ``ValidationError``) naming the field and
the allowed range; :func:`describe_error` turns it into one line for the CLI.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from granxr.boundary import BOUNDARIES, make_boundary

#: the most a packing fraction may be (hard-disk fluid/solid; random insertion stops ~0.55)
MAX_PACKING = 0.80
#: the box must hold this many of the largest diameters along a side
MIN_BOX_DIAMETERS = 4.0
#: most bath particles a scene may ask for (directly or through the packing fraction)
MAX_PARTICLES = 10_000_000


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, defer_build=True)


class System(_Section):
    box: float = Field(gt=0, allow_inf_nan=False, description="side L of the square box (of the square around a round container)", json_schema_extra={"units": "length"})
    packing_fraction: float | None = Field(default=None, gt=0, le=MAX_PACKING, allow_inf_nan=False, description=(
        "area fraction φ of the disks over the container's area, tracer included (gives the number of bath disks); give this "
        "or n_particles"), json_schema_extra={"units": "1"})
    n_particles: int | None = Field(default=None, ge=1, le=MAX_PARTICLES, description=(
        "number of bath disks; give this or packing_fraction"), json_schema_extra={"units": "1"})
    radius: float = Field(default=0.5, gt=0, allow_inf_nan=False, description=(
        "bath disk radius R_b (0.5: lengths in bath diameters, as in the paper)"), json_schema_extra={"units": "length"})
    mass: Literal["sphere", "disk"] = Field(default="sphere", description=(
        "mass and inertia of a disk of radius R: a sphere's (m = ρ 4/3 π R³, I = 2/5 m R², the "
        "paper) or a flat disk's (m = ρ π R², I = 1/2 m R²)"), json_schema_extra={"units": "1"})
    density: float = Field(default=1.0, gt=0, allow_inf_nan=False, description="ρ of the mass rule",
                           json_schema_extra={"units": "mass / length^3 (sphere) or mass / length^2 (disk)"})

    @model_validator(mode="after")
    def _one_of(self) -> System:
        if (self.packing_fraction is None) == (self.n_particles is None):
            raise ValueError("give exactly one of system.packing_fraction or system.n_particles")
        return self


#: a run reference in ``initial.from``: ``KEY@T`` / ``KEY@last`` (see the module docstring)
RUN_SOURCE_FORM = "KEY@T or KEY@last (KEY: the run's 16 hex digits or a unique prefix; T: a frame time)"
#: the file forms of ``initial.from``
FILE_SOURCE_FORM = "PATH.gsd, PATH.gsd@K (K a frame index) or the PATH of a LAMMPS data file"
_HEX16 = re.compile(r"[0-9a-f]{16}")
_PIN = "#sha256:"


@dataclass(frozen=True)
class Source:
    """A parsed ``initial.from`` (:func:`parse_source`): ``kind`` "run" (``key``, ``time``;
    ``time`` None = last frame), "gsd" (``path``, ``frame``; None = last) or "lammps"
    (``path``); ``digest``: the pinned sha256 (16 hex digits) of a file, or None."""

    kind: Literal["run", "gsd", "lammps"]
    text: str
    key: str | None = None
    time: float | None = None
    path: str | None = None
    frame: int | None = None
    digest: str | None = None


def parse_source(text: str) -> Source:
    """The saved state an ``initial.from`` value names (module docstring); ValueError naming
    ``initial.from`` and the allowed form for a malformed one."""
    base, pin, pinned = text.rpartition(_PIN)
    digest: str | None = pinned if pin else None
    if not pin:
        base = text
    elif not _HEX16.fullmatch(pinned):
        raise ValueError(f"initial.from: the pin after '{_PIN}' must be 16 lowercase hex digits, got {digest!r}")
    if not base.strip():
        raise ValueError(f"initial.from: expected {RUN_SOURCE_FORM}, or {FILE_SOURCE_FORM}; got {text!r}")
    head, at, tail = base.rpartition("@")
    if at and not any(c in head for c in "/\\.") and head:
        # a run reference: hex digits @ a time or "last"
        if digest is not None:
            raise ValueError(f"initial.from: a run reference takes no '{_PIN}' pin, got {text!r}")
        if not re.fullmatch(r"[0-9a-f]{1,16}", head):
            raise ValueError(f"initial.from: expected {RUN_SOURCE_FORM} (a file name with '@' is "
                             f"written ./NAME), got {text!r}")
        if tail == "last":
            return Source("run", text, key=head)
        try:
            t = float(tail)
        except ValueError:
            t = math.nan
        if not (math.isfinite(t) and t >= 0):
            raise ValueError(f"initial.from: expected {RUN_SOURCE_FORM} with T a finite time >= 0 or "
                             f"'last', got {text!r}")
        return Source("run", text, key=head, time=t)
    m = re.fullmatch(r"(?s)(.*\.gsd)(?:@(.*))?", base)
    if m is not None:
        index = m.group(2)
        if index is None or index == "last":
            return Source("gsd", text, path=m.group(1), digest=digest)
        if not re.fullmatch(r"[0-9]+", index):
            raise ValueError(f"initial.from: a GSD frame is PATH.gsd@K with K a frame index (0, 1, ...) "
                             f"or 'last', got {text!r}")
        return Source("gsd", text, path=m.group(1), frame=int(index), digest=digest)
    return Source("lammps", text, path=base, digest=digest)


def file_digest(path: str | Path) -> str:
    """The first 16 hex digits of the sha256 of a file's bytes (ValueError naming
    ``initial.from`` if it cannot be read)."""
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as exc:
        raise ValueError(f"initial.from: cannot read {path}: {exc.strerror or exc}") from None
    return h.hexdigest()[:16]


def gsd_frames(path: str | Path) -> int:
    """The number of frames of a GSD file."""
    from granxr.io._common import need

    hoomd = need("gsd.hoomd", "reading GSD")  # granxr.io.MissingExtra without the gsd package
    try:
        with hoomd.open(str(path), "r") as f:
            return len(f)
    except (OSError, RuntimeError) as exc:
        raise ValueError(f"initial.from: cannot read GSD file {path}: {exc}") from None


def source_identity(src: Source) -> str:
    """What the run key hashes for ``initial.from`` (module docstring): ``KEY@T`` with the
    exact time, or ``sha256:<digest>`` (``@K`` for GSD) of a file, read from the file when the
    digest is not pinned. ValueError for a run reference not yet resolved (a prefix or
    ``@last``)."""
    if src.kind == "run":
        if src.key is None or len(src.key) != 16 or src.time is None:
            raise ValueError(f"initial.from = {src.text!r}: a key prefix or '@last' is resolved against "
                             f"the catalog before the run is keyed (granxr.initial.resolve_source; "
                             f"granxr.simulate and granxr run do it)")
        return f"{src.key}@{src.time!r}"
    assert src.path is not None
    digest = src.digest if src.digest is not None else file_digest(src.path)
    if src.kind == "lammps":
        return f"sha256:{digest}"
    frame = src.frame
    if frame is None:
        frame = gsd_frames(src.path) - 1
    return f"sha256:{digest}@{frame}"


class Initial(_Section):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, defer_build=True,
                              validate_by_name=True, validate_by_alias=True, serialize_by_alias=True)

    v2: float = Field(default=1.0, gt=0, allow_inf_nan=False, description=(
        "bath <v²> of the initial Maxwellian (exact over the bath disks; total momentum and "
        "angular momentum zero); ignored with from"), json_schema_extra={"units": "length^2 / time^2"})
    from_: str | None = Field(default=None, alias="from", min_length=1, max_length=4096, description=(
        "start from a saved state, used as is (positions, velocities, spins; N, box, radii and "
        "masses must be the scene's): KEY@T or KEY@last, a frame of the stationary run KEY of the "
        "catalog (a unique key prefix is resolved to the full key before keying); PATH.gsd or "
        "PATH.gsd@K, a GSD file's last or K-th frame; any other PATH, a LAMMPS data file. Keyed by "
        "the run key and time, or by the file's sha256, not its path"), json_schema_extra={"units": "1"})

    @field_validator("from_")
    @classmethod
    def _source(cls, v: str | None) -> str | None:
        if v is not None:
            try:
                parse_source(v)
            except ValueError as exc:  # pydantic names the field (initial.from) itself
                raise ValueError(str(exc).removeprefix("initial.from: ")) from None
        return v

    @property
    def source(self) -> Source | None:
        """The parsed ``from`` (:func:`parse_source`), or None."""
        return None if self.from_ is None else parse_source(self.from_)


class Tracer(_Section):
    radius: float = Field(gt=0, allow_inf_nan=False, description="tracer radius R_s (particle 0)",
                          json_schema_extra={"units": "length"})
    v2: float | None = Field(default=None, ge=0, allow_inf_nan=False, description=(
        "tracer <v_s²> initially and at each escape release; default: equipartition with the bath "
        "(unheated runs) or the tracer's own heated velocity, carried (heated runs)"),
        json_schema_extra={"units": "length^2 / time^2"})


class BoundarySpec(_Section):
    kind: str = Field(default="periodic", description=(
        "periodic (a torus), reflecting (four walls) or channel (periodic in x, walls at y = 0 and "
        "L): granxr.boundary.BOUNDARIES"), json_schema_extra={"units": "1"})

    @field_validator("kind")
    @classmethod
    def _known(cls, v: str) -> str:
        if v not in BOUNDARIES:
            raise ValueError(f"must be one of {', '.join(BOUNDARIES)}, got {v!r}")
        return v


class Collisions(_Section):
    normal_restitution: float = Field(default=1.0, ge=0, le=1, allow_inf_nan=False, description=(
        "e_n: the normal relative velocity at contact is reversed and multiplied by e_n (1: "
        "elastic)"), json_schema_extra={"units": "1"})
    tangential_restitution: float | None = Field(default=None, ge=-1, le=1, allow_inf_nan=False, description=(
        "β0 of Walton's rough-disk rule when sticking (the tangential contact velocity becomes "
        "−β0 times itself); absent or −1: smooth disks, no spin"), json_schema_extra={"units": "1"})
    friction: float | None = Field(default=None, ge=0, allow_inf_nan=False, description=(
        "Coulomb coefficient μ capping the tangential impulse at μ times the normal one; absent: "
        "no cap (always sticking), 0: smooth"), json_schema_extra={"units": "1"})
    contact_duration: float | None = Field(default=None, gt=0, allow_inf_nan=False, description=(
        "t_c of the TC model (Luding & McNamara): a collision within t_c of a partner's previous "
        "one is elastic and smooth, which prevents inelastic collapse; inelastic scenes only (an "
        "elastic scene has no collapse to prevent and ignores it)"),
        json_schema_extra={"units": "time"})
    viscoelastic: float | None = Field(default=None, ge=0, allow_inf_nan=False, description=(
        "δ of viscoelastic disks (Brilliantov & Pöschel): e_n(g) = 1 − C1 δ g^(1/5) + C2 δ² g^(2/5) at the "
        "normal impact speed g, C1 = 1.15344, C2 = 0.79826, clipped to [0, 1]; in place of a constant "
        "normal_restitution"), json_schema_extra={"units": "time^(1/5)/length^(1/5)"})

    @model_validator(mode="after")
    def _one_normal_law(self):
        if self.viscoelastic is not None and self.normal_restitution != 1:
            raise ValueError("collisions.viscoelastic replaces normal_restitution: give one of them, got "
                             f"normal_restitution = {self.normal_restitution}")
        return self

    @property
    def inelastic(self) -> bool:
        """Collisions lose energy: e_n < 1 or a viscoelastic δ > 0."""
        return self.normal_restitution < 1 or bool(self.viscoelastic)

    @property
    def rough(self) -> bool:
        """Tangential impulses exist: e_s > −1 and a non-zero (or unlimited) friction."""
        return (self.tangential_restitution is not None and self.tangential_restitution > -1
                and (self.friction is None or self.friction > 0))

    def kernel_law(self) -> dict[str, float | None]:
        """The law as the engines' kernels take it: a record with these fields by name (see
        ``granxr.simulators._kernel_parts.Law``), ``None`` where the effect is absent: e_n = 1
        (elastic), smooth disks (tangential restitution and friction; a rough law's friction
        None is no Coulomb cap), no TC model (its t_c acts only on inelastic collisions), no
        viscoelasticity (δ = 0). A new collision law is a field here, its entry below and its
        effect in :attr:`Scene.effects`; its rule goes in ``granxr.simulators._laws`` and its name
        in the ``law_fields`` of each simulator that has it."""
        return dict(normal_restitution=self.normal_restitution if self.normal_restitution < 1 else None,
                    tangential_restitution=self.tangential_restitution if self.rough else None,
                    friction=self.friction if self.rough else None,
                    contact_duration=self.contact_duration if self.inelastic else None,
                    viscoelastic=self.viscoelastic if self.viscoelastic else None)


class Heating(_Section):
    eta0_sq: float = Field(gt=0, allow_inf_nan=False, description=(
        "η0²: the random acceleration's strength, <ξ_a(t) ξ_b(t')> = η0² δ_ab δ(t − t'): each "
        "kick adds a Gaussian velocity of variance η0² δt per component"), json_schema_extra={"units": "length^2 / time^3"})
    interval: float = Field(gt=0, allow_inf_nan=False, description="δt between kicks (at t = k δt)",
                            json_schema_extra={"units": "time"})
    zero_momentum: bool = Field(default=True, description=(
        "remove the mean kick, with equal weight per particle (every particle keeps the same "
        "acceleration noise, as in the paper; total momentum stays zero exactly when all "
        "masses are equal, a heavy tracer in a periodic box makes it random-walk)"),
        json_schema_extra={"units": "1"})


class Run(_Section):
    equilibrate: float = Field(default=0.0, ge=0, allow_inf_nan=False, description=(
        "time run before recording begins"), json_schema_extra={"units": "time"})
    duration: float = Field(gt=0, allow_inf_nan=False, description=(
        "time recorded (stationary), or the longest a tracer is followed after a release (escape)"),
        json_schema_extra={"units": "time"})
    sample_every: float = Field(gt=0, allow_inf_nan=False, description=(
        "time between frames (frames = log: the grid the frames are taken from)"),
                                json_schema_extra={"units": "time"})
    frames: Literal["linear", "log"] = Field(default="linear", description=(
        "linear: a frame every sample_every; log: linear_frames frames every sample_every, then "
        "frames_per_decade frames per decade of time (on the sample_every grid, the last at duration)"),
        json_schema_extra={"units": "1"})
    linear_frames: int = Field(default=10, ge=1, le=10_000_000, description=(
        "frames = log: the frames k·sample_every, k = 0 … linear_frames, before the log spacing"),
        json_schema_extra={"units": "1"})
    frames_per_decade: int = Field(default=10, ge=1, le=1000, description=(
        "frames = log: frames per factor 10 of time after the linear ones"), json_schema_extra={"units": "1"})
    record_particles: bool = Field(default=True, description=(
        "false: frames hold no position, velocity, image or spin (only collisions, the energy "
        "ledger and the online correlators): a long run in kilobytes"), json_schema_extra={"units": "1"})
    energy_ledger: bool = Field(default=False, description=(
        "per particle type, at every frame: kinetic_energy, collision_energy (cumulative, gained "
        "in collisions) and injected_energy (cumulative, heating kicks)"), json_schema_extra={"units": "1"})
    collision_stats: bool = Field(default=False, description=(
        "per particle type, over the pair collisions after equilibration (event-driven): the sums "
        "of Δv·v (v before the collision) and v², and the count; collision_dv_v / collision_v2 is "
        "the mean relative velocity change per collision (the paper's ν̃ for the tracer)"),
        json_schema_extra={"units": "1"})

    @model_validator(mode="after")
    def _sampling(self) -> Run:
        if self.sample_every > self.duration:
            raise ValueError(f"run.sample_every must be <= run.duration = {self.duration}, "
                             f"got {self.sample_every}")
        if self.duration / self.sample_every > 50_000_000 and self.frames == "linear":
            raise ValueError("run.duration / run.sample_every must be <= 5e7 frames (or run.frames = 'log')")
        if self.duration / self.sample_every > 1e15:
            raise ValueError("run.duration / run.sample_every must be <= 1e15")
        return self

    @property
    def frame_steps(self) -> np.ndarray:
        """k of the frames at k·sample_every (int64, increasing, from 0 to the last at or before
        duration): every k (linear), or k = 0 … linear_frames, then frames_per_decade per decade."""
        last = int(math.floor(self.duration / self.sample_every + 1e-9))
        if self.frames == "linear":
            return np.arange(last + 1, dtype=np.int64)
        k0 = min(self.linear_frames, last)
        n_dec = math.log10(last / k0) if last > k0 else 0.0
        j = np.arange(1, int(math.ceil(n_dec * self.frames_per_decade)) + 1)
        logs = np.round(k0 * 10.0 ** (j / self.frames_per_decade)).astype(np.int64)
        return np.unique(np.concatenate([np.arange(k0 + 1), np.minimum(logs, last), [last]]))

    @property
    def n_frames(self) -> int:
        if self.frames == "linear":
            return int(math.floor(self.duration / self.sample_every + 1e-9)) + 1
        return int(self.frame_steps.size)


#: default radius of the bulk escapes' central disc (``correlators.bulk_region``)
BULK_REGION = 2.5


class Correlators(_Section):
    every: float | None = Field(default=None, gt=0, allow_inf_nan=False, description=(
        "δ: the correlators' sampling interval (default: run.sample_every)"), json_schema_extra={"units": "time"})
    points: int = Field(default=16, ge=4, le=1024, description=(
        "p: points per level of the multiple-tau scheme (lags 0 … p−1 at level 0)"), json_schema_extra={"units": "1"})
    average: int = Field(default=2, ge=2, le=16, description=(
        "m: samples of one level that make one sample of the next (p must be a multiple of m)"),
        json_schema_extra={"units": "1"})
    wavevectors: int = Field(default=0, ge=0, le=32, description=(
        "shells of the box's smallest wavevectors whose transverse currents are kept at every "
        "sample, for the viscosity and S_⊥(k) without particle frames (0: none)"),
        json_schema_extra={"units": "1"})
    bulk_follow: float | None = Field(default=None, gt=0, allow_inf_nan=False, description=(
        "bulk escapes (walled runs): follow every disk that starts in the central disc for this "
        "long, until it reaches a wall, and keep their MSD (granxr.multitau; None: none)"),
        json_schema_extra={"units": "time"})
    bulk_region: float | None = Field(default=None, gt=0, allow_inf_nan=False, description=(
        "radius of the bulk escapes' central disc (default 2.5)"), json_schema_extra={"units": "length"})
    bulk_margin: float | None = Field(default=None, ge=0, allow_inf_nan=False, description=(
        "surface-to-wall distance at which a followed disk has escaped (default 0: it touches the wall)"),
        json_schema_extra={"units": "length"})
    bulk_origin_every: float | None = Field(default=None, gt=0, allow_inf_nan=False, description=(
        "time between the bulk escapes' origins (default bulk_follow: each disk followed once at a time)"),
        json_schema_extra={"units": "time"})

    @model_validator(mode="after")
    def _levels(self) -> Correlators:
        if self.points % self.average:
            raise ValueError(f"correlators.points must be a multiple of correlators.average = {self.average}, "
                             f"got {self.points}")
        if self.bulk_follow is None:
            for name in ("bulk_region", "bulk_margin", "bulk_origin_every"):
                if getattr(self, name) is not None:
                    raise ValueError(f"correlators.{name} is read only with correlators.bulk_follow (the bulk "
                                     f"escapes); set bulk_follow or leave {name} out")
        return self

    def bulk(self, walls):
        """The :class:`granxr.multitau.Bulk` of this section in the box ``walls`` (a
        :class:`granxr.boundary.Boundary`; None without ``bulk_follow``)."""
        if self.bulk_follow is None:
            return None
        from granxr.multitau import Bulk

        return Bulk(self.bulk_follow, BULK_REGION if self.bulk_region is None else self.bulk_region,
                    0.0 if self.bulk_margin is None else self.bulk_margin,
                    self.bulk_follow if self.bulk_origin_every is None else self.bulk_origin_every, walls)


class Protocol(_Section):
    kind: Literal["stationary", "escape"] = Field(default="stationary", description=(
        "stationary: every disk recorded at every frame; escape: the tracer released at the "
        "centre and followed until it touches a wall, repeated (needs walls and a tracer)"), json_schema_extra={"units": "1"})
    trajectories: int = Field(default=500, ge=1, le=1_000_000, description="escape releases",
                              json_schema_extra={"units": "1"})
    decorrelate: float = Field(default=5.0, ge=0, allow_inf_nan=False, description=(
        "time the whole gas runs between an exit and the next release"), json_schema_extra={"units": "time"})


#: the fields of [protocol] each protocol kind reads (the others are not part of the run key)
PROTOCOL_FIELDS: dict[str, frozenset[str]] = {
    "stationary": frozenset({"kind"}),
    "escape": frozenset({"kind", "trajectories", "decorrelate"}),
}


class TimeStep(_Section):
    contact_time: float = Field(default=0.002, gt=0, allow_inf_nan=False, description=(
        "τ_c: how long a binary soft contact lasts (the spring-dashpot is solved for it and e_n); "
        "contacts overlap by ~v_n τ_c / π, refused when that passes 0.1 of the contact distance"),
        json_schema_extra={"units": "time"})
    steps_per_contact: int = Field(default=50, ge=4, le=100_000, description=(
        "time steps per contact time (dt = τ_c / steps_per_contact)"), json_schema_extra={"units": "1"})


#: the sections every simulator reads (the physics); simulators add their own optional ones
#: (``Simulator.sections``, e.g. ``time_step``)
PHYSICS_SECTIONS: frozenset[str] = frozenset({
    "system", "initial", "tracer", "boundary", "collisions", "heating", "run", "protocol", "correlators"})

#: optional sections whose presence is the option, defaults and all (``[correlators]`` with
#: every field at its default still switches the correlators on): kept in the run key even empty;
#: any other section with only default values is the physics of its absence (``[collisions]``:
#: elastic smooth disks)
PRESENCE_SECTIONS: frozenset[str] = frozenset({"correlators"})

#: flat index names of scene fields: static knowledge in one table (section, field) -> column
FLAT_NAMES: dict[tuple[str, str], str] = {
    ("", "name"): "name", ("", "seed"): "seed", ("", "simulator"): "simulator",
    ("system", "box"): "box", ("system", "packing_fraction"): "packing_fraction",
    ("system", "n_particles"): "n_particles", ("system", "radius"): "radius",
    ("system", "mass"): "mass_law", ("system", "density"): "density",
    ("initial", "v2"): "v2", ("initial", "from"): "initial_from",
    ("tracer", "radius"): "tracer_radius", ("tracer", "v2"): "tracer_v2",
    ("boundary", "kind"): "boundary",
    ("collisions", "normal_restitution"): "normal_restitution",
    ("collisions", "tangential_restitution"): "tangential_restitution",
    ("collisions", "friction"): "friction", ("collisions", "contact_duration"): "contact_duration",
    ("collisions", "viscoelastic"): "viscoelastic",
    ("heating", "eta0_sq"): "eta0_sq", ("heating", "interval"): "heating_interval",
    ("heating", "zero_momentum"): "heating_zero_momentum",
    ("run", "equilibrate"): "equilibrate", ("run", "duration"): "duration",
    ("run", "sample_every"): "sample_every", ("run", "frames"): "frames",
    ("run", "linear_frames"): "linear_frames", ("run", "frames_per_decade"): "frames_per_decade",
    ("run", "record_particles"): "record_particles", ("run", "energy_ledger"): "energy_ledger",
    ("correlators", "every"): "correlator_every", ("correlators", "points"): "correlator_points",
    ("correlators", "average"): "correlator_average",
    ("protocol", "kind"): "protocol", ("protocol", "trajectories"): "trajectories",
    ("protocol", "decorrelate"): "decorrelate",
    ("time_step", "contact_time"): "contact_time",
    ("time_step", "steps_per_contact"): "steps_per_contact",
}


class Scene(BaseModel):
    """One run: system, initial state, optional tracer, boundary, collision law, heating,
    sampling and protocol. Frozen; derive variants with :meth:`with_overrides`."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, defer_build=True)

    name: str = Field(default="scene", min_length=1, max_length=200, description=(
        "a label (not part of the run key)"), json_schema_extra={"units": "1"})
    seed: int = Field(default=0, ge=0, lt=2**63, description=(
        "random seed of the initial state, heating kicks and releases (same seed, same trajectory)"),
        json_schema_extra={"units": "1"})
    simulator: str = Field(default="event-driven", min_length=1, description=(
        "simulator plugin: event-driven or time-step (granxr simulators lists them)"), json_schema_extra={"units": "1"})
    system: System
    initial: Initial = Initial()
    tracer: Tracer | None = None
    boundary: BoundarySpec = BoundarySpec()
    collisions: Collisions | None = None
    heating: Heating | None = None
    run: Run
    protocol: Protocol = Protocol()
    correlators: Correlators | None = None
    time_step: TimeStep | None = None

    # ------------------------------------------------------------------ validation
    @model_validator(mode="after")
    def _consistent(self) -> Scene:
        s = self.system
        largest = max(s.radius, self.tracer.radius if self.tracer else 0.0)
        if s.box < MIN_BOX_DIAMETERS * 2 * largest:
            raise ValueError(f"system.box must be >= {MIN_BOX_DIAMETERS:g} largest diameters "
                             f"({MIN_BOX_DIAMETERS * 2 * largest:g}), got {s.box}")
        if s.packing_fraction is not None:
            # N_b from phi, L and R_b without forming R_b^2 (which underflows for tiny radii)
            ratio = s.box / s.radius
            est = s.packing_fraction / math.pi * ratio * ratio  # inf, not OverflowError
            if not est <= MAX_PARTICLES:
                raise ValueError(f"system.packing_fraction = {s.packing_fraction:g} with system.radius = "
                                 f"{s.radius:g} and system.box = {s.box:g} gives {est:.3g} bath "
                                 f"particles, allowed at most {MAX_PARTICLES}")
        phi = self.packing_fraction
        if not 0 < phi <= MAX_PACKING:
            raise ValueError(f"system.n_particles gives packing fraction {phi:.3f}, allowed (0, {MAX_PACKING}]")
        if self.n_particles < 1:
            raise ValueError("system.packing_fraction leaves no bath particle (n_particles = 0)")
        if self.correlators is not None and self.correlators.every is not None \
                and self.correlators.every > self.run.duration:
            raise ValueError(f"correlators.every must be <= run.duration = {self.run.duration}, "
                             f"got {self.correlators.every}")
        if self.correlators is not None and self.correlators.wavevectors \
                and not all(make_boundary(self.boundary.kind, s.box).periodic):
            raise ValueError(f"correlators.wavevectors is for boundary.kind = 'periodic' (the box's Fourier "
                             f"modes are hydrodynamic modes only without walls), got {self.boundary.kind!r}")
        cs = self.correlators
        if cs is not None and cs.bulk_follow is not None:
            b = make_boundary(self.boundary.kind, s.box)
            if all(b.periodic):
                raise ValueError(f"correlators.bulk_follow is for walled boundaries (a disk escapes to a wall), "
                                 f"got boundary.kind = {self.boundary.kind!r}")
            region = BULK_REGION if cs.bulk_region is None else cs.bulk_region
            if not region < s.box / 2:
                raise ValueError(f"correlators.bulk_region must be < system.box / 2 = {s.box / 2:g}, got {region:g}")
            every = cs.every if cs.every is not None else self.run.sample_every
            if not every <= cs.bulk_follow <= self.run.duration:
                raise ValueError(f"correlators.bulk_follow must be in [{every:g}, run.duration = "
                                 f"{self.run.duration:g}] (at least one correlator sample), got {cs.bulk_follow:g}")
        if self.protocol.kind == "escape":
            r = self.run
            for field, bad in (("run.frames", r.frames != "linear"), ("run.record_particles", not r.record_particles),
                               ("run.energy_ledger", r.energy_ledger), ("[correlators]", self.correlators is not None)):
                if bad:
                    raise ValueError(f"{field} is for protocol.kind = 'stationary' (escape runs record "
                                     f"the tracer at every run.sample_every)")
            if self.tracer is None:
                raise ValueError("protocol.kind = 'escape' needs a [tracer] section")
            if not make_boundary(self.boundary.kind, s.box).walls:
                walled = [k for k, b in BOUNDARIES.items() if not all(b.periodic)]
                raise ValueError(f"protocol.kind = 'escape' needs walls: boundary.kind one of "
                                 f"{', '.join(walled)}, got {self.boundary.kind!r}")
        return self

    # ------------------------------------------------------------------ derived numbers
    @property
    def n_particles(self) -> int:
        """Bath particles; the tracer (if any) comes on top. From φ: N_b = round((φA − πR_s²)/(πR_b²)),
        A the container's area (L² for the square box)."""
        s = self.system
        if s.n_particles is not None:
            return s.n_particles
        assert s.packing_fraction is not None  # System requires exactly one of the two
        area = s.packing_fraction * self.area - (math.pi * self.tracer.radius**2 if self.tracer else 0.0)
        return max(0, int(round(area / (math.pi * s.radius**2))))

    @property
    def n_total(self) -> int:
        return self.n_particles + (1 if self.tracer else 0)

    @property
    def packing_fraction(self) -> float:
        s = self.system
        area = self.n_particles * math.pi * s.radius**2
        if self.tracer:
            area += math.pi * self.tracer.radius**2
        return area / self.area

    @property
    def area(self) -> float:
        """The container's area, that φ is taken over (``Boundary.area``: L² for the square box)."""
        return make_boundary(self.boundary.kind, self.system.box).area()

    def mass_of(self, radius: float) -> float:
        """m = ρ·4/3·πR³ for "sphere" (spheres in a plane, the paper), ρ·πR² for "disk"."""
        if self.system.mass == "sphere":
            return self.system.density * 4.0 / 3.0 * math.pi * radius**3
        return self.system.density * math.pi * radius**2

    def inertia_of(self, radius: float) -> float:
        """I = q m R², q = 2/5 (sphere) or 1/2 (disk)."""
        q = 0.4 if self.system.mass == "sphere" else 0.5
        return q * self.mass_of(radius) * radius**2

    @cached_property
    def effects(self) -> frozenset[str]:
        """The physics this scene switches on (absent sections mean absent physics)."""
        fx = {"collisions"}
        fx |= make_boundary(self.boundary.kind, self.system.box).effects
        c = self.collisions
        if c is not None:
            if c.inelastic:
                fx.add("restitution")
                if c.contact_duration is not None:
                    fx.add("contact_duration")
            if c.rough:
                fx.update(("friction", "spin"))
        if self.heating is not None:
            fx.add("heating")
        if self.tracer is not None:
            fx.add("tracer")
        if self.initial.from_ is not None:
            fx.add("saved_state")
        if self.run.collision_stats:
            fx.add("collision_stats")
        return frozenset(fx)

    # ------------------------------------------------------------------ identity
    def canonical(self) -> dict[str, Any]:
        """JSON-able dict without unset optionals, name included: the scene as written, stored
        in the run's attrs (the key hashes :func:`keyed`, not this)."""
        return self.model_dump(mode="json", exclude_none=True)

    def to_json(self) -> str:
        return json.dumps(self.canonical(), sort_keys=True, separators=(",", ":"))


    @cached_property
    def key(self) -> str:
        """The run key with the scene's own simulator: :func:`granxr.catalog.keys.run_key` (the
        catalog's rule, which asks the plugins for the sections they read)."""
        from granxr.catalog.keys import run_key

        return run_key(self)

    @cached_property
    def noise_seed(self) -> int:
        """The seed of the engines' random streams (heating kicks, escape releases): ``seed``,
        or for a run from a saved state a hash of ``seed`` and the state's identity
        (:func:`source_identity`), so that a continuation does not replay the kicks its source
        received from time 0 on."""
        src = self.initial.source
        if src is None:
            return self.seed
        text = f"{self.seed}:{source_identity(src)}"
        return int(hashlib.sha256(text.encode()).hexdigest()[:15], 16)

    def flat(self) -> dict[str, Any]:
        """Flat fields for the catalog index (names from :data:`FLAT_NAMES`)."""
        data = self.canonical()
        out: dict[str, Any] = {}
        for (section, field), column in FLAT_NAMES.items():
            src = data if section == "" else data.get(section, {})
            out[column] = src.get(field) if isinstance(src, dict) else None
        out["n_particles"] = self.n_particles
        if out["packing_fraction"] is None:
            out["packing_fraction"] = self.packing_fraction
        out["phi"] = self.packing_fraction  # actual, tracer included
        return out

    # ------------------------------------------------------------------ I/O
    @classmethod
    def from_toml(cls, path: str | Path) -> Scene:
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ValueError(f"cannot read scene file {path}: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise ValueError(f"{path}: not a TOML scene file: byte {exc.start} is not UTF-8 text") from None
        return cls.from_toml_string(text, source=str(path))

    @classmethod
    def from_toml_string(cls, text: str, source: str = "<string>") -> Scene:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{source}: not valid TOML: {exc}") from None
        return cls.model_validate(data)

    def to_toml(self) -> str:
        return dumps_toml(self.canonical())

    def with_overrides(self, overrides: dict[str, Any]) -> Scene:
        """A new validated scene with dotted overrides, e.g. ``{"boundary.kind": "reflecting"}``."""
        data = self.canonical()
        for dotted, value in overrides.items():
            set_dotted(data, dotted, value)
        return Scene.model_validate(data)


# ---------------------------------------------------------------------- helpers
def set_dotted(data: dict[str, Any], dotted: str, value: Any) -> None:
    parts = dotted.split(".")
    if not all(parts) or len(parts) > 2:
        raise ValueError(f"override {dotted!r}: expected 'field' or 'section.field'")
    node = data
    for p in parts[:-1]:
        node = node.setdefault(p, {})
        if not isinstance(node, dict):
            raise ValueError(f"override {dotted!r}: {p!r} is not a section")
    node[parts[-1]] = value


def parse_value(text: str) -> Any:
    """A CLI value: TOML scalar syntax (numbers, true/false, quoted strings), else a bare string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _toml_scalar(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a JSON string is a valid TOML basic string
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps_toml(data: dict[str, Any]) -> str:
    """Write a two-level dict (scalars, then tables of scalars) as TOML."""
    lines = [f"{k} = {_toml_scalar(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append("")
            lines.append(f"[{k}]")
            lines.extend(f"{kk} = {_toml_scalar(vv)}" for kk, vv in v.items())
    return "\n".join(lines) + "\n"


def describe_error(exc: BaseException) -> str:
    """One line naming the field(s) and the problem, for the CLI."""
    if isinstance(exc, ValidationError):
        parts = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err["loc"])
            msg = err["msg"]
            if msg.startswith("Value error, "):
                msg = msg[len("Value error, "):]
            if err["type"] == "extra_forbidden":
                msg = "unknown key (typo?)"
            elif "input" in err and not isinstance(err["input"], dict) and "got" not in msg:
                msg = f"{msg}, got {err['input']!r}"
            parts.append(f"{loc}: {msg}" if loc else msg)
        return "invalid scene: " + "; ".join(parts)
    return str(exc)
