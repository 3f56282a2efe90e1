"""Trajectories in and out: other codes' files as granxr datasets, granxr runs as their files.

=================  =============================  ============================================
format             in                             out
=================  =============================  ============================================
LAMMPS text dump   :func:`read_lammps_dump`       :func:`write_lammps_dump`
LAMMPS data file   :func:`read_lammps_data`       :func:`write_lammps_data`
HOOMD GSD          :func:`read_gsd`               :func:`write_gsd`
extended XYZ       (OVITO and ASE read it)        :func:`write_extxyz`
=================  =============================  ============================================

Every reader returns a stationary ``granxr.trajectory/1`` dataset (``ds.gran`` takes it as it
is) whose ``scene`` attr states what the file states, with a seed drawn from the file's bytes
(two files, two run keys); :func:`import_dataset` registers it as a run of a catalog. What a
reader cannot represent it refuses in one line naming the file, the frame and the field
(ValueError); it never guesses. An optional package that is missing (gsd) raises
:class:`MissingExtra` naming the extra to install. The formats' details are in each module
(:mod:`granxr.io.lammps`, :mod:`granxr.io.gsd`, :mod:`granxr.io.extxyz`) and in
``docs/interchange.md``.
"""

from granxr.io._common import MissingExtra, frame_at, import_dataset
from granxr.io.extxyz import write_extxyz
from granxr.io.gsd import read_gsd, write_gsd
from granxr.io.lammps import read_lammps_data, read_lammps_dump, write_lammps_data, write_lammps_dump

__all__ = ["read_lammps_dump", "write_lammps_dump", "read_lammps_data", "write_lammps_data", "read_gsd",
           "write_gsd", "write_extxyz", "import_dataset", "frame_at", "MissingExtra"]
