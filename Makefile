# The two commands of the README: `make demo` and `make test`.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench validate clean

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

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_jacobian.py

validate: $(STAMP)
	$(BIN)/ddbsc validate -o results/validation

clean:
	rm -rf $(VENV) results
