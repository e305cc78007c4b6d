# Every target creates the virtual environment it needs, so a fresh clone is enough.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint schemas bench clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

$(VENV)/.bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev,bench]'
	touch $(VENV)/.bench

run: $(STAMP)
	$(BIN)/wayplan serve --host 127.0.0.1 --port 8000

lint: $(STAMP)
	$(BIN)/ruff check service clients tests bench
	$(BIN)/ruff format --check service clients tests bench

test: lint
	$(BIN)/python -m pytest -q

schemas: $(STAMP)
	$(BIN)/python -m wayplan.schemas schemas

bench: $(VENV)/.bench
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
