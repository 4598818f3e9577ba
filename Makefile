# On a fresh machine `make demo` and `make test` do all the set-up themselves:
# they create .venv, install the project into it (editable) and run.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
OUT := out

.PHONY: demo demo-offline test vcan-test lint bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

# The live ECU with a built-in tester: on vcan0 when it exists, else on an embedded bus.
demo: $(STAMP)
	$(BIN)/emulator demo --out $(OUT)

# The offline model over the same pedal profile, to CSV and PNG.
demo-offline: $(STAMP)
	$(BIN)/emulator simulate \
	  --pedal "0:0,0.5:0,0.7:100,2.5:100,2.7:0,4:0,4.3:45,6:45,6.2:0" --duration 8 \
	  --csv $(OUT)/simulate.csv --plot $(OUT)/simulate.png

# Everything; the SocketCAN tests (marker vcan) last and by name: natively on vcan0, else in a
# virtme-ng guest, else skipped with the reason.
test: $(STAMP)
	$(BIN)/python -m pytest -q -m "not vcan"
	$(BIN)/python -m pytest -v -rs -m vcan

# Only the SocketCAN tests.
vcan-test: $(STAMP)
	$(BIN)/python -m pytest -v -rs -m vcan

lint: $(STAMP)
	$(BIN)/ruff check emulator tests benchmarks
	$(BIN)/ruff format --check emulator tests benchmarks

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_physics.py
	$(BIN)/python benchmarks/bench_scenarios.py

clean:
	rm -rf $(OUT) build *.egg-info
	find . -name __pycache__ -prune -exec rm -rf {} +
