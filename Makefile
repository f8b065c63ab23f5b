# Quick start: `make demo` (install, then solve, validate and plot the default scenario)
# and `make test` (install with the test extras, run the test suite). Both work on a fresh machine.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
SCENARIO ?= scenarios/double_integrator_3d.yaml
RESULTS := results

.PHONY: install demo test lint docs bench bench-readme reproduce reproduce-ci clean

# The package and its dependencies only; the test extras (pytest, hypothesis, dask, cvxpy, ...) on top for `make test`.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e .
	touch $(STAMP)

$(TEST_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e '.[test]'
	touch $(TEST_STAMP)

install: $(STAMP)

demo: $(STAMP)
	@mkdir -p $(RESULTS)
	$(BIN)/erosion solve $(SCENARIO) -o $(RESULTS)/demo.h5 --overwrite
	$(BIN)/erosion validate $(RESULTS)/demo.h5
	$(BIN)/erosion plot $(RESULTS)/demo.h5 -o figures/demo --overwrite
	@echo "next: source $(VENV)/bin/activate  (puts erosion on the PATH), then: erosion check scenarios/unicycle.yaml"

test: $(TEST_STAMP)
	$(BIN)/python -m pytest -q

# The generated table of datasets of docs/result-file.md, from erosion_cli/io/file_format.py.
docs: $(STAMP)
	$(BIN)/python scripts/result_file_doc.py

# ruff with the rules of pyproject.toml's [tool.ruff] (ruff is in the test extras).
lint: $(TEST_STAMP)
	$(BIN)/ruff check .

# One table of solve and validate times against the baseline and the random-number floor (issue 15);
# `make bench BENCH_FLAGS=--quick` for a short run; `make bench-readme` copies the table into docs/results.md.
BENCH_FLAGS ?=
BENCH_TABLE := results/bench.md
bench: $(STAMP)
	$(BIN)/python bench/run.py --markdown $(BENCH_TABLE) $(BENCH_FLAGS)

bench-readme: $(STAMP)
	$(BIN)/python scripts/update_results.py $(BENCH_TABLE)

reproduce: $(STAMP)
	$(BIN)/python bench/reproduce.py

# CI: both paper cases solved, validated with the fewest paths that certify delta, checked.
reproduce-ci: $(STAMP)
	$(BIN)/python bench/reproduce.py --ci

clean:
	rm -rf $(VENV) $(RESULTS) .pytest_cache
