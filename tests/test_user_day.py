"""A user's day (issue 24): a field the run does not read is named with the reason, in one line,
on the command line and in Python."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import granxr
from granxr.catalog.keys import UnusedFieldWarning, unread
from granxr.scene import Scene

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "catalog" / "scenes" / "quickstart.toml"


def test_unread_fields_say_why():
    s = Scene.from_toml(QUICK)
    assert unread(s) == []
    why = unread(s.with_overrides({"protocol.trajectories": 10, "time_step.contact_time": 0.001}))
    assert why == ["protocol.trajectories is ignored: protocol.kind = 'stationary' reads only kind",
                   "[time_step] is ignored: simulator 'event-driven' does not read it"]
    assert unread(s.with_overrides({"time_step.contact_time": 0.001}), "time-step") == []


def test_the_cli_warns_in_one_line(tmp_path):
    over = {"run.duration": 1.0, "run.equilibrate": 0.0}
    args = [a for k, v in over.items() for a in ("--set", f"{k}={v}")]
    out = subprocess.run([sys.executable, "-m", "granxr.cli", "run", str(QUICK), "--set", "protocol.trajectories=10",
                          *args, "--catalog", str(tmp_path), "-q"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert out.stderr.strip().splitlines() == [
        "granxr: warning: protocol.trajectories is ignored: protocol.kind = 'stationary' reads only kind"]
    s = Scene.from_toml(QUICK).with_overrides({**over, "protocol.trajectories": 10})
    with pytest.warns(UnusedFieldWarning, match="protocol.trajectories is ignored"):
        ds = granxr.simulate(s, catalog=tmp_path)  # the same run (the key leaves the field out)
    assert ds.attrs["key"] == Scene.from_toml(QUICK).with_overrides(over).key
