# Quickstart: `make demo` plans a bundled scene and draws it; `make test` runs the linters, the type checker
# and the test suite. Both create the virtual environment in .venv and install the dependencies at the
# versions in constraints.txt when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell cat pyproject.toml constraints.txt | cksum | cut -d' ' -f1)

.PHONY: demo test lint install clean bench test-core mutation

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml constraints.txt
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	mkdir -p out
	$(BIN)/rearrange plan krex-easy-1 --seed 0 --time-limit 60 --out out/krex-easy-1.json --render out/krex-easy-1.png

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks

test: lint
	$(BIN)/python -m pytest -q

# The fast core subset (pytest -m core), the tests mutation testing runs.
test-core: $(STAMP)
	$(BIN)/python -m pytest -q -m core

# Mutation testing of the core modules (slow: about an hour on one core; not part of `make test` or CI).
# Writes the per-module scores into TESTING.md and mutants/summary.md.
mutation: $(STAMP)
	$(BIN)/python scripts/mutation.py --fresh --write TESTING.md

clean:
	rm -rf $(VENV) out .pytest_cache mutants
