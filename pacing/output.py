"""Atomic file output: write to a temporary file beside the target, then rename.

A crash or Ctrl-C never leaves a half-written file where a finished one is
expected, and never destroys the previous version.  The temporary file is
``.<target name>.pacing-<8 random characters>.tmp`` beside the target, so
that a process killed with SIGKILL leaves only files that `stale_temporaries`
recognises as its own: a tidy-up removes those and never a file of the
user's that merely looks like a temporary one.
"""
from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path

# mkstemp creates files 0600; a finished file gets the mode open() would give it (0666 less the umask).
# The umask can only be read by setting it, so it is read once, at import, not per write (threads).
_UMASK = os.umask(0o022)
os.umask(_UMASK)
FILE_MODE = 0o666 & ~_UMASK


#: The part of a temporary file's name between the target's name and the random characters.
TEMP_TAG = ".pacing-"


def stale_temporaries(folder: str | Path, target: str) -> list[Path]:
    """The temporary files `write_bytes_atomic` left in `folder` for targets whose names match `target`.

    Parameters
    ----------
    folder : path
    target : str
        A regular expression that the whole target name must match
        (``r"[0-9a-f]{12}\\.json"``).
    """
    pattern = re.compile(rf"\.(?:{target}){re.escape(TEMP_TAG)}[a-z0-9_]{{8}}\.tmp")
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(p for p in folder.iterdir() if pattern.fullmatch(p.name) and p.is_file() and not p.is_symlink())


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}{TEMP_TAG}", suffix=".tmp", dir=path.parent)
    try:
        if hasattr(os, "fchmod"):  # POSIX (Windows has no modes to fix)
            os.fchmod(fd, FILE_MODE)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | Path, obj) -> Path:
    return write_text_atomic(path, json.dumps(obj, indent=2, sort_keys=False, default=plain) + "\n")


def plain(obj):
    """JSON fallback for numpy scalars and arrays."""
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_result(result, out_dir: str | Path, *, plan=None) -> list[Path]:
    """Write ``segments.csv`` and ``summary.json`` of a `Result` (and ``plan.csv`` of `plan`) into `out_dir`."""
    out_dir = Path(out_dir)
    frame = result.to_frame()
    written = [
        write_text_atomic(out_dir / "segments.csv", frame.to_csv(index=False, float_format="%.10g")),
        write_json_atomic(out_dir / "summary.json", result.summary()),
    ]
    if plan is not None:
        from .plan import write_plan

        written.append(write_plan(plan, out_dir / "plan.csv"))
    return written
