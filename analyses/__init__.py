"""Pure analysis functions on granxr trajectory datasets (installed as ``granxr.analyses``).

Every function takes a ``granxr.trajectory/1`` dataset (eager or dask-backed, possibly stacked
along sweep dimensions) and returns a labelled DataArray / Dataset (``units``, ``long_name``,
the run's attrs) without computing dask-backed data. Plotting lives in
:mod:`granxr.analyses.plot` (imported on demand: hvplot is heavy).
"""

import sys as _sys

from granxr import theory
from granxr.analyses.angular import angular_momentum
from granxr.analyses.bulk import bulk_diffusion, bulk_escapes
from granxr.analyses.collisions import collision_frequency
from granxr.analyses.fits import (
                                  diffusion,
                                  heated_free_msd,
                                  langevin_fit,
                                  langevin_msd,
                                  langevin_msd_rms,
                                  langevin_v2,
                                  power_law,
                                  v2,
)
from granxr.analyses.inertia import diffusion_tensor, inertia, rotation_persistence
from granxr.analyses.msd import msd
from granxr.analyses.vacf import relaxation_time, vacf, vacf_error, vacf_integral
from granxr.analyses.viscosity import transverse_current_acf, transverse_structure_factor, viscosity

# the theory lives below the simulators and the analyses (granxr.theory); this name stays
_sys.modules.setdefault(__name__ + ".theory", theory)

__all__ = [
    "msd", "vacf", "vacf_error", "vacf_integral", "relaxation_time", "diffusion", "v2",
    "langevin_fit", "langevin_msd", "langevin_msd_rms", "langevin_v2", "inertia",
    "diffusion_tensor", "rotation_persistence", "angular_momentum", "collision_frequency", "bulk_escapes", "bulk_diffusion",
    "heated_free_msd", "power_law", "transverse_current_acf", "viscosity", "transverse_structure_factor",
]
