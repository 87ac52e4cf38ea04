# One place for set-up: every target below installs what it needs into .venv
# from constraints.txt (the pinned versions) on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

COMPAT_VENV := .venv-compat
COMPAT_STAMP := $(COMPAT_VENV)/.installed
# Core tests: everything that needs neither rclpy nor bag libraries.
ROS_TESTS_RE := nodes|contract|bringup|colcon|equivalence|recorder|bagio|analysis|replay|realtime|lockstep
CORE_TESTS = $(shell ls test/test_*.py | grep -vE '$(ROS_TESTS_RE)')

.PHONY: setup demo demo-all readme test test-main test-compat bench clean

$(STAMP): constraints.txt setup.py package.xml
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

$(COMPAT_STAMP): constraints-jazzy-apt.txt setup.py
	$(PY) -m venv $(COMPAT_VENV)
	$(COMPAT_VENV)/bin/pip install --quiet -r constraints-jazzy-apt.txt
	$(COMPAT_VENV)/bin/pip install --quiet --no-deps -e .
	touch $(COMPAT_STAMP)

## The whole test suite (this is what .ci/run runs): everything on the pinned
## versions, then the core tests again on Ubuntu 24.04's numpy 1.26 / scipy 1.11.
test: test-main test-compat

test-main: $(STAMP)
	$(BIN)/python -m pytest -q test

test-compat: $(COMPAT_STAMP)
	$(COMPAT_VENV)/bin/python -m pytest -q -p no:cacheprovider $(CORE_TESTS)

## Regenerate the results blocks of README.md from the code.
readme: $(STAMP)
	$(BIN)/python tools/update_readme.py

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) $(COMPAT_VENV) build install log runs
