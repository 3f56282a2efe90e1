"""``ds.gran`` / ``tree.gran``: a thin facade over :mod:`granxr.analyses` (pint-xarray style).

Every method is one line delegating to a pure function of ``granxr.analyses`` with the same
name and parameters; plotting methods (``plot_*``) import :mod:`granxr.analyses.plot` (hvplot)
on first use. Importing this module imports nothing heavy and compiles nothing.

On a :class:`xarray.DataTree`, ``tree.gran.<name>(...)`` maps the analysis over every node
holding a trajectory dataset (attrs ``schema``) and returns a tree of the same shape whose
nodes hold the results (DataArray results stored as a variable named after the method).
"""

from __future__ import annotations

import math

import xarray as xr

__all__ = ["GranDatasetAccessor", "GranDataTreeAccessor"]

#: granxr.analyses.viscosity.TAIL_FROM (e^-2), written out: importing this module imports no analysis
_TAIL_FROM = math.exp(-2.0)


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
        """Check the dataset against the granxr.trajectory/1 schema. See
        :func:`granxr.schema.validate`.
        """
        from granxr.schema import validate

        return validate(self._ds)

    def msd(self, species=None, per_particle=False, all_data=False, online=None):
        """Mean square displacement <|r(t0 + t) - r(t0)|^2> (stationary) or <|r(t) - r(0)|^2>
        (escape). See :func:`granxr.analyses.msd`.
        """
        return _an().msd(self._ds, species=species, per_particle=per_particle, all_data=all_data, online=online)

    def vacf(self, species=None, all_data=False, online=None):
        """Normalised VACF C(t), dims (..., lag). See :func:`granxr.analyses.vacf`."""
        return _an().vacf(self._ds, species=species, all_data=all_data, online=online)

    def vacf_integral(self, species=None, all_data=False, online=None):
        """Cumulative trapezoid int_0^t C(t') dt' along ``lag`` (units: time). See
        :func:`granxr.analyses.vacf_integral` of :func:`granxr.analyses.vacf`.
        """
        return _an().vacf_integral(_an().vacf(self._ds, species=species, all_data=all_data, online=online))

    def vacf_error(self, species=None, all_data=False, n_blocks=8):
        """Standard error of :func:`vacf` at each lag, dims (..., lag): C_b(t) of ``n_blocks``
        blocks of particles / trajectories, std_b / sqrt(n_b) (one particle: blocks of time).
        See :func:`granxr.analyses.vacf_error`.
        """
        return _an().vacf_error(self._ds, species=species, all_data=all_data, n_blocks=n_blocks)

    def relaxation_time(self, species=None, c=None, all_data=False, n_blocks=8, floor_sigmas=2.0,
                        c_err=None):
        """Relaxation times of C(t): Dataset ``tau_r`` (first zero), ``tau_e`` (1/e), ``tau_int``
        (integral of C up to the noise-floor cutoff ``t_star``), ``tau_e_err``, ``tau_int_err``
        and, when collisions are recorded, ``collisions`` / ``collisions_e`` /
        ``collisions_int`` (tau x collision rate per particle: 2 dN_coll / (N dt). See
        :func:`granxr.analyses.relaxation_time`.
        """
        return _an().relaxation_time(self._ds, species=species, c=c, all_data=all_data,
                                     n_blocks=n_blocks, floor_sigmas=floor_sigmas, c_err=c_err)

    def diffusion(self, t_min=None, t_max=None, species=None, n_blocks=8, all_data=False,
                  saturation_fraction=0.05, slope_max=1.2, online=None):
        """D from MSD ~ 4 D t + c on [t_min, t_max] (frames, or the online correlators). See
        :func:`granxr.analyses.diffusion`."""
        return _an().diffusion(self._ds, t_min=t_min, t_max=t_max, species=species,
                               n_blocks=n_blocks, all_data=all_data,
                               saturation_fraction=saturation_fraction, slope_max=slope_max, online=online)

    def v2(self, species=None, all_data=False):
        """Mean square velocity v^2(t) = <|v|^2> over particles or trajectories, dims (..., time).
        See :func:`granxr.analyses.v2`.
        """
        return _an().v2(self._ds, species=species, all_data=all_data)

    def langevin_fit(self, t_min=None, t_max=None, dim=None, species=None, all_data=False, n_blocks=8,
                     v2_0=None, v2_inf=None):
        """Fit eq. lang4 to v^2(t) -> Dataset gamma, v2_0, v2_inf (+ ``*_err``), D = v2_inf/(2
        gamma). See :func:`granxr.analyses.langevin_fit`.
        """
        return _an().langevin_fit(self._ds, t_min=t_min, t_max=t_max, dim=dim, species=species,
                                  all_data=all_data, n_blocks=n_blocks, v2_0=v2_0, v2_inf=v2_inf)

    def langevin_msd_rms(self, gamma, v2_0=None, v2_inf=None, t_max=None, t_min=None, species=None,
                         all_data=False):
        """Relative rms deviation of a measured MSD from eq. lang5, dims (...). See
        :func:`granxr.analyses.langevin_msd_rms`.
        """
        return _an().langevin_msd_rms(self._ds, gamma, v2_0=v2_0, v2_inf=v2_inf, t_max=t_max,
                                      t_min=t_min, species=species, all_data=all_data)

    def inertia(self, species=None, unwrap=False):
        """Inertia tensor about the centre of mass and its principal values / axis, dims (...,
        time). See :func:`granxr.analyses.inertia`.
        """
        return _an().inertia(self._ds, species=species, unwrap=unwrap)

    def rotation_persistence(self, species=None, unwrap=False, smooth=None):
        """How long the principal axis keeps turning one way: Dataset ``persistence``,
        ``complete_runs``, ``omega_corr_time``, ``turns`` (dims (...)) from the ``angle`` (...,
        time) of :func:`inertia` (or that angle itself). See
        :func:`granxr.analyses.rotation_persistence` of :func:`granxr.analyses.inertia`.
        """
        inertia = _an().inertia(self._ds, species=species, unwrap=unwrap)
        return _an().rotation_persistence(inertia, smooth=smooth)

    def diffusion_tensor(self, dt=None, species=None, unwrap=False):
        """D(t) = (I(t + dt) - I(t)) / (N m dt) and eigenvalues D1 >= D2, dims (..., time). See
        :func:`granxr.analyses.diffusion_tensor`.
        """
        return _an().diffusion_tensor(self._ds, dt=dt, species=species, unwrap=unwrap)

    def angular_momentum(self, species=None, about="centre_of_mass"):
        """Total L_z(t) about the centre of mass (``about="centre_of_mass"``, the paper's) or the box
        centre (``about="box"``), from wrapped positions, and per-frame crossing jumps. See
        :func:`granxr.analyses.angular_momentum`.
        """
        return _an().angular_momentum(self._ds, species=species, about=about)

    def collision_frequency(self):
        """Collision rate per particle ``frequency`` and mean free time ``tau_c`` = 1/frequency.
        See :func:`granxr.analyses.collision_frequency`.
        """
        return _an().collision_frequency(self._ds)

    def transverse_current_acf(self, kmax=3, online=None):
        """Transverse current autocorrelation C⊥(k, t) = Re⟨j⊥(k, t0 + t) j⊥(k, t0)*⟩ / N, averaged
        over time origins and the wavevectors of each of the ``kmax`` smallest |k| shells, dims
        (..., k, lag), from the frames or the run's kept currents (``online``). See
        :func:`granxr.analyses.transverse_current_acf`.
        """
        return _an().transverse_current_acf(self._ds, kmax=kmax, online=online)

    def viscosity(self, kmax=3, runs="auto", n_blocks=8, floor_sigmas=2.0, tail_from=_TAIL_FROM, c=None,
                  c_err=None, online=None):
        """Kinematic shear viscosity ν(k) = 1/(k² ∫_0^∞ C⊥(k, t)/C⊥(k, 0) dt) of the ``kmax``
        smallest |k| shells, a Dataset on (..., k): ``nu``, ``nu_err``, ``eta`` (= ν ρ)... See
        :func:`granxr.analyses.viscosity`.
        """
        return _an().viscosity(self._ds, kmax=kmax, runs=runs, n_blocks=n_blocks, floor_sigmas=floor_sigmas,
                               tail_from=tail_from, c=c, c_err=c_err, online=online)

    def bulk_escapes(self, region=None, margin=0.0, follow=None, origin_every=None):
        """Every disk in the central disc of a stationary walled run, followed until it comes within
        ``margin`` of a wall, as an escape dataset: its (disk, origin) trajectories
        (``.gran.msd()`` etc. apply). See :func:`granxr.analyses.bulk_escapes`."""
        return _an().bulk_escapes(self._ds, region=region, margin=margin, follow=follow, origin_every=origin_every)

    def bulk_diffusion(self, t_min=1.0, t_max=2.0, species=None):
        """D of the bulk escapes on the lags [t_min, t_max], from a run's online ``bulk_msd`` or an
        escape dataset of :func:`bulk_escapes`. See :func:`granxr.analyses.bulk_diffusion`."""
        return _an().bulk_diffusion(self._ds, t_min=t_min, t_max=t_max, species=species)

    def transverse_structure_factor(self, kmax=3, runs="auto", n_blocks=8, online=None):
        """Transverse velocity structure factor S⊥(k) = ⟨|j⊥(k, t)|²⟩_t / N of the ``kmax``
        smallest |k| shells, a Dataset on (..., k): ``S_perp``, ``S_perp_err``, ``T_over_m``,
        ``S_rel`` (= S⊥ / T_over_m)... See :func:`granxr.analyses.transverse_structure_factor`.
        """
        return _an().transverse_structure_factor(self._ds, kmax=kmax, runs=runs, n_blocks=n_blocks, online=online)

    # ---- figures (hvplot)
    def plot_msd(self, species=None, all_data=False):
        """MSD vs lag, log-log (lag 0 dropped). See :func:`granxr.analyses.plot.msd`."""
        return _plot().msd(self.msd(species=species, all_data=all_data))

    def plot_vacf(self, species=None):
        """C(t) vs lag (lag 0 dropped on a log x axis). See :func:`granxr.analyses.plot.vacf`."""
        return _plot().vacf(self.vacf(species=species))

    def plot_vacf_integral(self, species=None):
        """int_0^t C dt' vs lag. See :func:`granxr.analyses.plot.vacf_integral`."""
        return _plot().vacf_integral(self.vacf_integral(species=species))

    def plot_v2(self, species=None, fit=False):
        """v^2(t). See :func:`granxr.analyses.plot.v2`."""
        v = self.v2(species=species)
        return _plot().v2(v, _an().langevin_fit(v) if fit else None)

    def plot_inertia(self, species=None):
        """lambda_n(t), lambda_p(t) of the inertia tensor. See
        :func:`granxr.analyses.plot.inertia`.
        """
        return _plot().inertia(self.inertia(species=species))

    def plot_diffusion_tensor(self, dt=None):
        """D1(t), D2(t) (paper fig. 2). See :func:`granxr.analyses.plot.diffusion_tensor`."""
        return _plot().diffusion_tensor(self.diffusion_tensor(dt=dt))

    def plot_angular_momentum(self):
        """L_z(t) (paper fig. 4). See :func:`granxr.analyses.plot.angular_momentum`."""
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

    def bulk_escapes(self, region=None, margin=0.0, follow=None, origin_every=None):
        """:meth:`GranDatasetAccessor.bulk_escapes` of every run."""
        return self._map("bulk_escapes", region=region, margin=margin, follow=follow, origin_every=origin_every)

    def bulk_diffusion(self, t_min=1.0, t_max=2.0, species=None):
        """:meth:`GranDatasetAccessor.bulk_diffusion` of every run."""
        return self._map("bulk_diffusion", t_min=t_min, t_max=t_max, species=species)

    def msd(self, species=None, per_particle=False, all_data=False, online=None):
        """:meth:`GranDatasetAccessor.msd` of every run."""
        return self._map("msd", species=species, per_particle=per_particle, all_data=all_data, online=online)

    def vacf(self, species=None, all_data=False, online=None):
        """:meth:`GranDatasetAccessor.vacf` of every run."""
        return self._map("vacf", species=species, all_data=all_data, online=online)

    def vacf_integral(self, species=None, all_data=False, online=None):
        """:meth:`GranDatasetAccessor.vacf_integral` of every run."""
        return self._map("vacf_integral", species=species, all_data=all_data, online=online)

    def vacf_error(self, species=None, all_data=False, n_blocks=8):
        """:meth:`GranDatasetAccessor.vacf_error` of every run."""
        return self._map("vacf_error", species=species, all_data=all_data, n_blocks=n_blocks)

    def relaxation_time(self, species=None, all_data=False, n_blocks=8, floor_sigmas=2.0):
        """:meth:`GranDatasetAccessor.relaxation_time` of every run."""
        return self._map("relaxation_time", species=species, all_data=all_data, n_blocks=n_blocks,
                         floor_sigmas=floor_sigmas)

    def diffusion(self, t_min=None, t_max=None, species=None, n_blocks=8, all_data=False,
                  saturation_fraction=0.05, slope_max=1.2, online=None):
        """:meth:`GranDatasetAccessor.diffusion` of every run."""
        return self._map("diffusion", t_min=t_min, t_max=t_max, species=species,
                         n_blocks=n_blocks, all_data=all_data,
                         saturation_fraction=saturation_fraction, slope_max=slope_max, online=online)

    def v2(self, species=None, all_data=False):
        """:meth:`GranDatasetAccessor.v2` of every run."""
        return self._map("v2", species=species, all_data=all_data)

    def langevin_fit(self, t_min=None, t_max=None, dim=None, species=None, all_data=False, n_blocks=8,
                     v2_0=None, v2_inf=None):
        """:meth:`GranDatasetAccessor.langevin_fit` of every run (v2_0 / v2_inf floats)."""
        return self._map("langevin_fit", t_min=t_min, t_max=t_max, dim=dim, species=species,
                         all_data=all_data, n_blocks=n_blocks, v2_0=v2_0, v2_inf=v2_inf)

    def inertia(self, species=None, unwrap=False):
        """:meth:`GranDatasetAccessor.inertia` of every run."""
        return self._map("inertia", species=species, unwrap=unwrap)

    def rotation_persistence(self, species=None, unwrap=False, smooth=None):
        """:meth:`GranDatasetAccessor.rotation_persistence` of every run."""
        return self._map("rotation_persistence", species=species, unwrap=unwrap, smooth=smooth)

    def diffusion_tensor(self, dt=None, species=None, unwrap=False):
        """:meth:`GranDatasetAccessor.diffusion_tensor` of every run."""
        return self._map("diffusion_tensor", dt=dt, species=species, unwrap=unwrap)

    def angular_momentum(self, species=None, about="centre_of_mass"):
        """:meth:`GranDatasetAccessor.angular_momentum` of every run."""
        return self._map("angular_momentum", species=species, about=about)

    def collision_frequency(self):
        """:meth:`GranDatasetAccessor.collision_frequency` of every run."""
        return self._map("collision_frequency")

    def transverse_current_acf(self, kmax=3, online=None):
        """:meth:`GranDatasetAccessor.transverse_current_acf` of every run."""
        return self._map("transverse_current_acf", kmax=kmax, online=online)

    def viscosity(self, kmax=3, runs="auto", n_blocks=8, floor_sigmas=2.0, tail_from=_TAIL_FROM, online=None):
        """:meth:`GranDatasetAccessor.viscosity` of every run."""
        return self._map("viscosity", kmax=kmax, runs=runs, n_blocks=n_blocks, floor_sigmas=floor_sigmas,
                         tail_from=tail_from, online=online)

    def transverse_structure_factor(self, kmax=3, runs="auto", n_blocks=8, online=None):
        """:meth:`GranDatasetAccessor.transverse_structure_factor` of every run."""
        return self._map("transverse_structure_factor", kmax=kmax, runs=runs, n_blocks=n_blocks, online=online)
