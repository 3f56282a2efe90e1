"""Runs that start from a saved state (``initial.from``): a frame of a catalog run (``KEY@T``), a
GSD file, a continuation (``granxr.continue_run``, ``granxr continue``).

Real catalogs on disk, real engines. What is checked: the saved frame is the new run's frame 0
bit for bit (float32 for GSD); the run key follows the state's identity (key and time, the
file's bytes, not its path) and scenes without ``initial.from`` keep their keys; a state that
does not fit the scene is refused in one line; a heated continuation draws fresh kicks; and an
elastic gas continued for tau is statistically the same gas as one run for 2 tau (energy, the
seam, the velocity memory across the seam and the diffusion coefficient)."""

from __future__ import annotations

import json
import logging
import shutil
import subprocess
import sys

import numpy as np
import pytest
import xarray as xr

import granxr
from granxr.catalog import open_catalog
from granxr.initial import resolve_source
from granxr.scene import Scene

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_initial_from")

#: a small rough, inelastic gas in a channel (periodic in x: images; walls in y; spin)
ROUGH = {"name": "rough", "seed": 2, "system": {"box": 12.0, "n_particles": 40}, "initial": {"v2": 16.0},
         "boundary": {"kind": "channel"},
         "collisions": {"normal_restitution": 0.9, "tangential_restitution": 0.4, "friction": 0.3,
                        "contact_duration": 1e-4},
         "run": {"duration": 2.0, "sample_every": 0.25}}


def _scene(d: dict, **over) -> Scene:
    return Scene.model_validate(d).with_overrides(over) if over else Scene.model_validate(d)


@pytest.fixture(scope="module")
def rough_sources(tmp_path_factory):
    """The catalog and the rough source run of each simulator."""
    root = tmp_path_factory.mktemp("from-cat")
    runs = {sim: granxr.simulate(_scene(ROUGH, simulator=sim), catalog=root).load()
            for sim in ("event-driven", "time-step")}
    return root, runs


def _in_contact(pos, radius, L):
    """(N,) bool: disks overlapping or touching another (minimum image along x, the channel's
    periodic axis) or a wall (y = 0, y = L)."""
    d = pos[:, None, :] - pos[None, :, :]
    d[..., 0] -= L * np.round(d[..., 0] / L)
    dist = np.hypot(d[..., 0], d[..., 1])
    np.fill_diagonal(dist, np.inf)
    pairs = (dist <= (radius[:, None] + radius[None, :]) * (1 + 1e-9)).any(axis=1)
    return pairs | (pos[:, 1] <= radius * (1 + 1e-9)) | (pos[:, 1] >= L - radius * (1 + 1e-9))


@pytest.mark.parametrize("sim", ["event-driven", "time-step"])
def test_a_run_from_key_at_t_starts_with_that_frame_bit_for_bit(rough_sources, sim):
    root, runs = rough_sources
    src = runs[sim]
    key = src.attrs["key"]
    scene = _scene(ROUGH, simulator=sim, **{"initial.from": f"{key[:7]}@1.25", "run.duration": 0.5})
    ds = granxr.simulate(scene, catalog=root).load()
    assert json.loads(ds.attrs["scene"])["initial"]["from"] == f"{key}@1.25"   # stored resolved
    assert ds.attrs["initial_from"] == f"{key}@1.25" and ds.attrs["initial_from_time"] == 1.25
    new, old = ds.isel(time=0), src.sel(time=1.25)
    assert np.any(old.image.values != 0)                      # the images carried are not all 0
    for name in ("position", "spin", "image"):
        np.testing.assert_array_equal(new[name].values, old[name].values, err_msg=name)
    v_new, v_old = new.velocity.values, old.velocity.values
    if sim == "event-driven":
        np.testing.assert_array_equal(v_new, v_old)
    else:  # soft disks in contact at t get their half-step force kick (engine: v_half stored)
        free = ~_in_contact(old.position.values, src.radius.values, ROUGH["system"]["box"])
        assert free.sum() >= 30
        np.testing.assert_array_equal(v_new[free], v_old[free])
    # the run went on from there
    assert not np.array_equal(ds.position.values[-1], new.position.values)


def test_the_key_is_the_states_identity(rough_sources):
    root, runs = rough_sources
    src = runs["event-driven"]
    key = src.attrs["key"]
    cat = open_catalog(root)

    def keyed(value, **over):
        return resolve_source(_scene(ROUGH, **{"initial.from": value, **over}), cat)

    at1, at15 = keyed(f"{key}@1.0"), keyed(f"{key}@1.5")
    other = runs["time-step"].attrs["key"]
    keys = {at1.key, at15.key, keyed(f"{other}@1.0").key, _scene(ROUGH).key}   # another time, source
    assert len(keys) == 4
    # a prefix, a time written otherwise, and @last resolve to the full key and the stored time
    assert keyed(f"{key[:5]}@1").initial.from_ == f"{key}@1.0" and keyed(f"{key[:5]}@1").key == at1.key
    assert keyed(f"{key}@1.0000000000001").initial.from_ == f"{key}@1.0"
    assert keyed(f"{key}@last").initial.from_ == f"{key}@2.0" == keyed(f"{key}@2.0").initial.from_
    # initial.v2 is not used with a saved state, so it does not key the run
    assert keyed(f"{key}@1.0", **{"initial.v2": 3.0}).key == at1.key
    with pytest.raises(ValueError, match=r"initial\.from.*prefix or '@last'"):
        _scene(ROUGH, **{"initial.from": f"{key[:5]}@1.0"}).key     # not keyable unresolved
    with pytest.raises(ValueError, match=r"no frame at time 1\.3 .*nearest: 1\.0, 1\.25, 1\.5 "):
        keyed(f"{key}@1.3")
    with pytest.raises(ValueError, match="initial.from: no complete run whose key starts with 'abcdef'"):
        keyed("abcdef@1.0")


@pytest.mark.parametrize("value,needle", [
    ("0123456789abcdef0@last", "KEY@T"), ("0123abcd@yesterday", "KEY@T"), ("0123abcd@-1", "KEY@T"),
    ("run@2.data", "./NAME"), ("state.gsd@first", "PATH.gsd@K")])
def test_a_malformed_from_names_the_field_and_the_form(value, needle):
    from granxr.scene import describe_error

    with pytest.raises(ValueError) as exc:
        _scene(ROUGH, **{"initial.from": value})
    line = describe_error(exc.value)
    assert line.startswith("invalid scene: initial.from: ") and needle in line and "\n" not in line


def test_scenes_without_from_keep_their_keys():
    # keys of the rule before initial.from existed (one scene per simulator, protocol, section)
    scenes = {
        "58da63c4185818f0": {"system": {"box": 20.0, "packing_fraction": 0.3},
                             "run": {"duration": 10.0, "sample_every": 0.1}},
        "794d31074fc9a6bf": {"seed": 7, "simulator": "time-step", "system": {"box": 12.0, "n_particles": 40},
                             "initial": {"v2": 4.0}, "boundary": {"kind": "channel"},
                             "collisions": {"normal_restitution": 0.9, "tangential_restitution": 0.4,
                                            "friction": 0.3},
                             "run": {"duration": 2.0, "sample_every": 0.25}},
        "53a45140d3e35b8d": {"seed": 3, "system": {"box": 30.0, "packing_fraction": 0.2},
                             "tracer": {"radius": 2.0}, "heating": {"eta0_sq": 1.0, "interval": 0.01},
                             "collisions": {"normal_restitution": 0.8}, "boundary": {"kind": "reflecting"},
                             "protocol": {"kind": "escape", "trajectories": 10},
                             "run": {"duration": 5.0, "sample_every": 0.05}},
    }
    for key, d in scenes.items():
        s = Scene.model_validate(d)
        assert s.key == key and s.noise_seed == s.seed and "saved_state" not in s.effects
        assert Scene.model_validate({**d, "initial": {**d.get("initial", {}), "from": None}}).key == key


def test_a_gsd_file_as_the_source(rough_sources, tmp_path):
    from granxr.io import read_gsd, write_gsd

    root, runs = rough_sources
    src = runs["event-driven"]
    path = write_gsd(src, tmp_path / "state.gsd")
    saved = read_gsd(path)
    scene = _scene(ROUGH, **{"initial.from": str(path), "run.duration": 0.5})
    ds = granxr.simulate(scene, catalog=root).load()
    stored = json.loads(ds.attrs["scene"])["initial"]["from"]
    last = saved.sizes["time"] - 1
    assert stored.startswith(f"{path}@{last}#sha256:")                   # frame and content pinned
    f0 = ds.isel(time=0)
    for name in ("position", "velocity", "image", "spin"):                # the file's, as read
        np.testing.assert_array_equal(f0[name].values, saved[name].values[last], err_msg=name)
    for name in ("position", "velocity", "spin"):                         # the run's, to float32
        np.testing.assert_allclose(f0[name].values, src[name].values[-1], rtol=1e-6, atol=2e-6, err_msg=name)
    assert not np.array_equal(f0.position.values, src.position.values[-1])
    # frame K of the file
    k1 = granxr.simulate(_scene(ROUGH, **{"initial.from": f"{path}@1", "run.duration": 0.5}), catalog=root)
    np.testing.assert_array_equal(k1.position.values[0], saved.position.values[1])

    # the key: the file's bytes and the frame, not its path
    key = scene.key
    assert key == ds.attrs["key"] == Scene.model_validate_json(ds.attrs["scene"]).key
    moved = shutil.move(path, tmp_path / "elsewhere.gsd")
    assert scene.with_overrides({"initial.from": str(moved)}).key == key
    assert Scene.model_validate_json(ds.attrs["scene"]).key == key      # re-keyed from the pin, no file
    assert scene.with_overrides({"initial.from": f"{moved}@{last}"}).key == key
    assert scene.with_overrides({"initial.from": f"{moved}@1"}).key != key
    edited = src.copy(deep=True)
    edited["velocity"][-1, 0, 0] += 0.5
    write_gsd(edited, moved)
    assert scene.with_overrides({"initial.from": str(moved)}).key != key
    # a stored scene pinning the old content refuses the edited file
    again = Scene.model_validate_json(ds.attrs["scene"]).with_overrides({"initial.from": stored.replace(
        str(path), str(moved))})
    with pytest.raises(ValueError, match=r"initial\.from: .*the file changed"):
        granxr.simulate(again, catalog=tmp_path / "other")


def test_a_lammps_data_file_as_the_source(rough_sources, tmp_path):
    from granxr.io import write_lammps_data

    root, runs = rough_sources
    src = runs["event-driven"]
    path = write_lammps_data(src, tmp_path / "state.data", frame=4)
    ds = granxr.simulate(_scene(ROUGH, **{"initial.from": str(path), "run.duration": 0.5}), catalog=root).load()
    assert json.loads(ds.attrs["scene"])["initial"]["from"].startswith(f"{path}#sha256:")
    for name in ("position", "velocity", "image", "spin"):                # text at full precision
        np.testing.assert_array_equal(ds[name].values[0], src[name].values[4], err_msg=name)


def test_spin_follows_the_scene(rough_sources):
    root, runs = rough_sources
    rough = runs["event-driven"]
    smooth_scene = _scene(ROUGH, **{"collisions.tangential_restitution": None, "collisions.friction": None})
    smooth = granxr.simulate(smooth_scene, catalog=root)
    assert "spin" not in smooth
    # a smooth scene from a rough state: the spin is dropped, the rest is the state
    a = granxr.simulate(smooth_scene.with_overrides({"initial.from": f"{rough.attrs['key']}@1.0",
                                                     "run.duration": 0.5}), catalog=root)
    assert "spin" not in a and "initial_spin" not in a.attrs
    np.testing.assert_array_equal(a.velocity.values[0], rough.velocity.sel(time=1.0).values)
    # a rough scene from a smooth state: zero spin, and the run says so
    b = granxr.simulate(_scene(ROUGH, **{"initial.from": f"{smooth.attrs['key']}@1.0", "run.duration": 0.5}),
                        catalog=root)
    np.testing.assert_array_equal(b.spin.values[0], 0.0)
    assert np.any(b.spin.values[-1] != 0)                                   # rough collisions spin them up
    assert b.attrs["initial_spin"] == "zero: the saved state has no spin"


@pytest.mark.parametrize("over,field", [
    ({"system.n_particles": 41}, "system.n_particles"),
    ({"system.box": 12.5}, "system.box"),
    ({"system.radius": 0.45}, "system.radius"),
    ({"system.density": 2.0}, "system.density"),
    ({"system.n_particles": 39, "tracer.radius": 0.5}, "[tracer]"),
])
def test_a_state_that_does_not_fit_the_scene_is_refused_in_one_line(rough_sources, over, field):
    root, runs = rough_sources
    key = runs["event-driven"].attrs["key"]
    before = len(open_catalog(root).index)
    with pytest.raises(ValueError) as exc:
        granxr.simulate(_scene(ROUGH, **{"initial.from": f"{key}@1.0", "run.duration": 0.5, **over}),
                        catalog=root)
    msg = str(exc.value)
    assert msg.startswith("initial.from: ") and field in msg and "\n" not in msg
    assert " in the source " in msg and " in the scene " in msg              # both values
    assert len(open_catalog(root).index) == before                          # nothing written


def test_a_heated_continuation_draws_fresh_kicks(tmp_path):
    # one disk, kicked and never colliding: its velocity changes only by the kicks
    eta0_sq, dt = 2.0, 0.1
    scene = Scene.model_validate({"seed": 5, "system": {"box": 8.0, "n_particles": 1},
                                  "heating": {"eta0_sq": eta0_sq, "interval": dt, "zero_momentum": False},
                                  "run": {"duration": 4.0, "sample_every": dt}})
    src = granxr.simulate(scene, catalog=tmp_path)
    cont = granxr.continue_run(src.attrs["key"], 4.0, catalog=tmp_path)
    # frame k is recorded before kick k (at t = k dt): the velocity steps between frames k, k+1
    # are the kicks k = 1, 2, ... of each run
    kicks_src = np.diff(src.velocity.values[:, 0], axis=0)[1:]
    kicks_new = np.diff(cont.velocity.values[:, 0], axis=0)[1:]
    np.testing.assert_array_equal(cont.velocity.values[0], src.velocity.values[-1])
    assert np.all(kicks_src != 0) and np.all(kicks_new != 0)
    assert not np.any(np.isclose(kicks_new, kicks_src, rtol=1e-6, atol=0))   # no replayed kick
    # and the kicks keep their strength: <dv_a^2> = eta0^2 dt per component (78 samples: chi^2,
    # relative sd 0.16)
    ratio = float(np.mean(kicks_new ** 2)) / (eta0_sq * dt)
    assert 0.5 < ratio < 1.6


# ---------------------------------------------------------------------- continuation statistics
GAS = {"name": "gas", "system": {"box": 27.0, "n_particles": 300}, "initial": {"v2": 1.0},
       "run": {"duration": 40.0, "sample_every": 0.25}}
TAU = 20.0
FIT = (3.0, 10.0)   # diffusive range of the MSD (mean free time ~0.5): lags up to 10 span the seam


def _joined(first: xr.Dataset, second: xr.Dataset) -> xr.Dataset:
    """One trajectory: ``second`` (which starts with ``first``'s last frame) after ``first``."""
    tail = second.isel(time=slice(1, None))
    tail = tail.assign_coords(time=tail.time + first.time.values[-1])
    names = ["position", "velocity", "image"]
    out = xr.concat([first[names], tail[names]], dim="time")
    return out.assign(radius=first.radius, mass=first.mass).assign_attrs(first.attrs)


def _cross_seam(ds: xr.Dataset, t: float, a: float) -> np.ndarray:
    """v_i(t - a) . v_i(t + a) / <v^2> per particle."""
    v = ds.velocity
    prod = (v.sel(time=t - a) * v.sel(time=t + a)).sum("spatial").values
    return prod / float((v.sel(time=t) ** 2).sum("spatial").mean())


def test_an_elastic_gas_continued_is_the_gas_run_twice_as_long(tmp_path):
    single, joined = [], []
    for seed in range(4):                                   # one run of 2 tau ...
        single.append(granxr.simulate(_scene(GAS, seed=seed), catalog=tmp_path).load())
    for seed in range(10, 14):                              # ... and, other seeds, tau then tau more
        first = granxr.simulate(_scene(GAS, seed=seed, **{"run.duration": TAU}), catalog=tmp_path).load()
        second = granxr.continue_run(first.attrs["key"][:8], TAU, catalog=tmp_path).load()
        assert json.loads(second.attrs["scene"])["initial"]["from"] == f"{first.attrs['key']}@{TAU!r}"
        for name in ("position", "velocity", "image"):       # the seam: the same state, images included
            np.testing.assert_array_equal(second[name].values[0], first[name].values[-1], err_msg=name)
        joined.append(_joined(first, second))
    assert all(j.sizes["time"] == s.sizes["time"] for j, s in zip(joined, single))

    # energy: elastic collisions conserve it, so <v^2> stays the initial 1 through the seam (a
    # state rescaled, zeroed or passed through float32 on the way would be off by more than 1e-9;
    # a fresh Maxwellian of the scene's v2 would not: the next two checks see that)
    for ds in single + joined:
        v2 = (ds.velocity ** 2).sum("spatial").mean("particle").values
        np.testing.assert_allclose(v2, 1.0, rtol=1e-9)
    # velocity memory across the seam: <v(tau - a) . v(tau + a)> as in the uninterrupted gas
    a = 0.25
    c_single = np.concatenate([_cross_seam(ds, TAU, a) for ds in single])
    c_joined = np.concatenate([_cross_seam(ds, TAU, a) for ds in joined])
    err = np.hypot(c_single.std(ddof=1) / np.sqrt(c_single.size), c_joined.std(ddof=1) / np.sqrt(c_joined.size))
    assert c_single.mean() > 6 * err                         # a memory that a restart would erase
    assert abs(c_joined.mean() - c_single.mean()) < 2 * err, (c_joined.mean(), c_single.mean(), err)
    # diffusion: D from the MSD of the unwrapped paths, fitted over lags that span the seam
    d_single = np.array([float(ds.gran.diffusion(*FIT)["D"]) for ds in single])
    d_joined = np.array([float(ds.gran.diffusion(*FIT)["D"]) for ds in joined])
    err = np.hypot(d_single.std(ddof=1) / 2, d_joined.std(ddof=1) / 2)   # 4 seeds each
    assert 0 < err < 0.05 * d_single.mean()                  # precise enough to see a broken seam
    assert abs(d_joined.mean() - d_single.mean()) < 2 * err, (d_joined, d_single)


# ---------------------------------------------------------------------- CLI
def _cli(*args):
    return subprocess.run([sys.executable, "-m", "granxr.cli", *args], capture_output=True, text=True,
                          timeout=600)


def test_granxr_continue_and_run_from(rough_sources, tmp_path, capsys):
    root, runs = rough_sources
    key = runs["event-driven"].attrs["key"]
    out = _cli("continue", key[:6], "--duration", "0.5", "--catalog", str(root))
    assert out.returncode == 0, out.stderr
    new = out.stdout.split()[0]
    ds = open_catalog(root).open(new)
    assert json.loads(ds.attrs["scene"])["initial"]["from"] == f"{key}@2.0"
    assert json.loads(ds.attrs["scene"])["run"]["equilibrate"] == 0.0 and ds.sizes["time"] == 3
    np.testing.assert_array_equal(ds.position.values[0], runs["event-driven"].position.values[-1])
    # granxr run with the state as an override: the same run (same key, reused)
    toml = tmp_path / "rough.toml"
    toml.write_text(_scene(ROUGH).to_toml())
    run = _cli("run", str(toml), "--catalog", str(root), "--set", f"initial.from={key[:6]}@last",
               "--set", "run.duration=0.5")
    assert run.returncode == 0, run.stderr
    assert run.stdout.split()[0] == new and f"reused {new[:8]}" in run.stdout
    from granxr.cli import main

    capsys.readouterr()
    for args, needle in ((["continue", "ffffffff", "--duration", "1"], "ffffffff"),
                         (["continue", key, "--duration", "0.1"], "run.sample_every"),
                         (["continue", key], "--duration"),
                         (["run", str(toml), "--set", f"initial.from={key}@1.3"], "no frame at time 1.3")):
        assert main([*args, "--catalog", str(root)]) == 2, args
        out, err = capsys.readouterr()
        lines = err.strip().splitlines()
        assert out == "" and len(lines) == 1 and needle in lines[0] and lines[0].startswith("granxr: error: "), lines
    logger = logging.getLogger("granxr")  # main() logs to the captured stderr: detach it again
    for h in [h for h in logger.handlers if getattr(h, "_granxr_cli", False)]:
        logger.removeHandler(h)
    logger.setLevel(logging.NOTSET)
