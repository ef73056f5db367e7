# kinrec — set-up, tests, demo and benchmarks. Everything runs inside .venv.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test lint demo bench clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/pip install -q -e '.[test]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/ruff check kinrec tests bench
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check kinrec tests bench

demo: $(STAMP)
	$(BIN)/kinrec segment samples/milk_cartoon_all_small_clorox.pcd
	$(BIN)/kinrec train samples/train --db models/demo.h5
	$(BIN)/kinrec recognize samples/milk_cartoon_all_small_clorox.pcd --db models/demo.h5

bench: $(STAMP)
	$(BIN)/python bench/run_all.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
