# On a fresh machine `make demo` and `make test` do all the set-up themselves:
# they create .venv, install the project into it (editable) and run.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-stamp
OUT := out

.PHONY: demo demo-offline check test vcan-test lint generate bench clean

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

# The test tiers (docs/testing.md): markers realtime (waits on the wall clock), soak (long runs or
# memory) and vcan (real SocketCAN, natively or in a VM). pytest-xdist spreads tests over the cores.
PYTEST := $(BIN)/python -m pytest --durations=20

# The fast tier, while you work: every test that needs no VM, no real-time wait and no soak, in parallel.
check: $(STAMP)
	$(PYTEST) -q -n auto -m "not vcan and not realtime and not soak"

# Everything, as CI: the tests that wait on no wall clock in parallel (--dist loadgroup: a module's
# shared fixture made once, tests/conftest.py); then the wall-clock ones alone, one after another, so
# that no busy core makes a live process miss a frame; then the SocketCAN tests by name: natively on
# vcan0, else in a virtme-ng guest, else skipped with the reason.
test: $(STAMP)
	$(PYTEST) -q -n auto --dist loadgroup -m "not vcan and not realtime"
	$(PYTEST) -q -m "realtime and not vcan"
	$(PYTEST) -v -rs -m vcan

# Only the SocketCAN tests.
vcan-test: $(STAMP)
	$(PYTEST) -v -rs -m vcan

# The generated modules, written again from their generators.
generate: $(STAMP)
	$(BIN)/python -m emulator.solver.lu_codegen
	$(BIN)/python -m emulator.model.valve_codegen

# Style, format, the layers' contract (pyproject.toml, import-linter) and the generated modules current.
lint: $(STAMP)
	$(BIN)/ruff check emulator tests benchmarks
	$(BIN)/ruff format --check emulator tests benchmarks
	$(BIN)/lint-imports
	$(BIN)/python -m emulator.solver.lu_codegen --check
	$(BIN)/python -m emulator.model.valve_codegen --check

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_physics.py
	$(BIN)/python benchmarks/bench_scenarios.py

clean:
	rm -rf $(OUT) build *.egg-info
	find . -name __pycache__ -prune -exec rm -rf {} +
