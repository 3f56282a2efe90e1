"""Trajectories in and out (granxr.io): LAMMPS dumps written by LAMMPS itself (tests/data/lammps:
the inputs that made them are beside them) read into the granxr schema; GSD and extended XYZ
written from real runs and read back."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import granxr
from granxr import schema
from granxr.io import read_gsd, read_lammps_dump, write_extxyz, write_gsd
from granxr.scene import Scene

DATA = Path(__file__).resolve().parent / "data" / "lammps"


def test_a_lammps_dump_is_a_granxr_dataset():
    ds = read_lammps_dump(DATA / "periodic.dump", dt=0.005, radius=0.5)
    schema.validate(ds)
    assert ds.attrs["boundary"] == "periodic" and ds.sizes == {"time": 11, "particle": 64, "spatial": 2}
    np.testing.assert_allclose(ds.time.values, np.arange(11) * 40 * 0.005)
    L = ds.attrs["box"]
    assert np.all((ds.position.values >= 0) & (ds.position.values < L))
    assert np.abs(ds.image.values).max() >= 1  # atoms crossed the box in 2 time units
    assert list(ds.lammps_id.values) == list(range(1, 65))
    m = ds.gran.msd()  # the analyses take it as it is
    assert float(m.isel(lag=0)) == 0 and np.all(np.diff(m.values) > 0)


def test_unwrapped_columns_and_image_columns_give_one_path():
    a = read_lammps_dump(DATA / "periodic.dump", dt=0.005, radius=0.5)
    b = read_lammps_dump(DATA / "unwrapped.dump", dt=0.005, radius=0.5)
    L = a.attrs["box"]
    np.testing.assert_allclose((b.position + b.image * L).values, (a.position + a.image * L).values,
                               atol=1e-4)  # the dump's 6 significant digits
    assert b.attrs["velocity_source"].startswith("central differences")


def test_images_are_reconstructed_from_jumps(tmp_path):
    # the same dump without its ix iy columns: crossings come back from the jumps between frames
    lines, out = (DATA / "periodic.dump").read_text().splitlines(), []
    for line in lines:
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


def test_clear_errors():
    with pytest.raises(ValueError, match="radius="):
        read_lammps_dump(DATA / "periodic.dump")
    with pytest.raises(ValueError, match="ITEM: TIMESTEP"):
        read_lammps_dump(DATA / "in.gas")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    s = Scene.from_toml("catalog/scenes/quickstart.toml").with_overrides(
        {"system.box": 10.0, "run.equilibrate": 0.0, "run.duration": 1.0, "run.sample_every": 0.1})
    return granxr.simulate(s, catalog=tmp_path_factory.mktemp("cat")).load()


def test_gsd_round_trip(run, tmp_path):
    path = write_gsd(run, tmp_path / "run.gsd")
    back = read_gsd(path)
    schema.validate(back)
    assert back.attrs["scene"] == run.attrs["scene"]
    np.testing.assert_allclose(back.position.values, run.position.values, atol=1e-5)
    np.testing.assert_allclose(back.velocity.values, run.velocity.values, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(back.image.values, run.image.values)
    np.testing.assert_array_equal(back.time.values, run.time.values)
    np.testing.assert_allclose(back.gran.msd().values, run.gran.msd().values, rtol=1e-5, atol=1e-6)


def test_extxyz_frames(run, tmp_path):
    path = write_extxyz(run, tmp_path / "run.xyz")
    lines = path.read_text().splitlines()
    n = run.sizes["particle"]
    assert len(lines) == run.sizes["time"] * (n + 2)
    assert 'pbc="T T F"' in lines[1] and "Properties=species:S:1:pos:R:3:velo:R:3:radius:R:1" in lines[1]
    first = lines[2].split()
    np.testing.assert_allclose([float(first[1]), float(first[2])], run.position.values[0, 0])


def test_import_and_export_from_the_cli(tmp_path, capsys):
    from granxr.cli import main

    cat = str(tmp_path / "cat")
    dump = str(DATA / "periodic.dump")
    assert main(["import", "lammps", dump, "--dt", "0.005", "--radius", "0.5", "--catalog", cat]) == 0
    key = capsys.readouterr().out.split()[0]
    run = granxr.open_catalog(cat).open(key)
    schema.validate(run)
    direct = read_lammps_dump(dump, dt=0.005, radius=0.5)
    np.testing.assert_array_equal(run.position.values, direct.position.values)
    np.testing.assert_allclose(run.gran.msd().values, direct.gran.msd().values)
    assert granxr.open_catalog(cat).index.loc[key, "simulator"] == "lammps"
    out = str(tmp_path / "run.gsd")
    assert main(["export", key[:6], "--format", "gsd", "--out", out, "--catalog", cat]) == 0
    np.testing.assert_allclose(read_gsd(out).position.values, run.position.values, atol=1e-5)
    capsys.readouterr()
    assert main(["import", "lammps", dump, "--catalog", cat]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--radius" in err
