# cstsim developer entry points. `make run` and `make test` set up .venv first.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# test processes: one per core (pytest-xdist); the tests of one file share a process
JOBS ?= $(shell nproc 2>/dev/null || echo 2)

.PHONY: run test test-slow test-all lint bench validate clean core-test

$(STAMP): pyproject.toml setup.py src/cstsim/_build_core.py src/cstsim/_cflags.py core/flags.mk $(wildcard core/src/*.c core/src/*.h core/include/* core/fmi/* core/fmi/include/*)
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e ".[test]"
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/cstsim run

# the quick suite (about two minutes): lint, types and every test not marked slow
# (tests/conftest.py lists the slow ones); test-slow runs those, test-all everything
test: lint
	$(BIN)/python -m pytest -n $(JOBS) --dist loadfile -m "not slow"
	@echo "slow tests left out: run 'make test-slow' (or 'make test-all' for everything)"

test-slow: $(STAMP)
	$(BIN)/python -m pytest -n $(JOBS) --dist loadfile -m slow

test-all: lint
	$(BIN)/python -m pytest -n $(JOBS) --dist loadfile

lint: $(STAMP)
	$(BIN)/ruff check src tests bench examples
	$(BIN)/ruff format --check src tests bench examples
	$(BIN)/mypy

validate: $(STAMP)
	$(BIN)/cstsim validate

bench: $(STAMP)
	$(BIN)/python bench/bench_solver.py
	$(BIN)/python bench/bench_batch.py
	$(BIN)/python bench/bench_replay.py
	$(BIN)/python bench/bench_fmu.py
	$(BIN)/python bench/bench_frontdoor.py
	$(BIN)/python bench/bench_optimise.py

# the C core alone (core/Makefile, flags from core/flags.mk): library and C tests
core-test:
	$(MAKE) -C core test

clean:
	rm -rf $(VENV) build out src/cstsim/_core*.so src/cstsim/_core.c core/build
