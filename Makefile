# cavitypde: the two entry points of README.md.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test venv clean bench

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

venv: $(STAMP)

# Main job: the validation run with figures under out/.  It replaces only its own earlier output
# (listed in out/.cavitypde-demo.json) and leaves any other file under out/ alone.
demo: $(STAMP)
	MPLBACKEND=Agg PYVISTA_OFF_SCREEN=true $(VENV)/bin/cavitypde demo --out out

# Tests, headless.
test: $(STAMP)
	MPLBACKEND=Agg PYVISTA_OFF_SCREEN=true $(PY) -m pytest -q

# Benchmarks (not tests): figures are printed; record them in benchmarks/RESULTS.md.
bench: $(STAMP)
	$(PY) -m pip install --quiet -e '.[bench,fast]'
	$(PY) benchmarks/ode.py
	$(PY) benchmarks/porous.py
	$(PY) benchmarks/pic_gas.py
	$(PY) benchmarks/pic_parcels.py

# Build and test caches only: out/ holds results (and maybe the user's files), remove it yourself.
clean:
	rm -rf build *.egg-info src/*.egg-info .pytest_cache .hypothesis
