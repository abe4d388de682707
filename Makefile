# The two commands: `make demo` and `make test`; each sets itself up first (idempotent).
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
ENV := AMENT_PREFIX_PATH=$(CURDIR)/$(VENV) ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST PATH=$(CURDIR)/$(VENV)/bin:$$PATH

.PHONY: setup demo test test-slow test-all bench bench-smoke figures clean

setup:
	@bash scripts/setup.sh

demo: setup
	@$(ENV) $(PY) -m feed_axis_sim.cli launch config/servo_axis.yaml --mode lockstep --record bags

test: setup
	@$(VENV)/bin/ruff check -q feed_axis_sim test bench launch
	@$(VENV)/bin/mypy
	@$(ENV) $(PY) -m pytest -q test

# the slow set alone: reference runs, the workspace build with its colcon test, the tests across network
# namespaces (test/hosts: as root; they skip otherwise). CI runs it after make test
test-slow: setup
	@$(ENV) $(PY) -m pytest -q -m slow test

test-all: setup
	@$(ENV) $(PY) -m pytest -q -m "slow or not slow" test

bench: setup
	@$(ENV) $(PY) bench/run_all.py

bench-smoke: setup
	@$(ENV) $(PY) bench/run_all.py --smoke

# the documentation's figures (docs/figures/*.png, < 200 kB each; about 2 min): feed_axis_sim/analysis/figures.py
figures: setup
	@$(ENV) OPENBLAS_NUM_THREADS=1 $(PY) -m feed_axis_sim.analysis.figures docs/figures

clean:
	rm -rf build $(VENV) log
