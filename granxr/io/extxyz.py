"""Extended XYZ out, for OVITO and ASE (:func:`write_extxyz`).

:func:`write_extxyz` (ds, path) -> Path
    a stationary run (T frames, N disks) as T extended-XYZ frames. Each comment line holds
    ``Lattice`` (L, L, 0: a 2D cell), ``pbc`` per axis (walls: F; z: F), ``Time`` and
    ``Properties``; each row one disk, z = 0. The columns, and which reader takes which:

    ==================  ======================================  ==================================
    column              OVITO                                   ASE (``ase.io.read``)
    ==================  ======================================  ==================================
    species:S:1         Particle Type, named b / s / ...        ignored (Z below wins)
    pos:R:3             Position                                positions
    velo:R:3            Velocity                                arrays["velo"]
    mass:R:1            Mass                                    arrays["mass"]
    radius:R:1          Radius                                  arrays["radius"]
    image:I:3           property "image"                        arrays["image"]
    Z:I:1               property "Z"                            numbers: 0, the dummy element X
    masses:R:1          property "masses"                       masses (``get_masses``)
    momenta:R:3         property "momenta"                      momenta (``get_velocities``)
    granxr_species:S:1  property "granxr_species"               arrays["granxr_species"]
    spin:R:1            property "spin" (rough runs only)       arrays["spin"]
    ==================  ======================================  ==================================

    Disks are not chemical elements: ASE sees element X (Z = 0) with each disk's own mass, and
    the species names in ``arrays["granxr_species"]`` (written as ``species``, ASE would read
    ``b`` as boron and ``s`` as sulfur, with their masses).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import xarray as xr

from granxr.boundary import make_boundary
from granxr.io._common import species_of, stationary

__all__ = ["write_extxyz"]


def write_extxyz(ds: xr.Dataset, path) -> Path:
    """A stationary run as extended XYZ (see the module docstring)."""
    ds = stationary(ds)
    L = float(ds.attrs["box"])
    pbc = " ".join("T" if p else "F" for p in make_boundary(ds.attrs["boundary"], L).periodic) + " F"
    species = np.array(species_of(ds), dtype=object)
    r, m = ds["radius"].values, ds["mass"].values
    n = len(species)
    spin = ds["spin"].values if "spin" in ds else None
    props = ("species:S:1:pos:R:3:velo:R:3:mass:R:1:radius:R:1:image:I:3:Z:I:1:masses:R:1:momenta:R:3:"
             "granxr_species:S:1" + (":spin:R:1" if spin is not None else ""))
    zero = np.zeros(n)
    path = Path(path)
    with open(path, "w") as f:
        for k in range(ds.sizes["time"]):
            x, v = ds["position"].values[k], ds["velocity"].values[k]
            img = ds["image"].values[k] if "image" in ds else np.zeros((n, 2), np.int64)
            f.write(f"{n}\n")
            f.write(f'Lattice="{L!r} 0 0 0 {L!r} 0 0 0 0" Properties={props} '
                    f'Time={float(ds["time"].values[k])!r} pbc="{pbc}"\n')
            cols = [x[:, 0], x[:, 1], zero, v[:, 0], v[:, 1], zero, m, r]
            num = np.column_stack(cols)
            mom = m[:, None] * v
            for q in range(n):
                a = " ".join(repr(float(c)) for c in num[q])
                tail = f" {float(spin[k, q])!r}" if spin is not None else ""
                f.write(f"{species[q]} {a} {int(img[q, 0])} {int(img[q, 1])} 0 0 {float(m[q])!r} "
                        f"{float(mom[q, 0])!r} {float(mom[q, 1])!r} 0.0 {species[q]}{tail}\n")
    return path
