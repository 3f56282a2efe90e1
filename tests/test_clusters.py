"""The cluster recipe (docs/clusters.md) as far as one machine allows: a sweep through
``--scheduler`` on a real dask.distributed LocalCluster, and the recipe's dask-jobqueue SLURM
cluster built from the page's own code (its job script read, no job submitted)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import granxr
from granxr.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_a_sweep_through_an_existing_scheduler(tmp_path, capsys):
    from distributed import LocalCluster

    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scene = "{ROOT / "catalog" / "scenes" / "quickstart.toml"}"\n'
                     '[grid]\n"boundary.kind" = ["periodic", "reflecting"]\n'
                     '[set]\n"system.box" = 10.0\n"run.duration" = 1.0\n"run.equilibrate" = 0.0\n')
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0") as cluster:
        code = main(["sweep", str(sweep), "--scheduler", cluster.scheduler_address, "--catalog",
                     str(tmp_path / "cat")])
    assert code == 0
    assert "dask dashboard: http" in capsys.readouterr().err
    idx = granxr.open_catalog(tmp_path / "cat").index
    assert sorted(idx.boundary) == ["periodic", "reflecting"]


def test_the_slurm_recipe_builds_its_jobs():
    pytest.importorskip("dask_jobqueue")
    page = (ROOT / "docs" / "clusters.md").read_text()
    code = re.search(r"```python\n(.*?)```", page, re.S).group(1)
    ns: dict = {"__name__": "recipe"}
    exec(compile(code, "docs/clusters.md", "exec"), ns)
    cluster = ns["slurm_cluster"](jobs=0, partition="debug", walltime="00:10:00", env="true")
    try:
        script = cluster.job_script()
        assert "#SBATCH --partition=debug" in script and "#SBATCH -t 00:10:00" in script
        assert "--nthreads 1" in script and cluster.scheduler_address in script
    finally:
        cluster.close()
