# usv-colav: every target bootstraps its own virtualenv from python3.
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
export MAVLINK20 := 1
export MAVLINK_DIALECT := ardupilotmega
MAVPROXY_PINS := MAVProxy==1.8.75 pynmeagps==1.1.8 defusedxml==0.7.1 pyserial==3.5

.PHONY: demo test bench campaign venv clean docker-smoke mutation

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,report,campaign]'
	# MAVProxy, a real GCS for tests/e2e/test_e2e_gcs.py, without its hard map/camera dependencies
	# (vtk, opencv-python: ~0.9 GB that its console mode never imports)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --no-deps $(MAVPROXY_PINS)
	$(BIN)/usv-colav warm-up
	# matplotlib's font list (built once per user on its first import, a few seconds), so that the first
	# 'make demo' does not build it while it draws the plots
	$(BIN)/python -c "import matplotlib.font_manager"
	touch $(STAMP)

venv: $(STAMP)

## the main job: plant + service + Zenoh subscriber on loopback, Table 3 scenario, sped up
demo: $(STAMP)
	$(BIN)/python tools/demo.py $(DEMO_ARGS)

## the test suite (what .ci/run runs); as root it installs Debian's chromium for the report's render test.
## PYTEST_WORKERS processes (pytest-xdist; 0 = one process), each test file on one worker (module fixtures
## run once); PYTEST_ARGS="tests/service/test_statustext.py -x" for a part of it
PYTEST_WORKERS ?= 2
test: $(STAMP)
	@command -v chromium >/dev/null 2>&1 || [ "$$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1 || \
	  { apt-get update -qq >/dev/null 2>&1; DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null 2>&1; } || true
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile $(PYTEST_ARGS)

## a quick scenario campaign (lockstep, 2 Dask workers): the canonical set + 20 random encounters
CAMPAIGN_ARGS ?= --source config/scenarios --source random:20 --workers 2 --out runs/campaign-quick
campaign: $(STAMP)
	$(BIN)/usv-colav campaign run $(CAMPAIGN_ARGS)

## benchmarks (installs the reference optimizers too); each prints a table
bench: $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,report,campaign,bench]'
	$(BIN)/python -m bench.run_all $(BENCH_ARGS)

## build the image and run check-config + a short loop against the plant (skipped without docker/podman)
docker-smoke: $(STAMP)
	tools/docker_smoke.sh

## mutation testing of the safety core with mutmut (not in CI; docs/testing.md): every mutant in scope,
## or MUTATION_ARGS="--sample 40" for a seeded sample per module; prints mutmut's score per module
mutation: $(STAMP)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[test,report,campaign,mutation]'
	$(BIN)/python tools/mutation.py $(MUTATION_ARGS)

## the virtualenv and build artefacts; not runs/ (demo outputs and resumable campaigns: remove those by hand)
clean:
	rm -rf $(VENV) build *.egg-info mutants
