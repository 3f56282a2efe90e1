"""LAMMPS data files (granxr.io.read_lammps_data) that the reader must refuse in one line, or read
while skipping what it does not need. Each test builds small files by hand from one valid
``atom_style sphere`` 2D file (4 atoms in a 10 x 10 box, z from -0.5 to 0.5)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from granxr.io import read_lammps_data
from granxr.testing import one_line

pytestmark = pytest.mark.xdist_group("test_io_data_file")

HEADER = "LAMMPS data file (by hand)\n\n4 atoms\n2 atom types\n\n0 10 xlo xhi\n0 10 ylo yhi\n-0.5 0.5 zlo zhi\n"
#: id type diameter density x y z ix iy iz (atom 3 is type 2, the tracer)
ATOMS = ["1 1 1.0 1.5 1.0 1.0 0 0 0 0", "2 1 1.0 1.5 6.0 2.0 0 1 -1 0", "3 2 2.0 1.0 3.0 7.0 0 0 0 0",
         "4 1 1.0 1.5 8.0 8.0 0 -2 0 0"]
#: id vx vy vz wx wy wz
VELOCITIES = ["1 0.1 0.2 0 0 0 1.0", "2 -0.3 0.0 0 0 0 0", "3 0.0 0.5 0 0 0 -2.0", "4 0.25 -0.25 0 0 0 0.5"]


def data_file(tmp_path: Path, name: str, *, header: str = HEADER, atoms_title: str = "Atoms # sphere",
              atoms: list[str] | None = None, velocities: list[str] | None = None, before: str = "",
              after: str = "") -> Path:
    """The valid file, or a variant of it: other header, title, rows, or text before/after Atoms."""
    atoms = ATOMS if atoms is None else atoms
    velocities = VELOCITIES if velocities is None else velocities
    text = header + "\n" + before + f"{atoms_title}\n\n" + "\n".join(atoms) + "\n\n"
    if velocities:
        text += "Velocities\n\n" + "\n".join(velocities) + "\n\n"
    path = tmp_path / name
    path.write_text(text + after)
    return path


def refused(path: Path, *words: str, **kw) -> str:
    with pytest.raises(ValueError) as e:
        read_lammps_data(path, **kw)
    assert e.value.__cause__ is None and (e.value.__suppress_context__ or e.value.__context__ is None)  # no chain
    return one_line(e, path.name, *words)


def edit(rows: list[str], k: int, column: int, value: str) -> list[str]:
    """``rows`` with column ``column`` of row ``k`` set to ``value``."""
    out = [r.split() for r in rows]
    out[k][column] = value
    return [" ".join(r) for r in out]


@pytest.fixture
def valid(tmp_path):
    ds = read_lammps_data(data_file(tmp_path, "valid.data"), species={1: "b", 2: "s"})
    assert list(ds.lammps_id.values) == [3, 1, 2, 4] and ds.species.values[0] == "s"
    np.testing.assert_array_equal(ds.radius.values, [1.0, 0.5, 0.5, 0.5])
    return ds


def test_the_atom_style_is_never_guessed_from_the_column_count(tmp_path, valid):
    # atom_style full (id mol type q x y z [ix iy iz]) and ellipsoid (id type ellipsoidflag
    # density x y z) have sphere's 7 or 10 columns: without a style comment they were read as spheres
    full = ["1 1 1 0.5 1.0 1.0 0", "2 1 1 -0.5 6.0 2.0 0", "3 1 2 0.0 3.0 7.0 0", "4 1 1 0.0 8.0 8.0 0"]
    refused(data_file(tmp_path, "full7.data", atoms_title="Atoms", atoms=full, velocities=[]),
            "line 10", "Atoms", "no style comment", "7 columns", "full", "ellipsoid", "'# sphere'", "'# atomic'")
    refused(data_file(tmp_path, "full10.data", atoms_title="Atoms", atoms=[r + " 0 0 0" for r in full],
                      velocities=[]), "Atoms", "10 columns", "full", "'# sphere'")
    ellipsoid = ["1 1 0 1.5 1.0 1.0 0", "2 1 0 1.5 6.0 2.0 0", "3 2 0 1.5 3.0 7.0 0", "4 1 0 1.5 8.0 8.0 0"]
    refused(data_file(tmp_path, "ell.data", atoms_title="Atoms", atoms=ellipsoid), "7 columns", "'# sphere'")
    # the same rows as sphere's without the comment: also refused (the count does not say sphere)
    refused(data_file(tmp_path, "nocomment.data", atoms_title="Atoms"), "10 columns", "'# sphere'")
    # a style comment naming a style the reader does not read
    refused(data_file(tmp_path, "full_named.data", atoms_title="Atoms # full", atoms=full, velocities=[]),
            "line 10", "Atoms # full", "granxr reads atom_style sphere or atomic")
    # 8 columns: atomic with image flags, but also line, tri, electron: refused without a comment
    masses = "Masses\n\n1 2.0\n2 3.0\n\n"
    atomic8 = ["1 1 1.0 1.0 0 0 0 0", "2 1 6.0 2.0 0 1 -1 0", "3 2 3.0 7.0 0 0 0 0", "4 1 8.0 8.0 0 -2 0 0"]
    refused(data_file(tmp_path, "atomic8.data", atoms_title="Atoms", atoms=atomic8, velocities=[], before=masses),
            "8 columns", "atomic", "line", "'# atomic'", radius=0.5)
    # 5 columns is atomic alone, and '# atomic' with 8 says it: both read
    five = read_lammps_data(data_file(tmp_path, "atomic5.data", atoms_title="Atoms", before=masses,
                                      atoms=[" ".join(r.split()[:5]) for r in atomic8], velocities=[]), radius=0.5)
    np.testing.assert_array_equal(five.mass.values, [2.0, 2.0, 3.0, 2.0])
    eight = read_lammps_data(data_file(tmp_path, "atomic8c.data", atoms_title="Atoms # atomic", before=masses,
                                       atoms=atomic8, velocities=[]), radius=0.5)
    np.testing.assert_array_equal(eight.position.values, valid.position.values[:, [1, 2, 0, 3]])
    np.testing.assert_array_equal(eight.image.values, valid.image.values[:, [1, 2, 0, 3]])


def test_duplicate_atom_ids_are_refused(tmp_path, valid):
    atoms = edit(ATOMS, 2, 0, "1")
    refused(data_file(tmp_path, "dup.data", atoms=atoms, velocities=[]), "line 14", "Atoms", "id",
            "atom id 1 appears more than once", "line 12")
    velocities = edit(VELOCITIES, 3, 0, "2")
    refused(data_file(tmp_path, "vdup.data", velocities=velocities), "Velocities", "atom id 2 appears more than once")


def test_malformed_files_are_refused_in_one_line_naming_the_line_and_the_field(tmp_path, valid):
    refused(data_file(tmp_path, "nan_word.data", atoms=edit(ATOMS, 1, 4, "x1")), "line 13", "Atoms", "x",
            "not a number", "'x1'")
    refused(data_file(tmp_path, "ragged.data", atoms=edit(ATOMS, 2, 9, "")), "line 14", "Atoms",
            "9 values", "line 12", "10")
    refused(data_file(tmp_path, "vword.data", velocities=edit(VELOCITIES, 0, 2, "fast")), "line 19",
            "Velocities", "vy", "not a number", "'fast'")
    refused(data_file(tmp_path, "vragged.data", velocities=edit(VELOCITIES, 3, 6, "")), "line 22",
            "Velocities", "6 values", "7")
    refused(data_file(tmp_path, "sphere6.data", atoms=[" ".join(r.split()[:6]) for r in ATOMS]), "line 12",
            "Atoms", "6 columns, atom_style sphere has 7 or 10")
    refused(data_file(tmp_path, "float_n.data", header=HEADER.replace("4 atoms", "4.0 atoms")), "line 3",
            "atoms", "expected an integer", "'4.0 atoms'")
    refused(data_file(tmp_path, "zero.data", header=HEADER.replace("4 atoms", "0 atoms"), atoms=[], velocities=[]),
            "line 3", "atoms", "no atoms")
    # atom_style atomic with a type missing from Masses
    atomic = [" ".join(r.split()[:2] + r.split()[4:7]) for r in ATOMS]
    refused(data_file(tmp_path, "masses.data", atoms_title="Atoms # atomic", atoms=atomic, velocities=[],
                      before="Masses\n\n1 2.0\n\n"), "line 18", "Atoms", "type", "type 2 has no mass in Masses",
            radius=0.5)
    # a capitalised line that is no LAMMPS section, where a section header would be
    refused(data_file(tmp_path, "unknown.data", after="Foo Coeffs\n\n1 2.0\n"), "line 24", "'Foo Coeffs'",
            "not a section of a LAMMPS data file")


def test_sections_it_does_not_need_are_skipped_by_their_header(tmp_path, valid):
    before = "Masses\n\n1 5.0\n2 5.0\n\nBond Coeffs # harmonic\n\n1 100.0 1.5\n\nPair Coeffs # gran\n\n1 1.0\n2 1.0\n\n"
    after = ("PairIJ Coeffs # gran\n\n1 1 1.0 1.0 0\n1 2 1.0 1.0 0\n2 2 1.0 1.0 0\n\n"
             "Bonds\n\n1 1 1 2\n\nAngle Coeffs\n\n1 10.0 120.0\n")
    ds = read_lammps_data(data_file(tmp_path, "extra.data", before=before, after=after), species={1: "b", 2: "s"})
    for v in ("position", "image", "velocity", "spin", "radius", "mass", "lammps_id", "lammps_type"):
        np.testing.assert_array_equal(ds[v].values, valid[v].values, err_msg=v)
    assert list(ds.species.values) == list(valid.species.values)


def test_positions_that_are_not_finite_are_refused(tmp_path, valid):
    refused(data_file(tmp_path, "nan.data", atoms=edit(ATOMS, 0, 4, "nan")), "line 12", "Atoms", "x",
            "not a finite number", "atom id 1")
    refused(data_file(tmp_path, "inf.data", atoms=edit(ATOMS, 3, 5, "-inf")), "line 15", "Atoms", "y",
            "not a finite number", "atom id 4")
    refused(data_file(tmp_path, "vnan.data", velocities=edit(VELOCITIES, 1, 1, "nan")), "line 20",
            "Velocities", "vx", "not a finite number", "atom id 2")


def test_motion_out_of_the_plane_is_refused(tmp_path, valid):
    # like the dump reader's vz: a data file from a 3D run (rotation about x or y, motion along z)
    for c, name, k, line in ((4, "wx", 0, 19), (5, "wy", 2, 21), (3, "vz", 3, 22)):
        refused(data_file(tmp_path, f"{name}.data", velocities=edit(VELOCITIES, k, c, "0.5")), f"line {line}",
                "Velocities", name, f"atom id {k + 1}", "3D data", "LAMMPS dimension 2")
