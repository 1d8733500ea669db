# Quick start: `make demo` and `make test` create and reuse a local virtual environment.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench docs clean core core-check core-selftest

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

test: $(STAMP) core
	$(BIN)/python -m pytest -q

# the C core (ecu_diag/core, docs/core.md): host shared libraries, double and float, for
# the ctypes binding and the tests; CORE_OUT elsewhere builds a copy there
CORE        := ecu_diag/core
CORE_OUT    ?= out/core
CORE_CC     ?= gcc
CORE_CFLAGS := -std=c99 -Wall -Wextra -Wconversion -Werror -O2 -fPIC
CORE_INC    := -I$(CORE)/include -I$(CORE)/generated
CORE_SRC    := $(wildcard $(CORE)/src/*.c) $(wildcard $(CORE)/generated/*.c)
CORE_DEPS   := $(CORE_SRC) $(wildcard $(CORE)/include/*.h) $(wildcard $(CORE)/generated/*.h)
# $(call need,COMMAND,PACKAGE): fail with one line when COMMAND is not installed
need = @command -v $(1) >/dev/null 2>&1 || { echo "$(1) not found: apt-get install $(2)"; exit 1; }

core: $(CORE_OUT)/libcore_double.so $(CORE_OUT)/libcore_float.so

$(CORE_OUT)/libcore_double.so: $(CORE_DEPS)
	$(call need,$(CORE_CC),gcc)
	@mkdir -p $(@D)
	$(CORE_CC) $(CORE_CFLAGS) -shared $(CORE_INC) -o $@ $(CORE_SRC) -lm

$(CORE_OUT)/libcore_float.so: $(CORE_DEPS)
	$(call need,$(CORE_CC),gcc)
	@mkdir -p $(@D)
	$(CORE_CC) $(CORE_CFLAGS) -DCORE_FLOAT32 -shared $(CORE_INC) -o $@ $(CORE_SRC) -lm

# the C self-test, both numeric types
core-selftest: $(CORE_DEPS) $(CORE)/tests/test_core.c
	$(call need,$(CORE_CC),gcc)
	@mkdir -p $(CORE_OUT)
	$(CORE_CC) $(CORE_CFLAGS) $(CORE_INC) -o $(CORE_OUT)/test_core_double $(CORE)/tests/test_core.c $(CORE_SRC) -lm
	$(CORE_CC) $(CORE_CFLAGS) -DCORE_FLOAT32 $(CORE_INC) -o $(CORE_OUT)/test_core_float $(CORE)/tests/test_core.c $(CORE_SRC) -lm
	$(CORE_OUT)/test_core_double
	$(CORE_OUT)/test_core_float

core-check:
	$(call need,cppcheck,cppcheck)
	cppcheck --std=c99 --enable=warning,style,performance,portability --error-exitcode=1 \
	    --inline-suppr --quiet $(CORE_INC) \
	    $(CORE)/src $(CORE)/generated/calibration.c $(CORE)/tests/test_core.c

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
