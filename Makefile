# The README's two commands: `make demo` and `make test`. Both create .venv when missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint lab-day bench clean clean-kernels

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[test,bench,cluster]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/kilostation demo --out demo-output

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# The suite on every core (pytest-xdist), each test file on one worker (its fixtures shared).
test: lint
	$(BIN)/python -m pytest -q -n auto --dist loadfile

# The lab's day end to end (kilostation demo on 6 robots, every step checked: 3 minutes or
# more) and trial fit's known-answer run on a live lab (its intervals hold their truths
# about three runs in four): make test leaves both out and says so in one line each.
lab-day: $(STAMP)
	KILOSTATION_LAB_DAY=1 $(BIN)/python -m pytest -q tests/station/test_demo_day.py tests/station/test_trial_fit.py

bench: $(STAMP)
	for b in benchmarks/bench_*.py; do $(BIN)/python $$b || exit 1; done

# Drop every compiled kernel (they are cached per version of sim_backend's sources, and
# next to the sources where the cache folder cannot be written).
clean-kernels:
	find station ohc_protocol vision_tracker sim_backend calibration -name '*.nbi' -delete -o -name '*.nbc' -delete
	rm -rf "$${KILOSTATION_KERNEL_CACHE:-$${XDG_CACHE_HOME:-$$HOME/.cache}/kilostation/kernels}"

clean: clean-kernels
	rm -rf $(VENV) demo-output
