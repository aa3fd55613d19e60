"""Run the examples of docs/cli.md and paste their real output into it.

docs/cli.md marks each example as::

    <!-- run: pacing solve tracks/ecmi2009-proxy.csv --method nlp -->
    ```console
    ... replaced by this script ...
    ```
    <!-- end run -->

The command after ``run:`` is run by bash in a scratch folder that sees the
repository's ``tracks/`` (so ``--out`` folders never land in the
repository), with ``pacing`` meaning ``python -m pacing`` of this checkout,
``MPLBACKEND=Agg`` and 80 columns.  Options before the colon shorten long
output (of each command of an ``&&`` chain):
``<!-- run head=25 tail=5: pacing demo -->``.  Text outside the
markers is left alone, so anyone can add examples::

    python docs/cli_examples.py          # all examples
    python docs/cli_examples.py demo     # only those whose command contains 'demo'
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "cli.md"
BLOCK = re.compile(r"<!-- run(?P<opts>[^:]*): (?P<cmd>.+?) -->\n.*?<!-- end run -->", re.S)


def run(cmd: str, cwd: Path) -> str:
    prelude = f'pacing() {{ "{sys.executable}" -m pacing "$@"; }}\n'
    env = dict(os.environ, PYTHONPATH=str(ROOT), MPLBACKEND="Agg", COLUMNS="80", TERM="dumb")
    proc = subprocess.run(["bash", "-c", prelude + cmd], cwd=cwd, env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=300)
    out = proc.stdout
    if proc.returncode and "echo" not in cmd:  # a failing example must say so in the doc
        out += f"[exit status {proc.returncode}]\n"
    return out


def shorten(text: str, opts: str) -> str:
    o = dict(kv.split("=") for kv in opts.split())
    lines = text.rstrip("\n").splitlines()
    head, tail = int(o.get("head", 10**9)), int(o.get("tail", 0))
    if len(lines) > head + tail:
        cut = len(lines) - head - tail
        lines = lines[:head] + [f"... ({cut} lines not shown)"] + (lines[-tail:] if tail else [])
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    only = argv[0] if argv else None
    text = DOC.read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory(prefix="pacing-cli-") as tmp:
        (Path(tmp) / "tracks").symlink_to(ROOT / "tracks")

        def replace(m: re.Match) -> str:
            cmd, opts = m["cmd"], m["opts"]
            if only and only not in cmd:
                return m.group(0)
            shown = []
            for part in cmd.split(" && "):  # each command of a chain with its own output
                print(f"$ {part}", file=sys.stderr)
                shown += [f"$ {part}", shorten(run(part, Path(tmp)), opts)]
            body = "\n".join(x for x in shown if x)
            return f"<!-- run{opts}: {cmd} -->\n```console\n{body}\n```\n<!-- end run -->"

        new = BLOCK.sub(replace, text)
    tmp_doc = DOC.with_suffix(".md.tmp")
    tmp_doc.write_text(new, encoding="utf-8")
    tmp_doc.replace(DOC)
    print(f"updated {DOC.relative_to(ROOT)}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
