# Two commands on a fresh machine; each makes its own virtual environment first.
#   make demo   the main job on the simulated rig: stickslip-demo, report in ./report
#   make test   the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin

.PHONY: venv demo test study bench clean

$(BIN)/rig_node: requirements.txt setup.py package.xml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements.txt
	$(BIN)/pip install --quiet --no-deps -e .
	touch $@

venv: $(BIN)/rig_node

demo: venv
	$(BIN)/stickslip-demo

# the tests two at a time (pytest-xdist, a file per worker, each worker its own ROS_DOMAIN_ID),
# then those that judge the rig in real time alone on the machine
test: venv
	$(BIN)/python -m pytest -q -n 2 --dist loadfile -m 'not realtime' test
	$(BIN)/python -m pytest -q -m realtime test

bench: venv   # ratios against baselines, printed and in bench-results.json (about 18 minutes)
	$(BIN)/python bench/run.py

study: venv   # the controllers' closed-loop tables (about 6 minutes)
	$(BIN)/python bench/control_study.py

clean:
	rm -rf $(VENV) build install log *.egg-info
