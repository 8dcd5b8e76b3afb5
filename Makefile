# Quick start: `make demo` (set up + main job), `make test` (set up + tests). Both create or reuse .venv.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
# The clone's root on the venv's sys.path, so that `python -m benchmarks` and `python -m tools.X` run from any
# folder of the clone (torchrl's wheel installs a stray namespace folder `benchmarks`, which ours wins over).
CLONE_PTH := heli_mj_clone.pth

.PHONY: setup postgres chromium xvfb cxx demo test test-fast lint docs wheel-check bench results check-recording clean clean-runs

$(BIN)/heli: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet --constraint constraints.txt torch==2.13.0
	$(BIN)/pip install --quiet --constraint constraints.txt -e '.[all,dev,postgresql,docs,accel]'
	$(BIN)/python -c 'import pathlib, sysconfig; pathlib.Path(sysconfig.get_path("purelib"), "$(CLONE_PTH)").write_text("$(CURDIR)\n")'
	touch $(BIN)/heli

setup: $(BIN)/heli

# $(call debian,CHECK,PACKAGES,WHAT): Debian's PACKAGES where the shell test CHECK fails, when root with
# apt-get; otherwise a note that WHAT is skipped. Nothing is downloaded from anywhere but Debian's archive.
debian = { $(1); } >/dev/null 2>&1 || \
  { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1 && apt-get update -qq && \
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $(2) >/dev/null; } || \
  echo "no $(2) (need root and apt-get): $(3) will be skipped"

# The PostgreSQL server binaries for the tuning test (tests/test_tune_postgres.py starts a throw-away server
# on 127.0.0.1).
postgres:
	@$(call debian,ls /usr/lib/postgresql/*/bin/initdb || command -v initdb,postgresql,the PostgreSQL test)

# Chromium for the browser check of recordings (tests/test_browser_check.py, `python -m tools.check_recording`).
# Playwright (a dev dependency from PyPI) drives it; no browser is downloaded from anywhere else.
chromium:
	@$(call debian,command -v chromium || command -v chromium-browser,chromium fonts-liberation,the browser check test)

# A virtual X screen for the viewer window test (tests/test_viewer.py, `heli view`).
xvfb:
	@$(call debian,command -v Xvfb,xvfb,the viewer window test)

# A C++ compiler for torch's compiles (Inductor writes C++): the SAC loss and the batched aero (agents/sac/compiled.py,
# agents/sac/compiled_aero.py; tests/test_compiled.py, tests/test_compiled_aero.py).
cxx:
	@$(call debian,command -v g++,g++,the compiled-loss test)

demo: setup
	$(BIN)/heli demo

# The suite on every core (pytest-xdist, at most 4 workers); a module's tests that share a module-scoped fixture
# stay on one worker (tests/conftest.py). `.venv/bin/pytest` alone runs it in one process.
test: setup postgres chromium xvfb cxx
	$(BIN)/pytest -n auto --maxprocesses 4 --dist loadgroup

# The edit loop: the suite without its slow tests (those that train, compile, or start a browser, a server or a
# viewer: the `slow` marker, tests/slow.py, whose guard fails a test that does so unmarked).
test-fast: setup
	$(BIN)/pytest -m "not slow" -n auto --maxprocesses 4 --dist loadgroup

lint: setup
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# The documentation site into site/ (MkDocs, strict: a broken link or a missing reference fails the build).
docs: setup
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet

# The wheel in fresh virtual environments outside the checkout: the core alone, then with `learning`.
wheel-check: setup
	.ci/wheel-check

bench: setup
	$(BIN)/python -m benchmarks sim --json runs/bench_sim.json

# The shipped controllers over seeds 0-9 into results/eval/ and results/robust/ (docs/results.md; then python -m tools.report
# renders its tables).
results: setup
	results/fly.sh

# The 27 hover flights of LQR recorded and checked in headless Chromium (screenshot runs/hover_27.png).
check-recording: setup chromium
	$(BIN)/heli record --no-progress --out runs/hover_27.rrd
	$(BIN)/python -m tools.check_recording runs/hover_27.rrd --time 1.5

# clean keeps runs/ (hours of training, the tuning studies); clean-runs removes it.
clean:
	rm -rf $(VENV) .pytest_cache site

clean-runs:
	rm -rf runs
