"""Accessor facade (Dataset and DataTree) and hvplot figures rendered to PNG / HTML."""

from __future__ import annotations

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
    text = path.read_text()
    assert len(text) > 1000 and "<html" in text.lower()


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
