"""Compiled kernels: numba, with its cache in the user's cache folder (or none).

`pacing.solvers.exact` runs its loops over segments as numba kernels
(compiled to machine code by LLVM the first time they run).  Compiling
takes seconds, so the machine code is cached on disk and a later process
(the next ``pacing solve``) loads it in milliseconds.

Where the cache goes.  numba's own default is the ``__pycache__`` folder
beside the source file, which for an installed package is inside
``site-packages``.  `pacing` never writes there: `jit` points numba's cache
at

* ``$PACING_CACHE_DIR/numba`` when the variable ``PACING_CACHE_DIR`` is set,
* else ``$XDG_CACHE_HOME/pacing/numba``, else ``~/.cache/pacing/numba``;

and compiles in memory only (every process compiles again, nothing is
written anywhere) when ``PACING_NO_JIT_CACHE=1`` is set or that folder
cannot be created or written.  Nothing a command writes for the user goes
there: its files go to ``--out`` only; the cache is machine code, safe to
delete at any time.

References
----------
.. [1] S. K. Lam, A. Pitrou, S. Seibert, "Numba: a LLVM-based Python JIT
   compiler", Proc. LLVM-HPC 2015, doi:10.1145/2833157.2833162.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

#: Set to 1 to compile in memory only (nothing is cached on disk).
NO_CACHE_VARIABLE = "PACING_NO_JIT_CACHE"
#: Set to a folder to put pacing's caches there (the kernels go to its ``numba`` subfolder).
CACHE_VARIABLE = "PACING_CACHE_DIR"


def cache_dir() -> Path | None:
    """The folder of the compiled-kernel cache, or None when caching is off or impossible."""
    if os.environ.get(NO_CACHE_VARIABLE, "").strip() not in ("", "0"):
        return None
    root = os.environ.get(CACHE_VARIABLE)
    if root:
        base = Path(root)
    else:
        xdg = os.environ.get("XDG_CACHE_HOME")
        base = (Path(xdg) if xdg else Path.home() / ".cache") / "pacing"
    folder = base / "numba"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryFile(dir=folder).close()  # writable?
    except OSError:
        return None
    return folder


def jit(fn):
    """``numba.njit`` with the machine code cached in `cache_dir` (never beside the source).

    numba chooses a function's cache locator when it is decorated: the
    first of its locators is the folder ``numba.config.CACHE_DIR``, which is
    set for the moment of the decoration only (other numba users in the
    process keep their setting).  Without a cache folder the function is
    compiled in memory (``cache=False``), so numba never falls back to the
    source's ``__pycache__``.
    """
    import numba

    folder = cache_dir()
    if folder is None:
        return numba.njit(cache=False, nogil=True)(fn)
    old = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(folder)
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    finally:
        numba.config.CACHE_DIR = old
