# Two commands on a fresh clone (Python 3.11 and the package registries only):
#   make demo   set up .venv and run the main job
#   make test   set up .venv and run the quick tests (not marked integration or slow: about 2 minutes)
#   make test-all  the whole default suite (what CI runs: .ci/run)
PYTHON ?= python3.11
VENV := .venv
STAMP := $(VENV)/.installed

.PHONY: setup demo test test-all test-slow bench

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet -e '.[all,test]'
	$(VENV)/bin/python -m robotarium_bridge.server_env  # the Robotarium servers' Python 3.10 and libraries, cached
	touch $(STAMP)

demo: setup
	$(VENV)/bin/phmarl cosim

test: setup
	$(VENV)/bin/python -m pytest -m 'not slow and not integration'

test-all: setup
	$(VENV)/bin/python -m pytest

test-slow: setup
	$(VENV)/bin/python -m pytest -m slow

bench: setup
	$(VENV)/bin/python benchmarks/policy_inference.py
	$(VENV)/bin/python benchmarks/train_throughput.py
	$(VENV)/bin/python benchmarks/world_step.py
	$(VENV)/bin/python benchmarks/bus_latency.py
	$(VENV)/bin/python benchmarks/robotarium_rehearsal.py
	$(VENV)/bin/python benchmarks/barrier_qp.py
	$(VENV)/bin/python benchmarks/member_flood.py
	$(VENV)/bin/python benchmarks/load_tolerance.py
	$(VENV)/bin/phmarl cosim > /dev/null && $(VENV)/bin/python benchmarks/link_fates.py
