# The README's test command is `make test`: it creates .venv, installs the project with its test
# dependencies, then runs lint, types and the whole test suite. CI (.ci/run) runs exactly this.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test lint typecheck pytest serve bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

lint: $(STAMP)
	$(BIN)/ruff check app worker tests bench
	$(BIN)/ruff format --check app worker tests bench

typecheck: $(STAMP)
	$(BIN)/mypy

# pytest exits 5 when it collects no test: that is a failure here, as any non-zero code is.
pytest: $(STAMP)
	$(BIN)/python -m pytest

test: lint typecheck pytest

serve: $(STAMP)
	$(BIN)/drivebench serve

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache build *.egg-info
