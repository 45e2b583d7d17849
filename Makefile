# usv-colav: every target bootstraps its own virtualenv from python3.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
export MAVLINK20 := 1
export MAVLINK_DIALECT := ardupilotmega

.PHONY: demo test bench venv clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,report,campaign]'
	touch $(STAMP)

venv: $(STAMP)

## the main job: plant + service + Zenoh subscriber on loopback, Table 3 scenario, sped up
demo: $(STAMP)
	$(BIN)/python tools/demo.py $(DEMO_ARGS)

## the test suite (what .ci/run runs)
test: $(STAMP)
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

## benchmarks (installs the reference optimizers too); each prints a table
bench: $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,report,bench]'
	$(BIN)/python -m bench.run_all $(BENCH_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info runs
