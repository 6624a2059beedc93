# trms: the README's two commands are `make demo` and `make test`; both set up .venv/ first if needed.
VENV := .venv
PY := $(VENV)/bin/python
PYTEST_WORKERS ?= 2

.PHONY: setup demo test lint bench figures clean

setup:
	@bash tools/setup.sh

demo: setup
	@$(PY) -m trms_bringup.cli.demo --out demo-output

test: setup lint
	@PYTEST_WORKERS=$(PYTEST_WORKERS) bash tools/run_tests.sh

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
