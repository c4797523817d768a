# Every target creates .venv on first use and installs the package into it.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-fast typecheck bench lint clean

# Makefile is a prerequisite too: the install line (extras) lives here. The ray extra makes
# `make test` run the Ray backend tests, the two-node cluster one included.
# A half-built .venv (interrupted venv creation or install, a moved checkout, a removed
# system Python) is detected by its pip not running, and rebuilt from scratch. The stamp is
# written only after the install succeeded, so a failed install is retried on the next run.
$(STAMP): pyproject.toml Makefile
	@if ! $(BIN)/python -m pip --version >/dev/null 2>&1; then \
		echo "creating $(VENV) (none, or a broken one)"; \
		rm -rf $(VENV); \
		$(PY) -m venv $(VENV) || { rm -rf $(VENV); \
			echo "error: '$(PY) -m venv' failed: apt-get install python3-venv" >&2; exit 1; }; \
	fi
	rm -f $(STAMP)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[dev,ray]"
	touch $(STAMP)

demo: $(STAMP)
	bash scripts/demo.sh

# The full suite (what .ci/run calls): the type checker, then every test.
test: $(STAMP) typecheck
	$(BIN)/python -m pytest -q --durations=15

# The inner loop: unit tests only (no multi-second end-to-end runs), under a minute.
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

typecheck: $(STAMP)
	$(BIN)/mypy

bench: $(STAMP)
	$(BIN)/marta bench

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/ruff format --check src tests benchmarks scripts

clean:
	rm -rf $(VENV) build dist src/*.egg-info
