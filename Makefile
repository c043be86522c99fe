# Two commands on a fresh clone: `make run` (set up, train + evaluate on the default config)
# and `make test` (set up, run the test suite). Everything installs into .venv.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

.PHONY: setup run test test-all lint bench wheel-check

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

run: setup
	$(PY) launch/run.py $(ARGS)

test: setup  # two workers, a test file each at a time (the suite's module fixtures train once)
	$(PY) -m pytest -q -n 2 --dist loadfile

test-all: setup
	$(PY) -m pytest -q -n 2 --dist loadfile -m ''

bench: setup  # the population benchmark against Stable-Baselines3 (benchmarks/README.md has the rest)
	$(PY) -m pip install --quiet -e '.[bench]'
	$(PY) benchmarks/population.py

wheel-check:  # build the wheel, install it in a clean venv, train/evaluate/report elsewhere
	.ci/wheel-check

lint: setup
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
