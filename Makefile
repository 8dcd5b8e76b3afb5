# Quick start: `make demo` (set up + main job), `make test` (set up + tests). Both create or reuse .venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: setup demo test lint bench clean

$(BIN)/heli: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --constraint constraints.txt torch==2.13.0
	$(BIN)/pip install --quiet --constraint constraints.txt -e '.[dev]'
	touch $(BIN)/heli

setup: $(BIN)/heli

demo: setup
	$(BIN)/heli demo

test: setup
	$(BIN)/pytest

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

bench: setup
	$(BIN)/heli bench sim --json runs/bench_sim.json

clean:
	rm -rf $(VENV) runs .pytest_cache
