"""The event-driven engine's speed before and after a change, in the same run (not a test).

    python benchmarks/compare_builds.py [--base REV] [--rounds 3] [--collisions 600000] [--docs]

Builds ``REV`` (default ``HEAD``) of this repository into a temporary directory (``git worktree``
and ``pip install --no-deps --target``), then runs the probe below alternately on that build and
on the working tree, each in a fresh process pinned to one core, and prints the collision rates
(M collisions per CPU-second, :func:`event_driven.measure`) of every round and the median ratio
new / base per scene. Alternating rounds keep a shared machine's drift out of the ratios.

Scenes (N = 1369, φ = 0.30 unless said): elastic periodic, reflecting walls, channel (the
working tree only if the base lacks it), inelastic e_n = 0.9, rough (e_n 0.9, β0 0.4, μ 0.25),
heated (kicks every 0.01), and elastic periodic at N = 10⁴.

``--docs`` writes the table of the run into section ``compare_builds`` of docs/benchmarks.md
(``benchmarks/_docs.py``).
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

import numpy as np

CASES = [("elastic periodic", {}, 37), ("reflecting", dict(boundary="reflecting"), 37),
         ("channel", dict(boundary="channel"), 37), ("inelastic", dict(normal_restitution=0.9), 37),
         ("rough", dict(normal_restitution=0.9, tangential_restitution=0.4, friction=0.25), 37),
         ("heated dt=0.01", dict(heating=(0.01, 0.01, True)), 37), ("N=10000", {}, 100)]
LABELS = {"reflecting": "reflecting walls", "inelastic": "inelastic e_n = 0.9",
          "rough": "rough (e_n 0.9, β0 0.4, μ 0.25)", "heated dt=0.01": "heated, kicks every 0.01",
          "N=10000": "elastic periodic, N = 10⁴"}


def probe(tree, ncoll):
    """One round in this process: {scene: M collisions / CPU-s} for the engine importable here."""
    sys.path.insert(0, os.path.join(tree, "benchmarks"))
    import event_driven as B

    out = {}
    for name, kw, n_side in CASES:
        try:
            e = B.make(n_side, **kw)
        except ValueError:  # a boundary the build does not have
            continue
        e.run_until(0.01)  # compile or load from the cache outside the timing
        out[name] = B.measure(e, ncoll, warm=0.2, rescale="normal_restitution" in kw)[0] / 1e6
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="HEAD")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--collisions", type=int, default=600_000)
    ap.add_argument("--docs", action="store_true", help="write the table into docs/benchmarks.md")
    ap.add_argument("--probe", help=argparse.SUPPRESS)  # internal: run one round on this tree
    args = ap.parse_args()
    if args.probe:
        try:  # one core (the base build may predate granxr.testing.pin_one_core)
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
        except (AttributeError, OSError):
            pass
        print(json.dumps(probe(args.probe, args.collisions)))
        return
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    tmp = tempfile.mkdtemp(prefix="granxr-base-")
    wt, site = os.path.join(tmp, "tree"), os.path.join(tmp, "site")
    try:
        subprocess.run(["git", "-C", repo, "worktree", "add", "-q", "--detach", wt, args.base], check=True)
        subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", site, wt],
                       check=True)
        runs = {"base": [], "new": []}
        for _ in range(args.rounds):
            for which, tree, path in (("base", wt, site), ("new", repo, None)):
                env = dict(os.environ)
                if path:
                    env["PYTHONPATH"] = path
                    env["NUMBA_CACHE_DIR"] = os.path.join(tmp, "numba")
                r = subprocess.run([sys.executable, __file__, "--probe", tree, "--collisions",
                                    str(args.collisions)], env=env, check=True, capture_output=True,
                                   text=True, cwd=tmp)
                runs[which].append(json.loads(r.stdout.strip().splitlines()[-1]))
                print(which, " ".join(f"{k}: {v:.3f}" for k, v in runs[which][-1].items()), flush=True)
        print(f"M collisions/CPU-s, median of {args.rounds} alternating rounds; base = {args.base}")
        rows = []
        for name, _, _ in CASES:
            b = [r[name] for r in runs["base"] if name in r]
            n = [r[name] for r in runs["new"] if name in r]
            if n:
                ratio = f"{np.median(n) / np.median(b):.3f}" if b else "(new)"
                print(f"  {name:18s} base {np.median(b) if b else float('nan'):.3f}  new {np.median(n):.3f}  "
                      f"new/base {ratio}")
                rows.append((LABELS.get(name, name), f"{np.median(b):.3f}" if b else "— (not in the base)", f"{np.median(n):.3f}",
                             ratio if b else "—"))
        if args.docs:
            from _docs import command_line, revision, table, write_section

            rev = subprocess.run(["git", "-C", repo, "rev-parse", "--short", args.base], capture_output=True,
                                 text=True).stdout.strip() or args.base
            new = f"the working tree ({revision()})"
            base = args.base if rev == args.base else f"{args.base} ({rev})"
            body = (f"The event-driven engine of {base} against {new}: M collisions per CPU-s, "
                    f"medians of {args.rounds} alternating rounds of {args.collisions:,} collisions a scene, each "
                    "build in a fresh process on one core:\n\n" +
                    table(["scene (N = 1369, φ = 0.30 unless said)", f"base {rev}", "new", "new / base"], rows))
            write_section("compare_builds", command_line(), body)
    finally:
        subprocess.run(["git", "-C", repo, "worktree", "remove", "--force", wt], check=False)
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
