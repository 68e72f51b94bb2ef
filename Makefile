# yaw_predictor: every environment step lives here, so a fresh machine needs only make.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# DDS stays on this machine in every target.
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST

.PHONY: venv run demo predict test test-fast lint bench clean validate-6dof validate-node-live

$(STAMP): requirements.txt requirements-dev.txt setup.py setup.cfg package.xml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -r requirements-dev.txt
	$(BIN)/pip install --quiet --no-deps --no-build-isolation -e .
	@# An editable install skips setup.py's data_files: lay the ament index entry,
	@# package.xml and config/ into the venv prefix as colcon would.
	mkdir -p $(VENV)/share/ament_index/resource_index/packages $(VENV)/share/yaw_predictor
	cp resource/yaw_predictor $(VENV)/share/ament_index/resource_index/packages/
	cp package.xml $(VENV)/share/yaw_predictor/
	cp -r config $(VENV)/share/yaw_predictor/
	@# ros2 run looks in <prefix>/lib/<pkg>/: link the entry points there too.
	mkdir -p $(VENV)/lib/yaw_predictor
	for exe in $$(ls $(BIN) | grep -E '^(yaw_predictor_node|flight_simulator_node)$$'); do \
	  ln -sf ../../bin/$$exe $(VENV)/lib/yaw_predictor/$$exe; done
	touch $(STAMP)

venv: $(STAMP)

# The main job: the embedded default end to end (node + simulator over DDS, live
# view, MCAP recording, replay report), then the batch prediction beside it.
run: venv
	$(BIN)/yaw-predictor demo -o out/demo --force
	$(BIN)/yaw-predictor predict -o out/prediction.csv --plot out/prediction.png -q --force

demo: run

predict: venv
	$(BIN)/yaw-predictor predict -o out/prediction.csv --plot out/prediction.png --force

# Every test (CI's command): test/unit (no rclpy, no processes), test/integration
# (ROS over DDS, processes), test/acceptance (slow references, the demo end to end),
# test/lint. Tiers and how to run them: test/README.md.
test: venv
	$(BIN)/python -m pytest -q test

# The fast tier alone (no rclpy, no processes).
test-fast: venv
	$(BIN)/python -m pytest -q test/unit

lint: venv
	$(BIN)/python -m pytest -q test/lint

bench: venv
	$(BIN)/python benchmarks/bench_predict.py
	$(BIN)/python benchmarks/bench_streaming.py
	$(BIN)/python benchmarks/bench_wkb.py
	$(BIN)/python benchmarks/bench_replay.py --repeat 3
	$(BIN)/python benchmarks/bench_recording.py --repeat 3

# Optional: Stone's theory against the RocketPy 6-DOF simulator (installs the extra).
validate-6dof: venv
	$(BIN)/pip install --quiet -r requirements-rocketpy.txt
	$(BIN)/python validation/validate_6dof.py

# Optional: the installed node against the RocketPy coasts played live, scored from its
# own recordings (installs the extra; out/validation_live/).
validate-node-live: venv
	$(BIN)/pip install --quiet -r requirements-rocketpy.txt
	$(BIN)/python validation/validate_node_live.py

clean:
	rm -rf $(VENV) build install log out *.egg-info
