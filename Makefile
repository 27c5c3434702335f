# Two commands: `make demo` (set up, then run the main job) and `make test` (set up, then test).
# Everything goes into .venv; system packages are installed only when missing (see setup-system).

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test golden lint bench setup setup-system clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $@

setup: setup-system $(STAMP)

# Debian packages the later stages need, installed only when missing (fast when all are there):
# EGL + Mesa for headless GL (llvmpipe without a GPU), Chromium for the browser viewer's tests,
# LLVM 19 for Mitsuba's llvm_ad_rgb (Dr.Jit aborts with Debian's default LLVM 15; optional:
# without it `sample --renderer mitsuba` falls back to scalar_rgb).
SYSTEM_PACKAGES := libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri chromium libllvm19

setup-system:
	@missing=""; \
	for p in $(SYSTEM_PACKAGES); do \
	  dpkg -s $$p 2>/dev/null | grep -q '^Status: install ok installed' \
	    || missing="$$missing $$p"; \
	done; \
	if [ -z "$$missing" ]; then exit 0; fi; \
	if [ "$$(id -u)" != 0 ]; then \
	  echo "setup-system: not root, skipping; install these Debian packages:$$missing"; exit 0; \
	fi; \
	echo "setup-system: installing$$missing"; \
	export DEBIAN_FRONTEND=noninteractive; \
	apt-get update -qq && apt-get install -y -qq --no-install-recommends $$missing

demo:
	@start=$$(date +%s); $(MAKE) --no-print-directory setup; \
	  echo "set-up took $$(( $$(date +%s) - start )) s"
	@start=$$(date +%s); $(BIN)/btfquilt demo -o out/demo --force; \
	  echo "demo run took $$(( $$(date +%s) - start )) s"

lint: setup
	$(BIN)/ruff check src tests benchmarks
	$(BIN)/ruff format --check src tests benchmarks
	$(BIN)/mypy
	$(BIN)/lint-imports

# The whole suite, on every core (pytest-xdist; see addopts in pyproject.toml).
test: lint
	$(BIN)/python -m pytest -q

# Write the golden images of tests/render anew; review the PNGs, then commit them.
golden: setup
	BTFQUILT_UPDATE_GOLDEN=1 $(BIN)/python -m pytest -q -n 0 tests/render -k golden

# Each benchmark prints its figures, then one JSON line; the JSON lines of its captured output
# (out/bench/logs) become benchmarks/RESULTS.md, one table per benchmark.
BENCH_LOGS := out/bench/logs

bench: SHELL := /bin/bash
bench: .SHELLFLAGS := -o pipefail -c
bench: setup
	@mkdir -p $(BENCH_LOGS) && rm -f $(BENCH_LOGS)/bench_*.log
	@for b in benchmarks/bench_*.py; do \
	  echo "== $$b"; \
	  $(BIN)/python -u $$b | tee $(BENCH_LOGS)/$$(basename $$b .py).log || exit 1; \
	done
	@$(BIN)/python benchmarks/results.py $(BENCH_LOGS)/bench_*.log

clean:
	rm -rf $(VENV) out build *.egg-info src/*.egg-info
