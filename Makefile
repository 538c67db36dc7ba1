# inspo-bench: `make bench` (install, run a real suite, print the table) and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
BENCH := $(VENV)/bin/inspo-bench
TORCH := torch==2.13.0

.PHONY: install test test-all lint bench scenes demos clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip

# torch first, from the CPU wheel: a bare `torch` requirement would pull a multi-GB CUDA build.
$(VENV)/.installed: pyproject.toml | $(PY)
	$(PY) -m pip install -q $(TORCH)
	$(PY) -m pip install -q -e '.[dev]'
	touch $@

install: $(VENV)/.installed

test: install
	$(PY) -m pytest -q

test-all: install
	$(PY) -m pytest -q -m ""

lint: install
	$(VENV)/bin/ruff check inspo_bench tests

# The main job: a real suite through the unsteered policy, then the table.
# (Until the trained policies land, the runner is exercised with the test double.)
BENCH_POLICY ?= tests.doubles:toy_policy
bench: install
	PYTHONPATH=. $(BENCH) run --suite pusht --steerer none --policy $(BENCH_POLICY) --workers 2
	PYTHONPATH=. $(BENCH) run --suite pusht --steerer none --policy $(BENCH_POLICY) --workers 2 --nominal
	$(BENCH) table --suite pusht --out results/pusht_table.md

# Regenerate the frozen data (deterministic; takes minutes).
scenes: install
	$(BENCH) scenes pusht --seed 0 --n 50 --workers 2 --format json > suites/pusht_scenes.json

demos: install
	$(BENCH) demos pusht --episodes 200 --seed 0 --workers 2 --out inspo_bench/data/pusht_demos.npz

clean:
	rm -rf $(VENV) results/inspo.db results/scenes
