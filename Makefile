# The two commands of the README: `make demo` and `make test`.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-numerics lint bench validate clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/ddbsc run experiment-1 -o results/experiment-1
	$(BIN)/ddbsc render results/experiment-1

lint: $(STAMP)
	$(BIN)/ruff check ddbsc fem_reference validation tests benchmarks tools

test: lint
	$(BIN)/python -m pytest -q

# The tests whose numbers depend on summation order (golden numbers, the studies, the
# kernels and the batched path against single strands): run them again under another
# OPENBLAS_CORETYPE / NUMBA_CPU_NAME / NUMBA_NUM_THREADS.
NUMERICS := tests/scenes/test_golden.py tests/validation tests/assembly \
	tests/dynamics/test_batch.py tests/dynamics/test_alpha.py tests/dynamics/test_analysis.py

test-numerics: $(STAMP)
	$(BIN)/python -m pytest -q $(NUMERICS)

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_jacobian.py

validate: $(STAMP)
	$(BIN)/ddbsc validate -o results/validation

clean:
	rm -rf $(VENV) results
