# usv-colav: every target bootstraps its own virtualenv from python3.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
export MAVLINK20 := 1
export MAVLINK_DIALECT := ardupilotmega

.PHONY: demo test bench campaign venv clean mutation

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,report,campaign]'
	touch $(STAMP)

venv: $(STAMP)

## the main job: plant + service + Zenoh subscriber on loopback, Table 3 scenario, sped up
demo: $(STAMP)
	$(BIN)/python tools/demo.py $(DEMO_ARGS)

## the test suite (what .ci/run runs); as root it installs Debian's chromium for the report's render test
test: $(STAMP)
	@command -v chromium >/dev/null 2>&1 || [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1 || \
	  { apt-get update -qq >/dev/null 2>&1; DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null 2>&1; } || true
	$(BIN)/python -m pytest -q $(PYTEST_ARGS)

## a quick scenario campaign (lockstep, 2 Dask workers): the canonical set + 20 random encounters
CAMPAIGN_ARGS ?= --source config/scenarios --source random:20 --workers 2 --out runs/campaign-quick
campaign: $(STAMP)
	$(BIN)/usv-colav campaign run $(CAMPAIGN_ARGS)

## benchmarks (installs the reference optimizers too); each prints a table
bench: $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,report,bench]'
	$(BIN)/python -m bench.run_all $(BENCH_ARGS)

## mutation testing of the safety core with mutmut (not in CI; docs/testing.md): every mutant in scope,
## or MUTATION_ARGS="--sample 40" for a seeded sample per module; prints mutmut's score per module
mutation: $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,report,campaign,mutation]'
	$(BIN)/python tools/mutation.py $(MUTATION_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info runs mutants
