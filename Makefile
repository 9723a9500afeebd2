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
	$(VENV)/bin/python -m pytest --durations=30

test-slow: setup
	$(VENV)/bin/python -m pytest -m slow

BENCHES ?= policy_inference world_step pybullet_rest_drift bus_latency barrier_qp train_throughput padding_bound \
	robotarium_rehearsal member_flood load_tolerance recorder_write link_fates
# make bench: measure each (on an idle machine), keep its run folder in runs/bench/ and make its page in docs/results/;
# make bench BENCHES=world_step: one of them. recorder_write and link_fates read the newest co-simulation (make demo).
bench: setup
	@ls runs/cosim/*/run.mcap > /dev/null 2>&1 || $(VENV)/bin/phmarl cosim > /dev/null
	@for b in $(BENCHES); do \
	  $(VENV)/bin/python benchmarks/$$b.py --out runs/bench/$$b && \
	  $(VENV)/bin/phmarl report runs/bench/$$b --out docs/results/bench_$$b.md || exit 1; \
	done
