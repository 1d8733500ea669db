# Quick start: `make demo` and `make test` create and reuse a local virtual environment.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: firmware-objects demo check test bench docs clean core core-check core-selftest firmware

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[bench,plot,test]'
	touch $(STAMP)

# hub, ECU and plant as three processes: FTP75 with a battery short circuit at 400 s,
# accelerated, the first 600 s; every child stops when the demo ends, fails or gets Ctrl-C;
# the ECU's DTC memory stays in out/demo/dtc.nvm (docs/uds.md: read it with ecu-diag tester)
demo: $(STAMP)
	$(BIN)/truck-bench loop --system 1 --out out/demo --nvm out/demo/dtc.nvm -- \
	    scenarios/ftp75_batt_sc.toml --duration 600 --plot out/demo/run.png

# the two tiers of tests (docs/testing.md): check leaves out what drives a whole drive
# cycle or a closed loop (the marker slow), test runs everything
check: $(STAMP) core
	$(BIN)/python -m pytest -q -m "not slow"

test: $(STAMP) core
	$(BIN)/python -m pytest -q

# the C core (ecu_diag/core, docs/core.md): host shared libraries, double and float, for
# the ctypes binding and the tests; CORE_OUT elsewhere builds a copy there, and CORE_GEN
# from the generated files of another directory (python -m ecu_diag.core.generate --out)
CORE        := ecu_diag/core
CORE_OUT    ?= out/core
CORE_GEN    ?= $(CORE)/generated
CORE_CC     ?= gcc
CORE_CFLAGS := -std=c99 -Wall -Wextra -Wconversion -Werror -O2 -fPIC
CORE_INC    := -I$(CORE)/include -I$(CORE_GEN)
CORE_SRC    := $(wildcard $(CORE)/src/*.c) $(wildcard $(CORE_GEN)/*.c)
CORE_DEPS   := $(CORE_SRC) $(wildcard $(CORE)/include/*.h) $(wildcard $(CORE_GEN)/*.h)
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
	    $(CORE)/src $(CORE)/generated/calibration.c $(CORE)/tests/test_core.c \
	    $(CORE)/tests/core_trace.c $(CORE)/firmware/startup.c
	for n in $(SYSTEMS); do \
	    cppcheck --std=c99 --enable=warning,style,performance,portability --error-exitcode=1 \
	        --inline-suppr --quiet $(CORE_INC) -DCORE_SYSTEM=$$n $(CORE)/tests/core_ecu.c || exit 1; \
	done

# the core on a Cortex-M4F (docs/core.md): bare-metal images for the MPS2-AN386 board under
# QEMU, start-up code and linker script in $(FW), and the host float build of the trace they
# are compared with; FW_OUT elsewhere builds a copy there
FW         := $(CORE)/firmware
FW_OUT     ?= out/firmware
FW_CC      ?= arm-none-eabi-gcc
FW_SIZE    := $(patsubst %gcc,%size,$(FW_CC))
FW_CFLAGS  := -mcpu=cortex-m4 -mfpu=fpv4-sp-d16 -mfloat-abi=hard -mthumb -std=c99 -Wall -Wextra \
              -Wconversion -Werror -O2 -ffunction-sections -fdata-sections -DCORE_FLOAT32
FW_LDFLAGS := -T $(FW)/mps2_an386.ld -nostartfiles --specs=nano.specs --specs=rdimon.specs \
              -Wl,--gc-sections
FW_DEPS    := $(CORE_DEPS) $(FW)/startup.c $(FW)/mps2_an386.ld
SYSTEMS    := 1 2 3
FW_IMAGES  := $(FW_OUT)/core_selftest.elf $(FW_OUT)/core_trace.elf \
              $(foreach n,$(SYSTEMS),$(FW_OUT)/core_system$(n).elf)
FW_HOST    := $(FW_OUT)/core_trace_host $(foreach n,$(SYSTEMS),$(FW_OUT)/core_system$(n)_host)
FW_COST    := $(foreach n,$(SYSTEMS),$(FW_OUT)/core_system$(n)_cost.elf $(FW_OUT)/core_system$(n)_cost_host)
TRACE_SRC  := $(CORE)/tests/core_trace.c
TRACE_DEPS := $(TRACE_SRC) $(CORE)/tests/frame_file.h $(CORE)/tests/frame_io.h
ECU_SRC    := $(CORE)/tests/core_ecu.c
ECU_DEPS   := $(ECU_SRC) $(CORE)/tests/frame_file.h $(CORE)/tests/frame_io.h
# the cross compiler, and newlib's semihosting library for it
need_fw = $(call need,$(FW_CC),gcc-arm-none-eabi); \
    [ -e "$$($(FW_CC) $(FW_CFLAGS) -print-file-name=librdimon_nano.a)" ] \
    || { echo "newlib for $(FW_CC) not found: apt-get install libnewlib-arm-none-eabi"; exit 1; }

# the Cortex-M4F images (out/firmware/*.elf) and the host trace; prints the images' sizes
firmware: $(FW_IMAGES) $(FW_HOST) $(FW_COST)
	$(FW_SIZE) $(FW_IMAGES)

$(FW_OUT)/core_selftest.elf: $(FW_DEPS) $(CORE)/tests/test_core.c
	$(need_fw)
	@mkdir -p $(@D)
	$(FW_CC) $(FW_CFLAGS) $(CORE_INC) $(FW_LDFLAGS) -o $@ $(FW)/startup.c $(CORE)/tests/test_core.c $(CORE_SRC) -lm

$(FW_OUT)/core_trace.elf: $(FW_DEPS) $(TRACE_DEPS)
	$(need_fw)
	@mkdir -p $(@D)
	$(FW_CC) $(FW_CFLAGS) $(CORE_INC) $(FW_LDFLAGS) -o $@ $(FW)/startup.c $(TRACE_SRC) $(CORE_SRC) -lm

$(FW_OUT)/core_trace_host: $(CORE_DEPS) $(TRACE_DEPS)
	$(call need,$(CORE_CC),gcc)
	@mkdir -p $(@D)
	$(CORE_CC) $(CORE_CFLAGS) -DCORE_FLOAT32 $(CORE_INC) -o $@ $(TRACE_SRC) $(CORE_SRC) -lm

# the core's objects for the Cortex-M4F with each function's stack and the call graph
# (-fstack-usage, -fcallgraph-info=su: out/firmware/obj/*.o, *.su, *.ci), for
# benchmarks/bench_firmware.py's sizes and worst-case stack
FW_OBJ     := $(FW_OUT)/obj
firmware-objects: $(FW_DEPS)
	$(need_fw)
	@mkdir -p $(FW_OBJ)
	for src in $(CORE_SRC); do \
	    $(FW_CC) $(FW_CFLAGS) $(CORE_INC) -fstack-usage -fcallgraph-info=su -c $$src \
	        -o $(FW_OBJ)/$$(basename $$src .c).o || exit 1; \
	done

# the ECU's core on the target, one image per diagnosis system, and its host float build;
# the _cost images print each tick's SysTick counts instead (benchmarks/bench_firmware.py)
$(FW_OUT)/core_system%.elf: $(FW_DEPS) $(ECU_DEPS)
	$(need_fw)
	@mkdir -p $(@D)
	$(FW_CC) $(FW_CFLAGS) -DCORE_SYSTEM=$* $(CORE_INC) $(FW_LDFLAGS) -o $@ $(FW)/startup.c $(ECU_SRC) $(CORE_SRC) -lm

$(FW_OUT)/core_system%_cost.elf: $(FW_DEPS) $(ECU_DEPS)
	$(need_fw)
	@mkdir -p $(@D)
	$(FW_CC) $(FW_CFLAGS) -DCORE_SYSTEM=$* -DCORE_COST $(CORE_INC) $(FW_LDFLAGS) -o $@ $(FW)/startup.c $(ECU_SRC) $(CORE_SRC) -lm

$(FW_OUT)/core_system%_cost_host: $(CORE_DEPS) $(ECU_DEPS)
	$(call need,$(CORE_CC),gcc)
	@mkdir -p $(@D)
	$(CORE_CC) $(CORE_CFLAGS) -DCORE_FLOAT32 -DCORE_SYSTEM=$* -DCORE_COST $(CORE_INC) -o $@ $(ECU_SRC) $(CORE_SRC) -lm

$(FW_OUT)/core_system%_host: $(CORE_DEPS) $(ECU_DEPS)
	$(call need,$(CORE_CC),gcc)
	@mkdir -p $(@D)
	$(CORE_CC) $(CORE_CFLAGS) -DCORE_FLOAT32 -DCORE_SYSTEM=$* $(CORE_INC) -o $@ $(ECU_SRC) $(CORE_SRC) -lm

# each benchmark prints its figures and writes them to out/bench/*.json for make docs
bench: $(STAMP)
	mkdir -p out/bench
	$(BIN)/python benchmarks/bench_plant.py --json out/bench/plant.json
	$(BIN)/python benchmarks/bench_ecu.py --system 1 --json out/bench/ecu_system1.json
	$(BIN)/python benchmarks/bench_ecu.py --system 2 --json out/bench/ecu_system2.json
	$(BIN)/python benchmarks/bench_ecu.py --system 3 --json out/bench/ecu_system3.json
	$(BIN)/python benchmarks/bench_ecu.py --system 3 --core c --json out/bench/ecu_system3_c.json
	$(BIN)/python benchmarks/bench_loop.py --duration 600 --repeat 3 --json out/bench/loop.json
	$(BIN)/python benchmarks/bench_loop.py --realtime --duration 60 --json out/bench/loop_realtime.json
	$(BIN)/python benchmarks/bench_hub.py --json out/bench/hub.json
	$(BIN)/python benchmarks/bench_view.py --json out/bench/view.json
	$(BIN)/truck-bench complexity --json out/bench/complexity.json
	$(BIN)/python benchmarks/bench_evaluate.py --json out/bench/evaluate.json
	$(BIN)/python benchmarks/bench_dask.py --json out/bench/dask.json
	$(BIN)/python benchmarks/bench_firmware.py --json out/bench/firmware.json
	$(BIN)/python benchmarks/bench_vehicles.py --json out/bench/vehicles.json

# the generated tables of README.md and docs/: from out/bench when there is one, then
# from what docs/results/ holds
docs: $(STAMP)
	if [ -d out/bench ]; then $(BIN)/truck-bench docs --benchmarks out/bench; fi
	if [ -f out/bench/firmware.json ]; then $(BIN)/truck-bench docs --firmware out/bench/firmware.json; fi
	if [ -f out/bench/vehicles.json ]; then $(BIN)/truck-bench docs --vehicles out/bench/vehicles.json; fi
	$(BIN)/truck-bench docs

clean:
	rm -rf $(VENV) out .pytest_cache
