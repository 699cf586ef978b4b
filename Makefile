# dummyarm: `make demo` runs the main job on the twin; `make test` runs the whole suite.
# Both install what they need: Debian packages (tools/deps.sh) and a virtualenv in .venv.
SHELL := /bin/bash
.DEFAULT_GOAL := help

VENV ?= .venv
PY := $(VENV)/bin/python
VENV_STAMP := $(VENV)/.installed
PYTHON_DIRS := host tests hardware tools

# DEPS installs the Debian packages. tools/fresh-machine-check.sh runs the real first run; to
# watch the order without removing packages, point DEPS at a step that creates ARDUINO_AVR.
DEPS ?= tools/deps.sh

.PHONY: help deps clean

help:
	@echo "make demo   run the paper's experiment on the twin (no hardware needed)"
	@echo "make test   install what is missing and run the whole suite"
	@echo "make bench  print the benchmark tables"

deps:
	@$(DEPS)

clean:
	rm -rf build

# Every goal that needs the Debian packages runs tools/deps.sh first and then make again. This
# first pass reads nothing of an installed package (the Arduino core's file list, simavr's
# pkg-config flags): on a fresh machine those only exist once deps.sh has run.
NEEDS_DEPS := venv lint format pytest test demo bench firmware sim native-test fuzz
ifndef DUMMYARM_DEPS_DONE
.PHONY: $(NEEDS_DEPS) deps-then-make
$(NEEDS_DEPS): deps-then-make
	@:
deps-then-make:
	@$(DEPS)
	@$(MAKE) --no-print-directory DUMMYARM_DEPS_DONE=1 $(filter $(NEEDS_DEPS),$(MAKECMDGOALS))
else
.PHONY: venv lint format test pytest demo bench

$(VENV_STAMP): pyproject.toml
	@test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	@touch $@

venv: $(VENV_STAMP)

include firmware/firmware.mk

lint: venv
	$(VENV)/bin/ruff check $(PYTHON_DIRS)
	$(VENV)/bin/ruff format --check $(PYTHON_DIRS)
	clang-format --dry-run -Werror $(C_SOURCES)
	$(VENV)/bin/pio project config >/dev/null

format: venv
	$(VENV)/bin/ruff check --fix $(PYTHON_DIRS)
	$(VENV)/bin/ruff format $(PYTHON_DIRS)
	clang-format -i $(C_SOURCES)

# The suite runs on PYTEST_WORKERS processes (pytest-xdist), a test file to a worker (the groups
# of tests/conftest.py): tests that share a port or a pty are in one file. Most of the suite waits
# on real-time devices (the twin's FRI cycles, the emulated dummy, simavr) rather than computing,
# so four workers on two cores overlap those waits (the whole pytest run took 490 s so, idle).
# The groups go out longest first, in the order conftest.py collects them (--no-loadscope-reorder).
# No test judges the machine's speed, so the load they make is safe. `make pytest PYTEST_WORKERS=0` runs
# the suite in this process alone; PYTEST_ARGS narrows it (`make pytest PYTEST_ARGS=tests/timeline`).
PYTEST_WORKERS ?= 4
PYTEST_ARGS ?=
pytest: venv firmware sim
	$(PY) -m pytest -q -n $(PYTEST_WORKERS) --dist loadgroup --no-loadscope-reorder --durations=15 $(PYTEST_ARGS)

# The checks share no port or file, so the short ones run side by side (the firmware's, simavr
# harness's and fuzzers' compiles on both cores, lint, the native tests), each one's output printed
# whole when it ends; then pytest, whose progress shows as it goes (held back as a whole, nine
# minutes of it would look like a hang). `make test TEST_JOBS=1` runs the short checks one by one.
TEST_JOBS ?= 4
test:
	@$(MAKE) --no-print-directory -j$(TEST_JOBS) --output-sync=target lint native-test fuzz firmware sim
	@$(MAKE) --no-print-directory pytest

demo: venv firmware sim
	$(VENV)/bin/dummyarm reproduce --out build/demo --force

bench: venv firmware sim
	$(PY) tests/bench/run.py
endif
