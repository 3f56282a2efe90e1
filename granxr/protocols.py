"""Measurement protocols shared by every simulator whose engine has the common engine API.

An *engine* (``granxr.simulators.event_driven.engine.Engine``, ``…time_step.engine.Engine``)
exposes ``time``, ``collisions``, ``wall_collisions``, ``events``, ``virial``,
``particle_collisions`` (N,), ``run_until(t)``, ``sample(times, particles=None,
stop_on_wall_of=None) -> dict`` (``position``/``velocity`` (k, n, 2), ``image`` (periodic),
``spin`` (rough), ``collisions`` (k,), ``particle_collisions`` (k, n), ``exit_time``),
``state()`` and ``set_state(position, velocity, spin=None)``. An engine may also offer
``correlate(correlator)``: it then feeds a started :class:`granxr.multitau.MultiTau` from inside
its kernel at the correlator's own sample times (``None`` stops), so that the protocol asks it
for the frames only; without it the protocol samples the correlator's times like frames and
pushes them. The protocols drive it and stream to a :class:`granxr.catalog.RunWriter`:

``stationary``
    equilibrate for ``run.equilibrate``, then record every particle at the exact instants
    ``k · run.sample_every`` (k = 0 … duration/sample_every); variables ``position``,
    ``velocity``, ``image`` (periodic; a run from a saved state counts on from the state's
    images, so its unwrapped path continues the source's), ``spin`` (rough disks), ``collisions``
    (cumulative pair collisions since recording began), ``radius``, ``mass``, ``species``; with
    ``[correlators]`` the online ``msd_online``, ``vacf_online`` (type, lag) and, for
    ``correlators.wavevectors`` > 0, ``transverse_current`` (current_time, wavevector) with
    ``wavevector_n`` (wavevector, spatial) at every correlator sample; for
    ``correlators.bulk_follow`` (walled runs) the bulk escapes ``bulk_msd``, ``bulk_count`` and
    ``bulk_exits`` (type, bulk_lag) and their ``bulk_*`` attrs; with
    ``run.collision_stats`` (both protocols, event-driven) ``collision_dv_v``, ``collision_v2``
    and ``collision_count`` (type,): the pair-collision sums after equilibration. Run attrs: the virial
    compressibility factor Z = 1 + Σ r_ij·Δp_ij / (2 E_kin t) over the recording (E_kin = N·T in
    2D), the mean kinetic energy and the collisions recorded.
``escape``
    bath and tracer equilibrated with walls; then, ``protocol.trajectories`` times: the tracer is
    moved to the centre (bath disks in the way are re-inserted at random free spots) and
    followed until it first touches a wall (or ``run.duration``), then the whole gas evolves
    ``protocol.decorrelate`` before the next release. The release velocity:

    * elastic and unheated runs: a Maxwellian with ⟨v_s²⟩ = ``tracer.v2`` (default: equipartition
      with the current bath, m_s⟨v_s²⟩ = m_b⟨v_b²⟩), and the release conserves the translational
      kinetic energy: the bath velocities are rescaled by the energy the new tracer velocity
      takes or gives (without this, a heavy tracer released from rest drains ~its equipartition
      energy from the bath at every release, and 500 releases cool the bath several fold);
    * heated runs: the bath is never rescaled (its energy is set by the balance of heating and
      dissipation, not conserved), and the tracer keeps the velocity it has from moving among
      the heated bath since the previous exit (the first time: since the start), turned by a
      uniformly random angle, i.e. it starts from its own heated steady state (not
      equipartition, which heating breaks); an explicit ``tracer.v2`` gives a Maxwellian with
      that ⟨v_s²⟩ instead (e.g. 0 for a release from rest).

    Only the tracer is recorded (``tracer_position``, continuous along a periodic axis of a channel;
    ``tracer_velocity``, ``tracer_collisions``: NaN after exit; ``exit_time``); run attrs ``bath_v2_first`` / ``bath_v2_last`` /
    ``bath_v2_mean``: the bath ⟨v²⟩ at the first, the last and averaged over the releases;
    ``tracer_v2_release``: the mean of |v_s|² at release.
"""

from __future__ import annotations

import math
import time
from typing import Any, Protocol, runtime_checkable

import numpy as np

from granxr.boundary import BOUNDARY_EFFECTS, make_boundary
from granxr.exact import mean_square, xdot2, xsum
from granxr.plugins import Simulator

#: frames sampled per engine call (one compiled call per block)
SAMPLE_BLOCK = 256

#: what an engine with the common API can simulate and what the protocols record
ENGINE_EFFECTS = frozenset({"collisions", "restitution", "contact_duration", "friction", "spin", "heating",
                            "tracer", "saved_state"}) | BOUNDARY_EFFECTS
PROTOCOLS = frozenset({"stationary", "escape"})
RECORDS = frozenset({"position", "image", "velocity", "spin", "radius", "mass", "collisions",
                     "tracer_position", "tracer_velocity", "tracer_collisions", "exit_time"})


@runtime_checkable
class Engine(Protocol):
    """The engine API the shared protocols drive (module docstring); every simulator that runs
    through :func:`run_protocol` returns one from its ``engine_for(scene, state)``, and the
    contract suite checks it (``isinstance`` and the method signatures) for each of them."""

    time: float
    collisions: int
    wall_collisions: int
    events: int
    virial: float
    wall_momentum: float
    particle_collisions: np.ndarray  # (N,)

    def run_until(self, t: float) -> None:
        """Advance the system to time ``t`` (absolute)."""

    def sample(self, times: Any, particles: Any = None, stop_on_wall_of: Any = None) -> dict[str, Any]:
        """Frames at the absolute ``times`` (k,): position/velocity (k, n, 2), collisions (k,),
        particle_collisions (k, n), image (periodic), spin (rough), exit_time."""

    def state(self) -> dict[str, np.ndarray]:
        """The current configuration: position, velocity (N, 2), spin (N,) for rough disks."""

    def set_state(self, position: np.ndarray, velocity: np.ndarray, spin: np.ndarray | None = None) -> None:
        """Replace the configuration at the current time (re-predicting every event)."""


class EngineSimulator(Simulator):
    """A simulator plugin whose engine has the common engine API (:class:`Engine`): it simulates
    :data:`ENGINE_EFFECTS` with the shared protocols; a subclass gives ``name``, ``description``,
    ``version`` and ``engine_for(scene, state) -> Engine``."""

    supports = ENGINE_EFFECTS
    protocols = PROTOCOLS
    records = RECORDS

    @staticmethod
    def engine_for(scene, state) -> Engine:  # pragma: no cover - interface
        raise NotImplementedError

    def run(self, scene, writer) -> None:
        run_protocol(self, scene, writer, self.engine_for)


def engine_spec(scene, state):
    """The :class:`granxr.simulators._common.EngineSpec` every simulator's engine is built from:
    configuration, masses, box, boundary, seed (``Scene.noise_seed``: the scene's seed, another
    for a run from a saved state), the scene's collision law (``Collisions.kernel_law``; inertia
    and spin only for rough disks), its ``[heating]`` section and the type indices it asks for."""
    from granxr.simulators._common import EngineSpec

    c = scene.collisions
    rough = c is not None and c.rough
    types = _types(state.species)[1]
    return EngineSpec(state.position, state.velocity, state.radius, state.mass, scene.system.box,
                      scene.boundary.kind, inertia=state.inertia if rough else None,
                      spin=state.spin if rough else None, law=c.kernel_law() if c is not None else {},
                      heating=scene.heating, seed=scene.noise_seed,
                      ledger_types=types if scene.run.energy_ledger else None,
                      collision_types=types if scene.run.collision_stats else None)


def run_protocol(simulator, scene, writer, engine_for) -> None:
    """Build the initial state (a saved state, ``initial.from``, from the writer's catalog)
    and the engine (``engine_for(scene, state)``), run the scene's protocol into ``writer`` and
    add the run totals (and where a saved state came from) to its attrs."""
    simulator.check(scene)
    t0 = time.process_time()
    from granxr.initial import initial_state  # numba: imported when a run starts

    state = initial_state(scene, catalog=getattr(writer, "catalog", None))
    writer.attrs.update(state.notes)
    engine = engine_for(scene, state)
    writer.write_static(spatial=np.array(["x", "y"]))
    (escape if scene.protocol.kind == "escape" else stationary)(scene, state, engine, writer)
    writer.attrs.update(collisions_total=int(engine.collisions), events_total=int(engine.events),
                        wall_collisions_total=int(engine.wall_collisions),
                        cpu_time_s=time.process_time() - t0, n_particles=int(len(state.radius)))


def _types(species: np.ndarray) -> tuple[list[str], np.ndarray]:
    """The particle types present ("s" tracer first, then "b") and each particle's index in them."""
    names = [t for t in ("s", "b") if np.any(species == t)]
    return names, np.array([names.index(str(x)) for x in species], dtype=np.int64)


def _collision_stats(engine, start, names, writer) -> None:
    """Write the per-type pair-collision sums since ``start`` (the engine's at the end of
    equilibration): ``collision_dv_v``, ``collision_v2``, ``collision_count`` (type,)."""
    if start is None:
        return
    d = engine.collision_stats - start
    writer.write_static(type=np.array(names), collision_dv_v=d[0], collision_v2=d[1],
                        collision_count=np.rint(d[2]).astype(np.int64))


def stationary(scene, state, engine, writer) -> None:
    """Equilibrate, then record at the frame times ``run.frame_steps · sample_every`` (every
    particle unless ``run.record_particles`` is false) and feed the online correlators at every
    ``correlators.every`` (see module docstring)."""
    run, cs = scene.run, scene.correlators
    writer.write_static(particle=np.arange(len(state.radius)), species=state.species,
                        radius=state.radius, mass=state.mass)
    total = run.equilibrate + run.duration
    engine.run_until(run.equilibrate)
    writer.progress(run.equilibrate, total)
    c0, v0 = int(engine.collisions), float(engine.virial)
    stats0 = engine.collision_stats if run.collision_stats else None
    frames = run.frame_steps * run.sample_every
    times, corr, feeds = frames, None, False
    names, types = _types(state.species)
    if cs is not None:
        from granxr.multitau import MultiTau  # numba: compiled when a run asks for it

        dt = cs.every if cs.every is not None else run.sample_every
        walls = make_boundary(scene.boundary.kind, scene.system.box)
        corr = MultiTau(types, len(names), dt, run.duration, cs.points, cs.average, shells=cs.wavevectors,
                        box=(scene.system.box, scene.system.box), masses=state.mass,
                        bulk=cs.bulk(walls), radii=state.radius)
        feeds = callable(getattr(engine, "correlate", None))
        if feeds:  # the engine takes the samples inside its kernel: no frames made for them
            corr.start(run.equilibrate)
            engine.correlate(corr)
        else:      # sampled like frames, then pushed
            on_grid = np.arange(corr.n_samples) * dt
            times = np.union1d(frames, on_grid)
            is_corr = np.isin(times, on_grid)
    is_frame = np.isin(times, frames)
    box = np.asarray(scene.system.box, dtype=np.float64)
    if run.energy_ledger or corr is not None:
        writer.write_static(type=np.array(names))
    if run.energy_ledger:
        onehot = (types[:, None] == np.arange(len(names))[None, :]).astype(np.float64)  # (N, T)
        rough = scene.collisions is not None and scene.collisions.rough
        inertia = np.asarray(state.inertia if rough else np.zeros(len(types)), dtype=np.float64)
        ledger0 = None
    ekin_sum, n_ekin = 0.0, 0
    for start in range(0, len(times), SAMPLE_BLOCK):
        block = times[start:start + SAMPLE_BLOCK]
        s = engine.sample(run.equilibrate + block)
        f = is_frame[start:start + SAMPLE_BLOCK]
        if f.any():
            frame = dict(time=block[f], collisions=np.asarray(s["collisions"], np.int64)[f] - c0)
            if run.record_particles:
                frame.update(position=s["position"][f], velocity=s["velocity"][f])
                for name in ("image", "spin"):
                    if name in s:
                        frame[name] = s[name][f]
                if "image" in frame and state.image is not None:  # a saved state's images go on
                    frame["image"] = frame["image"] + state.image.astype(frame["image"].dtype)
            if run.energy_ledger:
                v = s["velocity"][f]
                w = s["spin"][f] if "spin" in s else np.zeros(v.shape[:2])
                ke = 0.5 * (state.mass[None, :] * (v ** 2).sum(-1) + inertia[None, :] * w ** 2)
                gained = np.stack([s["collision_energy"][f], s["injected_energy"][f]])
                if ledger0 is None:  # the ledger counts from the first frame on
                    ledger0 = gained[:, 0].copy()
                gained = gained - ledger0[:, None]
                frame.update(kinetic_energy=ke @ onehot, collision_energy=gained[0], injected_energy=gained[1])
            writer.append("time", **frame)
            ekin_sum += float(0.5 * (state.mass[None, :, None] * s["velocity"][f] ** 2).sum())
            n_ekin += int(f.sum())
        if corr is not None and not feeds:
            corr.push(s["position"], s["velocity"], s.get("image"), box,
                      np.flatnonzero(is_corr[start:start + SAMPLE_BLOCK]))
        writer.progress(run.equilibrate + block[-1], total)
    if corr is not None and feeds:
        if corr.taken < corr.n_samples:  # the last sample time, rounded past the last frame's
            engine.run_until(run.equilibrate + (corr.n_samples - 1) * corr.dt)
        engine.correlate(None)
        if corr.taken != corr.n_samples:
            raise RuntimeError(f"the engine took {corr.taken} of {corr.n_samples} correlator samples")
    ekin = ekin_sum / n_ekin
    if run.duration > 0 and ekin > 0:
        writer.attrs["Z"] = 1.0 + (float(engine.virial) - v0) / (2.0 * ekin * run.duration)
    writer.attrs["kinetic_energy_mean"] = ekin
    writer.attrs["collisions_recorded"] = int(engine.collisions) - c0
    if corr is not None:
        lag, msd, vacf, pairs = corr.result()
        writer.write_static(lag=lag, msd_online=msd, vacf_online=vacf,
                            online_pairs=pairs, type_count=corr.counts)
        writer.attrs.update(correlator_every=float(corr.dt), correlator_points=corr.p,
                            correlator_average=corr.m, correlator_bytes=int(corr.nbytes))
        if cs.wavevectors:
            n, j = corr.currents()
            writer.write_static(current_time=np.arange(corr.n_samples) * corr.dt, wavevector=np.arange(len(n)),
                                wavevector_n=n, transverse_current=j)
        bulk = cs.bulk(walls)
        if bulk is not None:
            blag, bmsd, bcnt, bexit = corr.bulk_result()
            writer.write_static(bulk_lag=blag, bulk_msd=bmsd, bulk_count=bcnt, bulk_exits=bexit)
            writer.attrs.update(bulk_region=float(bulk.region), bulk_margin=float(bulk.margin),
                                bulk_origins=int(corr.bulk_origins),
                                bulk_origin_every=float(bulk.origin_every), bulk_follow=float(bulk.follow))
    _collision_stats(engine, stats0, names, writer)


def escape(scene, state, engine, writer) -> None:
    """Repeated releases of the tracer from the centre until it touches a wall."""
    from granxr.initial import reinsert

    run, proto = scene.run, scene.protocol
    rng = np.random.default_rng([scene.noise_seed, 1])
    box = scene.system.box
    centre = np.array([box / 2, box / 2])
    rel = np.arange(run.n_frames) * run.sample_every
    writer.write_static(time=rel)
    engine.run_until(run.equilibrate)
    stats0 = engine.collision_stats if run.collision_stats else None
    mb = float(state.mass[1]) if len(state.mass) > 1 else float(state.mass[0])
    ms = float(state.mass[0])
    m = np.asarray(state.mass, float)
    heated = scene.heating is not None
    bath_v2, release_v2 = [], []
    for j in range(proto.trajectories):
        st = engine.state()
        pos, vel = st["position"].copy(), st["velocity"].copy()
        pos[0] = centre
        d = np.hypot(*(pos[1:] - centre).T)
        blocking = 1 + np.flatnonzero(d < state.radius[0] + state.radius[1:])
        pos = reinsert(pos, state.radius, state.boundary, blocking, rng)
        ke = 0.5 * xsum(m[:, None] * vel * vel) if not heated else math.nan
        if scene.tracer.v2 is not None:
            vel[0] = rng.standard_normal(2) * math.sqrt(scene.tracer.v2 / 2)
        elif heated:  # its own heated steady state, carried, in a random direction
            a = rng.uniform(0.0, 2.0 * math.pi)
            c, sn = math.cos(a), math.sin(a)
            vel[0] = (c * vel[0, 0] - sn * vel[0, 1], sn * vel[0, 0] + c * vel[0, 1])
        else:
            vel[0] = rng.standard_normal(2) * math.sqrt(mean_square(vel[1:]) * mb / ms / 2)
        if not heated:
            # energy bookkeeping with exactly rounded sums (granxr.exact): a rescaling that
            # differs by an ulp between machines would give another (chaotic) trajectory
            ke_bath = 0.5 * xsum(m[1:, None] * vel[1:] * vel[1:])
            target = ke - 0.5 * ms * xdot2(vel[0])
            if ke_bath > 0 and target > 0:  # the bath gives (or takes) the tracer's new energy
                vel[1:] *= math.sqrt(target / ke_bath)
        release_v2.append(xdot2(vel[0]))
        bath_v2.append(mean_square(vel[1:]) if len(vel) > 1 else math.nan)
        engine.set_state(pos, vel, st.get("spin"))
        t_release = engine.time
        c_release = int(engine.particle_collisions[0])
        s = engine.sample(t_release + rel, particles=np.array([0]), stop_on_wall_of=0)
        exit_time = float(s["exit_time"]) - t_release if np.isfinite(s["exit_time"]) else math.nan
        p = np.asarray(s["position"], float)[:, 0, :]
        if "image" in s:  # a periodic axis (channel): the continuous path, as released at the centre
            p = p + np.asarray(s["image"], float)[:, 0, :] * box
        v = np.asarray(s["velocity"], float)[:, 0, :]
        cnt = np.asarray(s["particle_collisions"], float)[:, 0] - c_release
        after = rel > exit_time if np.isfinite(exit_time) else np.zeros(len(rel), bool)
        p[after], v[after], cnt[after] = np.nan, np.nan, np.nan
        writer.append("trajectory", trajectory=np.array([j]), tracer_position=p[None],
                      tracer_velocity=v[None], tracer_collisions=cnt[None],
                      exit_time=np.array([exit_time]))
        engine.run_until(engine.time + proto.decorrelate)
        writer.progress(j + 1, proto.trajectories)
    writer.attrs.update(tracer_radius=float(state.radius[0]), tracer_mass=ms,
                        bath_radius=float(state.radius[-1]), bath_mass=mb,
                        bath_v2_first=bath_v2[0] if bath_v2 else math.nan,
                        bath_v2_last=bath_v2[-1] if bath_v2 else math.nan,
                        bath_v2_mean=float(np.mean(bath_v2)) if bath_v2 else math.nan,
                        tracer_v2_release=float(np.mean(release_v2)) if release_v2 else math.nan)
    _collision_stats(engine, stats0, _types(state.species)[0], writer)
