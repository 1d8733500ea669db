# Quick start: `make demo` and `make test` create and reuse a local virtual environment.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench docs clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[bench,plot,test]'
	touch $(STAMP)

# hub, ECU and plant as three processes: FTP75 with a battery short circuit at 400 s,
# accelerated, the first 600 s; every child stops when the demo ends, fails or gets Ctrl-C
demo: $(STAMP)
	$(BIN)/truck-bench loop --system 1 --out out/demo -- \
	    scenarios/ftp75_batt_sc.toml --duration 600 --plot out/demo/run.png

test: $(STAMP)
	$(BIN)/python -m pytest -q

# each benchmark prints its figures and writes them to out/bench/*.json for make docs
bench: $(STAMP)
	mkdir -p out/bench
	$(BIN)/python benchmarks/bench_plant.py --json out/bench/plant.json
	$(BIN)/python benchmarks/bench_ecu.py --system 1 --json out/bench/ecu_system1.json
	$(BIN)/python benchmarks/bench_ecu.py --system 2 --json out/bench/ecu_system2.json
	$(BIN)/python benchmarks/bench_ecu.py --system 3 --json out/bench/ecu_system3.json
	$(BIN)/python benchmarks/bench_loop.py --duration 600 --repeat 3 --json out/bench/loop.json
	$(BIN)/python benchmarks/bench_loop.py --realtime --duration 60 --json out/bench/loop_realtime.json
	$(BIN)/truck-bench complexity --json out/bench/complexity.json
	$(BIN)/python benchmarks/bench_evaluate.py --json out/bench/evaluate.json

# the generated tables of README.md and docs/: from out/bench when there is one, then
# from what docs/results/ holds
docs: $(STAMP)
	if [ -d out/bench ]; then $(BIN)/truck-bench docs --benchmarks out/bench; fi
	$(BIN)/truck-bench docs

clean:
	rm -rf $(VENV) out .pytest_cache
