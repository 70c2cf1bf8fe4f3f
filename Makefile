# jacserve: the two set-up commands are `make demo` and `make test`.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install demo test lint screenshots clean

install: $(STAMP)

# hatch_build.py compiles the single-call C extension at install: a change to it or to its source reinstalls.
# Each long step says what it does first: pip runs quietly for minutes on a fresh clone.
$(STAMP): pyproject.toml hatch_build.py src/jacserve/kinematics/_singlecall.c
	@echo "jacserve: creating the virtual environment $(VENV) with $(PYTHON)"
	$(PYTHON) -m venv $(VENV)
	@echo "jacserve: upgrading pip in $(VENV)"
	$(PY) -m pip install --quiet --upgrade pip
	@echo "jacserve: installing jacserve and its dependencies (Pinocchio, numba, matplotlib, plotly, the test tools) into $(VENV) with pip; a few minutes the first time"
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

# The main job on the bundled seed arm (planar-2r at θ = (0.3, 0.9) rad), with its HTML report.
demo: install
	mkdir -p reports
	@echo "jacserve: analysing planar-2r at q = (0.3, 0.9) rad and writing its report, reports/planar-2r.html"
	$(VENV)/bin/jacserve analyze planar-2r --q 0.3,0.9 --qdot 0.1,0.2 --report reports/planar-2r.html
	@echo "open $(CURDIR)/reports/planar-2r.html"

test: install
	@echo "jacserve: running the test suite (its browser tests need chromium, and skip without it)"
	$(PY) -m pytest -q

lint: install
	$(PY) -m ruff check src tests benchmarks scripts

# The README's screenshots (docs/img/report*.png, docs/img/view.png), shot anew in headless Chromium.
screenshots: install
	@echo "jacserve: regenerating docs/img with headless Chromium (the report and jacserve view)"
	$(PY) scripts/make_screenshots.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
