# Quick start: `make demo` and `make test` create and reuse a local virtual environment.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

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

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_plant.py
	$(BIN)/python benchmarks/bench_ecu.py --system 1
	$(BIN)/python benchmarks/bench_ecu.py --system 2
	$(BIN)/python benchmarks/bench_ecu.py --system 3
	$(BIN)/python benchmarks/bench_loop.py
	$(BIN)/truck-bench complexity

clean:
	rm -rf $(VENV) out .pytest_cache
