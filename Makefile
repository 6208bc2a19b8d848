# Every target creates the environment it needs: `make run` and `make test`
# work on a fresh clone with nothing installed but Python 3.10+. `make run` installs
# the core package (what the simulated cell needs); `make test` adds every extra the
# tests drive (the Franka backend and franky-sim, Ray, the ROS 2 stack, the tools).
PYTHON ?= python3
export OPENBLAS_NUM_THREADS ?= 1
VENV := .venv
BIN := $(VENV)/bin
CORE := $(VENV)/.core
STAMP := $(VENV)/.installed
EXTRAS := dev,bench,franka,cluster,ros2,ros2-test

.PHONY: run test lint schemas bench clean

$(CORE): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e .
	$(BIN)/python -m pbd.perception.warmup
	$(BIN)/python -m pbd.control.warmup
	touch $(CORE)

$(STAMP): $(CORE)
	$(BIN)/pip install --quiet -e '.[$(EXTRAS)]'
	touch $(STAMP)

## run: the main job on the embedded default
run: $(CORE)
	$(BIN)/pbd run examples/wafer_tray_stacking.json --cell examples/cells/sim_panda.json

## test: lint and the test suite
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest --durations=15

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

schemas: $(CORE)
	$(BIN)/pbd schema --out schemas

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
