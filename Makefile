# SureGrip Lab. `make demo` and `make test` bootstrap .venv (and system packages) on first use.
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DEMO   := demo

.PHONY: demo test lint bench clean

TSTAMP := $(VENV)/.installed-test

$(STAMP): pyproject.toml scripts/bootstrap.sh
	@bash scripts/bootstrap.sh

$(TSTAMP): $(STAMP)
	@bash scripts/bootstrap.sh --test
	@touch $(TSTAMP)

demo: $(STAMP)
	$(BIN)/labrun protocols/pull_cone.yaml --yes --seed 1 --out $(DEMO)/results
	$(BIN)/labrun render fig7 $(DEMO)/fig7.npy --seed 1
	$(BIN)/labrun detect $(DEMO)/fig7.npy --table
	$(BIN)/labrun report $(DEMO)/results --out $(DEMO)/report --compare results/paper

test: $(TSTAMP)
	$(BIN)/ruff check suregrip tests benchmarks
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check suregrip tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_detect.py
	$(BIN)/python benchmarks/bench_report.py
	$(BIN)/python benchmarks/bench_gauge.py
	$(BIN)/python benchmarks/bench_vo.py

clean:
	rm -rf $(VENV) $(DEMO) .pytest_cache .ruff_cache
