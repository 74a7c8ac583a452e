# shake2learn — the two commands:
#     make demo    run the main job on the simulated rig (set-up and build included)
#     make test    run the whole test suite              (set-up and build included)
# plus `make demo-check` (the demo's claim over ten rig draws), `make bench` (speed/memory
# targets), `make paper` (the paper's experiments in simulation), `make lint` (ruff), `make build`,
# `make shell`, `make clean`.
# Everything is set up on first use: .venv from requirements/, then a colcon build of ros2_ws.

SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
WS := ros2_ws
RUN := scripts/s2l-run
STAMP_ENV := $(VENV)/.s2l-installed
STAMP_BUILD := $(WS)/install/.s2l-built
# Run-time knobs: `make demo SCENARIO=... SEED=... MAX_SHAKES=...`, `make demo-check SCENARIO=... REPEAT=...`,
# `make test PYTEST_ARGS="-k bags"`.
SCENARIO ?=
SEED ?=
REPEAT ?= 10
PYTEST_ARGS ?=
LINT_ARGS ?=
MAX_SHAKES ?=
DEMO_ARGS = $(strip $(if $(SCENARIO),--scenario $(SCENARIO),) $(if $(SEED),--seed $(SEED),) \
	$(if $(MAX_SHAKES),--max-shakes $(MAX_SHAKES),))

# Rebuild when any package file changes (colcon itself is incremental).
WS_SOURCES := $(shell find $(WS)/src -type f -not -name '*.pyc' -not -path '*/__pycache__/*' 2>/dev/null)

.PHONY: demo demo-check test bench paper lint build env shell lock clean distclean

demo: build
	$(RUN) s2l-demo $(DEMO_ARGS)

# The demo's claim: REPEAT live runs (rig seeds SEED.., default 1..10) and their tally; exits
# non-zero when the scenario's claim (config/scenarios.yaml `check`) does not hold.
demo-check: build
	$(RUN) s2l-demo $(DEMO_ARGS) --repeat $(REPEAT)

test: build
	$(RUN) python -m pytest tests $(PYTEST_ARGS)

bench: build
	$(RUN) python bench/run_all.py

# The paper's experiments on the simulated rig, beside the paper's numbers: docs/paper_report/.
paper: build
	$(RUN) s2l-paper --out docs/paper_report

# ruff over ros2_ws/src, tests, bench and tools (ruff.toml); `make lint LINT_ARGS=--statistics`.
lint: $(STAMP_ENV)
	tools/lint.sh $(LINT_ARGS)

env: $(STAMP_ENV)
build: $(STAMP_BUILD)

$(STAMP_ENV): requirements/ros-wheels.txt requirements/python.txt $(wildcard requirements/constraints-*.txt) tools/bootstrap.sh
	PYTHON=$(PYTHON) VENV=$(VENV) tools/bootstrap.sh
	touch $@

$(STAMP_BUILD): $(STAMP_ENV) $(WS_SOURCES)
	$(RUN) tools/build.sh
	touch $@

# An interactive shell with the environment (venv, ROS, the workspace) sourced.
shell: build
	@bash --rcfile <(echo 'source ~/.bashrc 2>/dev/null; source scripts/s2l-env.sh; PS1="(s2l) $$PS1"')

# Re-pin every transitive dependency after editing requirements/*.txt.
lock: $(STAMP_ENV)
	$(VENV)/bin/python tools/lock_constraints.py requirements/constraints-py$$($(VENV)/bin/python -c 'import sys; print("%d.%d" % sys.version_info[:2])').txt

clean:
	rm -rf $(WS)/build $(WS)/install $(WS)/log

distclean: clean
	rm -rf $(VENV)
