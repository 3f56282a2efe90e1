"""docs/paper-full.md and the study's summaries in docs/, from a ``granxr paper`` job's output
(not a test).

    python benchmarks/paper_page.py --out PATH [--page] [--minutes M]

``--out``: the job's output folder (``summary.json``, ``claims.md``). Writes
``docs/paper-SCALE.json``: the job's ``summary.json`` without the figure paths, which
``tests/test_claims_power.py`` decides again with the current rules. With ``--page`` (full scale)
also ``docs/paper-full.md``: a header (the job's runs, its wall time ``--minutes`` when the
catalog was filled from scratch, the code's revision and the machine) and the job's ``claims.md``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import _docs


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--page", action="store_true")
    ap.add_argument("--minutes", type=float, default=None, help="the job's wall time from an empty catalog")
    ap.add_argument("--note", default="", help="a sentence on how the output was made, added to the header")
    args = ap.parse_args(argv)
    out = Path(args.out)
    summary = json.loads((out / "summary.json").read_text())
    summary.pop("figures", None)
    scale = summary["scale"]
    dest = _docs.ROOT / "docs" / f"paper-{scale}.json"
    dest.write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
    print(f"wrote {dest.relative_to(_docs.ROOT)}")
    if not args.page:
        return
    runs = summary.get("runs", {})
    n = int(runs.get("computed", 0)) + int(runs.get("reused", 0))
    took = (f"{n} runs simulated and analysed in {args.minutes:.0f} minutes on 2 cores from an empty catalog"
            if args.minutes else f"{n} runs") + (f"; {args.note}" if args.note else "")
    claims = (out / "claims.md").read_text().split("\n", 1)[1].lstrip("\n")
    head = (f"# The paper's claims, `granxr paper --scale {scale}`\n\n"
            f"Written by `granxr paper --scale {scale}` and `{_docs.command_line()}` ({took}; "
            f"{_docs.today()} (UTC), {', '.join(filter(None, [_docs.revision(), _docs.machine()]))}). "
            "Errors are standard errors over independent runs (seeds); every verdict follows the rule given "
            "under `why` (`granxr.study.claims`), and `power` says whether this scale resolves what the rule "
            "tests. A claim whose disagreement rests on a cause shared with others names it; each cause is "
            "explained once below the table. The run's `summary.txt` has the tables behind the claims (the "
            "finite-size law: D(L), ν(k), the predicted slope and which law the data pick; the walls' bulk D "
            "with the centre's density; the cost of each box).\n\n")
    page = _docs.ROOT / "docs" / f"paper-{scale}.md"
    page.write_text(head + claims)
    print(f"wrote {page.relative_to(_docs.ROOT)}")


if __name__ == "__main__":
    main()
