# The README's test command is `make test`: it creates .venv, installs the project with its test
# dependencies, then runs lint, types and the whole test suite. CI (.ci/run) runs exactly this.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install browser-deps test lint typecheck pytest serve bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The browser tests (tests/browser) drive Debian's chromium with Playwright (never `playwright
# install`) and check every page with axe-core from npm. As root (CI) a missing chromium is
# installed with apt; otherwise the tests fail saying how to install it.
CHROMIUM := /usr/bin/chromium
AXE := $(VENV)/axe/node_modules/axe-core/axe.min.js

$(AXE):
	npm install --silent --no-audit --no-fund --prefix $(VENV)/axe axe-core@4

browser-deps: $(AXE)
	@if [ ! -x $(CHROMIUM) ] && [ "$$(id -u)" = 0 ]; then \
		apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	fi

install: $(STAMP) browser-deps

lint: $(STAMP)
	$(BIN)/ruff check app worker tests bench
	$(BIN)/ruff format --check app worker tests bench

typecheck: $(STAMP)
	$(BIN)/mypy

# pytest exits 5 when it collects no test: that is a failure here, as any non-zero code is.
pytest: $(STAMP) browser-deps
	$(BIN)/python -m pytest

test: lint typecheck pytest

serve: $(STAMP)
	$(BIN)/drivebench serve

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache build *.egg-info
