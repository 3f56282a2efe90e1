"""The paper job end to end at the tiny scale: real sweep on a LocalCluster, analyses from the
catalog, theory, a verdict per claim, figures rendered to PNG and HTML, summary written; a second
call computes nothing."""

from __future__ import annotations

import json
import math

import pytest
from granxr.analyses import claims as cl
from granxr.analyses import theory as th

from granxr.cli import main


def test_paper_job_tiny(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["paper", "--scale", "tiny", "--catalog", str(tmp_path / "cat"), "--out", str(out),
                 "--workers", "2"]) == 0
    text = capsys.readouterr().out
    assert "verdicts on the paper's claims" in text and "periodic boundaries" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"]["computed"] > 0
    # equation of state and collision rate of every periodic elastic run (means over seeds)
    for row in summary["periodic"]:
        assert row["Z"] == pytest.approx(float(th.z_henderson(0.3)), rel=0.03)
        assert row["collision_rate"] == pytest.approx(summary["theory"]["enskog_rate"], rel=0.08)
        assert row["seeds"] == 2 and row["D_err"] > 0 and row["D"] > 0
        # Green-Kubo: tau_int = int C dt = 2 D / <v^2> (D of the same runs' short window; 30 %)
        assert row["tau_int"] == pytest.approx(2 * row["D_common"] / 25.0, rel=0.3)
    # the paper's nu~ checkpoint at R_s = R_b (equipartition: v_s = v_b): -0.274, 3.65 collisions
    assert summary["nu_equal"]["nu_uniform"] == pytest.approx(-0.274, abs=0.002)
    # heated tracers: the bath keeps v_b^2 ~ 25 over the releases (the protocol fix) and the
    # release speeds come from the heated state (stationary heated runs with the tracer)
    for r in summary["heated_radii"]:
        assert r["v2_b"] == pytest.approx(25.0, rel=0.25)
        assert r["v2_release"] > 0
    # a verdict per claim, schema and ids as documented
    claims = summary["claims"]
    assert [c["id"] for c in claims] == list(cl.CLAIM_IDS)
    for c in claims:
        assert set(c) == {"id", "paper", "measured", "verdict", "why", "numbers"}
        assert c["verdict"] in cl.VERDICTS and c["paper"] and c["measured"] and c["why"]
    assert "verdict" in (out / "summary.txt").read_text()
    # every figure as PNG and HTML
    pngs = summary["figures"]
    assert len(pngs) >= 20
    for p in pngs:
        with open(p, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
        assert (out / (p.rsplit("/", 1)[1][:-4] + ".html")).stat().st_size > 1000
    # a second call reuses every run and gives the same numbers
    assert main(["paper", "--scale", "tiny", "--catalog", str(tmp_path / "cat"), "--out", str(out),
                 "--no-figures", "--workers", "1"]) == 0
    again = json.loads((out / "summary.json").read_text())
    assert again["runs"]["computed"] == 0
    assert again["runs"]["reused"] == summary["runs"]["computed"] + summary["runs"]["reused"]
    assert again["periodic"][0]["D"] == summary["periodic"][0]["D"]
    assert not math.isnan(again["periodic"][0]["D"])
