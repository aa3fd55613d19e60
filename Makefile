# Two entry points for a fresh machine with only Python 3.11 and make:
#   make demo   creates .venv, installs, solves the bundled proxy course
#   make test   creates .venv, installs, runs the whole suite (notebooks too)
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
OUT    ?= demo-out

.PHONY: demo test test-fast bench venv clean

# constraints.txt pins the exact versions the numbers in docs/ were made with.
$(VENV)/.installed: pyproject.toml constraints.txt
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (set PYTHON=...)" >&2; exit 2; }
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e ".[dev]"
	touch $@

venv: $(VENV)/.installed

demo: venv
	MPLBACKEND=Agg $(PY) -m pacing demo --out $(OUT)

# One BLAS thread per test process: pytest-xdist already runs a worker per core, and OpenBLAS's own
# threads (numpy's and CasADi's) would spin on the same cores.
TESTENV := MPLBACKEND=Agg OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1

test: venv
	$(TESTENV) $(PY) -m pytest -q -n auto --nbmake tests notebooks

test-fast: venv
	$(TESTENV) $(PY) -m pytest -q -n auto -m "not slow" tests

bench: venv
	$(PY) benchmarks/run_all.py

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
