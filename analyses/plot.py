"""Figures of the paper from analysis results, with hvplot (HoloViews objects).

Each helper takes the result of the matching analysis and returns a HoloViews object; axis
labels come from ``long_name``/``units`` attrs, extra (sweep) dims become line colours
(``by=``), axes are logarithmic where the paper's figures use them (MSD). Render with
:func:`save`: ``*.png`` through the matplotlib backend, ``*.html`` through bokeh.

* :func:`msd` (fig. 1a, 5: log-log, lag 0 dropped), :func:`vacf`, :func:`vacf_integral` (fig. 1b),
  :func:`v2` (fig. 6a, optionally with a :func:`granxr.analyses.langevin_fit`), :func:`inertia`
  (lambda_n, lambda_p), :func:`diffusion_tensor` (fig. 2: D1, D2), :func:`angular_momentum`
  (fig. 4: L_z(t)), :func:`diffusion` (D vs a sweep coordinate, with error bars).

Importing this module imports hvplot/holoviews (seconds); ``granxr.analyses`` does not.
"""

from __future__ import annotations

import holoviews as hv
import hvplot.xarray  # noqa: F401  (registers the .hvplot accessor)
import xarray as xr

__all__ = ["msd", "vacf", "vacf_integral", "v2", "inertia", "diffusion_tensor",
           "angular_momentum", "diffusion", "save"]


def _line(da: xr.DataArray, x: str, logx: bool = False, logy: bool = False, title: str = ""):
    da = da.load() if hasattr(da.data, "dask") else da
    extra = [d for d in da.dims if d != x]
    name = da.name or "value"
    da = da.rename(name)
    kw = {"x": x, "logx": logx, "logy": logy, "title": title}
    if extra:
        kw["by"] = extra if len(extra) > 1 else extra[0]
    return da.hvplot.line(**kw)


def _positive_lag(da: xr.DataArray) -> xr.DataArray:
    return da.where(da["lag"] > 0, drop=True)


def msd(da: xr.DataArray, logx: bool = True, logy: bool = True):
    """MSD vs lag, log-log (lag 0 dropped)."""
    return _line(_positive_lag(da).rename("msd"), "lag", logx, logy, "mean square displacement")


def vacf(da: xr.DataArray, logx: bool = False):
    """C(t) vs lag."""
    da = _positive_lag(da) if logx else da
    return _line(da.rename("C"), "lag", logx, False, "velocity autocorrelation")


def vacf_integral(da: xr.DataArray):
    """int_0^t C dt' vs lag."""
    return _line(da.rename("int_C"), "lag", False, False, "integral of C(t)")


def v2(da: xr.DataArray, fit: xr.Dataset | None = None):
    """v^2(t); with ``fit`` (from ``langevin_fit``) the eq. lang4 curve is overlaid (dashed)."""
    dim = "time" if "time" in da.dims else "lag"
    p = _line(da.rename("v2"), dim, False, False, "mean square velocity")
    if fit is not None:
        from granxr.analyses.fits import langevin_v2

        curve = langevin_v2(da[dim], fit["gamma"], fit["v2_0"], fit["v2_inf"])
        curve = curve.transpose(*da.dims).rename("Langevin fit")
        curve.attrs = dict(da.attrs)
        p = p * _dashed(_line(curve, dim))
    return p


def _dashed(p):
    """Dashed curves in every loaded plotting backend (options of a backend that is not loaded
    cannot be set; an unloaded one simply draws solid lines)."""
    for backend, opt in (("matplotlib", {"linestyle": "dashed"}), ("bokeh", {"line_dash": "dashed"})):
        if _loaded(backend):
            p = p.opts(hv.opts.Curve(**opt), backend=backend)
    return p


def _vars(ds: xr.Dataset, names, dim: str, title: str, long_name: str):
    """Several variables of ``ds`` as one labelled line plot (coloured by ``quantity``)."""
    import pandas as pd

    da = xr.concat([ds[n] for n in names], dim=pd.Index(list(names), name="quantity"),
                   coords="minimal", compat="override")
    da.attrs = {"units": ds[names[0]].attrs.get("units", ""), "long_name": long_name}
    return _line(da.rename("value"), dim, title=title)


def inertia(ds: xr.Dataset):
    """lambda_n(t), lambda_p(t) of the inertia tensor."""
    return _vars(ds, ["lambda_n", "lambda_p"], "time", "principal moments of inertia",
                 "eigenvalues of I")


def diffusion_tensor(ds: xr.Dataset):
    """D1(t), D2(t) (paper fig. 2)."""
    return _vars(ds, ["D1", "D2"], "time", "eigenvalues of the diffusion tensor",
                 "D1, D2")


def angular_momentum(ds: xr.Dataset):
    """L_z(t) (paper fig. 4)."""
    return _line(ds["L_z"].rename("L_z"), "time", title="total angular momentum")


def diffusion(ds: xr.Dataset, x: str | None = None):
    """D with error bars against a sweep coordinate ``x`` (default: the first dim of D)."""
    D = ds["D"].load() if hasattr(ds["D"].data, "dask") else ds["D"]
    err = ds["D_err"].load() if hasattr(ds["D_err"].data, "dask") else ds["D_err"]
    if D.ndim == 0:
        D, err = D.expand_dims(run=[0]), err.expand_dims(run=[0])
    x = x or D.dims[0]
    pts = _line(D.rename("D"), x, title="diffusion coefficient")
    frame = xr.Dataset({"D": D, "D_err": err}).to_dataframe().reset_index()
    if D.ndim == 1:
        bars = hv.ErrorBars(frame, kdims=[x], vdims=["D", "D_err"])
        return pts * D.rename("D").hvplot.scatter(x=x) * bars
    return pts


def save(obj, path: str) -> str:
    """Render ``obj`` to ``path``: .png via matplotlib, .html via bokeh. Returns the path."""
    path = str(path)
    backend = "bokeh" if path.endswith(".html") else "matplotlib"
    if not _loaded(backend):
        hv.extension(backend)
    hv.save(obj, path, backend=backend)
    return path


def _loaded(backend: str) -> bool:
    try:
        return backend in hv.Store.renderers
    except Exception:  # pragma: no cover
        return False
