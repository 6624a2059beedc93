# trms: the README's two commands are `make demo` and `make test`; both set up .venv/ first if needed.
VENV := .venv
PY := $(VENV)/bin/python
PYTEST_WORKERS ?= 2

.PHONY: setup demo test check lint bench figures clean

setup:
	@bash tools/setup.sh

demo: setup
	@$(PY) -m trms_bringup.cli.demo --out demo-output

test: setup lint
	@PYTEST_WORKERS=$(PYTEST_WORKERS) bash tools/run_tests.sh

# the fast tier for the edit loop: ruff, every unit test and one case of each diagnosis suite (no DDS graphs)
check: setup lint
	@$(PY) -m pytest -q -n $(PYTEST_WORKERS) --dist worksteal -p no:cacheprovider -m "not ros and not wallclock and not slow and (not suite or check)"

lint: setup
	@$(VENV)/bin/ruff check .

bench: setup
	@$(PY) benchmarks/bench_simulation.py
	@$(PY) benchmarks/bench_controller.py
	@$(PY) benchmarks/bench_identification.py
	@$(PY) benchmarks/bench_executor.py
	@$(PY) benchmarks/bench_closed_loop.py
	@$(PY) benchmarks/bench_bag.py
	@$(PY) benchmarks/bench_diagnose.py
	@$(PY) benchmarks/bench_tuning.py

figures: setup
	@$(PY) -m trms_sim.figures --out figures

clean:
	rm -rf $(VENV) demo-output figures
