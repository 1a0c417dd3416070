# The commands people type. Everything installs into .venv from pyproject.toml.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
# `make bench` also times this commit's engine against the current code, in the same run;
# `make bench BASELINE=` (empty) leaves the comparison out.
BASELINE ?= fbf5173
# More options for bench/bench.py, e.g. `make bench BENCH_ARGS=--no-million` (skips the
# 10^6-case sweep of issue 13's table, minutes) or BENCH_ARGS="--quick --json bench.json".
BENCH_ARGS ?=

.PHONY: install test lint paper smoke bench clean clean-cache

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

lint: install
	$(BIN)/ruff check .
	$(BIN)/lint-imports

test: install lint
	$(BIN)/python -m pytest -q
	NUMBA_DISABLE_JIT=1 $(BIN)/python -m pytest -q -m nojit  # the kernels' Python, unjitted

paper: install
	IMPULSE_SWEEP=$(BIN)/impulse-sweep bash scripts/paper.sh

smoke: install
	$(BIN)/impulse-sweep run configs/smoke.yaml --out results/smoke

bench: install
	$(BIN)/python bench/bench.py $(if $(BASELINE),--baseline $(BASELINE)) $(BENCH_ARGS)

clean-cache:
	find impulse_sweep -name '*.nbi' -delete -o -name '*.nbc' -delete

clean: clean-cache
	rm -rf $(VENV) results/*/ .pytest_cache
