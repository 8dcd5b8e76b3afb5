# Quick start: `make demo` (set up + main job), `make test` (set up + tests). Both create or reuse .venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: setup postgres chromium demo test lint docs bench results check-recording clean clean-runs

$(BIN)/heli: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --constraint constraints.txt torch==2.13.0
	$(BIN)/pip install --quiet --constraint constraints.txt -e '.[dev,postgresql,docs]'
	touch $(BIN)/heli

setup: $(BIN)/heli

# The PostgreSQL server binaries for the tuning test (tests/test_tune_postgres.py starts a throw-away server
# on 127.0.0.1): Debian's postgresql package where they are missing, when root with apt-get.
postgres:
	@ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1 || command -v initdb >/dev/null 2>&1 || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq postgresql >/dev/null; } || \
	  echo "no PostgreSQL server binaries (need root and apt-get): the PostgreSQL test will be skipped"

# Chromium for the browser check of recordings (tests/test_browser_check.py, `heli check-recording`): Debian's
# chromium package where none is on PATH, when root with apt-get. Playwright (a dev dependency from PyPI)
# drives it; no browser is downloaded from anywhere else.
chromium:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium fonts-liberation >/dev/null; } || \
	  echo "no Chromium (need root and apt-get): the browser check test will be skipped"

demo: setup
	$(BIN)/heli demo

test: setup postgres chromium
	$(BIN)/pytest

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# The documentation site into site/ (MkDocs, strict: a broken link or a missing reference fails the build).
docs: setup
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet

bench: setup
	$(BIN)/heli bench sim --json runs/bench_sim.json

# The shipped controllers over seeds 0-9 into results/eval/ (docs/results.md; the table: python -m agents.report).
results: setup
	results/fly.sh

# The 27 hover flights of LQR recorded and checked in headless Chromium (screenshot runs/hover_27.png).
check-recording: setup chromium
	$(BIN)/heli record --no-progress --out runs/hover_27.rrd
	$(BIN)/heli check-recording runs/hover_27.rrd --time 1.5

# clean keeps runs/ (hours of training, the tuning studies); clean-runs removes it.
clean:
	rm -rf $(VENV) .pytest_cache site

clean-runs:
	rm -rf runs
