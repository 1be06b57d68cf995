# Set-up and everyday commands. `make demo` and `make test` work on a fresh machine.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
BROWSER_STAMP := $(VENV)/.browser

.PHONY: setup demo test lint typecheck schemas bench clean

$(STAMP): pyproject.toml tools/setup_system.sh
	bash tools/setup_system.sh
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet 'torch==2.13.0'
	$(BIN)/pip install --quiet -e '.[models,dask,dev]'
	touch $(STAMP)

setup: $(STAMP)

# chromium (apt) for the browser tests; Playwright itself comes with the dev extra. Where chromium
# cannot be installed the browser tests skip (saying how to install it), so this step never fails.
$(BROWSER_STAMP): $(STAMP) tools/setup_system.sh
	bash tools/setup_system.sh --browser || echo "chromium not installed: the browser tests will skip" >&2
	touch $(BROWSER_STAMP)

demo: $(STAMP)
	$(BIN)/uwlpd demo

test: $(STAMP) $(BROWSER_STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check uwlpd tests tools
	$(BIN)/lint-imports pyproject.toml --no-cache --no-logo

typecheck: $(STAMP)
	$(BIN)/mypy

schemas: $(STAMP)
	$(BIN)/uwlpd schemas --write schemas

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
