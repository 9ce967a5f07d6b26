# SureGrip Lab. `make demo` and `make test` bootstrap .venv (and system packages) on first use,
# installing exactly what requirements.lock holds.
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
TSTAMP := $(VENV)/.installed-test
DEMO   := demo
LATEST := .venv-latest
SHELL  := bash
PYVER  := $(shell cat .python-version)
COMPILE = pip compile pyproject.toml --extra dev --generate-hashes --python-version $(PYVER) \
          --quiet --custom-compile-command "make lock"

.PHONY: demo test lint bench lock test-latest clean

$(STAMP): pyproject.toml requirements.lock .python-version scripts/bootstrap.sh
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
	$(BIN)/python -m pytest -q -n auto --dist loadgroup

lint: $(STAMP)
	$(BIN)/ruff check suregrip tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_detect.py
	$(BIN)/python benchmarks/bench_report.py
	$(BIN)/python benchmarks/bench_gauge.py
	$(BIN)/python benchmarks/bench_vo.py

# Refresh the lock on purpose: the newest versions inside pyproject.toml's ranges, then `make test`.
lock: $(STAMP)
	$(BIN)/uv $(COMPILE) --upgrade -o requirements.lock
	@echo "lock: requirements.lock refreshed; run make test, then commit it"

# The newest versions inside the ranges, in a separate environment, to see drift before a lock
# refresh meets it (not run by CI). The lock and .venv are left as they are.
test-latest: $(TSTAMP)
	rm -rf $(LATEST)
	$(BIN)/uv venv -q --python $(BIN)/python $(LATEST)
	$(BIN)/uv pip install -q --python $(LATEST)/bin/python --upgrade --refresh -e '.[dev]'
	@grep -o '^[A-Za-z0-9_.-]*==[^ ]*' requirements.lock | tr 'A-Z_' 'a-z-' | sort > $(LATEST)/locked.txt
	@$(BIN)/uv pip freeze --python $(LATEST)/bin/python --exclude-editable | tr 'A-Z_' 'a-z-' | sort > $(LATEST)/newest.txt
	@echo "test-latest: versions newer than the lock (< locked, > newest):"
	@diff $(LATEST)/locked.txt $(LATEST)/newest.txt | grep '^[<>]' || echo "  none"
	$(LATEST)/bin/ruff check suregrip tests benchmarks
	$(LATEST)/bin/python -m pytest -q -n auto --dist loadgroup

clean:
	rm -rf $(VENV) $(LATEST) $(DEMO) .pytest_cache .ruff_cache
