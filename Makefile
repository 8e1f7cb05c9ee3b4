# Set-up and entry points. `make demo` and `make test` each do all set-up on a fresh machine.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint docs gallery view-check clean

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,plot,sim,mesh,view,docs]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/qpik demo

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) benchmarks/kinematics.py
	$(PY) benchmarks/step_time.py
	$(PY) benchmarks/soak.py --steps 10000

# the notes' gallery: every figure the README shows, regenerated (docs/gallery/*.png)
GALLERY := notes_2_direct_search notes_3_rmrc_inverse notes_3_0_1_self_motion notes_4_manipulability \
	notes_4_2_puma_wrist notes_4_3_pseudo_inverses notes_4_4_euler_drift notes_4_4_1_iterated_jacobian \
	notes_4_4_2_error_correction notes_4_4_3_qp_limits_drift mpc_preview avoid_obstacle unreachable_target

gallery: $(STAMP)
	mkdir -p docs/gallery
	for name in $(GALLERY); do MPLBACKEND=Agg $(PY) examples/$$name.py --plot docs/gallery/$$name.png || exit 1; done

# what a person sees in the viewer: a headless Chromium screenshot of `qpik view` (docs/viewer.png)
VIEW_PORT ?= 8097
view-check: $(STAMP)
	command -v chromium >/dev/null || (apt-get update && apt-get install -y chromium)
	$(VENV)/bin/qpik view panda --obstacle --seconds 45 --port $(VIEW_PORT) & \
	sleep 10; \
	chromium --headless=new --no-sandbox --disable-gpu --use-gl=angle --use-angle=swiftshader \
		--enable-unsafe-swiftshader --window-size=1280,800 --virtual-time-budget=15000 \
		--screenshot=docs/viewer.png http://127.0.0.1:$(VIEW_PORT) 2>/dev/null; \
	status=$$?; wait; test $$status -eq 0 && test -s docs/viewer.png && echo "screenshot: docs/viewer.png"

# the HTML reference (docs/_build/html/index.html): the README's sections and the public
# API's docstrings; any warning fails the build, and nothing is fetched from the network
docs: $(STAMP)
	$(VENV)/bin/sphinx-build -b html -W --keep-going -q docs docs/_build/html

lint: $(STAMP)
	$(VENV)/bin/ruff check qpik tests examples benchmarks
	$(VENV)/bin/ruff format --check qpik tests examples benchmarks
	$(VENV)/bin/mypy qpik --ignore-missing-imports

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache docs/_build docs/guide
