"""Writes notebooks/tutorial.ipynb (cells below) and executes it, saving the outputs and figures:

    python notebooks/make_tutorial.py

The tests execute the notebook again (tests/test_notebook.py)."""
from pathlib import Path

import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent

CELLS = [
    ("md", """# granxr in ten minutes

A 2D granular gas, simulated into a catalog of labelled Zarr runs, then asked questions lazily:
how does the boundary change diffusion? The steps:
1. describe a scene;
2. run it;
3. run a small sweep on dask;
4. browse the catalog;
5. compare boundaries lazily;
6. plot.

Everything runs in a throw-away catalog folder, and takes about a minute on a laptop."""),
    ("code", """import tempfile
import granxr

cat = granxr.open_catalog(tempfile.mkdtemp(prefix="granxr-tutorial-"))
scene = granxr.Scene.from_toml("../catalog/scenes/quickstart.toml").with_overrides(
    {"run.duration": 10.0, "run.equilibrate": 2.0})
scene.effects, scene.n_particles, scene.key"""),
    ("md", """A scene is an inert, validated description: the box, the disks, the boundary, the collision
law, the measurement. Its **key** hashes the physics: renaming it, or writing a default value out,
does not make another run. `simulate` runs it once (numba; the first call compiles) and returns
the run as a lazy, labelled dataset."""),
    ("code", """ds = granxr.simulate(scene, catalog=cat)
ds"""),
    ("md", """## Analyses through `ds.gran`

Every analysis returns a DataArray or Dataset with units and long names. `diffusion` fits MSD ≈ 4Dt
in a window it picks from the data; the window is reported. Results are lazy (dask) until
`.compute()`."""),
    ("code", """ds.gran.diffusion()[["D", "D_err", "t_min", "t_max"]].compute()"""),
    ("md", """## A small sweep on dask.distributed

`run_sweep` runs a grid of scenes on a `LocalCluster` (one worker process per core) and skips runs
that are already in the catalog. Here: both boundaries and two box sizes."""),
    ("code", """from granxr.sweep import run_sweep

scenes = [scene.with_overrides({"boundary.kind": b, "system.box": L})
          for b in ("periodic", "reflecting") for L in (16.0, 20.0)]
run_sweep(scenes, catalog=cat, n_workers=2, progress=False)
cat.index[["key", "boundary", "box", "n_particles", "wall_time_s"]]"""),
    ("md", """## Browsing

`search` filters on any scene field: a value, a list, a range `(lo, hi)`, or `None` for runs without
the field. `open_tree` gives an `xarray.DataTree` whose paths name the values that differ."""),
    ("code", """cat.search(boundary="reflecting", box=(15, 25))[["key", "box"]]"""),
    ("code", """cat.open_tree()"""),
    ("md", """## Boundaries compared, lazily

`open_sweep` stacks runs along the scene fields that vary. The analyses run per run on dask, and
nothing is computed until `.compute()`."""),
    ("code", """sweep = cat.open_sweep(boundary=["periodic", "reflecting"], box=[16.0, 20.0])
D = sweep.gran.diffusion()
D.D.compute().to_pandas()"""),
    ("md", """Walls cut the mean square displacement off at the box (and the fit window stops well below the
plateau). The paper's question is how much of D survives; `granxr paper` answers it at the
paper's sizes, claim by claim."""),
    ("code", """%matplotlib inline
import matplotlib.pyplot as plt

msd = sweep.gran.msd().sel(box=20.0).compute()
fig, ax = plt.subplots(figsize=(5, 3.5))
for b in msd.boundary.values:
    m = msd.sel(boundary=b)
    ax.loglog(m.lag[1:], m[1:], label=str(b))
ax.set_xlabel("lag t"); ax.set_ylabel("MSD"); ax.legend(); ax.set_title("L = 20")
plt.show()"""),
    ("md", """The same figure as an interactive hvplot object: `granxr.analyses.plot.msd(msd)`. Figures of the paper's
study: `granxr paper --scale quick`. Every scene field is described in `docs/scene.md`."""),
]


def build() -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell(src) if kind == "md" else nbformat.v4.new_code_cell(src)
                for kind, src in CELLS]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    return nb


if __name__ == "__main__":
    nb = build()
    NotebookClient(nb, timeout=900, kernel_name="python3", resources={"metadata": {"path": str(HERE)}}).execute()
    nbformat.write(nb, HERE / "tutorial.ipynb")
    print(f"wrote {HERE / 'tutorial.ipynb'}")
