# Quick start: `make demo` and `make test` create and reuse a local virtual environment.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	mkdir -p out
	$(BIN)/plant-sim run --cycle ftp75 --seed 1 --summary out/ftp75-summary.json --plot out/ftp75.png
	@echo "figure: out/ftp75.png, summary: out/ftp75-summary.json"

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_plant.py

clean:
	rm -rf $(VENV) out .pytest_cache
