"""Foreign GSD files as HOOMD writes them: what a frame omits, GSD readers take from frame 0.

HOOMD's writer keeps only some quantities per frame (by default positions and orientations:
the momenta -- velocity, image, angmom -- only in frame 0), and ``gsd.hoomd`` omits a chunk
that equals its default in frame 0 (zero velocities). The reader must not take frame 0's
velocities and images for the whole trajectory, must read a run that starts at rest, must keep
the file's moments of inertia, and must refuse what is not a granxr trajectory in one line.
An imported copy never stands in for a simulated run of the same scene."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import granxr
from granxr.io import import_dataset, read_gsd, write_gsd
from granxr.io._common import inertia_of
from granxr.scene import Scene
from granxr.testing import one_line

hoomd = pytest.importorskip("gsd.hoomd", reason="gsd is not installed")

L, N = 10.0, 3
V = np.array([[1.5, 0.0], [-1.0, 0.5], [0.2, -2.0]])
X0 = np.array([[3.0, 0.0], [-2.0, 1.0], [0.0, -4.0]])


def _frame(step: int, pos: np.ndarray, **particles) -> "hoomd.Frame":
    fr = hoomd.Frame()
    fr.configuration.step = step
    fr.configuration.dimensions = 2
    fr.configuration.box = [L, L, 0, 0, 0, 0]
    fr.particles.N = N
    fr.particles.types = ["A"]
    fr.particles.typeid = [0] * N
    p3 = np.zeros((N, 3), np.float32)
    p3[:, :2] = pos
    fr.particles.position = p3
    for name, value in particles.items():
        setattr(fr.particles, name, value)
    return fr


def _free_flight(path: Path, momenta_every_frame: bool, T: int = 8, dt: float = 1.0) -> np.ndarray:
    """Free flight through the periodic box, a frame per dt (each disk moves < L/2 a frame);
    the momenta in every frame or, as HOOMD's default writer, in frame 0 only. Returns the
    unwrapped path (T, N, 2) in the box from 0."""
    u = X0[None] + V[None] * dt * np.arange(T)[:, None, None]
    img = np.floor((u + L / 2) / L).astype(np.int32)
    with hoomd.open(str(path), "w") as f:
        for k in range(T):
            mom = {}
            if momenta_every_frame or k == 0:
                v3 = np.zeros((N, 3), np.float32)
                v3[:, :2] = V
                i3 = np.zeros((N, 3), np.int32)
                i3[:, :2] = img[k]
                mom = {"velocity": v3, "image": i3}
            f.append(_frame(k * 100, u[k] - img[k] * L, **mom))
    return u + L / 2


def test_momenta_in_frame_0_only_are_not_the_trajectorys(tmp_path):
    _free_flight(tmp_path / "every.gsd", True)
    true = _free_flight(tmp_path / "first.gsd", False)
    ref = read_gsd(tmp_path / "every.gsd", dt=0.01)
    ds = read_gsd(tmp_path / "first.gsd", dt=0.01)
    # the images are rebuilt from the jumps: the unwrapped path is the true one
    np.testing.assert_allclose((ds.position + ds.image * L).values, true, atol=1e-5)
    np.testing.assert_allclose((ref.position + ref.image * L).values, true, atol=1e-5)
    # stored every frame (gsd.hoomd leaves out the velocities where they equal frame 0's: the
    # image chunks of the crossings say that the momenta are per frame)
    assert ref.attrs["velocity_source"] == "file (particles/velocity)" and "not_per_frame" not in ref.attrs
    np.testing.assert_array_equal(ref.velocity.values, np.broadcast_to(V.astype(np.float32), ref.velocity.shape))
    # velocities from the path (free flight: the same), and the attrs say why
    assert ds.attrs["velocity_source"].startswith("central differences")
    np.testing.assert_allclose(ds.velocity.values, np.broadcast_to(V, ds.velocity.shape), rtol=1e-4)
    assert "particles/velocity" in ds.attrs["not_per_frame"]
    key = import_dataset(ds, catalog=tmp_path / "cat")  # the statement goes with the run
    assert granxr.Catalog(tmp_path / "cat").open(key).attrs["not_per_frame"] == ds.attrs["not_per_frame"]


def test_a_run_that_starts_at_rest_keeps_its_velocities(tmp_path):
    """gsd.hoomd does not store frame 0's all-zero velocities: later frames still hold theirs."""
    path = tmp_path / "rest.gsd"
    vx = np.array([0.0, 7.0, 14.0, 21.0])
    with hoomd.open(str(path), "w") as f:
        for k, v in enumerate(vx):
            v3 = np.zeros((N, 3), np.float32)
            v3[:, 0] = v
            f.append(_frame(k * 10, X0 + 0.5 * 0.07 * k * k, velocity=v3))
    with hoomd.open(str(path), "r") as f:
        assert not f.file.chunk_exists(frame=0, name="particles/velocity")
    ds = read_gsd(path, dt=0.01)
    assert ds.attrs["velocity_source"] == "file (particles/velocity)"
    np.testing.assert_array_equal(ds.velocity.values[:, 0, 0], vx)
    with pytest.raises(ValueError, match="pass dt"):  # velocities in the file's unit, times in steps
        read_gsd(path)


def test_the_files_moment_of_inertia_is_kept(tmp_path):
    """HOOMD's disks have I = m R²/2; granxr's default for a file without a scene is 2/5 m R²."""
    path = tmp_path / "spin.gsd"
    with hoomd.open(str(path), "w") as f:
        for k in range(3):
            mi = np.zeros((N, 3), np.float32)
            mi[:, 2] = 0.5 * 2.0 * 0.5**2
            am = np.zeros((N, 4), np.float32)
            am[:, 3] = 2 * mi[:, 2] * (3.0 + k)  # spin 3 + k (identity orientation)
            ori = np.zeros((N, 4), np.float32)
            ori[:, 0] = 1
            f.append(_frame(k, X0 + 0.01 * k, mass=np.full(N, 2.0, np.float32), diameter=np.ones(N, np.float32),
                            moment_inertia=mi, angmom=am, orientation=ori))
    ds = read_gsd(path, time_unit="timestep")
    np.testing.assert_allclose(ds.spin.values, np.broadcast_to([[3.0], [4.0], [5.0]], (3, N)))
    assert ds.attrs["inertia_factor"] == pytest.approx(0.5)
    np.testing.assert_allclose(inertia_of(ds), 0.25)
    write_gsd(ds, tmp_path / "again.gsd", dt=1.0)
    with hoomd.open(str(tmp_path / "again.gsd"), "r") as f:
        np.testing.assert_allclose(f[0].particles.moment_inertia[:, 2], 0.25)
        np.testing.assert_allclose(f[1].particles.angmom[:, 3], 2 * 0.25 * 4.0)


@pytest.mark.parametrize("edit,words", [
    (lambda k, fr: setattr(fr.particles, "position", np.full((N, 3), np.nan, np.float32)) if k == 1 else None,
     ("frame 1", "particles.position", "not finite")),
    (lambda k, fr: setattr(fr.configuration, "step", 10 - 5 * k), ("time", "frame 1", "must increase")),
    (lambda k, fr: setattr(fr.particles, "typeid", [0, 0, 3]), ("frame 0", "typeid 3", "1 types")),
    (lambda k, fr: setattr(fr.particles, "diameter", np.full(N, 1.0 + k, np.float32)),
     ("frame 1", "particles.diameter changes")),
    (lambda k, fr: setattr(fr.configuration, "box", [0, 0, 0, 0, 0, 0]), ("frame 0", "must be > 0")),
])
def test_what_is_not_a_granxr_trajectory_is_refused_in_one_line(tmp_path, edit, words):
    path = tmp_path / "bad.gsd"
    with hoomd.open(str(path), "w") as f:
        for k in range(3):
            fr = _frame(10 * k, X0 + 0.01 * k)
            edit(k, fr)
            f.append(fr)
    with pytest.raises(ValueError) as e:
        read_gsd(path, time_unit="timestep")
    one_line(e, "bad.gsd", *words)


def test_an_imported_copy_never_stands_in_for_the_simulation(tmp_path):
    """A granxr run written to GSD and imported has the run's own scene and key; simulating the
    scene afterwards computes it and keeps the simulated run at the key (the float32 copy goes
    to outdated/)."""
    s = Scene.from_toml("catalog/scenes/quickstart.toml").with_overrides(
        {"system.box": 8.0, "run.equilibrate": 0.0, "run.duration": 0.5, "run.sample_every": 0.1})
    ran = granxr.simulate(s, catalog=tmp_path / "a").load()
    write_gsd(ran, tmp_path / "run.gsd")
    key = import_dataset(read_gsd(tmp_path / "run.gsd"), catalog=tmp_path / "b")
    assert key == ran.attrs["key"]
    again = granxr.simulate(s, catalog=tmp_path / "b").load()
    assert again.attrs["simulator_version"] == ran.attrs["simulator_version"] != "imported"
    np.testing.assert_array_equal(again.position.values, ran.position.values)
    cat = granxr.Catalog(tmp_path / "b")
    assert len(cat.outdated) == 1
