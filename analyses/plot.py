"""Figures of the paper from analysis results, with hvplot (HoloViews objects).

Each helper takes the result of the matching analysis (or plain arrays) and returns a HoloViews
object; axis labels come from ``long_name``/``units`` attrs (or ``xlabel``/``ylabel``), extra
(sweep) dims become line colours (``by=``), axes are logarithmic where the paper's figures use
them (MSD), and every helper takes a ``title`` (the paper's figure label goes there).

Rendering contract: :func:`save` writes ``*.png`` through the matplotlib backend and ``*.html``
through bokeh (any other suffix: matplotlib, through ``hv.save``), and both show the same
axes (log/linear), title, axis labels, legend and line styles, whichever backend was loaded
first and whichever figure is built first in the process. For that, importing this module
registers every installed HoloViews plotting backend (bokeh, matplotlib) without changing
``hv.Store.current_backend``; the helpers set their options for every registered backend; and
:func:`save` first copies options that were set for another backend only (e.g. a plain
``hv.Curve(...).opts(title=...)``, which HoloViews stores for the current backend) to the target
backend, then renders, leaving the current backend unchanged. A PNG also carries the rendered
matplotlib figure's axes description as JSON in its ``granxr:axes`` text chunk (a list with, per
axes, ``xscale``, ``yscale``, ``title``, ``xlabel``, ``ylabel``, ``legend`` and ``linestyles``;
read it with :func:`png_axes`).

* :func:`msd` (fig. 1a, 5: log-log, lag 0 dropped), :func:`msd_over_t` (MSD/4t vs lag, log x),
  :func:`vacf`, :func:`vacf_integral` (fig. 1b), :func:`v2` (fig. 6a, optionally with a
  :func:`granxr.analyses.langevin_fit`), :func:`inertia` (lambda_n, lambda_p),
  :func:`diffusion_tensor` (fig. 2: D1, D2), :func:`angular_momentum` (fig. 4: L_z(t)),
  :func:`diffusion` (D vs a sweep coordinate, with error bars).
* Building blocks for figures from tables: :func:`points` (scatter with vertical error bars,
  NaN points dropped), :func:`curve` (a theory line, optionally dashed) and :func:`overlay`
  (several of them with a legend, one title, log axes).
* :func:`save` (one file) and :func:`save_both` (``stem.png`` and ``stem.html``).

Importing this module imports hvplot/holoviews (seconds); ``granxr.analyses`` does not. It also
imports, and the helpers build their objects, with only one of bokeh or matplotlib installed
(hvplot needs bokeh: without it the lines are drawn with HoloViews alone). Saving to the format
of a backend that is missing raises ImportError (HoloViews' plotting itself imports panel,
hence bokeh, so without bokeh nothing can be rendered).
"""

from __future__ import annotations

import importlib
import json
from collections.abc import Hashable
from functools import reduce

import holoviews as hv
import numpy as np
import xarray as xr

try:
    import hvplot.xarray  # noqa: F401  (registers the .hvplot accessor)

    _HVPLOT = True
except ImportError:  # hvplot needs bokeh (through panel): without it, lines are drawn by HoloViews
    _HVPLOT = False

__all__ = ["msd", "msd_over_t", "vacf", "vacf_integral", "v2", "inertia", "diffusion_tensor",
           "angular_momentum", "diffusion", "points", "curve", "overlay", "save", "save_both",
           "png_axes"]

_BACKEND_MODULES = {"bokeh": "holoviews.plotting.bokeh", "matplotlib": "holoviews.plotting.mpl"}
PNG_AXES_KEY = "granxr:axes"


def _register_backends() -> None:
    """Register the option trees and renderers of every installed plotting backend, so options
    can be set for each of them, without changing the current backend."""
    current = hv.Store.current_backend
    for backend, module in _BACKEND_MODULES.items():
        if backend not in hv.Store.renderers:
            try:
                importlib.import_module(module)
            except Exception:  # noqa: BLE001  (backend not installed or broken: skip it)
                pass
    if current in hv.Store.renderers and hv.Store.current_backend != current:
        hv.Store.set_current_backend(current)


_register_backends()


def _loaded(backend: str) -> bool:
    try:
        return backend in hv.Store.renderers
    except Exception:  # pragma: no cover
        return False


def _backends() -> list[str]:
    return [b for b in _BACKEND_MODULES if _loaded(b)]


# ---- backend-independent options

# bokeh pixels; matplotlib: the same aspect, fig_size as hvplot translates a bokeh width (w / 3 %)
_SIZE = {"bokeh": {"width": 700, "height": 350}, "matplotlib": {"aspect": 2.0, "fig_size": 700 / 3}}
_DASH = {"bokeh": {"line_dash": "dashed"}, "matplotlib": {"linestyle": "dashed"}}
_PAD = 0.05  # axis padding around points (error bars at the first/last x stay visible)


def _finish(obj, title=None, xlabel=None, ylabel=None, logx=None, logy=None, legend=None, size=True,
            padding=None):
    """Set plot options of ``obj`` (top level) for every registered backend; ``None``: leave as is."""
    plot = {k: v for k, v in (("title", title), ("xlabel", xlabel), ("ylabel", ylabel),
                              ("logx", logx), ("logy", logy), ("padding", padding)) if v is not None}
    if legend is not None:
        # bokeh draws no legend for a single series (matplotlib does): none in either backend
        plot.update(show_legend=bool(legend) and _n_series(obj) > 1, legend_position="right")
    for backend in _backends():
        kw = dict(plot, **(_SIZE[backend] if size else {}))
        if kw:
            obj = obj.opts(**kw, backend=backend)
    return obj


def _n_series(obj) -> int:
    """Number of legend entries of an overlay: lines of an NdOverlay, distinct labels else."""
    if isinstance(obj, hv.NdOverlay):
        return len(obj)
    if not isinstance(obj, hv.Overlay):
        return 0
    labels = {el.label for el in obj if not isinstance(el, hv.NdOverlay) and el.label}
    return len(labels) + sum(len(el) for el in obj if isinstance(el, hv.NdOverlay))


def _color(obj, color: str):
    """``obj`` (every element in it) drawn in ``color`` in every registered backend."""
    def paint(e, backend):
        # matplotlib's ErrorBars take a plain colour as ``edgecolor`` (``color`` only as an array)
        key = "edgecolor" if backend == "matplotlib" and isinstance(e, hv.ErrorBars) else "color"
        return e.opts(**{key: color}, backend=backend, clone=True)

    for backend in _backends():
        obj = obj.map(lambda e, b=backend: paint(e, b), [hv.Element])
    return obj


def _has_color(obj) -> bool:
    return any({"color", "edgecolor"} & set(_custom(b, e, "style"))
               for e in obj.traverse(lambda e: e, [hv.Element]) for b in _backends())


def _colour_series(items: list) -> list:
    """Give every series of ``items`` without a colour the next colour of the default cycle."""
    palette = list(hv.Cycle().values) or ["#30a2da"]
    i = 0

    def next_colour(series):
        nonlocal i
        c = palette[i % len(palette)]
        i += 1
        return series if _has_color(series) else _color(series, c)

    out = []
    for it in items:
        if isinstance(it, hv.NdOverlay):
            out.append(it.clone([(k, next_colour(v)) for k, v in it.items()]))
        else:
            out.append(next_colour(it))
    return out


def _dashed(p):
    """Dashed curves in every registered backend."""
    for backend in _backends():
        p = p.opts(hv.opts.Curve(**_DASH[backend]), backend=backend)
    return p


# plot options with the same name and meaning in bokeh and matplotlib
_SHARED_PLOT = ("title", "xlabel", "ylabel", "zlabel", "logx", "logy", "logz", "xlim", "ylim",
                "show_legend", "show_grid", "show_title", "invert_axes", "invert_xaxis",
                "invert_yaxis", "xticks", "yticks", "xrotation", "yrotation", "legend_position",
                "legend_cols", "labelled")
_LEGEND_POSITIONS = {"right", "left", "top", "bottom", "top_right", "top_left", "bottom_left",
                     "bottom_right"}
# style options: bokeh name <-> matplotlib name
_STYLE_NAMES = {"line_dash": "linestyle", "line_width": "linewidth", "color": "color",
                "alpha": "alpha"}
_DASH_NAMES = {"solid": "solid", "dashed": "dashed", "dotted": "dotted", "dashdot": "dashdot",
               "-": "solid", "--": "dashed", ":": "dotted", "-.": "dashdot"}


def _custom(backend: str, el, group: str) -> dict:
    try:
        return dict(hv.Store.lookup_options(backend, el, group, defaults=False).kwargs)
    except Exception:  # noqa: BLE001
        return {}


def _translate(src: str, group: str, key: str, value):
    """(name, value) of option ``key`` of backend ``src`` for the other backend, or None."""
    if group == "plot":
        if key not in _SHARED_PLOT:
            return None
        if key == "legend_position" and value not in _LEGEND_POSITIONS:
            return None
        return key, value
    names = _STYLE_NAMES if src == "bokeh" else {v: k for k, v in _STYLE_NAMES.items()}
    if key not in names:
        return None
    if key in ("line_dash", "linestyle"):
        value = _DASH_NAMES.get(value) if isinstance(value, str) else None
    elif key == "color" and not isinstance(value, str):
        return None
    return (names[key], value) if value is not None else None


def _for_backend(obj, backend: str):
    """A copy of ``obj`` in which options set for another registered backend only (plot options
    shared by bokeh and matplotlib, line style/width, colour, alpha; bokeh width/height as a
    matplotlib aspect and fig_size) are also set for ``backend``."""
    others = [b for b in _backends() if b != backend]
    if not others or not hasattr(obj, "map"):
        return obj
    registry = hv.Store.registry.get(backend, {})

    def fn(el):
        plot_cls = registry.get(type(el))
        if plot_cls is None:
            return el
        valid = {"plot": set(plot_cls.param), "style": set(getattr(plot_cls, "style_opts", []))}
        have = {g: _custom(backend, el, g) for g in valid}
        add = {"plot": {}, "style": {}}
        for src in others:
            for group in valid:
                got = _custom(src, el, group)
                for key, value in got.items():
                    t = _translate(src, group, key, value)
                    if t and t[0] in valid[group] and t[0] not in have[group] and t[0] not in add[group]:
                        add[group][t[0]] = t[1]
                if (group == "plot" and src == "bokeh" and backend == "matplotlib"
                        and "aspect" not in have["plot"] and "aspect" in valid["plot"]):
                    w, h = got.get("width"), got.get("height")
                    if isinstance(w, (int, float)) and isinstance(h, (int, float)) and w > 0 and h > 0:
                        add["plot"].setdefault("aspect", w / h)
                        if "fig_size" not in have["plot"]:
                            add["plot"].setdefault("fig_size", w / 3)
        if isinstance(el, hv.ErrorBars):  # matplotlib: a plain colour is ``edgecolor``
            if backend == "matplotlib" and "color" in add["style"]:
                add["style"].setdefault("edgecolor", add["style"].pop("color"))
            elif backend == "bokeh" and "color" not in have["style"]:
                c = _custom("matplotlib", el, "style").get("edgecolor") if "matplotlib" in others else None
                if isinstance(c, str):
                    add["style"]["color"] = c
        kw = dict(add["plot"], **add["style"])
        if not kw:
            return el
        try:
            return el.opts(**kw, backend=backend, clone=True)
        except Exception:  # noqa: BLE001  (an option this element does not take: keep it as is)
            return el

    return obj.map(fn, clone=True)


# ---- helpers

def _label(da, default: Hashable) -> str:
    attrs = getattr(da, "attrs", {}) or {}
    name = attrs.get("long_name") or getattr(da, "name", None) or default
    units = attrs.get("units")
    if units == "1" and attrs.get("dimensionality", "1") != "1":  # reduced units: show what it is built of
        units = attrs["dimensionality"]
    return f"{name} ({units})" if units and units != "1" else str(name)


def _line(da: xr.DataArray, x: str, logx: bool = False, logy: bool = False, title: str = "",
          xlabel: str | None = None, ylabel: str | None = None):
    da = da.load() if hasattr(da.data, "dask") else da
    extra = [d for d in da.dims if d != x]
    name = da.name or "value"
    da = da.rename(name)
    # the axes say what the quantity is built of ("length^2") in reduced units, or its physical
    # units after with_units, never hvplot's "(1)"
    xlabel = _label(da[x], x) if xlabel is None else xlabel
    ylabel = _label(da, name) if ylabel is None else ylabel
    kw = {"x": x, "logx": logx, "logy": logy, "title": title, "xlabel": xlabel, "ylabel": ylabel}
    if extra:
        kw["by"] = extra if len(extra) > 1 else extra[0]
    p = da.hvplot.line(**kw) if _HVPLOT else _hv_line(da, x, extra)
    return _finish(p, title=title, xlabel=xlabel, ylabel=ylabel, logx=logx, logy=logy,
                   legend=True if extra else None)


def _hv_line(da: xr.DataArray, x: str, extra: list[Hashable]):
    """What ``da.hvplot.line(x=x, by=extra)`` draws, with HoloViews alone (no hvplot)."""
    xd = hv.Dimension(x, label=_label(da[x], x))
    yd = hv.Dimension(da.name, label=_label(da, da.name))
    if not extra:
        return hv.Curve((da[x].values, da.values), xd, yd)
    da = da.transpose(*extra, x)
    keys = [da[d].values for d in extra]
    curves = {}
    for idx in np.ndindex(*da.shape[:-1]):
        key = tuple(k[i] for k, i in zip(keys, idx))
        curves[key if len(key) > 1 else key[0]] = hv.Curve((da[x].values, da.values[idx]), xd, yd)
    return hv.NdOverlay(curves, kdims=[hv.Dimension(d, label=_label(da[d], d)) for d in extra])


def _positive_lag(da: xr.DataArray) -> xr.DataArray:
    return da.where(da["lag"] > 0, drop=True)


def msd(da: xr.DataArray, logx: bool = True, logy: bool = True, title: str = "mean square displacement"):
    """MSD vs lag, log-log (lag 0 dropped); extra dims are line colours."""
    return _line(_positive_lag(da).rename("msd"), "lag", logx, logy, title)


def msd_over_t(da: xr.DataArray, logx: bool = True, title: str = "MSD / 4t"):
    """MSD(t) / (4 t) vs lag, log x (lag 0 dropped): tends to D in the diffusive regime, so a D
    that keeps growing slowly with t shows as a rising curve. Extra dims are line colours."""
    da = _positive_lag(da)
    lag = da["lag"]
    out = (da / (4.0 * lag)).rename("msd_4t")
    out.attrs = {"long_name": "MSD / 4t"}
    if "dimensionality" in da.attrs:
        from granxr.units import combine, unit_attrs

        out.attrs.update(unit_attrs(combine(da.attrs["dimensionality"], lag.attrs.get("dimensionality", "time"), -1),
                                    da.attrs))
    return _line(out, "lag", logx, False, title)


def vacf(da: xr.DataArray, logx: bool = False, title: str = "velocity autocorrelation"):
    """C(t) vs lag (lag 0 dropped on a log x axis)."""
    da = _positive_lag(da) if logx else da
    return _line(da.rename("C"), "lag", logx, False, title)


def vacf_integral(da: xr.DataArray, title: str = "integral of C(t)"):
    """int_0^t C dt' vs lag."""
    return _line(da.rename("int_C"), "lag", False, False, title)


def v2(da: xr.DataArray, fit: xr.Dataset | None = None, title: str = "mean square velocity"):
    """v^2(t); with ``fit`` (from ``langevin_fit``) the eq. lang4 curve is overlaid (dashed;
    without colour dims the legend names "simulation" and "Langevin fit")."""
    dim = "time" if "time" in da.dims else "lag"
    p = _line(da.rename("v2"), dim, False, False, title)
    if fit is not None:
        from granxr.analyses.fits import langevin_v2

        fitted = langevin_v2(da[dim], fit["gamma"], fit["v2_0"], fit["v2_inf"])
        fitted = fitted.transpose(*da.dims).rename("v2_fit")
        fitted.attrs = dict(da.attrs)
        f = _dashed(_line(fitted, dim))
        if da.ndim == 1:  # one line each: name them (with colour dims, dashed lines are the fit)
            p, f = p.relabel("simulation"), f.relabel("Langevin fit")
        p = _finish(p * f, title=title, logx=False, logy=False, legend=True)
    return p


def _vars(ds: xr.Dataset, names, dim: str, title: str, long_name: str):
    """Several variables of ``ds`` as one labelled line plot (coloured by ``quantity``)."""
    import pandas as pd

    da = xr.concat([ds[n] for n in names], dim=pd.Index(list(names), name="quantity"),
                   coords="minimal", compat="override")
    da.attrs = {k: ds[names[0]].attrs[k] for k in ("units", "dimensionality") if k in ds[names[0]].attrs}
    da.attrs["long_name"] = long_name
    return _line(da.rename("value"), dim, title=title)


def inertia(ds: xr.Dataset, title: str = "principal moments of inertia"):
    """lambda_n(t), lambda_p(t) of the inertia tensor."""
    return _vars(ds, ["lambda_n", "lambda_p"], "time", title, "eigenvalues of I")


def diffusion_tensor(ds: xr.Dataset, title: str = "eigenvalues of the diffusion tensor"):
    """D1(t), D2(t) (paper fig. 2)."""
    return _vars(ds, ["D1", "D2"], "time", title, "D1, D2")


def angular_momentum(ds: xr.Dataset, title: str = "total angular momentum"):
    """L_z(t) (paper fig. 4)."""
    return _line(ds["L_z"].rename("L_z"), "time", title=title)


def diffusion(ds: xr.Dataset, x: str | None = None, title: str = "diffusion coefficient"):
    """D with error bars against a sweep coordinate ``x`` (default: the first dim of D); with
    more than one dim, lines coloured by the others (no error bars)."""
    D = ds["D"].load() if hasattr(ds["D"].data, "dask") else ds["D"]
    err = ds["D_err"].load() if hasattr(ds["D_err"].data, "dask") else ds["D_err"]
    if D.ndim == 0:
        D, err = D.expand_dims(run=[0]), err.expand_dims(run=[0])
    x = x or str(D.dims[0])
    line = _line(D.rename("D"), x, title=title)
    if D.ndim != 1:
        return line
    xl, yl = _label(D[x], x), _label(D, "D")
    c = (list(hv.Cycle().values) or ["#30a2da"])[0]
    pts = points(D[x].values, D.values, err.values, xlabel=xl, ylabel=yl, color=c)
    return overlay(_color(line, c), pts, title=title, xlabel=xl, ylabel=yl)


def _values(a) -> np.ndarray:
    return np.asarray(getattr(a, "values", a), dtype=float).ravel()


def _dims(x, y, xlabel, ylabel, label=None):
    """(x dimension, y dimension, x axis label, y axis label). HoloViews' matplotlib backend
    reads a series ``label`` equal to a dimension's name or label as that column (and fails),
    so then the dimensions get a suffix; the axes keep the labels through plot options."""
    xl = xlabel if xlabel is not None else _label(x, "x")
    yl = ylabel if ylabel is not None else _label(y, "y")
    xn, yn = xl, yl
    while label and label in (xn, yn, f"{yn} error"):
        xn, yn = xn + "_", yn + "_"
    return hv.Dimension(xn), hv.Dimension(yn), xl, yl


def points(x, y, err=None, label: str | None = None, xlabel: str | None = None,
           ylabel: str | None = None, title: str = "", logx: bool = False, logy: bool = False,
           color: str | None = None):
    """Scatter of (x, y) with vertical error bars ``err`` (half-widths; ``None``: no bars).

    ``x``, ``y``, ``err``: array-likes (``xr.DataArray`` too: labels then come from
    ``long_name``/``units``). Points whose x or y is NaN/inf (undecided values) are dropped; a
    NaN error draws no bar. ``label`` names the series in an :func:`overlay`'s legend;
    ``color`` colours points and bars (default: :func:`overlay` gives each series its colour).
    Returns ``Scatter * ErrorBars`` (an Overlay), or the Scatter alone without ``err``.
    """
    xd, yd, xl, yl = _dims(x, y, xlabel, ylabel, label)
    xv, yv = _values(x), _values(y)
    if xv.shape != yv.shape:
        raise ValueError(f"x and y differ in size: {xv.size} != {yv.size}")
    keep = np.isfinite(xv) & np.isfinite(yv)
    kw = {"label": label} if label else {}
    scatter = hv.Scatter((xv[keep], yv[keep]), xd, yd, **kw)
    for backend in _backends():
        scatter = scatter.opts(**({"size": 8} if backend == "bokeh" else {"s": 40}), backend=backend)
    obj = scatter
    if err is not None:
        ev = np.broadcast_to(_values(err), xv.shape)[keep]
        ev = np.where(np.isfinite(ev), np.abs(ev), 0.0)
        ed = hv.Dimension(f"{yd.name} error")
        bars = hv.ErrorBars((xv[keep], yv[keep], ev), xd, [yd, ed], **kw)
        obj = scatter * bars
    if color is not None:
        obj = _color(obj, color)
    return _finish(obj, title=title, logx=logx, logy=logy, xlabel=xl, ylabel=yl, padding=_PAD)


def curve(x, y, label: str | None = None, dashed: bool = False, xlabel: str | None = None,
          ylabel: str | None = None, title: str = "", logx: bool = False, logy: bool = False,
          color: str | None = None):
    """A line through (x, y), e.g. a theory prediction; ``dashed=True`` draws it dashed.
    ``x``, ``y`` as in :func:`points`; non-finite points are dropped."""
    xd, yd, xl, yl = _dims(x, y, xlabel, ylabel, label)
    xv, yv = _values(x), _values(y)
    if xv.shape != yv.shape:
        raise ValueError(f"x and y differ in size: {xv.size} != {yv.size}")
    keep = np.isfinite(xv) & np.isfinite(yv)
    c = hv.Curve((xv[keep], yv[keep]), xd, yd, **({"label": label} if label else {}))
    if dashed:
        c = _dashed(c)
    if color is not None:
        c = _color(c, color)
    return _finish(c, title=title, logx=logx, logy=logy, xlabel=xl, ylabel=yl)


def _axis_labels(items):
    """Axis labels of the first item: its xlabel/ylabel options, else its dimensions'."""
    for it in items:
        el = next(iter(it.traverse(lambda e: e, [hv.Element])), None)
        if el is None or not (el.kdims and el.vdims):
            continue
        opts = {}
        for b in _backends():
            opts = {**_custom(b, it, "plot"), **opts}
        return (opts.get("xlabel") or el.kdims[0].pprint_label,
                opts.get("ylabel") or el.vdims[0].pprint_label)
    return None, None


def overlay(*items, title: str = "", xlabel: str | None = None, ylabel: str | None = None,
            logx: bool = False, logy: bool = False, legend: bool = True):
    """Several series (:func:`points`, :func:`curve`, any helper's figure) on one pair of axes,
    with a legend of their labels (if there are two or more: bokeh shows none for a single
    series, so neither backend does), one ``title`` and log axes as asked. ``None`` items and
    items without any point (e.g. all NaN) are skipped; axis labels default to those of the
    first item. Each series (an item, or a line of a figure with colour dims) without a colour
    of its own gets the next colour of the default cycle, the same for its points and error
    bars. The items are not modified."""
    series = [it.map(lambda e: e.clone(), clone=True) for it in items if it is not None]
    if not series:
        raise ValueError("overlay() needs at least one item")
    # series without any (finite) point: matplotlib leaves them out of the legend, bokeh not
    full = [it for it in series if any(len(e) for e in it.traverse(lambda e: e, [hv.Element]))]
    series = full or series[:1]
    series = _colour_series(series)
    dx, dy = _axis_labels(series)
    obj = reduce(lambda a, b: a * b, series)
    if not isinstance(obj, hv.Overlay):
        obj = hv.Overlay([obj])
    return _finish(obj, title=title, xlabel=xlabel or dx, ylabel=ylabel or dy, logx=logx,
                   logy=logy, legend=legend, padding=_PAD)


# ---- rendering

def _axes_description(fig) -> list[dict]:
    out = []
    for ax in fig.axes:
        leg = ax.get_legend()
        out.append({
            "xscale": ax.get_xscale(), "yscale": ax.get_yscale(), "title": ax.get_title(),
            "xlabel": ax.get_xlabel(), "ylabel": ax.get_ylabel(),
            "legend": [t.get_text() for t in leg.get_texts()] if leg is not None else [],
            "linestyles": sorted({ln.get_linestyle() for ln in ax.get_lines()}),
        })
    return out


def _tidy_log_ticks(fig) -> None:
    """No minor tick labels on log axes that show two or more powers of ten (matplotlib
    otherwise labels minor ticks of short log ranges, which overlap)."""
    from matplotlib.ticker import NullFormatter

    for ax in fig.axes:
        for axis, scale in ((ax.xaxis, ax.get_xscale()), (ax.yaxis, ax.get_yscale())):
            if scale != "log":
                continue
            lo, hi = sorted(axis.get_view_interval())
            if lo > 0 and np.floor(np.log10(hi) + 1e-9) - np.ceil(np.log10(lo) - 1e-9) >= 1:
                axis.set_minor_formatter(NullFormatter())


def _fix_semilog_aspect(plot) -> None:
    """HoloViews' matplotlib plots turn a numeric ``aspect`` into a data ratio measuring log
    axes in natural-log units, matplotlib in log10 units: with one log axis the figure comes
    out ln(10) too tall (log x) or too flat (log y). Rescale that data ratio."""
    ax = getattr(plot, "handles", {}).get("axis")
    aspect = getattr(plot, "aspect", None)
    logx, logy = bool(getattr(plot, "logx", False)), bool(getattr(plot, "logy", False))
    if (ax is None or logx == logy or getattr(plot, "data_aspect", None)
            or not (aspect == "square" or isinstance(aspect, (int, float)))):
        return
    ratio = ax.get_aspect()
    if isinstance(ratio, (int, float)):
        ax.set_aspect(ratio / np.log(10) if logx else ratio * np.log(10))


def _save_png(obj, path: str) -> None:
    """Render with matplotlib and write the figure itself, with its axes description."""
    renderer = hv.renderer("matplotlib")
    plot = renderer.get_plot(obj)
    fig = plot.state
    extra = [a for arts in plot.traverse(lambda p: p.handles.get("bbox_extra_artists"))
             if arts for a in arts]
    meta = {PNG_AXES_KEY: json.dumps(_axes_description(fig))}
    _fix_semilog_aspect(plot)
    _tidy_log_ticks(fig)
    fig.savefig(path, format="png", dpi=renderer.dpi, bbox_inches="tight",
                bbox_extra_artists=extra or None, facecolor=fig.get_facecolor(),
                edgecolor=fig.get_edgecolor(), metadata=meta)


def save(obj, path: str) -> str:
    """Render ``obj`` to ``path``: .html via bokeh (self-contained: bokeh's resources inline, so
    the page opens offline), .png (and any other suffix) via matplotlib,
    with the options of ``obj`` for that backend (completed from the other backend's, see the
    module docstring). The current HoloViews backend is left as it was. Returns the path."""
    path = str(path)
    backend = "bokeh" if path.endswith(".html") else "matplotlib"
    current = hv.Store.current_backend
    try:
        hv.renderer(backend)  # loads the backend if needed (keeps the current one)
        target = _for_backend(obj, backend)
        if path.endswith(".png"):
            _save_png(target, path)
        elif path.endswith(".html"):  # bokeh's JavaScript embedded: the page opens offline
            hv.save(target, path, backend=backend, resources="inline")
        else:
            hv.save(target, path, backend=backend)
    finally:
        if hv.Store.current_backend != current and current in hv.Store.renderers:
            hv.Store.set_current_backend(current)
    return path


def save_both(obj, stem) -> list[str]:
    """Write ``stem.png`` (matplotlib) and ``stem.html`` (bokeh); returns both paths."""
    stem = str(stem)
    for suffix in (".png", ".html"):
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
    return [save(obj, stem + ".png"), save(obj, stem + ".html")]


def png_axes(path) -> list[dict]:
    """The axes description :func:`save` stored in a PNG (empty list if there is none)."""
    from PIL import Image

    with Image.open(path) as im:
        text = dict(getattr(im, "text", {}) or {})
    raw = text.get(PNG_AXES_KEY)
    return json.loads(raw) if raw else []

