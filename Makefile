# Quick start: `make tui` (learn a bundled maze, live) and `make test` (lint, docs, every test).
# While changing code: `make check` (lint and the fast tests, on two workers).
# Both create .venv and install tmaze into it on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: setup tui lint check test docs bench clean

$(BIN)/tmaze: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test,cluster,plot,gym,docs,web]"
	touch $@

setup: $(BIN)/tmaze

tui: setup
	$(BIN)/tmaze tui mazes/maze55.txt

# ruff lint and format check (config in pyproject.toml)
lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# lint, then the fast tests: pyproject's addopts leave out the slow ones and run on two workers
check: setup lint
	$(BIN)/python -m pytest

# lint and docs first: a formatting slip or a broken link fails in seconds, not after the suite.
# -m "": every test, the slow ones too (it replaces addopts' -m 'not slow'); -n 0: one process
test: setup lint docs
	$(BIN)/python -m pytest -m "" -n 0

# the documentation site (docs/, mkdocs.yml) into site/; --strict: a broken link or reference fails
docs: setup
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet

bench: setup
	$(BIN)/tmaze bench

clean:
	rm -rf $(VENV) build site *.egg-info
