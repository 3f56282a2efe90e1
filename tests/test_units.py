"""Units other tools read: every variable and coordinate of granxr's datasets and of the analyses'
results carries CF units that pint parses and a dimensionality over length, time and mass;
pint-xarray quantifies them; :func:`granxr.units.with_units` turns the scene's reduced units
into physical ones with the physics unchanged (D scales as ℓ²/τ). Real runs in real stores."""

from __future__ import annotations

import numpy as np
import pint
import pint_xarray  # noqa: F401 - registers ds.pint
import pytest
import xarray as xr

import granxr
from granxr.units import combine, expression, exponents, with_units

# one worker runs this file: its module fixtures are made once (pytest-xdist, --dist loadgroup)
pytestmark = pytest.mark.xdist_group("test_units")

UREG = pint.UnitRegistry()


def scene(**over) -> granxr.Scene:
    base = {"name": "units", "seed": 3, "system": {"box": 14.0, "packing_fraction": 0.3, "radius": 0.5},
            "run": {"equilibrate": 1.0, "duration": 6.0, "sample_every": 0.05}}
    for k, v in over.items():
        base[k] = v
    return granxr.Scene.model_validate(base)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("units")
    rough = scene(collisions={"normal_restitution": 0.9, "tangential_restitution": 0.4, "friction": 0.3},
                  heating={"eta0_sq": 0.5, "interval": 0.01}, boundary={"kind": "reflecting"})
    escape = scene(system={"box": 14.0, "packing_fraction": 0.2, "radius": 1.0}, tracer={"radius": 1.5},
                   boundary={"kind": "reflecting"}, protocol={"kind": "escape", "trajectories": 4},
                   run={"equilibrate": 0.5, "duration": 6.0, "sample_every": 0.1})
    return {name: granxr.simulate(s, catalog=root) for name, s in
            (("periodic", scene()), ("rough", rough), ("escape", escape))}


def all_labelled(obj):
    """(name, attrs) of every variable and coordinate that carries units."""
    items = obj.variables.items() if isinstance(obj, xr.Dataset) else [(obj.name, obj.variable), *obj.coords.items()]
    return [(str(k), v.attrs) for k, v in items if "units" in v.attrs]


def test_every_variable_and_coordinate_has_units_pint_parses(runs):
    for name, ds in runs.items():
        labelled = dict(all_labelled(ds))
        numeric = {str(k) for k, v in ds.variables.items() if v.dtype.kind in "iuf"}
        assert numeric <= set(labelled), (name, numeric - set(labelled))
        for var, attrs in labelled.items():
            assert UREG.parse_units(attrs["units"]).dimensionless, (name, var)   # reduced: pure numbers
            exponents(attrs["dimensionality"])                                   # and what they are built of
        assert ds.attrs["Conventions"] == "CF-1.11" and ds.attrs["units_system"] == "reduced"
        q = ds.pint.quantify()
        assert str(q["velocity" if "velocity" in ds else "tracer_velocity"].pint.units) == "dimensionless"
    assert runs["periodic"]["velocity"].attrs["dimensionality"] == "length/time"
    assert runs["rough"]["spin"].attrs["dimensionality"] == "1/time"
    assert runs["escape"]["exit_time"].attrs["dimensionality"] == "time"
    # the unit system is stated: lengths in bath diameters (R_b = 0.5) or bath radii (R_b = 1)
    assert "diameter" in runs["periodic"].attrs["length_unit"]
    assert "radius" in runs["escape"].attrs["length_unit"]
    assert "v^2" in runs["periodic"].attrs["time_unit"] and "density" in runs["periodic"].attrs["mass_unit"]


def test_analysis_results_carry_their_dimensionality(runs):
    ds = runs["periodic"]
    want = {"msd": "length^2", "D": "length^2/time", "C": "1", "tau": "time", "L_z": "mass*length^2/time",
            "lambda_n": "mass*length^2", "gamma": "1/time", "v2": "length^2/time^2"}
    got = {"msd": ds.gran.msd(), "D": ds.gran.diffusion()["D"], "C": ds.gran.vacf(),
           "tau": ds.gran.collision_frequency()["tau_c"],
           "L_z": ds.gran.angular_momentum()["L_z"], "lambda_n": ds.gran.inertia()["lambda_n"],
           "v2": runs["escape"].gran.v2(), "gamma": runs["escape"].gran.langevin_fit()["gamma"]}
    for k, da in got.items():
        assert da.attrs["dimensionality"] == want[k], k
        for name, attrs in all_labelled(da):
            UREG.parse_units(attrs["units"])
    assert got["msd"]["lag"].attrs["dimensionality"] == "time"
    got["msd"].pint.quantify()


def test_with_units_rescales_and_keeps_the_physics(runs):
    ds = runs["periodic"]
    ell, tau, mu = 3e-3, 2e-2, 5e-5          # one scene length 3 mm, one time 20 ms, one mass 50 mg
    phys = with_units(ds, length="3 mm", time="20 ms", mass="50 mg")
    assert phys.attrs["units_system"] == "physical" and phys.attrs["box"] == pytest.approx(14.0 * 3)
    assert phys["velocity"].attrs["units"] == "mm/ms" and phys["time"].attrs["units"] == "ms"
    np.testing.assert_allclose(phys["position"].values, ds["position"].values * 3, rtol=1e-15)
    np.testing.assert_allclose(phys["velocity"].values, ds["velocity"].values * 3 / 20, rtol=1e-15)
    np.testing.assert_array_equal(phys["image"].values, ds["image"].values)
    # analyses on the relabelled run give the same physics in the new units
    D, Dp = ds.gran.diffusion()["D"], phys.gran.diffusion()["D"]
    assert Dp.attrs["units"] == "mm^2/ms"
    si = Dp.pint.quantify().pint.to("m^2/s")
    assert float(si.pint.magnitude) == pytest.approx(float(D) * ell**2 / tau, rel=1e-9)
    msd, msdp = ds.gran.msd(), phys.gran.msd()
    np.testing.assert_allclose(msdp.values, msd.values * 9, rtol=1e-9)
    np.testing.assert_allclose(msdp["lag"].values, msd["lag"].values * 20, rtol=1e-12)
    L = ds.gran.angular_momentum()["L_z"]
    Lp = with_units(L, length="3 mm", time="20 ms", mass="50 mg")
    assert Lp.attrs["units"] == "mg*mm^2/ms"
    np.testing.assert_allclose(Lp.pint.quantify().pint.to("kg*m^2/s").pint.magnitude,
                               L.values * mu * ell**2 / tau, rtol=1e-9)
    with pytest.raises(ValueError, match="already in physical units"):
        with_units(phys, length="1 m", time="1 s")


@pytest.mark.parametrize("kw, match", [({"length": "3 s", "time": "1 s"}, "length='3 s' is not a length"),
                                       ({"length": "3 mm", "time": "-1 s"}, "time='-1 s' must be positive"),
                                       ({"length": "three mm", "time": "1 s"}, "length='three mm' is not a quantity")])
def test_with_units_refuses_what_is_not_a_unit(runs, kw, match):
    with pytest.raises(ValueError, match=match):
        with_units(runs["periodic"], **kw)


def test_a_store_written_before_units_opens_labelled(runs, tmp_path):
    """Stores whose attrs say ``units = "length/time"`` (granxr before its unit system) open with
    CF units, dimensionality and the unit system; nothing is rewritten on disk."""
    import zarr

    ds = runs["periodic"]
    cat = granxr.Catalog(tmp_path / "cat")
    key = granxr.simulate(granxr.Scene.model_validate_json(ds.attrs["scene"]), catalog=cat).attrs["key"]
    g = zarr.open_group(cat.path_of(key), mode="r+")
    attrs = dict(g.attrs)
    for k in ("Conventions", "units_system", "length_unit", "time_unit", "mass_unit"):
        attrs.pop(k)
    g.attrs.put(attrs)
    g["velocity"].attrs.update({"units": "length/time"})
    g["velocity"].attrs.pop("dimensionality")
    old = granxr.Catalog(tmp_path / "cat").open(key)
    assert old["velocity"].attrs["units"] == "1" and old["velocity"].attrs["dimensionality"] == "length/time"
    assert old.attrs["units_system"] == "reduced" and "diameter" in old.attrs["length_unit"]
    assert zarr.open_group(cat.path_of(key), mode="r")["velocity"].attrs["units"] == "length/time"


def test_dimensionality_algebra():
    assert exponents("mass*length^2/time") == {"mass": 1, "length": 2, "time": -1}
    assert exponents("1/time^2") == {"time": -2} and exponents("1") == {}
    for e in ("mass*length^2/time", "1/time", "length", "1", "length^2/time^2"):
        assert expression(exponents(e)) == e
    assert combine("length^2", "time", -1) == "length^2/time"
    assert combine("length/time", "length/time") == "length^2/time^2"
    with pytest.raises(ValueError, match="not a dimensionality"):
        exponents("metre/time")
