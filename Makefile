# Quickstart: `make demo` plans a bundled scene, draws it and writes its viewer page; `make test` runs the
# linters, the type checker and the test suite. Both create the virtual environment in .venv and install the
# dependencies at the versions in constraints.txt when needed.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell cat pyproject.toml constraints.txt | cksum | cut -d' ' -f1)
# Test processes of `make test` (pytest-xdist), one per core by default; each test file runs whole in one.
TEST_WORKERS ?= auto

.PHONY: demo test lint install clean bench test-core mutation

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml constraints.txt
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev]'
	rm -f $(VENV)/.installed-*
	touch $(STAMP)

install: $(STAMP)

# A difficult scene the planner solves in a few seconds: the car must back out of a dead-end corridor with
# random actions before transits and pushes bring the box, stuck against the boundary, to the goal.
DEMO_SCENE := krex-difficult-3
DEMO_SEED := 6
demo: $(STAMP)
	mkdir -p out
	$(BIN)/rearrange plan $(DEMO_SCENE) --seed $(DEMO_SEED) --time-limit 60 --out out/$(DEMO_SCENE).json \
		--save-tree out/$(DEMO_SCENE).tree.npz
	$(BIN)/rearrange render out/$(DEMO_SCENE).json out/$(DEMO_SCENE).png --tree out/$(DEMO_SCENE).tree.npz
	$(BIN)/rearrange view out/$(DEMO_SCENE).json out/$(DEMO_SCENE).html --tree out/$(DEMO_SCENE).tree.npz
	@echo "open out/$(DEMO_SCENE).png (the path over its search tree) and out/$(DEMO_SCENE).html (the viewer) in a browser"

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy

# The viewer's tests run the page in headless Chromium: installed here when missing and run as root (Debian's
# chromium package); otherwise those tests are skipped, and pytest -rs lists them with the reason.
test: lint
	@command -v chromium >/dev/null 2>&1 || { \
		if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
			apt-get update && apt-get install -y chromium; \
		else \
			echo "make test: chromium is not installed and installing it needs root and apt-get:" \
				"the viewer's browser tests will be skipped (install it with: apt-get install chromium)"; \
		fi; }
	$(BIN)/python -m pytest -q -rs -n $(TEST_WORKERS) --dist loadfile

# The fast core subset (pytest -m core), the tests mutation testing runs.
test-core: $(STAMP)
	$(BIN)/python -m pytest -q -m core

# Mutation testing of the core modules (slow: about an hour on one core; not part of `make test` or CI).
# Writes the per-module scores into TESTING.md and mutants/summary.md.
mutation: $(STAMP)
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,mutation]'
	$(BIN)/python scripts/mutation.py --fresh --write TESTING.md

clean:
	rm -rf $(VENV) out .pytest_cache mutants
