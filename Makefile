# Set-up and entry points. `make demo` and `make test` each do all set-up on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,plot,sim,mesh]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/qpik demo

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) benchmarks/kinematics.py
	$(PY) benchmarks/step_time.py
	$(PY) benchmarks/soak.py --steps 10000

lint: $(STAMP)
	$(VENV)/bin/ruff check qpik tests examples benchmarks
	$(VENV)/bin/ruff format --check qpik tests examples benchmarks
	$(VENV)/bin/mypy qpik --ignore-missing-imports

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
