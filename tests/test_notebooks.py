"""The notebooks are stored without outputs; ``make test`` executes them (nbmake).

Stored outputs would go stale with every change of the code, make diffs
unreadable and could publish a notebook with errors; executing them in the
test suite is what keeps them right.  ``notebooks/clear_outputs.py`` strips
outputs after a run.
"""
from __future__ import annotations

import json

import pytest

from .conftest import ROOT

NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def test_the_three_notebooks_exist():
    assert [p.name for p in NOTEBOOKS] == ["01-report.ipynb", "02-heuristic-vs-nlp.ipynb", "03-real-course.ipynb"]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_stored_without_outputs(path):
    book = json.loads(path.read_text(encoding="utf-8"))
    for i, cell in enumerate(book["cells"]):
        if cell["cell_type"] == "code":
            assert cell["outputs"] == [], f"{path.name}: cell {i} has outputs; run notebooks/clear_outputs.py"
            assert cell["execution_count"] is None, f"{path.name}: cell {i} has an execution count"
