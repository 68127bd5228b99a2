# hierplan: `make demo` runs the closed loop, `make test` runs every check. Both set up first.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: all setup test lint typecheck pytest bench demo lock clean help

all: test

help:
	@echo "make setup      create .venv, install pinned requirements, colcon build (idempotent)"
	@echo "make test       setup + ruff + mypy --strict + pytest"
	@echo "make demo       setup + the closed-loop demo on the paper's known world (writes out/demo/)"
	@echo "make bench      setup + the benchmarks in bench/ (writes out/bench/)"
	@echo "make lock       regenerate requirements.lock from .venv"

setup:
	@bash scripts/setup.sh

lint: setup
	@echo "[test] ruff check + format --check"
	@$(VENV)/bin/ruff check src test bench scripts hierplan_global hierplan_mid hierplan_vision hierplan_terk_bridge
	@$(VENV)/bin/ruff format --check src test bench scripts hierplan_global hierplan_mid hierplan_vision hierplan_terk_bridge

typecheck: setup
	@echo "[test] mypy --strict src/"
	@$(VENV)/bin/mypy

pytest: setup
	@echo "[test] pytest"
	@$(PY) -m pytest $(PYTEST_ARGS)

test: lint typecheck pytest

bench: setup
	@$(PY) -m bench $(BENCH_ARGS)

demo: setup
	@./hierplan demo $(DEMO_ARGS)

lock:
	@$(PY) scripts/lock.py

clean:
	rm -rf build install log out test-logs .pytest_cache .mypy_cache .ruff_cache
