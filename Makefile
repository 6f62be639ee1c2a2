# SkyEye ROS 2: two commands on a fresh machine.
#   make demo   creates .venv, installs everything, runs the main job
#   make test   creates .venv if needed, runs the whole suite
SHELL := /bin/bash
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp

# DDS traffic stays on this machine; tests pick their own ROS_DOMAIN_ID per process.
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: venv lint test demo demo-train bench clean help

help:
	@echo "make demo   - create .venv, install, replay the sample drive through the shipped model and the live node"
	@echo "make demo-train - the whole pipeline from the sample drive at a small size, with the time of each step"
	@echo "make lint   - ruff check (lint + import order, ruff.toml)"
	@echo "make test   - create .venv if needed, ruff check, then the test suite"
	@echo "make bench  - run the benchmarks (slow; writes benchmarks/results/*.json)"

$(STAMP): setup.py package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip setuptools wheel
	$(PY) -m pip install --quiet -e '.[ros,test]'
	@touch $(STAMP)

venv: $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check .

# Two pytest processes: the ROS tests (DDS participants, executor threads) run apart from the torch-heavy core
# tests; in one process, three fusion node tests lost every DDS message after ~10 min of core tests (2026-12-17),
# while each directory passes on its own.
test: $(STAMP) lint
	@set +e; rc=0; for part in tests/core tests/ros; do \
	  $(PY) -m pytest -q -ra $$part; r=$$?; \
	  if [ $$r -eq 5 ]; then echo "make test: pytest collected no tests in $$part: treating as a failure"; r=1; fi; \
	  if [ $$r -ne 0 ]; then rc=$$r; fi; \
	done; exit $$rc

demo: $(STAMP)
	$(VENV)/bin/skyeye demo

demo-train: $(STAMP)
	$(VENV)/bin/skyeye demo --train

bench: $(STAMP)
	bash benchmarks/run_all.sh

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
