# flop_ros developer entry points. `make demo` and `make test` do all set-up on a fresh machine.
SHELL := /bin/bash
.SHELLFLAGS := -eo pipefail -c
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# Keep every ROS participant on loopback, on a domain of its own.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export ROS_DOMAIN_ID ?= 42
# numba's cache tracks each file's own source, not the compiled functions it calls from other files:
# key the cache by the model sources so that an edit anywhere in flop_ros/model recompiles everything
MODEL_HASH := $(shell cat $(CURDIR)/flop_ros/model/*.py | sha1sum | cut -c1-12)
export NUMBA_CACHE_DIR ?= $(CURDIR)/.venv/numba_cache/$(MODEL_HASH)

.PHONY: venv test lint typecheck unit demo bench clean

venv: $(STAMP)

$(STAMP): requirements-dev.txt setup.py
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "make: $(PYTHON) not found (set PYTHON=...)"; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -r requirements-dev.txt 2>&1 | { grep -v 'is ignored: it is neither' || true; }
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e . 2>&1 | { grep -v 'is ignored: it is neither' || true; }
	touch $(STAMP)

lint: venv
	$(BIN)/ruff check flop_ros msg_bridges test bench

typecheck: venv
	$(BIN)/mypy

unit: venv
	$(BIN)/python -m pytest -q

test: lint typecheck unit

demo: venv
	$(BIN)/flop_demo --out report

BENCH_STAMP := $(VENV)/.bench-installed

$(BENCH_STAMP): requirements-bench.txt $(STAMP)
	$(BIN)/python -m pip install -q -r requirements-bench.txt 2>&1 | { grep -v 'is ignored: it is neither' || true; }
	touch $(BENCH_STAMP)

# PyElastica is a benchmark extra only (requirements-bench.txt), never a runtime dependency
bench: $(BENCH_STAMP)
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) report .pytest_cache .mypy_cache .ruff_cache
