# kinrec — set-up, tests, demo and benchmarks. Everything runs inside .venv.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: install test lint demo bench fuzz clean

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
	$(BIN)/kinrec train samples/train --db models/demo.h5 --overwrite
	$(BIN)/kinrec recognize samples/milk_cartoon_all_small_clorox.pcd --db models/demo.h5
	@echo "== several objects in one scene, trained from rendered views of kinrec's built-in models"
	rm -rf build/render_demo
	for m in box can mug bowl bottle; do $(BIN)/kinrec render $$m --out build/render_demo/views --views 24 || exit 2; done
	$(BIN)/kinrec train build/render_demo/views --db models/render_demo.h5 --overwrite
	$(BIN)/kinrec render scene --objects box,can,mug,bowl,bottle --out build/render_demo/scene --count 1 --seed 4 --distance 0.6,0.9
	$(BIN)/kinrec recognize build/render_demo/scene/scene_000.pcd --db models/render_demo.h5

bench: $(STAMP)
	$(BIN)/pip install -q -e '.[test,bench]'
	$(BIN)/python bench/run_all.py

# Not part of `make test`: atheris over the PCD, RGB-D pair, camera and ground-truth readers, each for
# FUZZ_SECONDS; anything but a clean InputError (or a hang, or > 2 GB) stops with the input in fuzz/crash-*.
FUZZ_SECONDS ?= 60
FUZZERS := pcd rgbd camera groundtruth
fuzz: $(STAMP)
	$(BIN)/pip install -q -e '.[fuzz]'
	@for t in $(FUZZERS); do echo "fuzz $$t: $(FUZZ_SECONDS) s"; \
	  $(BIN)/python fuzz/fuzz_$$t.py -max_total_time=$(FUZZ_SECONDS) -rss_limit_mb=2048 -timeout=20 \
	    -artifact_prefix=fuzz/crash-$$t- -print_final_stats=1 || exit 1; done

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
