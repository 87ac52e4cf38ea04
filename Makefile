# One place for set-up: every target below installs what it needs into .venv
# from constraints.txt (the pinned versions) on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

COMPAT_VENV := .venv-compat
COMPAT_STAMP := $(COMPAT_VENV)/.installed
# Ubuntu 24.04's Jazzy runs Python 3.12: the compat venv uses a 3.12 when this machine has one
# (on PATH, or a pyenv build), else $(PY), and test-compat says which it got.
COMPAT_PY ?= $(or $(firstword $(foreach p,$(shell command -v python3.12 2>/dev/null) $(wildcard $(HOME)/.pyenv/versions/3.12*/bin/python3.12),$(if $(shell $(p) -c 'import sys; print(sys.version_info[:2] == (3, 12) or "")' 2>/dev/null),$(p)))),$(PY))
# Every pin of constraints.txt, with the apt stack's versions of the packages it pins instead.
APT_PINNED = $(shell sed -n 's/==.*//p' constraints-jazzy-apt.txt | paste -sd'|')

.PHONY: setup demo demo-all readme test test-main test-compat bench clean

$(STAMP): constraints.txt setup.py package.xml
	@$(PY) -c 'import sys; v = sys.version_info; sys.exit(0 if v >= (3, 11) else f"make: PY=$(PY) is Python {v[0]}.{v[1]}; the pins in constraints.txt (numpy 2.4, scipy 1.17) need Python 3.11 or newer: run make PY=python3.12 (or any 3.11+)")'
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[ros,bags,dev]'
	touch $(STAMP)

setup: $(STAMP)

## The default OSL experiment: frequency response (Table III) beside the paper.
demo: $(STAMP)
	$(BIN)/sea_experiment osl_frequency_response --out runs/demo

## Every offline experiment of both papers.
demo-all: $(STAMP)
	$(BIN)/sea_experiment osl_frequency_response --out runs/osl_frequency_response
	$(BIN)/sea_experiment osl_walking_perturbation --out runs/osl_walking_perturbation
	$(BIN)/sea_experiment rfsea_mass_estimation --out runs/rfsea_mass_estimation
	$(BIN)/sea_experiment rfsea_force_step --out runs/rfsea_force_step

$(COMPAT_STAMP): constraints-jazzy-apt.txt constraints.txt setup.py package.xml
	$(COMPAT_PY) -m venv $(COMPAT_VENV)
	$(COMPAT_VENV)/bin/pip install --quiet --upgrade pip
	{ grep -viE '^($(APT_PINNED))==' constraints.txt; cat constraints-jazzy-apt.txt; } > $(COMPAT_VENV)/constraints.txt
	$(COMPAT_VENV)/bin/pip install --quiet -c $(COMPAT_VENV)/constraints.txt -e '.[ros,bags,dev]'
	touch $(COMPAT_STAMP)

## The whole test suite (this is what .ci/run runs): everything on the pinned
## versions, then everything again on Ubuntu 24.04's Jazzy stack (Python 3.12 where
## this machine has it, numpy 1.26, scipy 1.11, PyYAML 6.0.1) with the ROS wheels for it.
test: test-main test-compat

test-main: $(STAMP)
	$(BIN)/python -m pytest -q test

test-compat: $(COMPAT_STAMP)
	@$(COMPAT_VENV)/bin/python -c 'import sys, numpy, scipy; v = sys.version_info; print(f"test-compat: Python {v[0]}.{v[1]}.{v[2]}, numpy {numpy.__version__}, scipy {scipy.__version__}" + ("" if v[:2] == (3, 12) else " (no Python 3.12 on this machine: Jazzy runs 3.12)"))'
	$(COMPAT_VENV)/bin/python -m pytest -q -p no:cacheprovider test

## Regenerate the results blocks of README.md from the code.
readme: $(STAMP)
	$(BIN)/python tools/update_readme.py

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) $(COMPAT_VENV) build install log runs
