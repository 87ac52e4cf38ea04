# One place for set-up: every target below installs what it needs into .venv
# from constraints.txt (the pinned versions) on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: setup demo demo-all test bench clean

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

## The whole test suite (this is what .ci/run runs).
test: $(STAMP)
	$(BIN)/python -m pytest -q test

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) build install log runs
