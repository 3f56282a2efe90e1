"""The paper job end to end at the tiny scale: real sweep on a LocalCluster, analyses from the
catalog, theory, a verdict per claim, figures rendered to PNG and HTML, summary written; a second
call computes nothing."""

from __future__ import annotations

import json
import math

import pytest
from granxr.study import claims as cl
from granxr import theory as th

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
    # the finite-size part: elastic periodic runs without particle frames (kilobytes each), T exact
    # (elastic: the initial <v^2> = 25 kept), D, nu and the predicted slope T/(4 pi rho (D + nu))
    m = 4 / 3 * math.pi * 0.5**3
    fs = summary["finite_size"]
    assert [r["box"] for r in fs] == [10.0, 14.0, 20.0]
    for r in fs:
        assert r["seeds"] == 2 and r["D"] > 0 and r["D_err"] > 0 and r["bytes_per_run"] < 1e6
        assert r["T"] == pytest.approx(m * 25.0 / 2, rel=1e-6) and r["rho"] == pytest.approx(0.3 / math.pi * 4 * m, rel=0.03)
        assert 0.5 < r["nu"] / r["nu_enskog"] < 2 and len(r["k"]) == len(r["nu_k"]) == len(r["S_rel"]) == 3
        assert r["slope"] == pytest.approx(float(th.finite_size_slope(r["T"], r["rho"], r["D"], r["nu"])), rel=1e-9)
        assert all(abs(v - 1) < 0.4 for v in r["S_rel"])  # the elastic gas' equipartition S_perp = T/m
        assert r["cpu_s"] > 0 and r["collisions"] > 0 and "window" in r["tail"]
    # the heated periodic runs' S_perp(k) (frames) against van Noije et al.'s 1 + eta0^2/(2 nu k^2 T/m)
    for r in summary["inelastic_periodic"]:
        assert len(r["S_rel"]) == len(r["S_rel_pred"]) == 3 and r["T_over_m"] > 0
    fnum = {c["id"]: c["numbers"] for c in summary["claims"]}
    assert fnum["finite-size-lnL"]["winner"] in ("lnL", "line", "saturation")
    assert set(fnum["finite-size-lnL"]["models"]) == {"lnL", "line", "saturation"}
    report = (out / "summary.txt").read_text()
    assert "finite-size law" in report and "the data pick" in report and "shear viscosity nu" in report
    # a verdict per claim, schema and ids as documented
    claims = summary["claims"]
    assert [c["id"] for c in claims] == list(cl.CLAIM_IDS)
    for c in claims:
        assert set(c) == {"id", "paper", "measured", "verdict", "why", "numbers", "cause", "resolved", "resolution",
                          "effect", "power_note"}
        assert c["verdict"] in cl.VERDICTS and c["paper"] and c["measured"] and c["why"]
        assert isinstance(c["resolved"], bool) and c["power_note"]
        res, eff = (math.inf if c[k] is None else c[k] for k in ("resolution", "effect"))
        assert c["resolved"] == (res < eff) or c["resolved"]  # a detected effect is resolved too
        assert c["cause"] is None or (c["verdict"] == "disagrees" and c["cause"] in {x["id"] for x in summary["causes"]})
    # the tiny scale resolves little, and says so: the claims at L = 60 cannot be decided at L = 14
    unresolved = [c["id"] for c in claims if not c["resolved"]]
    assert "tau_r" in unresolved and len(unresolved) >= 6
    assert (out / "summary.txt").read_text().count("NOT RESOLVED at this scale") == len(unresolved)
    # the walls at the finite-size boxes: bulk D on the fixed window, the centre's density above
    # the nominal 0.30 and falling with L (the strip the centres cannot enter), the D1D2 control
    walls = summary["walls"]
    assert [r["box"] for r in walls] == [10.0, 14.0, 20.0] and all(r["D"] > 0 and r["trajectories"] > 100 for r in walls)
    phis = [r["phi_centre"] for r in walls]
    assert 0.3 < phis[-1] < phis[0] < 0.37
    assert all(r["window"] == [1.0, 2.0] and r["margin"] == 1.0 for r in walls)
    assert all(math.isfinite(r["walls_split"]) and abs(r["walls_D1"] + r["walls_D2"]) < r["walls_split"]
               for r in summary["D1D2"])  # closed box: I(t) stationary, D1 + D2 ~ 0
    assert math.isfinite(summary["boundary_test"]["z"])
    assert "verdict" in (out / "summary.txt").read_text()
    # every figure as PNG and HTML
    pngs = summary["figures"]
    assert len(pngs) >= 24
    names = {p.rsplit("/", 1)[1] for p in pngs}
    assert {"fig_finite_size_D.png", "fig_vacf_tail.png", "fig_nu_k.png", "fig_heated_S_perp.png"} <= names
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
