# drill_sim: `make install`, `make demo`, `make test`. Everything the project needs is installed
# here, into .venv at the repository root; a second `make install` does nothing slow.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PYTHON ?= python3

# DDS discovery stays on this machine; a user on a rig network overrides these.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 42
export PYTHONUNBUFFERED := 1

.PHONY: install demo test bench clean

install: $(STAMP)

$(STAMP): requirements.txt requirements-test.txt setup.py setup.cfg package.xml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements-test.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -e .
	touch $(STAMP)

demo: install
	rm -rf runs/demo
	mkdir -p runs
	$(VENV)/bin/drill_sim simulate --params config/default.yaml --scenario config/scenarios/rpm_step.yaml \
		--duration 60 -o runs/demo
	@echo "bag written to runs/demo (open it with rosbags, Foxglove or 'ros2 bag info runs/demo')"

test: install
	$(PY) -m pytest -q test

bench: install
	$(PY) bench/simulate_speed.py

clean:
	rm -rf build install log runs .pytest_cache
