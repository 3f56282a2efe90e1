"""Accessor facade (Dataset and DataTree) and hvplot figures rendered to PNG / HTML: the saved
files are read back (PNG: the matplotlib axes description ``save`` stores in a tEXt chunk; HTML:
the bokeh document) to check axes scales, title, labels and legend agree in both backends."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import granxr.analyses as A
import numpy as np
import pytest
import xarray as xr
from granxr.analyses import testing

import granxr.accessor  # noqa: F401  (registers .gran)

PNG = b"\x89PNG\r\n\x1a\n"


def _ds(seed=0, T=100, N=12, L=10.0):
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(T, N, 2))
    pos = L / 2 + np.cumsum(v, 0) * 0.05
    return testing.stationary(pos, v, dt=0.05, box=L, species=["s"] + ["b"] * (N - 1),
                              collisions=np.arange(T) * 3)


def test_accessor_delegates():
    ds = _ds()
    xr.testing.assert_identical(ds.gran.msd(), A.msd(ds))
    xr.testing.assert_identical(ds.gran.msd(species="s"), A.msd(ds, species="s"))
    xr.testing.assert_identical(ds.gran.vacf(), A.vacf(ds))
    xr.testing.assert_identical(ds.gran.vacf_integral(), A.vacf_integral(A.vacf(ds)))
    xr.testing.assert_identical(ds.gran.inertia(), A.inertia(ds))
    xr.testing.assert_identical(ds.gran.diffusion_tensor(), A.diffusion_tensor(ds))
    xr.testing.assert_identical(ds.gran.angular_momentum(), A.angular_momentum(ds))
    xr.testing.assert_identical(ds.gran.collision_frequency(), A.collision_frequency(ds))
    xr.testing.assert_identical(ds.gran.diffusion(), A.diffusion(ds))
    xr.testing.assert_identical(ds.gran.v2(), A.v2(ds))
    xr.testing.assert_identical(ds.gran.relaxation_time(), A.relaxation_time(ds))
    assert ds.gran.validate() is ds


def test_datatree_accessor_maps_over_runs():
    tree = xr.DataTree.from_dict({"/periodic/L10": _ds(1), "/periodic/L20": _ds(2, L=20.0)})
    out = tree.gran.msd()
    assert isinstance(out, xr.DataTree)
    xr.testing.assert_identical(out["periodic/L10"].to_dataset()["msd"], A.msd(_ds(1)))
    d = tree.gran.diffusion()
    assert float(d["periodic/L20"]["D"]) == float(A.diffusion(_ds(2, L=20.0))["D"])


def _check_png(path):
    data = path.read_bytes()
    assert len(data) > 1000 and data[:8] == PNG


def _check_html(path):
    import re

    text = path.read_text()
    assert len(text) > 1000 and "<html" in text.lower()
    # offline: bokeh's JavaScript is in the page, no script is loaded from elsewhere
    assert not re.search(r"<script[^>]+src=[\"']https?://", text), "the page loads scripts from the network"
    assert "Bokeh" in text and len(text) > 200_000


@pytest.mark.parametrize("what", ["msd", "vacf", "vacf_integral", "v2", "inertia",
                                  "diffusion_tensor", "angular_momentum"])
def test_figures_render(tmp_path, what):
    from granxr.analyses import plot

    ds = _ds()
    obj = getattr(ds.gran, "plot_" + what)()
    _check_png(tmp_path.joinpath(what + ".png") if plot.save(obj, tmp_path / f"{what}.png") else None)
    plot.save(obj, tmp_path / f"{what}.html")
    _check_html(tmp_path / f"{what}.html")


def test_sweep_figures(tmp_path):
    from granxr.analyses import plot

    sw = xr.concat([_ds(3), _ds(4, L=20.0)], "box").assign_coords(box=[10.0, 20.0])
    m = A.msd(sw)
    obj = plot.msd(m)
    plot.save(obj, tmp_path / "msd_sweep.png")
    _check_png(tmp_path / "msd_sweep.png")
    d = A.diffusion(sw)
    plot.save(plot.diffusion(d), tmp_path / "D.png")
    _check_png(tmp_path / "D.png")
    plot.save(plot.v2(A.v2(sw), A.langevin_fit(A.v2(sw))), tmp_path / "v2.html")
    _check_html(tmp_path / "v2.html")


def test_import_is_light():
    import subprocess
    import sys

    code = ("import sys, granxr.accessor, granxr.analyses; "
            "print(sorted(m for m in ('numba', 'hvplot', 'holoviews', 'dask', 'bokeh') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


# ---- reading saved figures back

def _png_axes(path):
    """Axes description stored by ``plot.save`` in the PNG (read with PIL, not with granxr)."""
    from PIL import Image

    with Image.open(path) as im:
        return json.loads(im.text["granxr:axes"])


def _bokeh_figures(path):
    """Per bokeh Figure in a saved HTML file: scales, axis types/labels, title, legend, dashes."""
    html = open(path).read()
    docs = [json.loads(s) for s in
            re.findall(r'<script type="application/json"[^>]*>(.*?)</script>', html, re.S)]
    objs = {}

    def walk(o):
        if isinstance(o, dict):
            if o.get("type") == "object" and "id" in o and "attributes" in o:
                objs[o["id"]] = o
            for v in o.values():
                walk(v)
        elif isinstance(o, list):
            for v in o:
                walk(v)

    walk(docs)

    def get(ref):
        return objs.get(ref.get("id"), ref) if isinstance(ref, dict) else {}

    out = []
    for o in list(objs.values()):
        if o.get("name") != "Figure":
            continue
        a = o["attributes"]
        legend = []
        for side in ("right", "center", "left", "above", "below"):
            for m in a.get(side, []):
                m = get(m)
                if m.get("name") == "Legend":
                    for it in m["attributes"].get("items", []):
                        label = get(it).get("attributes", {}).get("label", {})
                        legend.append(label.get("value") if isinstance(label, dict) else label)
        dashes = set()
        for r in a.get("renderers", []):
            glyph = get(get(r).get("attributes", {}).get("glyph", {}))
            if glyph.get("name") == "Line":
                dashes.add("dashed" if glyph["attributes"].get("line_dash") else "solid")
        xaxis, yaxis = (get(a[k][0]) if a.get(k) else {} for k in ("below", "left"))
        out.append({
            "xscale": get(a.get("x_scale", {})).get("name"), "yscale": get(a.get("y_scale", {})).get("name"),
            "xaxis": xaxis.get("name"), "yaxis": yaxis.get("name"),
            "xlabel": xaxis.get("attributes", {}).get("axis_label"),
            "ylabel": yaxis.get("attributes", {}).get("axis_label"),
            "title": get(a.get("title", {})).get("attributes", {}).get("text"),
            "legend": legend, "dashes": dashes,
        })
    return out


_SCALE = {"log": "LogScale", "linear": "LinearScale"}


def _check_same(png, html, logx, logy, title):
    """The PNG (matplotlib) and HTML (bokeh) figures show the same axes, title, labels, legend."""
    (ax,), (fig,) = _png_axes(png), _bokeh_figures(html)
    assert (ax["xscale"], ax["yscale"]) == ("log" if logx else "linear", "log" if logy else "linear")
    assert (fig["xscale"], fig["yscale"]) == (_SCALE[ax["xscale"]], _SCALE[ax["yscale"]])
    assert fig["xaxis"] == ("LogAxis" if logx else "LinearAxis")
    assert fig["yaxis"] == ("LogAxis" if logy else "LinearAxis")
    assert ax["title"] == fig["title"] == title
    assert ax["xlabel"] == fig["xlabel"] and ax["ylabel"] == fig["ylabel"]
    assert ax["legend"] == fig["legend"]
    return ax, fig


# ---- the first plot built in a process keeps its options (bug: linear axes, no title in PNG)

_FRESH = """
import sys
import numpy as np, xarray as xr
{pre}
from granxr.analyses import plot
{post}
lag = np.arange(0, 50) * 0.1
da = xr.DataArray(np.arange(50.) ** 1.5, dims="lag", coords={{"lag": lag}}, name="msd")
obj = plot.msd(da)
print(plot.save(obj, sys.argv[1] + ".png"), plot.save(obj, sys.argv[1] + ".html"))
"""


@pytest.mark.parametrize("first", ["default", "matplotlib-current", "matplotlib-imported-first"])
def test_first_plot_in_fresh_process_keeps_log_axes_and_title(tmp_path, first):
    pre = "import holoviews as hv; hv.extension('matplotlib')" if first == "matplotlib-imported-first" else ""
    post = "plot.hv.Store.set_current_backend('matplotlib')" if first == "matplotlib-current" else ""
    stem = str(tmp_path / "msd")
    out = subprocess.run([sys.executable, "-c", _FRESH.format(pre=pre, post=post), stem],
                         capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-3000:]
    axes = _png_axes(stem + ".png")
    assert len(axes) == 1
    assert axes[0]["xscale"] == "log" and axes[0]["yscale"] == "log"
    assert axes[0]["title"] == "mean square displacement"
    (fig,) = _bokeh_figures(stem + ".html")
    assert fig["xscale"] == fig["yscale"] == "LogScale" and fig["xaxis"] == fig["yaxis"] == "LogAxis"
    assert fig["title"] == "mean square displacement"
    _check_same(stem + ".png", stem + ".html", True, True, "mean square displacement")


# ---- every helper: same figure in PNG and HTML, with the given title

def _sweep():
    return xr.concat([_ds(3), _ds(4, L=20.0)], "box").assign_coords(box=[10.0, 20.0])


def _figure(what):
    """(object, logx, logy, legend) for helper ``what``; title is "Fig. <what>"."""
    from granxr.analyses import plot

    t = f"Fig. {what}"
    sw = _sweep()
    L = np.array([10.0, 20.0, 40.0, np.nan, 80.0])
    D = np.array([0.1, 0.12, np.nan, 0.2, 0.15])
    E = np.array([0.01, np.nan, 0.01, 0.01, 0.02])
    if what == "msd":
        return plot.msd(A.msd(sw), title=t), True, True, ["10", "20"]
    if what == "msd_over_t":
        return plot.msd_over_t(A.msd(sw), title=t), True, False, ["10", "20"]
    if what == "vacf":
        return plot.vacf(A.vacf(_ds()), logx=True, title=t), True, False, []
    if what == "vacf_integral":
        return plot.vacf_integral(A.vacf_integral(A.vacf(_ds())), title=t), False, False, []
    if what == "v2":
        v = A.v2(_ds())
        return plot.v2(v, A.langevin_fit(v), title=t), False, False, ["simulation", "Langevin fit"]
    if what == "inertia":
        return plot.inertia(A.inertia(_ds()), title=t), False, False, ["lambda_n", "lambda_p"]
    if what == "diffusion_tensor":
        return plot.diffusion_tensor(A.diffusion_tensor(_ds()), title=t), False, False, ["D1", "D2"]
    if what == "angular_momentum":
        return plot.angular_momentum(A.angular_momentum(_ds()), title=t), False, False, []
    if what == "diffusion":
        return plot.diffusion(A.diffusion(sw), title=t), False, False, []
    if what == "points":
        return plot.points(L, D, E, label="periodic", xlabel="L", ylabel="D", title=t, logx=True), True, False, ["periodic"]
    if what == "curve":
        return plot.curve(L, D, "theory", dashed=True, xlabel="L", ylabel="D", title=t, logy=True), False, True, []
    if what == "overlay":
        obj = plot.overlay(plot.points(L, D, E, label="periodic", xlabel="L", ylabel="D"),
                           plot.points(L, D * 0.8, E, label="reflecting", xlabel="L", ylabel="D"),
                           plot.points(L, L * np.nan, E, label="undecided (all NaN)"),
                           None,
                           plot.curve([10, 80], [0.1, 0.1], "theory", dashed=True),
                           title=t, logx=True, logy=True)
        return obj, True, True, ["periodic", "reflecting", "theory"]
    if what == "overlay_single":  # one series: no legend in either backend
        return plot.overlay(plot.curve(L, D, "theory"), title=t), False, False, []
    if what == "msd_single":
        return plot.msd(A.msd(_sweep()).isel(box=[0]), title=t), True, True, []
    raise KeyError(what)


HELPERS = ["msd", "msd_over_t", "vacf", "vacf_integral", "v2", "inertia", "diffusion_tensor",
           "angular_momentum", "diffusion", "points", "curve", "overlay", "overlay_single",
           "msd_single"]


@pytest.mark.parametrize("what", HELPERS)
def test_helpers_png_and_html_agree(tmp_path, what):
    import holoviews as hv
    from granxr.analyses import plot

    obj, logx, logy, legend = _figure(what)
    before = hv.Store.current_backend
    paths = plot.save_both(obj, tmp_path / what)
    assert paths == [str(tmp_path / f"{what}.png"), str(tmp_path / f"{what}.html")]
    assert hv.Store.current_backend == before
    _check_png(tmp_path / f"{what}.png")
    _check_html(tmp_path / f"{what}.html")
    ax, fig = _check_same(*paths, logx, logy, f"Fig. {what}")
    if legend is not None:
        assert ax["legend"] == legend
    assert ax["xlabel"] and ax["ylabel"]
    if what in ("curve", "overlay", "v2"):  # dashed theory / fit curves in both backends
        assert "--" in ax["linestyles"] and "dashed" in fig["dashes"]
    assert plot.png_axes(paths[0]) == _png_axes(paths[0])


def test_points_drop_nan_and_colour_bars_like_points():
    import holoviews as hv
    from granxr.analyses import plot

    x = xr.DataArray([1.0, 2.0, np.nan, 4.0], attrs={"long_name": "box side", "units": "length"})
    p = plot.points(x, [1.0, np.nan, 3.0, 4.0], [0.1, 0.1, 0.1, np.nan])
    scatter, bars = p.get(0), p.get(1)
    assert isinstance(scatter, hv.Scatter) and isinstance(bars, hv.ErrorBars)
    np.testing.assert_array_equal(scatter.dimension_values(0), [1.0, 4.0])
    np.testing.assert_array_equal(bars.dimension_values(2), [0.1, 0.0])
    assert scatter.kdims[0].label == "box side (length)"
    assert isinstance(plot.points([1, 2], [3, 4]), hv.Scatter)
    # a series label equal to an axis label (HoloViews' matplotlib backend would read it as a column)
    same = plot.overlay(plot.points([1, 2], [3, 4], [1, 1], label="D", xlabel="L", ylabel="D"),
                        plot.curve([1, 2], [3, 4], "L", xlabel="L", ylabel="D"), title="labels")
    hv.render(same, backend="matplotlib")
    hv.render(same, backend="bokeh")
    o = plot.overlay(plot.points([1, 2], [3, 4], [1, 1], label="a"),
                     plot.points([1, 2], [5, 6], [1, 1], label="b"), plot.curve([1, 2], [1, 1], "c"))
    colours = []
    for item in (o.get(0), o.get(2), o.get(4)):
        for backend in ("bokeh", "matplotlib"):
            style = item.opts.get("style", backend=backend).kwargs
            colours.append(style.get("color") or style.get("edgecolor"))
    bars = o.get(1).opts.get("style", backend="matplotlib").kwargs["edgecolor"]
    assert bars == colours[0] and len(set(colours[::2])) == 3


def test_msd_over_t_values_and_dims():
    from granxr.analyses import plot

    m = A.msd(_sweep())
    obj = plot.msd_over_t(m)
    assert len(obj) == 2  # one line per box
    curve = obj.values()[0]
    lag = m["lag"].values[1:]
    np.testing.assert_allclose(curve.dimension_values(1), m.isel(box=0).values[1:] / (4 * lag))
    assert curve.dimension_values(0).min() > 0


def test_plain_holoviews_options_reach_both_backends(tmp_path):
    """Options set with ``.opts`` (current backend only) are rendered by the other backend too."""
    import holoviews as hv
    from granxr.analyses import plot

    raw = hv.Overlay([hv.Scatter([(1, 2), (10, 30)], "R_s", "D", label="sim"),
                      hv.Curve([(1, 2), (10, 30)], "R_s", "D", label="theory")])
    a = raw.opts(title="bokeh only", logx=True, backend="bokeh")
    _check_same(plot.save(a, tmp_path / "a.png"), plot.save(a, tmp_path / "a.html"), True, False, "bokeh only")
    b = hv.Curve([(1, 2), (10, 30)], "x", "y").opts(title="mpl only", logy=True, linestyle="dashed",
                                                   backend="matplotlib")
    ax, fig = _check_same(*plot.save_both(b, tmp_path / "b"), False, True, "mpl only")
    assert "--" in ax["linestyles"] and fig["dashes"] == {"dashed"}


def test_axis_labels_carry_the_dimensionality_or_the_units(tmp_path):
    """A reduced-unit run's axes name what the quantity is built of; after with_units, its
    physical units (docs/units.md)."""
    from granxr.analyses import plot
    from granxr.units import with_units

    m = _ds().gran.msd()
    for obj, want in ((m, ("lag time (time)", "mean square displacement (length^2)")),
                      (with_units(m, length="3 mm", time="20 ms"), ("lag time (ms)", "mean square displacement (mm^2)"))):
        path = plot.save(plot.msd(obj), tmp_path / "m.png")
        (ax,) = _png_axes(path)
        assert (ax["xlabel"], ax["ylabel"]) == want
        assert "(1)" not in ax["xlabel"] + ax["ylabel"]
