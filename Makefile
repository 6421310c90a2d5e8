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
# numba's cache: flop_ros chooses it itself (flop_ros/model/_cache.py: NUMBA_CACHE_DIR if set, else
# ~/.cache/flop_ros/numba/<hash of the model sources>); flop_warmup fills it once per version of the
# model sources, so that `make test` and `make demo` never compile twice
MODEL_HASH := $(shell find $(CURDIR)/flop_ros/model -name '*.py' | sort | xargs cat | sha1sum | cut -c1-12)
WARM_STAMP := $(VENV)/.warm-$(MODEL_HASH)

.PHONY: venv test lint typecheck unit demo demo-static bench clean browser demo-live

venv: $(STAMP) $(WARM_STAMP)

$(STAMP): requirements-dev.txt setup.py
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "make: $(PYTHON) not found (set PYTHON=...)"; exit 1; }
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q -r requirements-dev.txt 2>&1 | { grep -v 'is ignored: it is neither' || true; }
	$(BIN)/python -m pip install -q --no-deps --no-build-isolation -e . 2>&1 | { grep -v 'is ignored: it is neither' || true; }
	touch $(STAMP)

$(WARM_STAMP): $(STAMP)
	$(BIN)/flop_warmup
	rm -f $(VENV)/.warm-*
	touch $(WARM_STAMP)

lint: venv
	$(BIN)/ruff check flop_ros msg_bridges test bench examples

typecheck: venv
	$(BIN)/mypy

unit: venv
	$(BIN)/python -m pytest -q

test: lint typecheck unit

# The suite demo (issue 10): driver, scenario, controller, observer, static solver and recorder in
# lockstep sim time on the feasible circle with a tip-load step, recorded to report/demo_bag; then
# flop_analyze prints the metrics table and writes metrics.json and the plots into report/demo/.
demo: venv
	rm -rf report/demo_bag report/demo
	mkdir -p report
	$(BIN)/flop_bringup demo_recorded --record report/demo_bag 2>&1 | tee report/demo_bringup.log | grep -E '^\[bringup\]'
	$(BIN)/flop_analyze report/demo_bag --out report/demo

# Headless Chromium for the viewer's browser test (test/integration/test_viewer_browser.py): Debian's
# chromium and chromium-driver; nothing is done when they are there already
browser:
	@if [ -x /usr/bin/chromium ] && [ -x /usr/bin/chromedriver ]; then echo "browser: /usr/bin/chromium is installed"; \
	else apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium chromium-driver >/dev/null; fi

# The closed-loop suite in real time with the live cockpit (flop_viewer): open the printed URL; Ctrl-C stops
demo-live: venv
	$(BIN)/flop_bringup live --view

# The model-level comparison (static solvers against each other, figures and plots in report/)
demo-static: venv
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
