"""Every claim states whether its scale resolves what its rule tests (``resolved``), and the
rules flip when the data cross their thresholds.

The committed summaries of ``granxr paper --scale quick`` and ``--scale full``
(``docs/paper-quick.json``, ``docs/paper-full.json``, written by the job) are decided again from
their stored numbers by the current rules: the verdicts and powers are the stored ones, and
every claim whose verdict differs between the two scales is unresolved at the quick scale."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from granxr.study import claims as cl

DOCS = Path(__file__).resolve().parents[1] / "docs"


def decided(name):
    s = cl.read_summary(DOCS / name)
    again = cl.claims({k: v for k, v in s.items() if k not in ("claims", "causes")})
    return s, {c["id"]: c for c in again}


def test_a_verdict_that_changes_with_scale_is_unresolved_at_the_quick_scale():
    (sq, q), (sf, f) = decided("paper-quick.json"), decided("paper-full.json")
    assert sq["scale"] == "quick" and sf["scale"] == "full"
    for stored, again in ((sq, q), (sf, f)):
        for c in stored["claims"]:
            assert (again[c["id"]]["verdict"], again[c["id"]]["resolved"]) == (c["verdict"], c["resolved"]), c["id"]
    flips = [cid for cid in cl.CLAIM_IDS if q[cid]["verdict"] != f[cid]["verdict"]]
    assert flips, "the quick scale decides everything the full scale does"
    assert [cid for cid in flips if q[cid]["resolved"]] == []
    # the full scale decides the walls and D1D2, and leaves nothing undecided that it resolves
    assert f["R2_wall"]["verdict"] != "undecided" and f["D1D2"]["verdict"] != "undecided"
    assert f["R2_wall"]["resolution"] < 0.02  # a 2 % change at 2 sigma, end to end


def _trend_claim(rel, err, p, end_z, n=5):
    t = {"slope": rel, "slope_err": err, "p": p, "rel_change": rel, "rel_change_err": err, "n": n, "end_z": end_z}
    return {"id": "perio", "numbers": {"trend": t}}


@pytest.mark.parametrize("rel, err, p, end_z, resolved", [
    (0.00, 0.01, 0.9, 0.1, True),    # excludes a 5 % change
    (0.00, 0.04, 0.9, 0.1, False),   # 2 sigma = 8 %: cannot exclude 5 %
    (0.30, 0.04, 0.001, 6.0, True),  # detects the 30 % it sees
    (0.12, 0.04, 0.2, 2.5, False),   # sees 12 %, neither detects it nor excludes 5 %
])
def test_trend_power_flips_at_the_rules_thresholds(rel, err, p, end_z, resolved):
    pw = cl.power("perio", {}, _trend_claim(rel, err, p, end_z))
    assert pw["resolved"] is resolved
    assert pw["resolution"] == pytest.approx(2 * err)


def _walls(slope, err):
    rows = []
    for L in (20.0, 30.0, 40.0, 60.0, 120.0):
        D = 1.8 * (1 + slope * (L - 20) / 100)
        rows.append({"box": L, "D": D, "D_err": err * D, "window": [1.0, 2.0], "region": 2.5, "margin": 1.0,
                     "trajectories": 50000, "exited": 0.0, "phi_centre": 0.3, "D_rel_centre": 1.0,
                     "D_rel_centre_err": 0.01})
    return {"walls": rows}


def test_r2_wall_flips_with_the_walls_trend():
    flat = cl.claims(_walls(0.0, 0.003))
    c = {x["id"]: x for x in flat}["R2_wall"]
    assert c["verdict"] == "agrees" and c["resolved"] and c["numbers"]["resolution"] < 0.02
    c = {x["id"]: x for x in cl.claims(_walls(0.10, 0.003))}["R2_wall"]
    assert c["verdict"] == "disagrees" and c["resolved"]
    assert c["cause"] == "walls-bulk-density"  # D / D_Enskog(centre) flat: the density accounts for it
    c = {x["id"]: x for x in cl.claims(_walls(0.02, 0.03))}["R2_wall"]
    assert c["verdict"] == "undecided" and not c["resolved"]


def _d1d2(split, walls, ideal, err=0.1):
    return {"D1D2": [{"box": L, "D1": 7.0, "D1_err": 0.1, "D2": 7.0 - split, "D2_err": 0.1, "split": split,
                      "split_err": err, "split_ideal": ideal, "split_ideal_err": err, "walls_split": walls,
                      "walls_split_err": err, "walls_D1": walls / 2, "walls_D1_err": err, "walls_D2": -walls / 2,
                      "walls_D2_err": err} for L in (20.0, 40.0, 60.0)]}


@pytest.mark.parametrize("split, walls, ideal, verdict", [
    (6.0, 2.0, 3.0, "agrees"),      # above the walkers' and the walled gas' at every L
    (3.1, 2.0, 3.0, "disagrees"),   # the walkers' finite-N splitting
    (6.0, 6.1, 3.0, "disagrees"),   # no more than between walls
])
def test_d1d2_flips_with_its_null_and_the_walled_control(split, walls, ideal, verdict):
    c = {x["id"]: x for x in cl.claims(_d1d2(split, walls, ideal))}["D1D2"]
    assert c["verdict"] == verdict
    assert all(math.isfinite(z) for z in c["numbers"]["z_null"] + c["numbers"]["z_walls"])
    mixed = _d1d2(split, walls, ideal)
    mixed["D1D2"][1].update(split=ideal + 0.05)  # one box at the walkers' value: neither rule holds everywhere
    if verdict == "agrees":
        assert {x["id"]: x for x in cl.claims(mixed)}["D1D2"]["verdict"] == "undecided"
