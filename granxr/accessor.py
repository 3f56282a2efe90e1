"""``ds.gran`` / ``tree.gran``: a thin facade over :mod:`granxr.analyses` (pint-xarray style).

Every method is one line delegating to a pure function of ``granxr.analyses`` with the same
name and parameters; plotting methods (``plot_*``) import :mod:`granxr.analyses.plot` (hvplot)
on first use. Importing this module imports nothing heavy and compiles nothing.

On a :class:`xarray.DataTree`, ``tree.gran.<name>(...)`` maps the analysis over every node
holding a trajectory dataset (attrs ``schema``) and returns a tree of the same shape whose
nodes hold the results (DataArray results stored as a variable named after the method).
"""

from __future__ import annotations

import xarray as xr

__all__ = ["GranDatasetAccessor", "GranDataTreeAccessor"]


def _an():
    import granxr.analyses as analyses

    return analyses


def _plot():
    import granxr.analyses.plot as plot

    return plot


@xr.register_dataset_accessor("gran")
class GranDatasetAccessor:
    """Analyses of a ``granxr.trajectory/1`` dataset: ``ds.gran.msd()``, ``ds.gran.vacf()``..."""

    def __init__(self, ds: xr.Dataset):
        self._ds = ds

    def validate(self) -> xr.Dataset:
        from granxr.schema import validate

        return validate(self._ds)

    def msd(self, species=None, per_particle=False, all_data=False):
        return _an().msd(self._ds, species=species, per_particle=per_particle, all_data=all_data)

    def vacf(self, species=None, all_data=False):
        return _an().vacf(self._ds, species=species, all_data=all_data)

    def vacf_integral(self, species=None, all_data=False):
        return _an().vacf_integral(_an().vacf(self._ds, species=species, all_data=all_data))

    def vacf_error(self, species=None, all_data=False, n_blocks=8):
        """Standard error of C(t) from blocks: :func:`granxr.analyses.vacf_error`."""
        return _an().vacf_error(self._ds, species=species, all_data=all_data, n_blocks=n_blocks)

    def relaxation_time(self, species=None, c=None, all_data=False, n_blocks=8, floor_sigmas=2.0,
                        c_err=None):
        """tau_r (first zero of C), tau_e (1/e), tau_int (to the noise floor) of the VACF."""
        return _an().relaxation_time(self._ds, species=species, c=c, all_data=all_data,
                                     n_blocks=n_blocks, floor_sigmas=floor_sigmas, c_err=c_err)

    def diffusion(self, t_min=None, t_max=None, species=None, n_blocks=8, all_data=False,
                  saturation_fraction=0.05, slope_max=1.2):
        """D, D_err and whether the window is diffusive: :func:`granxr.analyses.diffusion`."""
        return _an().diffusion(self._ds, t_min=t_min, t_max=t_max, species=species,
                               n_blocks=n_blocks, all_data=all_data,
                               saturation_fraction=saturation_fraction, slope_max=slope_max)

    def v2(self, species=None, all_data=False):
        return _an().v2(self._ds, species=species, all_data=all_data)

    def langevin_fit(self, species=None, t_min=None, t_max=None, all_data=False, n_blocks=8,
                     v2_0=None, v2_inf=None):
        """Eq. lang4 fit of v^2(t) (gamma, v2_0, v2_inf; v2_0 / v2_inf optionally held fixed)."""
        return _an().langevin_fit(self._ds, t_min=t_min, t_max=t_max, species=species,
                                  all_data=all_data, n_blocks=n_blocks, v2_0=v2_0, v2_inf=v2_inf)

    def langevin_msd_rms(self, gamma, v2_0=None, v2_inf=None, t_max=None, t_min=None, species=None,
                         all_data=False):
        """Relative rms deviation of the MSD from eq. lang5 with the given Langevin parameters."""
        return _an().langevin_msd_rms(self._ds, gamma, v2_0=v2_0, v2_inf=v2_inf, t_max=t_max,
                                      t_min=t_min, species=species, all_data=all_data)

    def inertia(self, species=None, unwrap=False):
        return _an().inertia(self._ds, species=species, unwrap=unwrap)

    def rotation_persistence(self, species=None, unwrap=False, smooth=None):
        """How long the principal axis of :meth:`inertia` turns one way: ``rotation_persistence``."""
        inertia = _an().inertia(self._ds, species=species, unwrap=unwrap)
        return _an().rotation_persistence(inertia, smooth=smooth)

    def diffusion_tensor(self, dt=None, species=None, unwrap=False):
        return _an().diffusion_tensor(self._ds, dt=dt, species=species, unwrap=unwrap)

    def angular_momentum(self, species=None):
        return _an().angular_momentum(self._ds, species=species)

    def collision_frequency(self):
        return _an().collision_frequency(self._ds)

    # ---- figures (hvplot)
    def plot_msd(self, species=None, all_data=False):
        return _plot().msd(self.msd(species=species, all_data=all_data))

    def plot_vacf(self, species=None):
        return _plot().vacf(self.vacf(species=species))

    def plot_vacf_integral(self, species=None):
        return _plot().vacf_integral(self.vacf_integral(species=species))

    def plot_v2(self, species=None, fit=False):
        v = self.v2(species=species)
        return _plot().v2(v, _an().langevin_fit(v) if fit else None)

    def plot_inertia(self, species=None):
        return _plot().inertia(self.inertia(species=species))

    def plot_diffusion_tensor(self, dt=None):
        return _plot().diffusion_tensor(self.diffusion_tensor(dt=dt))

    def plot_angular_momentum(self):
        return _plot().angular_momentum(self.angular_momentum())


def _is_run(ds: xr.Dataset) -> bool:
    return "schema" in ds.attrs and ("position" in ds or "tracer_position" in ds)


@xr.register_datatree_accessor("gran")
class GranDataTreeAccessor:
    """Map ``granxr.analyses`` over the run nodes of a DataTree: ``tree.gran.msd()``."""

    def __init__(self, tree):
        self._tree = tree

    def _map(self, name: str, **kwargs):
        def one(ds: xr.Dataset):
            if not _is_run(ds):
                return xr.Dataset()
            res = getattr(ds.gran, name)(**kwargs)
            return res.to_dataset(name=name) if isinstance(res, xr.DataArray) else res

        return self._tree.map_over_datasets(one)

    def msd(self, species=None, per_particle=False, all_data=False):
        return self._map("msd", species=species, per_particle=per_particle, all_data=all_data)

    def vacf(self, species=None, all_data=False):
        return self._map("vacf", species=species, all_data=all_data)

    def vacf_integral(self, species=None, all_data=False):
        return self._map("vacf_integral", species=species, all_data=all_data)

    def vacf_error(self, species=None, all_data=False, n_blocks=8):
        """:meth:`GranDatasetAccessor.vacf_error` of every run."""
        return self._map("vacf_error", species=species, all_data=all_data, n_blocks=n_blocks)

    def relaxation_time(self, species=None, all_data=False, n_blocks=8, floor_sigmas=2.0):
        """:meth:`GranDatasetAccessor.relaxation_time` of every run."""
        return self._map("relaxation_time", species=species, all_data=all_data, n_blocks=n_blocks,
                         floor_sigmas=floor_sigmas)

    def diffusion(self, t_min=None, t_max=None, species=None, n_blocks=8, all_data=False,
                  saturation_fraction=0.05, slope_max=1.2):
        """:meth:`GranDatasetAccessor.diffusion` of every run."""
        return self._map("diffusion", t_min=t_min, t_max=t_max, species=species,
                         n_blocks=n_blocks, all_data=all_data,
                         saturation_fraction=saturation_fraction, slope_max=slope_max)

    def v2(self, species=None, all_data=False):
        return self._map("v2", species=species, all_data=all_data)

    def langevin_fit(self, species=None, t_min=None, t_max=None, all_data=False, n_blocks=8,
                     v2_0=None, v2_inf=None):
        """:meth:`GranDatasetAccessor.langevin_fit` of every run (v2_0 / v2_inf floats)."""
        return self._map("langevin_fit", species=species, t_min=t_min, t_max=t_max,
                         all_data=all_data, n_blocks=n_blocks, v2_0=v2_0, v2_inf=v2_inf)

    def inertia(self, species=None, unwrap=False):
        return self._map("inertia", species=species, unwrap=unwrap)

    def rotation_persistence(self, species=None, unwrap=False, smooth=None):
        """:meth:`GranDatasetAccessor.rotation_persistence` of every run."""
        return self._map("rotation_persistence", species=species, unwrap=unwrap, smooth=smooth)

    def diffusion_tensor(self, dt=None, species=None, unwrap=False):
        return self._map("diffusion_tensor", dt=dt, species=species, unwrap=unwrap)

    def angular_momentum(self, species=None):
        return self._map("angular_momentum", species=species)

    def collision_frequency(self):
        return self._map("collision_frequency")
