"""The ``ds.gran`` accessor is a facade: its signatures and docstrings follow the analysis
functions, and this test fails when they drift apart."""

from __future__ import annotations

import inspect
import re

import granxr.analyses as an
import granxr.analyses.plot as pl
import pytest

from granxr.accessor import GranDatasetAccessor, GranDataTreeAccessor

#: accessor methods that compose two analyses: their extra parameters belong to the first step
COMPOSED = {"vacf_integral": an.vacf, "rotation_persistence": an.inertia}


def _public(cls):
    return {n: m for n, m in inspect.getmembers(cls, inspect.isfunction) if not n.startswith("_")}


def _params(fn, skip=1):
    return {p.name: p.default for p in list(inspect.signature(fn).parameters.values())[skip:]}


def _sentence(fn):
    para = inspect.getdoc(fn).split("\n\n")[0].replace("\n", " ")
    m = re.match(r"(.+?(?<!eq)(?<!fig)(?<!Fig)[.;])(\s|$)", para)
    return (m.group(1) if m else para).rstrip(".:;")


ANALYSES = [n for n in _public(GranDatasetAccessor) if hasattr(an, n)]


def test_every_analysis_has_an_accessor_method():
    assert set(an.__all__) - set(ANALYSES) <= {"langevin_v2", "langevin_msd", "heated_free_msd", "power_law"}


@pytest.mark.parametrize("name", ANALYSES)
def test_accessor_signature_follows_the_analysis(name):
    method = getattr(GranDatasetAccessor, name)
    want = _params(getattr(an, name))
    if name in COMPOSED:
        want = {**_params(COMPOSED[name]), **want}
        want.pop("inertia_ds", None)
    assert _params(method) == want, f"ds.gran.{name} drifted from granxr.analyses.{name}"


@pytest.mark.parametrize("name", sorted(_public(GranDatasetAccessor)))
def test_accessor_docstring_comes_from_the_function(name):
    doc = inspect.getdoc(getattr(GranDatasetAccessor, name)) or ""
    if hasattr(an, name):
        fn, ref = getattr(an, name), f"granxr.analyses.{name}"
    elif name.startswith("plot_"):
        fn, ref = getattr(pl, name[5:]), f"granxr.analyses.plot.{name[5:]}"
    else:
        assert doc, f"ds.gran.{name} has no docstring"
        return
    assert " ".join(doc.split()).startswith(" ".join(_sentence(fn).split())), name
    assert ref in doc


@pytest.mark.parametrize("name", sorted(_public(GranDataTreeAccessor)))
def test_tree_accessor_maps_the_dataset_methods(name):
    ds_method = getattr(GranDatasetAccessor, name)
    tree = _params(getattr(GranDataTreeAccessor, name))
    full = _params(ds_method)
    # the tree passes the same keywords through (array-valued ones cannot be shared by runs)
    assert set(tree) <= set(full) and all(full[k] == v for k, v in tree.items()), name
    assert set(full) - set(tree) <= {"c", "c_err"}, name
    assert f"GranDatasetAccessor.{name}" in (inspect.getdoc(getattr(GranDataTreeAccessor, name)) or "")
