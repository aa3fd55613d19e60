"""Strip outputs and execution counts from the notebooks, in place.

The notebooks are stored without outputs (``tests/test_notebooks.py``
checks it) and executed by ``make test``.  After running them with outputs,
``pytest --nbmake --overwrite notebooks`` or Jupyter, run::

    .venv/bin/python notebooks/clear_outputs.py

before committing.  Uses only nbformat (installed with nbmake).
"""
from __future__ import annotations

import sys
from pathlib import Path

import nbformat


def clear(path: Path) -> bool:
    """Clear one notebook; return True if it changed."""
    book = nbformat.read(path, as_version=4)
    changed = False
    for cell in book.cells:
        if cell.cell_type != "code":
            continue
        if cell.outputs or cell.execution_count is not None:
            cell.outputs, cell.execution_count = [], None
            changed = True
        if cell.metadata.pop("execution", None) is not None:
            changed = True
    if changed:
        nbformat.write(book, path)
    return changed


def main(paths: list[str]) -> int:
    files = [Path(p) for p in paths] or sorted(Path(__file__).parent.glob("*.ipynb"))
    for path in files:
        print(f"{path}: {'cleared' if clear(path) else 'clean'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
