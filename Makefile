# Every target creates the virtual environment it needs, so a fresh clone is enough.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test lint schemas bench clean kernel-cache kernels bytecode

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

$(VENV)/.bench: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev,bench]'
	touch $(VENV)/.bench

# numba invalidates a cached kernel only when its own file changes, not when a helper it
# inlines from another file (heap.py, neighbours.py) does: drop the checkout's kernel
# cache whenever any kernel source differs from the last run.
KERNEL_HASH = $(shell cat service/wayplan/kernels/*.py | cksum | cut -d' ' -f1)
kernel-cache:
	@if [ "$$(cat .kernel-cache-hash 2>/dev/null)" != "$(KERNEL_HASH)" ]; then \
		find service bench -name '*.nbi' -delete -o -name '*.nbc' -delete; \
		echo "$(KERNEL_HASH)" > .kernel-cache-hash; \
	fi

# Compile every kernel into the checkout's cache before the suite, as the Dockerfile does
# at build time: from cold this takes about 50 s on 2 cores, which would otherwise fall on
# whichever test first starts a server. Cached kernels load in about a second.
kernels: $(STAMP) kernel-cache
	$(BIN)/python -c "from wayplan.engine import Engine; from wayplan.settings import WayplanSettings; Engine(WayplanSettings()).warmup()"

# An editable install is not byte-compiled, and with PYTHONDONTWRITEBYTECODE set (as in
# many containers) Python compiles every module of the service from source in every
# process: ~20 ms of each `wayplan plan`. Compiled here, as pip does for a wheel; only
# files changed since the last run are compiled again.
bytecode: $(STAMP)
	$(BIN)/python -m compileall -q service clients

run: $(STAMP) kernel-cache bytecode
	$(BIN)/wayplan serve --host 127.0.0.1 --port 8000

lint: $(STAMP)
	$(BIN)/ruff check service clients tests bench
	$(BIN)/ruff format --check service clients tests bench

test: lint kernels
	$(BIN)/python -m pytest -q

schemas: $(STAMP)
	$(BIN)/python -m wayplan.schemas schemas

bench: $(VENV)/.bench kernel-cache bytecode
	$(BIN)/python -m bench

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache .kernel-cache-hash
	find service bench -name '*.nbi' -delete -o -name '*.nbc' -delete
