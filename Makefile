PYTHON ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench bench-resilience bench-hostile lint clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "error: $(PYTHON) not found (set PYTHON=...)"; exit 2; }
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,docs]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/fleet run missions/gaussian-5.toml

test: $(STAMP)
	$(PY) -m pytest -q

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

.PHONY: docs
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict -d site

clean:
	rm -rf $(VENV) runs .pytest_cache
