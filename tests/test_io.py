"""Trajectories in and out (granxr.io), checked by the real programs.

* Readers: dumps that LAMMPS itself wrote (tests/data/lammps, with the inputs that made them;
  LAMMPS re-runs them when ``lmp`` is installed), including atoms outside the box between
  re-neighbourings; what a reader cannot represent is refused in one line.
* Writers: each file is read back by its real reader: extended XYZ by ASE and OVITO, GSD by
  ``gsd.hoomd``, LAMMPS dumps by MDAnalysis and LAMMPS (``rerun``), LAMMPS data files by LAMMPS
  (``read_data``: the same kinetic and rotational energy). A test whose program is absent skips
  with its reason; ``.ci/run`` installs them all.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import granxr
from granxr import schema
from granxr.io import (read_gsd, read_lammps_data, read_lammps_dump, write_extxyz, write_gsd, write_lammps_data,
                       write_lammps_dump)
from granxr.io._common import inertia_of, timestep_of
from granxr.scene import Scene
from granxr.testing import one_line

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_io")

DATA = Path(__file__).resolve().parent / "data" / "lammps"
LMP = shutil.which("lmp") or shutil.which("lmp_serial")
needs_lammps = pytest.mark.skipif(LMP is None, reason="LAMMPS (lmp) is not installed: apt-get install lammps")


def dump_frames(path: Path) -> list[np.ndarray]:
    """The ATOMS rows of every frame of a dump, sorted by id, parsed independently of granxr."""
    lines, out, i = path.read_text().splitlines(), [], 0
    while i < len(lines):
        if lines[i].startswith("ITEM: TIMESTEP"):
            n = int(lines[i + 3])
            rows = np.array([[float(v) for v in r.split()] for r in lines[i + 9:i + 9 + n]])
            out.append(rows[np.argsort(rows[:, 0])])
            i += 9 + n
        else:
            i += 1
    return out


def box_of(path: Path) -> float:
    lines = path.read_text().splitlines()
    lo, hi = map(float, lines[lines.index(next(x for x in lines if x.startswith("ITEM: BOX"))) + 1].split()[:2])
    return hi - lo


def direct_msd(unwrapped: np.ndarray) -> np.ndarray:
    """MSD (T,) over all atoms and time origins, by plain sums."""
    T = unwrapped.shape[0]
    return np.array([((unwrapped[k:] - unwrapped[:T - k]) ** 2).sum(-1).mean() for k in range(T)])


def run_lammps(script: str, cwd: Path) -> str:
    (cwd / "in.test").write_text(script)
    subprocess.run([LMP, "-in", "in.test", "-log", "log.lammps", "-screen", "none"], cwd=cwd, check=True,
                   timeout=300)
    return (cwd / "log.lammps").read_text()


# ----------------------------------------------------------------------------- LAMMPS dumps in
def check_granular_dump(path: Path) -> None:
    """The regression of the 120x MSD: rows outside [lo, hi) with stale image flags."""
    frames = dump_frames(path)
    L = box_of(path)
    cols = "id type x y ix iy vx vy radius mass".split()
    x, y, ix, iy = (cols.index(c) for c in ("x", "y", "ix", "iy"))
    outside = sum(int(np.sum((f[:, x] < 0) | (f[:, x] >= L) | (f[:, y] < 0) | (f[:, y] >= L))) for f in frames)
    assert outside > 0  # the case the reader must get right is in the file
    ds = read_lammps_dump(path, dt=0.001)
    schema.validate(ds)
    unwrapped = np.stack([f[:, [x, y]] + f[:, [ix, iy]] * L for f in frames])
    order = np.argsort(ds.lammps_id.values)  # the tracer comes first; undo for the comparison
    np.testing.assert_allclose((ds.position + ds.image * L).values[:, order], unwrapped, rtol=0, atol=1e-12 * L)
    assert np.all((ds.position.values >= 0) & (ds.position.values < L))
    msd = ds.gran.msd().values
    np.testing.assert_allclose(msd, direct_msd(unwrapped), rtol=1e-9, atol=0)


def test_a_lammps_granular_dump_with_atoms_outside_the_box():
    check_granular_dump(DATA / "granular.dump")


@needs_lammps
def test_lammps_writes_the_dump_anew_and_its_energy_is_the_datasets(tmp_path):
    script = (DATA / "in.granular").read_text()
    log = run_lammps(script, tmp_path)
    check_granular_dump(tmp_path / "granular.dump")
    ds = read_lammps_dump(tmp_path / "granular.dump", dt=0.001)
    # thermo "ke" (lj units: per atom, translational, N/(N-1)-free in 2D as dof = 2N - 2) at step 0
    rows = re.findall(r"^\s*0\s+(\S+)\s+(\S+)\s+(\S+)\s*$", log, re.M)
    ke_thermo = float(rows[0][0])
    n = ds.sizes["particle"]
    ke = 0.5 * float((ds.mass * (ds.velocity.isel(time=0) ** 2).sum("spatial")).sum()) / n
    assert ke == pytest.approx(ke_thermo, rel=1e-5)  # thermo prints 6 digits


def test_types_radii_masses_and_phi_are_the_dumps():
    ds = read_lammps_dump(DATA / "granular.dump", dt=0.001)
    assert set(ds.species.values) == {"type1", "type2"}
    named = read_lammps_dump(DATA / "granular.dump", dt=0.001, species={1: "b", 2: "s"})
    assert named.species.values[0] == "s" and int(named.lammps_id[0]) == 1  # the tracer is particle 0
    assert float(named.radius[0]) == pytest.approx(0.8) and np.all(named.radius.values[1:] == 0.5)
    np.testing.assert_allclose(named.mass.values, 4 / 3 * np.pi * named.radius.values ** 3, rtol=1e-5)
    L = named.attrs["box"]
    assert named.attrs["packing_fraction"] == pytest.approx(np.sum(np.pi * named.radius.values ** 2) / L ** 2)
    scene = Scene.model_validate_json(named.attrs["scene"])
    assert scene.tracer is not None and scene.tracer.radius == pytest.approx(0.8) and scene.n_particles == 224
    tracer = named.gran.msd(species="s")
    assert tracer.sizes["lag"] == named.sizes["time"]
    with pytest.raises(ValueError, match="type 2 is not in the species map"):
        read_lammps_dump(DATA / "granular.dump", dt=0.001, species={1: "b"})


def test_item_time_and_unwrapped_columns_give_the_same_path():
    a = read_lammps_dump(DATA / "granular.dump", dt=0.001)
    b = read_lammps_dump(DATA / "granular_timed.dump")  # ITEM: TIME: no dt needed
    np.testing.assert_allclose(b.time.values, a.time.values, rtol=1e-12)
    L = a.attrs["box"]
    np.testing.assert_allclose((b.position + b.image * L).values, (a.position + a.image * L).values,
                               rtol=0, atol=1.5e-4)  # the dumps' 6 significant digits (L ~ 21)
    np.testing.assert_allclose(b.radius.values, a.radius.values)
    np.testing.assert_allclose(b.gran.msd().values, a.gran.msd().values, rtol=1e-4, atol=1e-8)


def test_a_lammps_dump_is_a_granxr_dataset():
    ds = read_lammps_dump(DATA / "periodic.dump", dt=0.005, radius=0.5)
    schema.validate(ds)
    assert ds.attrs["boundary"] == "periodic" and ds.sizes == {"time": 11, "particle": 64, "spatial": 2}
    np.testing.assert_allclose(ds.time.values, np.arange(11) * 40 * 0.005)
    assert np.abs(ds.image.values).max() >= 1  # atoms crossed the box in 2 time units
    assert list(ds.lammps_id.values) == list(range(1, 65))


def test_unwrapped_columns_and_image_columns_give_one_path():
    a = read_lammps_dump(DATA / "periodic.dump", dt=0.005, radius=0.5)
    b = read_lammps_dump(DATA / "unwrapped.dump", dt=0.005, radius=0.5)
    L = a.attrs["box"]
    np.testing.assert_allclose((b.position + b.image * L).values, (a.position + a.image * L).values, atol=1e-4)
    assert b.attrs["velocity_source"].startswith("central differences")


def test_images_are_reconstructed_from_jumps(tmp_path):
    out = []
    for line in (DATA / "periodic.dump").read_text().splitlines():
        parts = line.split()
        if line.startswith("ITEM: ATOMS"):
            out.append("ITEM: ATOMS id type x y vx vy")
        elif len(parts) == 8 and not line.startswith("ITEM"):
            out.append(" ".join(parts[:4] + parts[6:]))
        else:
            out.append(line)
    (tmp_path / "noimg.dump").write_text("\n".join(out) + "\n")
    a = read_lammps_dump(DATA / "periodic.dump", dt=0.005, radius=0.5)
    b = read_lammps_dump(tmp_path / "noimg.dump", dt=0.005, radius=0.5)
    d = b.image.values - a.image.values
    np.testing.assert_array_equal(d, np.broadcast_to(d[:1], d.shape))  # the same crossings
    np.testing.assert_array_equal(b.gran.msd().values, a.gran.msd().values)


def test_a_walled_axis_and_scaled_columns():
    ds = read_lammps_dump(DATA / "channel.dump", dt=0.005, radius=0.5)
    schema.validate(ds)
    assert ds.attrs["boundary"] == "channel"
    assert np.all(ds.image.values[..., 1] == 0) and np.abs(ds.image.values[..., 0]).max() >= 1
    L = ds.attrs["box"]
    assert np.all((ds.position.values[..., 1] >= -1e-9) & (ds.position.values[..., 1] <= L + 1e-9))


def edited(tmp_path: Path, name: str, edit) -> Path:
    """A copy of granular.dump with ``edit(lines) -> lines`` applied."""
    lines = (DATA / "granular.dump").read_text().splitlines()
    path = tmp_path / name
    path.write_text("\n".join(edit(lines)) + "\n")
    return path


def test_what_a_dump_cannot_say_is_refused_in_one_line(tmp_path):
    with pytest.raises(ValueError) as e:  # velocities in LAMMPS time units, times in timesteps
        read_lammps_dump(DATA / "granular.dump")
    one_line(e, "granular.dump", "vx vy", "dt", "time_unit")
    steps = read_lammps_dump(DATA / "granular.dump", time_unit="timestep")
    assert steps.attrs["velocity_source"].startswith("central differences") and steps.time.values[1] == 50
    assert steps.attrs["time_unit"] == "one timestep"

    def triclinic(lines):
        return [x.replace("ITEM: BOX BOUNDS pp pp pp", "ITEM: BOX BOUNDS xy xz yz pp pp pp") for x in lines]

    with pytest.raises(ValueError) as e:
        read_lammps_dump(edited(tmp_path, "tri.dump", triclinic), dt=0.001)
    one_line(e, "tri.dump", "frame 0", "timestep 0", "triclinic")

    def three_d(lines):
        out, k = [], 0
        for x in lines:
            if x.startswith("ITEM: ATOMS"):
                x, k = x + " z", k + 1
            elif k == 2 and not x.startswith("ITEM") and len(x.split()) == 10:
                x = x + " 0.3"
            elif k and not x.startswith("ITEM") and len(x.split()) == 10:
                x = x + " 0"
            out.append(x)
        return out

    with pytest.raises(ValueError) as e:
        read_lammps_dump(edited(tmp_path, "z.dump", three_d), dt=0.001)
    one_line(e, "z.dump", "frame 1", "timestep 50", "z", "3D")

    def fewer(lines):
        i = [k for k, x in enumerate(lines) if x.startswith("ITEM: TIMESTEP")][3]
        lines = lines[:i + 3] + ["224"] + lines[i + 4:]
        return lines[:i + 9] + lines[i + 10:]

    with pytest.raises(ValueError) as e:
        read_lammps_dump(edited(tmp_path, "n.dump", fewer), dt=0.001)
    one_line(e, "n.dump", "frame 3", "timestep 150", "NUMBER OF ATOMS 224")

    with pytest.raises(ValueError) as e:
        read_lammps_dump(edited(tmp_path, "cut.dump", lambda lines: lines[:-100]), dt=0.001)
    one_line(e, "cut.dump", "frame 30", "timestep 1500", "truncated", "125 of 225")

    with pytest.raises(ValueError) as e:
        read_lammps_dump(edited(tmp_path, "nan.dump", lambda lines: lines[:20] + ["7 1 abc"] + lines[21:]), dt=0.001)
    one_line(e, "nan.dump", "frame 0", "line 21")

    def moving_box(lines):
        i = [k for k, x in enumerate(lines) if x.startswith("ITEM: BOX")][2]
        lines[i + 1] = lines[i + 2] = "0 21.5"
        return lines

    with pytest.raises(ValueError) as e:
        read_lammps_dump(edited(tmp_path, "box.dump", moving_box), dt=0.001)
    one_line(e, "box.dump", "frame 2", "BOX BOUNDS change")
    with pytest.raises(ValueError, match="ITEM: TIMESTEP"):
        read_lammps_dump(DATA / "in.gas")
    with pytest.raises(ValueError, match="radius="):
        read_lammps_dump(DATA / "periodic.dump", dt=0.005)


def test_bad_headers_and_arguments_are_refused_in_one_line(tmp_path):
    """Headers that are not numbers, a dump that ends inside a header, repeated ids, a dt that is
    not > 0, radii or masses that are not > 0, and a dt that disagrees with ITEM: TIME."""
    def at(item, k, text):
        def edit(lines):
            i = [j for j, x in enumerate(lines) if x.startswith(item)][k]
            lines[i + 1] = text
            return lines
        return edit

    for name, edit, words in [
            ("step.dump", at("ITEM: TIMESTEP", 2, "1e2.5"), ("frame 2", "TIMESTEP", "an integer", "'1e2.5'")),
            ("atoms.dump", at("ITEM: NUMBER OF ATOMS", 1, "many"),
             ("frame 1", "timestep 50", "NUMBER OF ATOMS", "an integer")),
            ("half.dump", at("ITEM: NUMBER OF ATOMS", 0, "224.5"), ("frame 0", "NUMBER OF ATOMS", "an integer")),
            ("bounds.dump", at("ITEM: BOX BOUNDS", 4, "0 nan"), ("frame 4", "BOX BOUNDS (xlo xhi)", "2 numbers")),
            ("ylo.dump", at("ITEM: BOX BOUNDS", 0, "0"), ("frame 0", "line 6", "BOX BOUNDS (xlo xhi)")),
            ("ends.dump", lambda lines: lines + ["ITEM: TIMESTEP"], ("frame 31", "truncated header", "TIMESTEP")),
            ("twice.dump", lambda lines: lines[:9] + [lines[10]] + lines[10:], ("frame 0", "atom id", "more than once"))]:
        with pytest.raises(ValueError) as e:
            read_lammps_dump(edited(tmp_path, name, edit), dt=0.001)
        one_line(e, name, *words)
    # a timed dump that ends on its ITEM: TIME without a newline
    text = (DATA / "granular_timed.dump").read_text()
    (tmp_path / "tail.dump").write_text(text + "ITEM: TIME\n1.55")
    with pytest.raises(ValueError) as e:
        read_lammps_dump(tmp_path / "tail.dump")
    one_line(e, "tail.dump", "truncated header", "'ITEM: TIMESTEP'")
    (tmp_path / "tail2.dump").write_text(text + "ITEM: TIME")
    with pytest.raises(ValueError) as e:
        read_lammps_dump(tmp_path / "tail2.dump")
    one_line(e, "tail2.dump", "truncated header", "the time after 'ITEM: TIME'")
    for dt in (0.0, -0.001, float("nan"), float("inf")):
        with pytest.raises(ValueError) as e:
            read_lammps_dump(DATA / "granular.dump", dt=dt)
        one_line(e, "dt", "> 0")
    for key, value in (("radius", -0.5), ("radius", {1: 0.0}), ("mass", float("nan"))):
        with pytest.raises(ValueError) as e:
            read_lammps_dump(DATA / "periodic.dump", dt=0.005, **{"radius": 0.5, key: value})
        one_line(e, "periodic.dump", f"{key}: every disk's {key} must be a finite number > 0", "atom id 1")
    # the timed dump's dt is 0.001: that dt agrees, another does not
    np.testing.assert_allclose(read_lammps_dump(DATA / "granular_timed.dump", dt=0.001).time.values,
                               read_lammps_dump(DATA / "granular_timed.dump").time.values, rtol=1e-12)
    with pytest.raises(ValueError) as e:
        read_lammps_dump(DATA / "granular_timed.dump", dt=0.002)
    one_line(e, "granular_timed.dump", "frame 1", "ITEM: TIME", "disagrees with timestep x dt", "leave out dt")


# ----------------------------------------------------------------------------- writers
@pytest.fixture(scope="module")
def cat(tmp_path_factory):
    return tmp_path_factory.mktemp("cat")


def _quick(cat, **over):
    s = Scene.from_toml("catalog/scenes/quickstart.toml").with_overrides(
        {"system.box": 10.0, "run.equilibrate": 0.0, "run.duration": 1.0, "run.sample_every": 0.1, **over})
    return granxr.simulate(s, catalog=cat).load()


@pytest.fixture(scope="module")
def run(cat):
    return _quick(cat)


@pytest.fixture(scope="module")
def rough(cat):
    """Rough disks with a tracer: spin, two species and two radii."""
    return _quick(cat, **{"collisions.tangential_restitution": 0.6, "collisions.normal_restitution": 0.95,
                          "tracer.radius": 1.0})


def test_extxyz_is_read_by_ase(rough, tmp_path):
    ase_io = pytest.importorskip("ase.io", reason="ase is not installed: pip install 'granxr[io]'")
    path = write_extxyz(rough, tmp_path / "run.xyz")
    frames = ase_io.read(str(path), index=":")
    assert len(frames) == rough.sizes["time"]
    L = rough.attrs["box"]
    for k in (0, len(frames) - 1):
        a = frames[k]
        np.testing.assert_array_equal(a.positions[:, :2], rough.position.values[k])
        np.testing.assert_allclose(a.get_velocities()[:, :2], rough.velocity.values[k], rtol=1e-15, atol=1e-14)
        np.testing.assert_array_equal(a.get_masses(), rough.mass.values)  # not boron's and sulfur's
        np.testing.assert_array_equal(a.arrays["radius"], rough.radius.values)
        np.testing.assert_array_equal(a.arrays["spin"], rough.spin.values[k])
        np.testing.assert_array_equal(a.arrays["image"][:, :2], rough.image.values[k])
        assert list(a.arrays["granxr_species"]) == list(rough.species.values)
        assert set(a.get_chemical_symbols()) == {"X"}
        np.testing.assert_array_equal(a.cell.lengths()[:2], [L, L])
        assert list(a.pbc) == [True, True, False]
        assert a.info["Time"] == rough.time.values[k]


def test_extxyz_is_read_by_ovito(rough, tmp_path):
    ovito_io = pytest.importorskip("ovito.io", reason="ovito is not installed: pip install ovito")
    path = write_extxyz(rough, tmp_path / "run.xyz")
    pipeline = ovito_io.import_file(str(path))
    assert pipeline.num_frames == rough.sizes["time"]
    data = pipeline.compute(3)
    p = data.particles
    exact = {"rtol": 1e-15, "atol": 0}  # OVITO's parser rounds in the last digit
    np.testing.assert_allclose(np.asarray(p["Position"])[:, :2], rough.position.values[3], **exact)
    np.testing.assert_allclose(np.asarray(p["Velocity"])[:, :2], rough.velocity.values[3], **exact)
    np.testing.assert_allclose(np.asarray(p["Mass"]), rough.mass.values, **exact)
    np.testing.assert_allclose(np.asarray(p["Radius"]), rough.radius.values, **exact)
    names = [p["Particle Type"].type_by_id(t).name for t in np.asarray(p["Particle Type"])]
    assert names == list(rough.species.values)
    assert tuple(data.cell.pbc) == (True, True, False)
    np.testing.assert_array_equal(np.diag(np.asarray(data.cell[...])[:2, :2]), [10.0, 10.0])


def test_gsd_is_read_by_gsd_hoomd(rough, tmp_path):
    hoomd = pytest.importorskip("gsd.hoomd", reason="gsd is not installed: pip install 'granxr[io]'")
    path = write_gsd(rough, tmp_path / "run.gsd")
    steps, dt = timestep_of(rough)
    inertia = inertia_of(rough)
    np.testing.assert_allclose(inertia, 0.4 * rough.mass.values * rough.radius.values ** 2)
    with hoomd.open(str(path), "r") as f:
        assert len(f) == rough.sizes["time"]
        for k in (0, 4):
            fr = f[k]
            assert fr.configuration.step == steps[k] and steps[k] * dt == pytest.approx(rough.time.values[k])
            assert fr.log["granxr/time"][0] == rough.time.values[k]
            np.testing.assert_allclose(fr.particles.moment_inertia[:, 2], inertia, rtol=1e-6)
            w = fr.particles.angmom[:, 3] / (2 * fr.particles.moment_inertia[:, 2])
            np.testing.assert_allclose(w, rough.spin.values[k], rtol=1e-5, atol=1e-5)
            np.testing.assert_allclose(fr.particles.diameter, 2 * rough.radius.values, rtol=1e-7)
    back = read_gsd(path)
    schema.validate(back)
    assert back.attrs["scene"] == rough.attrs["scene"]
    for v in ("position", "velocity", "spin"):
        np.testing.assert_allclose(back[v].values, rough[v].values, rtol=1e-6, atol=1e-5)
    np.testing.assert_array_equal(back.image.values, rough.image.values)
    np.testing.assert_array_equal(back.time.values, rough.time.values)
    np.testing.assert_allclose(back.mass.values, rough.mass.values, rtol=1e-7)
    assert list(back.species.values) == list(rough.species.values)


def test_the_gsd_step_is_the_time_step_engines(cat, tmp_path):
    pytest.importorskip("gsd.hoomd", reason="gsd is not installed")
    ds = _quick(cat, simulator="time-step", **{"run.duration": 0.2, "run.sample_every": 0.05})
    path = write_gsd(ds, tmp_path / "ts.gsd")
    import gsd.hoomd

    dt = 0.002 / 50  # the scene's contact_time / steps_per_contact (defaults)
    with gsd.hoomd.open(str(path), "r") as f:
        assert [fr.configuration.step for fr in f] == [round(t / dt) for t in ds.time.values]


def test_a_foreign_gsd_without_velocities(tmp_path):
    hoomd = pytest.importorskip("gsd.hoomd", reason="gsd is not installed")
    path = tmp_path / "foreign.gsd"
    start = np.random.default_rng(4).uniform(-3.9, 3.9, (5, 2))
    with hoomd.open(str(path), "w") as f:
        for k in range(3):
            fr = hoomd.Frame()
            fr.configuration.step = 100 * k
            fr.configuration.dimensions = 2
            fr.configuration.box = [8.0, 8.0, 0, 0, 0, 0]
            fr.particles.N = 5
            pos = np.zeros((5, 3), np.float32)
            pos[:, :2] = start + 0.01 * k
            fr.particles.position = pos
            f.append(fr)
    ds = read_gsd(path, dt=0.01)
    assert ds.attrs["velocity_source"].startswith("central differences")
    np.testing.assert_allclose(ds.velocity.values[1], 0.01 / 1.0, rtol=1e-3)  # 0.01 per 100 steps of 0.01
    with pytest.raises(ValueError) as e:
        read_gsd(_single(path, tmp_path))
    one_line(e, "one frame", "velocit")


def _single(path: Path, tmp_path: Path) -> Path:
    import gsd.hoomd

    out = tmp_path / "single.gsd"
    with gsd.hoomd.open(str(path), "r") as f, gsd.hoomd.open(str(out), "w") as g:
        g.append(f[0])
    return out


def test_lammps_dump_out_is_read_by_mdanalysis_and_back(rough, tmp_path):
    mda = pytest.importorskip("MDAnalysis", reason="MDAnalysis is not installed: pip install 'granxr[io]'")
    path = write_lammps_dump(rough, tmp_path / "run.dump")
    _, dt = timestep_of(rough)
    u = mda.Universe(str(path), format="LAMMPSDUMP", dt=dt)
    assert len(u.trajectory) == rough.sizes["time"]
    for ts in u.trajectory[::5]:
        k = ts.frame
        assert ts.time == pytest.approx(rough.time.values[k])
        np.testing.assert_allclose(ts.positions[:, :2], rough.position.values[k], rtol=1e-6, atol=1e-5)  # float32
        np.testing.assert_allclose(ts.velocities[:, :2], rough.velocity.values[k], rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(u.atoms.masses, rough.mass.values, rtol=1e-6)
    back = read_lammps_dump(path, dt=dt, species={1: "b", 2: "s"})
    for v in ("position", "velocity", "spin", "radius", "mass"):
        np.testing.assert_array_equal(back[v].values, rough[v].values)
    np.testing.assert_array_equal(back.image.values, rough.image.values)
    np.testing.assert_allclose(back.time.values, rough.time.values, rtol=1e-12, atol=1e-15)
    assert list(back.species.values) == list(rough.species.values)
    timed = read_lammps_dump(write_lammps_dump(rough, tmp_path / "timed.dump", time=True))
    np.testing.assert_array_equal(timed.time.values, rough.time.values)


@needs_lammps
def test_lammps_continues_a_granxr_state(rough, tmp_path):
    """read_data takes the data file with the same kinetic and rotational energy; rerun takes the dump."""
    write_lammps_data(rough, tmp_path / "state.data", frame=0)
    write_lammps_dump(rough, tmp_path / "run.dump")
    log = run_lammps("""units lj
dimension 2
boundary p p p
atom_style sphere
atom_modify map array
comm_modify vel yes
read_data state.data
compute k all ke
compute r all erotate/sphere
thermo_style custom step c_k c_r
thermo_modify norm no
run 0
variable k equal c_k
variable r equal c_r
print "granxr-check ke ${k} erot ${r}"
write_dump all custom state.dump id type x y ix iy vx vy radius mass omegaz modify format float %.17g
dump d all custom 1 rerun.dump id x y ix iy vx vy
dump_modify d format float %.17g
rerun run.dump dump x y ix iy vx vy
""", tmp_path)
    ke, erot = map(float, re.search(r"^granxr-check ke (\S+) erot (\S+)$", log, re.M).groups())
    v = rough.velocity.isel(time=0)
    assert ke == pytest.approx(0.5 * float((rough.mass * (v ** 2).sum("spatial")).sum()), rel=1e-12)
    assert erot == pytest.approx(0.5 * float((inertia_of(rough) * rough.spin.values[0] ** 2).sum()), rel=1e-12)
    state = read_lammps_dump(tmp_path / "state.dump", dt=1.0)
    for name in ("position", "velocity", "spin"):
        np.testing.assert_allclose(state[name].values[0], rough[name].values[0], rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(state.radius.values, rough.radius.values, rtol=1e-14)
    np.testing.assert_allclose(state.mass.values, rough.mass.values, rtol=1e-14)
    _, dt = timestep_of(rough)
    rerun = read_lammps_dump(tmp_path / "rerun.dump", dt=dt, radius=0.5)
    assert rerun.sizes["time"] == rough.sizes["time"]
    np.testing.assert_allclose(rerun.position.values, rough.position.values, rtol=1e-14, atol=1e-13)
    np.testing.assert_array_equal(rerun.image.values, rough.image.values)
    np.testing.assert_allclose(rerun.velocity.values, rough.velocity.values, rtol=1e-14, atol=1e-13)


def test_lammps_data_round_trip(rough, tmp_path):
    path = write_lammps_data(rough, tmp_path / "state.data", frame=-1)
    back = read_lammps_data(path, species={1: "b", 2: "s"})
    schema.validate(back)
    for v in ("position", "velocity", "spin"):
        np.testing.assert_array_equal(back[v].values[0], rough[v].values[-1])
    np.testing.assert_array_equal(back.image.values[0], rough.image.values[-1])
    np.testing.assert_allclose(back.mass.values, rough.mass.values, rtol=1e-14)
    np.testing.assert_array_equal(back.radius.values, rough.radius.values)
    assert list(back.species.values) == list(rough.species.values)


# ----------------------------------------------------------------------------- command line
def test_import_and_export_from_the_cli(run, tmp_path, capsys):
    from granxr.cli import main

    cat = str(tmp_path / "cat")
    dump = str(DATA / "granular.dump")
    assert main(["import", "lammps", dump, "--dt", "0.001", "--species", "1=b,2=s", "--catalog", cat]) == 0
    key = capsys.readouterr().out.split()[0]
    run_ = granxr.open_catalog(cat).open(key)
    schema.validate(run_)
    direct = read_lammps_dump(dump, dt=0.001, species={1: "b", 2: "s"})
    np.testing.assert_array_equal(run_.position.values, direct.position.values)
    np.testing.assert_allclose(run_.gran.msd().values, direct.gran.msd().values)
    row = granxr.open_catalog(cat).index.loc[key]
    assert row["simulator"] == "lammps" and row["phi"] == pytest.approx(direct.attrs["packing_fraction"])
    # another dump of the same box, N and sampling is another run
    assert main(["import", "lammps", str(DATA / "granular_timed.dump"), "--species", "1=b,2=s",
                 "--catalog", cat]) == 0
    assert capsys.readouterr().out.split()[0] != key
    for fmt, suffix in (("gsd", "gsd"), ("extxyz", "xyz"), ("lammps-dump", "dump"), ("lammps-data", "data")):
        out = str(tmp_path / f"run.{suffix}")
        assert main(["export", key[:6], "--format", fmt, "--out", out, "--catalog", cat]) == 0
        assert capsys.readouterr().out.strip() == out
    np.testing.assert_allclose(read_gsd(tmp_path / "run.gsd").position.values, run_.position.values, atol=1e-5)
    last = read_lammps_data(tmp_path / "run.data", species={1: "b", 2: "s"})
    np.testing.assert_array_equal(last.position.values[0], run_.position.values[-1])
    t = float(run_.time.values[3])
    assert main(["export", key, "--format", "lammps-data", "--time", repr(t), "--out", str(tmp_path / "t.data"),
                 "--catalog", cat]) == 0
    np.testing.assert_array_equal(read_lammps_data(tmp_path / "t.data", species={1: "b", 2: "s"}).position.values[0],
                                  run_.position.values[3])
    capsys.readouterr()
    assert main(["import", "gsd", str(tmp_path / "run.gsd"), "--catalog", str(tmp_path / "cat2")]) == 0
    capsys.readouterr()
    assert main(["import", "lammps", str(tmp_path / "t.data"), "--species", "1=b,2=s",
                 "--catalog", str(tmp_path / "cat2")]) == 0
    state = granxr.open_catalog(tmp_path / "cat2").open(capsys.readouterr().out.split()[0])
    np.testing.assert_array_equal(state.velocity.values[0], run_.velocity.values[3])
    for bad, words in ((["import", "lammps", dump, "--catalog", cat], ("--dt",)),
                       (["export", key, "--format", "lammps-data", "--time", "0.123", "--catalog", cat],
                        ("time 0.123", "nearest"))):
        assert main(bad) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and all(w in err for w in words), err


def test_a_missing_optional_package_is_one_line_and_exit_2(run, tmp_path):
    """gsd made unimportable in a child process (the same interpreter and packages)."""
    cat = tmp_path / "cat"
    key = granxr.io.import_dataset(run, cat)
    code = ("import sys; sys.modules['gsd'] = None; sys.modules['gsd.hoomd'] = None\n"
            "from granxr.cli import main\n"
            f"sys.exit(main(['export', {key!r}, '--format', 'gsd', '--out', {str(tmp_path / 'x.gsd')!r}, "
            f"'--catalog', {str(cat)!r}]))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 2, res.stderr
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and "gsd" in err[0] and "granxr[io]" in err[0], res.stderr
    assert not (tmp_path / "x.gsd").exists()


def test_export_metadata_is_json(run, tmp_path):
    pytest.importorskip("gsd.hoomd", reason="gsd is not installed")
    import gsd.hoomd

    with gsd.hoomd.open(str(write_gsd(run, tmp_path / "a.gsd")), "r") as f:
        attrs = json.loads(bytes(f[0].log["granxr/attrs"]).decode())
    assert attrs["scene"] == run.attrs["scene"] and attrs["seed"] == run.attrs["seed"]
