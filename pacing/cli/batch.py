"""``pacing batch``: many cases from a TOML manifest (`pacing.batch`)."""
from __future__ import annotations

import sys
from pathlib import Path


def register(sub) -> None:
    from .args import folder

    p = sub.add_parser("batch", help="solve many cases from a TOML manifest, on local processes or Dask")
    p.add_argument("manifest", type=Path, help="TOML manifest of cases (docs/cli.md, 'pacing batch')")
    p.add_argument("--out", type=folder, required=True, help="folder for cases/<id>.json and results.csv")
    p.add_argument("--jobs", type=int, help="worker processes (default: all cores; with --dask local, its workers)")
    p.add_argument("--dask", metavar="ADDRESS|local", help="run on a Dask scheduler, or 'local': a LocalCluster")
    p.add_argument("--no-reuse", action="store_true", help="build every NLP anew, no warm start (benchmarks)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    p.set_defaults(func=cmd_batch)


def cmd_batch(args) -> int:
    from ..batch import run_batch

    summary = run_batch(args.manifest, args.out, jobs=args.jobs, dask=args.dask, quiet=args.quiet,
                        reuse=not args.no_reuse)
    print(summary.line())
    if summary.interrupted:
        print(f"pacing: batch interrupted ({summary.interrupted}); run the same command again to finish it",
              file=sys.stderr)
        return 143 if summary.interrupted == "SIGTERM" else 130
    return 1 if summary.failed or summary.errors else 0
