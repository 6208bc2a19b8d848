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
NODE_STAMP := node_modules/.installed
EXTRAS := dev,bench,franka,cluster,ros2,ros2-test,xr,realsense

.PHONY: run test lint schemas bench clean xr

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

# The headset page's JavaScript packages, from package.json / package-lock.json (npm).
# `make run` needs none of them. `make xr`: three.js, for `pbd view --xr` and
# `pbd teach --input xr` users; the tests also take iwer (the headset emulator), and
# skip, saying why, when npm is missing.
xr: package.json package-lock.json
	npm ci --omit=dev --no-audit --no-fund

$(NODE_STAMP): package.json package-lock.json
	@if ! command -v npm >/dev/null 2>&1; then \
		echo "npm not found: the XR page's tests will skip (apt-get install nodejs npm)"; \
	elif npm ci --no-audit --no-fund; then \
		touch $(NODE_STAMP); \
	else \
		echo "npm ci failed: the XR page's tests will skip"; \
	fi

## run: the main job on the embedded default
run: $(CORE)
	$(BIN)/pbd run examples/wafer_tray_stacking.json --cell examples/cells/sim_panda.json

## test: lint and the test suite
test: $(STAMP) $(NODE_STAMP)
	$(BIN)/ruff check .
	$(BIN)/pytest --durations=15

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

schemas: $(CORE)
	$(BIN)/pbd schema --out schemas

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
