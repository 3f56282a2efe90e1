"""Units: the scene's reduced units, written as CF/UDUNITS strings that pint parses.

granxr computes in the units the scene's numbers are written in: a length unit ℓ (with
``system.radius = 0.5``, the paper's choice, one bath disk diameter), a time unit τ (set by the
speeds: ``initial.v2`` is in ℓ²/τ²) and a mass unit μ (set by ``system.density``). Every stored or
computed quantity says how it is built from them in its ``dimensionality`` attr, an expression
over ``length``, ``time`` and ``mass`` such as ``"length^2/time"`` or ``"mass*length^2"``.

Its ``units`` attr is the CF form of that expression in the dataset's unit system:

* ``units_system = "reduced"`` (what granxr writes): pure numbers in ℓ, τ, μ, so ``units = "1"``
  for every quantity (CF's dimensionless unit), and the dataset attrs ``length_unit``,
  ``time_unit`` and ``mass_unit`` say what ℓ, τ and μ are for that scene.
* ``units_system = "physical"`` (after :func:`with_units`, e.g. ``length="3 mm"``: one scene
  length is 3 mm): values rescaled and ``units`` such as ``"mm^2/ms"``, with ``length_unit`` etc.
  the unit symbols.

Either way ``pint.UnitRegistry().parse_units(v.attrs["units"])`` works for every variable and
coordinate, and pint-xarray's ``ds.pint.quantify()`` reads them. CF's standard-name table has no
entries for particles in a simulation box (its ``time`` requires a reference epoch), so granxr
sets none; ``Conventions = "CF-1.11"`` is set on every dataset.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from fractions import Fraction
from typing import Any

BASES = ("length", "time", "mass")
_ORDER = ("mass", "length", "time")  # how expressions and units are written: mass*length^2/time
CONVENTIONS = "CF-1.11"
#: named dimensionless units kept as written (angles in radians)
ANGLES = ("rad",)
#: a base to a power: an integer, or a fraction in parentheses (``time^(1/5)``)
_TERM = re.compile(r"^\s*(length|time|mass)\s*(?:\^\s*(-?\d+|\(\s*-?\d+\s*/\s*\d+\s*\)))?\s*$")


def exponents(expr: str) -> dict[str, Fraction]:
    """``"mass*length^2/time"`` -> ``{"mass": 1, "length": 2, "time": -1}`` (``"1"`` or ``""``: {})."""
    out = {b: Fraction(0) for b in BASES}
    text = expr.replace(" ", "")
    if text in ("", "1"):
        return {}
    top = re.search(r"/(?![^()]*\))", text)  # the first "/" outside a fraction's parentheses
    num, den = (text[:top.start()], text[top.end():]) if top else (text, "")
    for part, sign in ((num, 1), (den, -1)):
        for term in filter(None, part.split("*")):
            if term == "1":
                continue
            m = _TERM.match(term)
            if m is None:
                raise ValueError(f"not a dimensionality over length, time, mass: {expr!r}")
            out[m.group(1)] += sign * Fraction((m.group(2) or "1").strip("() ").replace(" ", ""))
    return {b: e for b, e in out.items() if e}


def _power(e) -> str:
    """An exponent as written: ``2``, or ``(1/5)`` for a fraction."""
    e = Fraction(e)
    return str(e.numerator) if e.denominator == 1 else f"({e})"


def expression(exps: Mapping[str, Fraction | int]) -> str:
    """The canonical expression of exponents (inverse of :func:`exponents`)."""
    ordered = [(b, exps.get(b, 0)) for b in _ORDER]
    num = [b if e == 1 else f"{b}^{_power(e)}" for b, e in ordered if e > 0]
    den = [b if e == -1 else f"{b}^{_power(-e)}" for b, e in ordered if e < 0]
    if not num and not den:
        return "1"
    return ("*".join(num) or "1") + ("/" + "*".join(den) if den else "")


def combine(a: str, b: str, power_b: int = 1) -> str:
    """The dimensionality of ``a * b**power_b``."""
    ea, eb = exponents(a), exponents(b)
    return expression({k: ea.get(k, 0) + power_b * eb.get(k, 0) for k in BASES})


def cf_units(expr: str, symbols: Mapping[str, str] | None = None) -> str:
    """The CF/UDUNITS string of ``expr`` with these unit ``symbols`` (None: reduced, ``"1"``)."""
    exps = exponents(expr)
    if symbols is None or not exps:
        return "1"
    ordered = [(b, exps[b]) for b in _ORDER if b in exps]
    num = [symbols[b] if e == 1 else f"{symbols[b]}^{_power(e)}" for b, e in ordered if e > 0]
    den = [symbols[b] if e == -1 else f"{symbols[b]}^{_power(-e)}" for b, e in ordered if e < 0]
    return ("*".join(num) or "1") + ("/" + "*".join(den) if den else "")


def symbols_of(attrs: Mapping[str, Any] | None) -> dict[str, str] | None:
    """The unit symbols of a dataset's attrs when its system is physical, else None (reduced)."""
    if not attrs or attrs.get("units_system") != "physical":
        return None
    return {b: str(attrs[f"{b}_unit"]) for b in BASES}


def unit_attrs(expr: str, like: Mapping[str, Any] | None = None) -> dict[str, str]:
    """``units`` and ``dimensionality`` of a quantity of ``expr`` in the unit system of a dataset
    with attrs ``like`` (None: reduced)."""
    if expr in ANGLES:  # a plane angle: dimensionless, named (pint and UDUNITS read "rad")
        return {"units": expr, "dimensionality": "1"}
    expr = expression(exponents(expr))
    return {"units": cf_units(expr, symbols_of(like)), "dimensionality": expr}


def system_attrs(scene: Any) -> dict[str, str]:
    """The dataset attrs stating the reduced units of ``scene`` (a granxr Scene)."""
    sys_ = scene.system
    r = float(sys_.radius)
    if r == 0.5:
        length = "one bath disk diameter (system.radius R_b = 0.5)"
    elif r == 1.0:
        length = "one bath disk radius (system.radius R_b = 1)"
    else:
        length = f"the scene's length unit: the bath disk radius R_b is {r:g} of it"
    v2 = float(scene.initial.v2)
    time = (f"the scene's time unit: the initial bath <v^2> is {v2:g} length^2/time^2 "
            "(with heating, the kick strength heating.eta0_sq is in length^2/time^3)")
    law = "rho (4/3) pi R^3" if sys_.mass == "sphere" else "rho pi R^2"
    mass = f"the scene's mass unit: a disk of radius R has mass {law}, rho = system.density = {float(sys_.density):g}"
    return {"Conventions": CONVENTIONS, "units_system": "reduced",
            "length_unit": length, "time_unit": time, "mass_unit": mass}


def _quantity(text: str, base: str) -> tuple[float, str]:
    """``"3 mm"`` -> (3.0, "mm"), checked by pint to be a ``base`` (length, time or mass)."""
    import pint

    ureg = _registry()
    try:
        q = ureg.Quantity(text)
    except (pint.errors.PintError, ValueError, AttributeError, TypeError) as exc:
        raise ValueError(f"{base}={text!r} is not a quantity pint reads (e.g. '3 mm'): {exc}") from None
    if not q.check(f"[{base}]"):
        raise ValueError(f"{base}={text!r} is not a {base} (its dimensionality is {q.dimensionality}, not [{base}])")
    if not q.magnitude > 0:
        raise ValueError(f"{base}={text!r} must be positive")
    return float(q.magnitude), f"{q.units:~}".replace(" ", "")


_UREG: Any = None


def _registry() -> Any:
    global _UREG
    if _UREG is None:
        import pint

        _UREG = pint.UnitRegistry()
    return _UREG


def with_units(obj: Any, length: str, time: str, mass: str = "1 kg") -> Any:
    """``obj`` (a Dataset or DataArray of granxr, reduced units) in physical units: one scene
    length is ``length`` (e.g. ``"3 mm"``), one scene time ``time``, one scene mass ``mass``.

    Each variable and coordinate with a ``dimensionality`` attr is multiplied by its scale
    (``length^2/time``: ℓ²/τ) and labelled (``mm^2/ms``); so is the ``box`` attr or coordinate,
    so that the analyses give the same physics in the new units. Returns a new object.
    """
    import xarray as xr

    if symbols_of(obj.attrs) is not None:
        raise ValueError("this object is already in physical units (attrs units_system = 'physical')")
    scale, symbols = {}, {}
    for base, text in (("length", length), ("time", time), ("mass", mass)):
        scale[base], symbols[base] = _quantity(text, base)
    attrs = {"units_system": "physical", **{f"{b}_unit": symbols[b] for b in BASES},
             "scene_units": ", ".join(f"1 scene {b} = {t}" for b, t in
                                      (("length", length), ("time", time), ("mass", mass)))}

    def factor(expr: str) -> float:
        f = Fraction(1)
        root = 1.0  # the fractional powers (time^(1/5)), in floating point
        for b, e in exponents(expr).items():
            if e.denominator == 1:
                f *= Fraction(scale[b]) ** int(e)
            else:
                root *= float(scale[b]) ** float(e)
        return float(f) * root

    def convert(var: xr.DataArray | xr.Variable) -> Any:
        expr = var.attrs.get("dimensionality")
        if expr is None:
            return var
        f = factor(expr)
        out = var * f if f != 1.0 and var.dtype.kind in "fc" else var.copy()
        out.attrs = {**var.attrs, "units": cf_units(expr, symbols)}
        return out

    if isinstance(obj, xr.DataArray):
        out = convert(obj)
        out = out.assign_coords({k: convert(c.variable) for k, c in obj.coords.items() if "dimensionality" in c.attrs})
        out.attrs.update(attrs)
        if "box" in out.attrs:
            out.attrs["box"] = float(out.attrs["box"]) * scale["length"]
        return out
    ds = obj.copy()
    for name in list(ds.data_vars):
        ds[name] = convert(ds[name])
    ds = ds.assign_coords({k: convert(ds[k].variable) for k in ds.coords if "dimensionality" in ds[k].attrs})
    if "box" in ds.coords and "dimensionality" not in ds["box"].attrs:
        ds = ds.assign_coords(box=ds["box"] * scale["length"])
    ds.attrs.update(attrs)
    if "box" in ds.attrs:
        ds.attrs["box"] = float(ds.attrs["box"]) * scale["length"]
    return ds
