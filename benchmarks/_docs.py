"""The benchmark scripts' sections of ``docs/benchmarks.md``: each table there is written by the
script that measures it (``python benchmarks/NAME.py --docs``), never by hand.

Contract
--------
* A section is the text between a line ``<!-- begin NAME -->`` and a line ``<!-- end NAME -->``.
  ``NAME`` is the script's name (``benchmarks/NAME.py``), or ``NAME:PART`` for one of several
  sections that the same script writes (``event_driven:drift``, ``analyses:sweep``, ...).
* :func:`write_section` replaces everything between the two marker lines, and nothing else: the
  rest of the file is left byte for byte as it was (line endings included). A section whose
  markers are missing is added at the end of the file (the file made if need be). A file with a
  begin marker and no end marker, or a section twice, is refused (``ValueError``), not guessed at.
* The new text starts with a stamp: the exact command that produced it (:func:`command_line`:
  the script's arguments and the ``GRANXR_*`` environment variables it was run with), the date
  (UTC, ``YYYY-MM-DD``), the code measured (:func:`revision`: the commit, and whether tracked
  files outside docs/ differed from it) and the machine (CPU model from /proc/cpuinfo, core
  count, Python and numba versions); then the body, the tables (:func:`table`) of the figures of
  that run only.
* Writing the same section twice on the same day and machine gives the same file (idempotent).
  Explanations of the figures belong outside the markers: a later run overwrites the inside.

The scripts import this module as ``_docs`` (``python benchmarks/x.py`` puts ``benchmarks/`` first
on ``sys.path``), only when ``--docs`` is given.
"""
from __future__ import annotations

import datetime as _dt
import os
import platform
import re
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Iterable, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs" / "benchmarks.md"
_ENV_PREFIX = "GRANXR_"


def begin_marker(name: str) -> str:
    return f"<!-- begin {name} -->"


def end_marker(name: str) -> str:
    return f"<!-- end {name} -->"


_PLACEHOLDER = "PATH"


def _outside(arg: str) -> bool:
    """An absolute path that does not lie inside the repository."""
    return os.path.isabs(arg) and not Path(arg).resolve().is_relative_to(ROOT)


def command_line(argv: Sequence[str] | None = None, environ: dict[str, str] | None = None) -> str:
    """The command this process was started with, as one would type it from the repository root:
    ``GRANXR_BENCH_CPU=1 python benchmarks/event_driven.py --docs`` (the ``GRANXR_*`` variables
    set, the script's path relative to the root when it lies inside it). An absolute path outside
    the repository in an argument is written ``PATH``: it names this machine's folders, not a
    step a reader can repeat."""
    argv = list(sys.argv if argv is None else argv)
    environ = dict(os.environ if environ is None else environ)
    script = Path(argv[0]).resolve() if argv else None
    if script is not None and script.is_relative_to(ROOT):
        argv[0] = script.relative_to(ROOT).as_posix()
    argv[1:] = [_PLACEHOLDER if _outside(a) else a for a in argv[1:]]
    env = [f"{k}={shlex.quote(v)}" for k, v in sorted(environ.items()) if k.startswith(_ENV_PREFIX)]
    return " ".join(env + ["python", shlex.join(argv)])


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine() -> str:
    """``AMD EPYC, 2 cores, Python 3.11.7, numba 0.68.1`` (numba's version read from its package
    metadata: nothing imported)."""
    from importlib import metadata

    try:
        numba = metadata.version("numba")
    except metadata.PackageNotFoundError:
        numba = "absent"
    return f"{_cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}, numba {numba}"


def revision() -> str:
    """``at 6f07564`` (the checkout's commit), ``at 6f07564 + uncommitted changes`` when tracked
    files outside docs/ differ from it, ``""`` outside a git checkout."""
    def git(*args: str) -> str:
        r = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True)
        if r.returncode:
            raise OSError(r.stderr)
        return r.stdout.strip()

    try:
        head = git("rev-parse", "--short", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", ".", ":(exclude)docs")
    except OSError:
        return ""
    return f"at {head}" + (" + uncommitted changes" if dirty else "")


def today() -> str:
    """The date, UTC, ``YYYY-MM-DD``."""
    return _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d")


def stamp(command: str) -> str:
    return (f"<!-- written by the command below: re-run it rather than edit this block -->\n"
            f"`{command}` — {today()} (UTC), {', '.join(filter(None, [revision(), machine()]))}")


def _cell(v: object) -> str:
    return str(v).replace("|", "\\|").replace("\n", " ")


def table(header: Sequence[object], rows: Iterable[Sequence[object]]) -> str:
    """A markdown table: ``header`` then one line per row (cells by ``str``, ``|`` escaped; a row
    shorter than the header is padded with empty cells)."""
    header = [_cell(h) for h in header]
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [_cell(c) for c in r]
        if len(cells) > len(header):
            raise ValueError(f"row of {len(cells)} cells under a header of {len(header)}: {r!r}")
        cells += [""] * (len(header) - len(cells))
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def _block_re(name: str) -> re.Pattern[str]:
    return re.compile(rf"^{re.escape(begin_marker(name))}[ \t]*\r?\n(.*?)^{re.escape(end_marker(name))}[ \t]*$",
                      re.M | re.S)


def replace_section(text: str, name: str, inner: str) -> str:
    """``text`` with the inside of section ``name`` replaced by ``inner`` (which ends with a
    newline), or the section appended when its markers are missing."""
    if not re.fullmatch(r"[A-Za-z0-9_.:-]+", name):
        raise ValueError(f"section name {name!r}: letters, digits and _ . : - only")
    found = list(_block_re(name).finditer(text))
    has_begin = re.search(rf"^{re.escape(begin_marker(name))}[ \t]*$", text, re.M) is not None
    if len(found) > 1:
        raise ValueError(f"section {name!r} appears {len(found)} times")
    if found:
        m = found[0]
        return text[:m.start(1)] + inner + text[m.end(1):]
    if has_begin or re.search(rf"^{re.escape(end_marker(name))}[ \t]*$", text, re.M):
        raise ValueError(f"section {name!r}: a begin marker without its end marker, or the reverse")
    sep = "" if not text else ("\n" if text.endswith("\n") else "\n\n")
    return f"{text}{sep}{begin_marker(name)}\n{inner}{end_marker(name)}\n"


def write_section(name: str, command: str, body_markdown: str, path: str | os.PathLike[str] = DOCS) -> Path:
    """Replace section ``name`` of ``path`` (default docs/benchmarks.md) by the stamp of
    ``command`` and ``body_markdown``; the rest of the file is left as it was. Returns the path."""
    path = Path(path)
    try:
        with open(path, encoding="utf-8", newline="") as f:
            text = f.read()
    except FileNotFoundError:
        text = ""
    inner = stamp(command) + "\n\n" + body_markdown.strip("\n") + "\n"
    new = replace_section(text, name, inner)
    if new != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        try:
            with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
                f.write(new)
            if path.exists():
                os.chmod(tmp, path.stat().st_mode & 0o7777)
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
    print(f"wrote section {name!r} of {path}", file=sys.stderr)
    return path


def fmt(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant figures (integers from 10^(digits-1) up, exponent notation below 1e-3)."""
    if x != x:
        return "—"
    if x == 0:
        return "0"
    if abs(x) >= 10 ** (digits - 1) and abs(x) < 1e9:
        return f"{x:.0f}"
    if abs(x) >= 1e-3:
        return f"{x:#.{digits}g}".rstrip(".")
    return f"{x:.{max(digits - 1, 0)}e}"
