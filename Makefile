PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# docs is phony too: the docs/ folder (images) would otherwise make `make docs` look up to date
.PHONY: demo test test-all check docs bench bench-resilience bench-hostile lint clean

# pytest-xdist workers: one per core by default; WORKERS=0 runs the tests in this process.
WORKERS ?= auto
# Tests sharing a module fixture (one real flight) stay on one worker: they are marked
# xdist_group, and loadgroup sends each group to one worker and spreads the rest.
PYTEST := $(PY) -m pytest -q -n $(WORKERS) --dist loadgroup

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (set PYTHON=...)"; exit 2; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,docs]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/fleet run missions/gaussian-5.toml

# The quick tier, for the edit-test loop: unit and property tests on every core, then a few
# flights one at a time (two flights side by side on two cores starve each other's fakes,
# which then fall behind the station's clock).
test: $(STAMP)
	$(PYTEST) -m "not slow and not e2e"
	$(PY) -m pytest -q -m "e2e and not slow"

# Every test, the slow ones (marked slow) too: the live ones (e2e) one at a time, as above.
test-all: $(STAMP)
	$(PYTEST) -m "not e2e"
	$(PY) -m pytest -q -m e2e

# Everything CI checks (.ci/run): all tests, the linter, the documentation site.
check: $(STAMP)
	$(MAKE) test-all
	$(MAKE) lint
	$(MAKE) docs

bench: $(STAMP)
	$(PY) bench/sim_batch.py --subset 100
	$(PY) bench/fakes_scale.py
	$(PY) bench/station_scale.py
	$(PY) bench/replay_speed.py
	$(PY) bench/sweep_scale.py
	$(PY) bench/sampled_law.py

bench-resilience: $(STAMP)
	$(PY) bench/resilience.py --out bench-resilience.json

bench-hostile: $(STAMP)
	$(PY) bench/hostile.py --out bench-hostile.json

lint: $(STAMP)
	$(VENV)/bin/ruff check .

docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict -d site

clean:
	rm -rf $(VENV) runs .pytest_cache
