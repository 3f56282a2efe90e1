"""The paper job end to end at the tiny scale: real sweep on a LocalCluster, analyses from the
catalog, theory, figures rendered to PNG, summary written."""

from __future__ import annotations

import json

import pytest
from granxr.analyses import theory as th

from granxr.cli import main


def test_paper_job_tiny(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["paper", "--scale", "tiny", "--catalog", str(tmp_path / "cat"), "--out", str(out),
                 "--workers", "2"]) == 0
    text = capsys.readouterr().out
    assert "periodic boundaries" in text and "random heating" in text
    summary = json.loads((out / "summary.json").read_text())
    # equation of state of every periodic elastic run within 3 % of Henderson
    for row in summary["periodic"]:
        assert row["Z"] == pytest.approx(float(th.z_henderson(0.3)), rel=0.03)
        assert row["collision_rate"] == pytest.approx(summary["theory"]["enskog_rate"], rel=0.08)
        assert row["D"] > 0 and row["tau_r"] > 0
    for row in summary["escape"] + summary["radii"]:
        assert row["D"] > 0 and row.get("D_common", 1.0) > 0
    # the parameter-free prediction of the release from rest from the equilibrium releases' VACF
    lg = summary["langevin"]
    assert 0 <= lg["vacf_prediction_rms_dev"] < 1 and lg["v2_standard_error_rms"] > 0
    # v2(inf) grows with the heating strength, sub-linearly (paper: exponent 2/3); the energy
    # balance v2 = eta0^2 tau_c / P gives P of order the paper's 0.145 for acetate
    for fit in summary["heating"]["power_law"].values():
        assert 0.4 < fit["exponent"] < 0.95
    assert 0.05 < summary["heating"]["P"]["0.87"] < 0.3
    # second stage: heated tracers at the kick strength that gives v_b^2 ~ 25
    hr = summary["heated_radii"]
    assert [r["R_s"] for r in hr] == [0.5, 1.5]
    for r in hr:
        assert r["D"] > 0 and 10 < r["v2_b"] < 60 and r["eta0_sq"] > 0
    pngs = [p for p in summary["figures"]]
    assert len(pngs) >= 9
    for p in pngs:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    # a second call reuses every run
    assert main(["paper", "--scale", "tiny", "--catalog", str(tmp_path / "cat"), "--out", str(out),
                 "--no-figures", "--workers", "1"]) == 0
