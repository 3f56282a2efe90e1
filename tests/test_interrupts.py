"""Ctrl-C on the command line, with real signals to real processes: `granxr run` and
`granxr sweep` (a dask LocalCluster whose workers ignore Ctrl-C) and `granxr paper` print one line and exit 130,
leave nothing half-written in the catalog or in its `.tmp/`, and keep the runs that completed;
a Ctrl-C after the work is committed changes nothing (the command reports and exits 0)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import granxr

SCENE = """name = "slow"
seed = 1
[system]
box = 60.0
packing_fraction = 0.3
radius = 0.5
[initial]
v2 = 25.0
[run]
equilibrate = 1.0
duration = {duration}
sample_every = 0.5
"""


def _start(args: list[str], cwd: Path) -> subprocess.Popen:
    # a session of its own: the signal goes to its whole process group, as a terminal's Ctrl-C does
    return subprocess.Popen([sys.executable, "-m", "granxr.cli", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_for(pred, proc: subprocess.Popen, timeout: float = 240.0) -> None:
    """Until ``pred()``; a process that ends first, or the timeout, fails with its stderr (and the
    process group is stopped: nothing keeps running after the test)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if pred():
            return
        if proc.poll() is not None:
            raise AssertionError(f"the command ended (exit {proc.returncode}) first: {proc.communicate()[1][-2000:]}")
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGKILL)
    raise AssertionError(f"timed out after {timeout:g} s: {proc.communicate()[1][-2000:]}")


def _ctrl_c(proc: subprocess.Popen) -> tuple[int, str]:
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    return proc.returncode, err


def _in_progress(cat: Path) -> bool:
    return any((cat / ".tmp").glob("*.zarr/zarr.json"))


def _interrupted_cleanly(proc: subprocess.Popen, cat: Path, ready, settle: float) -> granxr.Catalog:
    """Wait until ``ready()``, then Ctrl-C: one line, exit 130, nothing left in ``.tmp`` or broken."""
    _wait_for(ready, proc)
    time.sleep(settle)
    rc, err = _ctrl_c(proc)
    assert rc == 130, err
    assert len(err.strip().splitlines()) == 1 and "interrupted" in err, err
    assert not list((cat / ".tmp").glob("*"))
    c = granxr.Catalog(cat)
    assert len(c.broken) == 0
    return c


def _complete_runs(cat: Path) -> int:
    return len(list((cat / "runs").glob("*.zarr")))


@pytest.mark.xdist_group("ctrl_c_during_run")  # one after the other: each has a core for its run
@pytest.mark.parametrize("simulator", ["event-driven", "time-step"])
def test_ctrl_c_during_run(tmp_path, simulator):
    # The time-step kernel returns objects that numba boxes in Python: a Ctrl-C there surfaced as
    # numba's SystemError before the engines' calls were made interruptible.
    # Long enough that no run ends before the Ctrl-C, on a loaded machine too: the event-driven
    # run covers some 400 time units a CPU-second, the time-step one about 0.5. The store appears
    # with the first block of frames, so the time-step run samples often enough for that to be
    # quick (the event-driven one, sampled so, would write gigabytes)
    duration = 1e5 if simulator == "event-driven" else 2000.0
    (tmp_path / "slow.toml").write_text(f'simulator = "{simulator}"\n' + SCENE.format(duration=duration))
    cat = tmp_path / "cat"
    often = ["--set", "run.sample_every=0.01"] if simulator == "time-step" else []
    proc = _start(["run", "slow.toml", "--catalog", str(cat), "-q", *often], tmp_path)
    c = _interrupted_cleanly(proc, cat, lambda: _in_progress(cat), settle=0.5)
    assert len(c.index) == 0


@pytest.mark.slow
def test_ctrl_c_during_sweep_keeps_the_complete_runs(tmp_path):
    (tmp_path / "slow.toml").write_text(SCENE.format(duration=2.0))
    (tmp_path / "grid.toml").write_text('scene = "slow.toml"\n[grid]\n"seed" = [1, 2, 3, 4, 5, 6, 7, 8]\n'
                                        '"run.duration" = [2.0, 1e5]\n')
    cat = tmp_path / "cat"
    proc = _start(["sweep", "grid.toml", "--catalog", str(cat), "--workers", "2", "-q"], tmp_path)
    # some short runs complete, then a long one is being written
    c = _interrupted_cleanly(proc, cat, lambda: _complete_runs(cat) >= 1 and _in_progress(cat), settle=1.0)
    assert len(c.index) >= 1
    for key in c.index["key"]:
        assert c.open(key).sizes["time"] > 1  # complete runs, readable


@pytest.mark.slow
def test_ctrl_c_during_paper(tmp_path):
    """``granxr paper`` goes through the sweep: Ctrl-C while its first runs are written."""
    cat = tmp_path / "cat"
    proc = _start(["paper", "--scale", "tiny", "--catalog", str(cat), "--no-figures", "-q"], tmp_path)
    c = _interrupted_cleanly(proc, cat, lambda: _in_progress(cat), settle=0.3)
    assert not (cat / "paper" / "tiny" / "summary.json").exists()
    assert all(c.open(key).sizes["time"] > 1 for key in c.index["key"] if "time" in c.open(key).sizes)


def test_ctrl_c_after_the_work_is_committed_changes_nothing(tmp_path):
    script = ("import os, signal, time\nfrom granxr import cli\ncli._done()\n"
              "os.kill(os.getpid(), signal.SIGINT)\ntime.sleep(0.3)\nprint('reported')\n")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "reported", out.stderr
