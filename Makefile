# hpfcan developer targets. Every target creates or reuses .venv and installs what it needs.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
LOWEST := .venv-lowest
LOWEST_STAMP := $(LOWEST)/.installed-stamp

.PHONY: install demo test test-all test-lowest explore lint smoke bench paper clean

$(STAMP): pyproject.toml tools/install_sionna.sh
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	tools/install_sionna.sh $(BIN)/python
	touch $(STAMP)

install: $(STAMP)  ## create .venv and install hpfcan with its dev tools

demo: $(STAMP)  ## the main job on the shipped default scenario
	$(BIN)/hpfcan solve configs/paper-cluttered.yaml --out results/paper-cluttered-solve --overwrite

test: $(STAMP)  ## the default test suite (CI runs this)
	$(BIN)/python -m pytest -m "not slow" --benchmark-skip -q

test-all: $(STAMP)  ## every test, slow studies included
	$(BIN)/python -m pytest --benchmark-skip -q

explore: $(STAMP)  ## property tests on many fresh random examples (not part of `make test`)
	HYPOTHESIS_PROFILE=explore $(BIN)/python -m pytest -m "hypothesis and not slow" \
		--benchmark-skip -q -p no:cacheprovider tests

# A separate venv with the lowest declared version of every dependency (pins derived from
# pyproject.toml by tools/lowest_requirements.py; transitive dependencies resolve as usual).
$(LOWEST_STAMP): pyproject.toml tools/lowest_requirements.py
	rm -rf $(LOWEST)
	$(PYTHON) -m venv $(LOWEST)
	$(LOWEST)/bin/python -m pip install --quiet --upgrade pip
	$(LOWEST)/bin/python tools/lowest_requirements.py > $(LOWEST)/lowest-requirements.txt
	$(LOWEST)/bin/python -m pip install --quiet -r $(LOWEST)/lowest-requirements.txt
	$(LOWEST)/bin/python -m pip install --quiet --no-deps -e .
	tools/install_sionna.sh $(LOWEST)/bin/python
	touch $(LOWEST_STAMP)

test-lowest: $(LOWEST_STAMP)  ## the default suite on the lowest declared dependency versions
	$(LOWEST)/bin/python -m pytest -m "not slow" --benchmark-skip -q

lint: $(STAMP)  ## ruff's checks and its formatting, on the package and the tests
	$(BIN)/ruff check hpfcan tests
	$(BIN)/ruff format --check hpfcan tests

smoke: $(STAMP)
	$(BIN)/hpfcan solve configs/smoke.yaml --out results/smoke-solve --overwrite

bench: $(STAMP)  ## benchmarks; numbers go to bench/out/
	mkdir -p bench/out
	$(BIN)/python -m pytest tests/benchmarks --benchmark-only -q \
		--benchmark-json=bench/out/benchmarks.json

paper: $(STAMP)  ## every study of the paper; writes experiments/REPORT.md
	$(BIN)/python experiments/paper.py

clean:
	rm -rf results .pytest_cache .benchmarks bench/out $(LOWEST)
