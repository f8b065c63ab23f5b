# Quick start: `make demo` (install, then solve, validate and plot the default scenario)
# and `make test` (install, run the test suite). Both work on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SCENARIO ?= scenarios/double_integrator_3d.yaml
RESULTS := results

.PHONY: install demo test bench bench-readme reproduce reproduce-ci clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	@mkdir -p $(RESULTS)
	$(BIN)/erosion solve $(SCENARIO) -o $(RESULTS)/demo.h5 --overwrite
	$(BIN)/erosion validate $(RESULTS)/demo.h5
	$(BIN)/erosion plot $(RESULTS)/demo.h5 -o figures/demo --overwrite

test: $(STAMP)
	$(BIN)/python -m pytest -q

# One table of solve and validate times against the baseline and the random-number floor (issue 15);
# `make bench BENCH_FLAGS=--quick` for a short run; `make bench-readme` copies the table into README.md.
BENCH_FLAGS ?=
BENCH_TABLE := results/bench.md
bench: $(STAMP)
	$(BIN)/python bench/run.py --markdown $(BENCH_TABLE) $(BENCH_FLAGS)

bench-readme: $(STAMP)
	$(BIN)/python bench/update_readme.py $(BENCH_TABLE)

reproduce: $(STAMP)
	$(BIN)/python bench/reproduce.py

# CI: both paper cases solved, validated with the fewest paths that certify delta, checked.
reproduce-ci: $(STAMP)
	$(BIN)/python bench/reproduce.py --ci

clean:
	rm -rf $(VENV) $(RESULTS) .pytest_cache
