"""Shared by the benchmark scripts: machine facts and docs/benchmarks.md sections.

Each script owns one section of ``docs/benchmarks.md``, between the markers
``<!-- begin NAME -->`` and ``<!-- end NAME -->``; running a script replaces
its own section (appending it the first time) and leaves the others alone.
"""
from __future__ import annotations

import datetime as _dt
import fcntl
import os
import platform
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "benchmarks.md"
HEADER = """# Benchmarks

Every figure here was printed by a script in `benchmarks/`; each section
names its command, the machine and the date.  `make bench` (or
`python benchmarks/run_all.py`) reruns them all.  Speed is reported here,
never asserted in tests.
"""


def machine() -> str:
    """One line: CPU model, cores, Python and numpy versions."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numpy

    return (f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numpy {numpy.__version__}, {platform.system()} {platform.release()}")


def write_section(name: str, title: str, command: str, body: str, doc: Path = DOC) -> None:
    """Replace (or append) section `name` of `doc` (default docs/benchmarks.md)."""
    stamp = _dt.datetime.now().strftime("%Y-%m-%d %H:%M")
    block = (f"<!-- begin {name} -->\n## {title}\n\n"
             f"Command: `{command}`  \nMachine: {machine()}  \nDate: {stamp}\n\n"
             f"{body.strip()}\n<!-- end {name} -->")
    DOC.parent.mkdir(parents=True, exist_ok=True)
    # one writer at a time: two benchmarks finishing together must not drop each other's section
    with open(DOC.with_suffix(".md.lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        text = doc.read_text() if doc.exists() else HEADER
        pattern = re.compile(rf"<!-- begin {re.escape(name)} -->.*?<!-- end {re.escape(name)} -->", re.S)
        if pattern.search(text):
            text = pattern.sub(lambda _m: block, text)
        else:
            text = text.rstrip() + "\n\n" + block + "\n"
        tmp = doc.with_suffix(".md.tmp")
        tmp.write_text(text)
        tmp.replace(doc)
    print(f"wrote section {name!r} of {doc.relative_to(ROOT)}", file=sys.stderr)
