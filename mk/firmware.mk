# The servo firmware of examples/firmware.  Included by the top Makefile; also works alone:
#   make -f mk/firmware.mk <target> [FW_BUILD=dir] [FW_ROBOT=name]
#
#   firmware             all of the below; prints the SIL comparison, the fuzz result, the qemu
#                        run and the ARM size / stack / instruction / time report, and writes
#                        examples/firmware/FIGURES.md (the one home of those figures; for another
#                        FW_ROBOT: FIGURES-<robot>.md)
#   firmware-host        host builds: build/firmware/host/ftc_host (double, software in the loop)
#                        and build/firmware/hostf/ftc_host_float (float firmware, double plant);
#                        tick/ and tickf/: the same running <robot>_ftc_tick
#   firmware-sil         the default scenario on ftc_host, compared with ftc_core.simulate
#   firmware-sanitize    ASan + UBSan builds of the generated code, fed random and extreme inputs
#   firmware-arm         the Cortex-M4F ELF and the no-double-maths check of its objects
#                        (FW_LAW_KIND=ftc_tick: the firmware runs <robot>_ftc_tick instead)
#   firmware-qemu        runs the ELF on qemu's mps2-an386 (Cortex-M4), at most FW_TIMEOUT s
#   firmware-report      ARM text/data/bss, stack and instruction counts of the tick, time estimate
#   firmware-toolchain   installs gcc-arm-none-eabi and libnewlib-arm-none-eabi when missing
#   firmware-clean
# The cross toolchain and qemu are Debian packages, installed by apt-get when missing (as root).
# FW_ROBOT: the generated/<robot>/ model (default ed7220c), passed to every fwtool call (its
# default scenario: examples/firmware/tools/fwtool.py); another robot builds in
# build/firmware-<robot> unless FW_BUILD says otherwise (the objects do not depend on
# FW_ROBOT: give each robot its own FW_BUILD).

FW_SELF := $(lastword $(MAKEFILE_LIST))
FW_DEFAULT_ROBOT := ed7220c
FW_ROBOT ?= $(FW_DEFAULT_ROBOT)
FW_GEN ?= generated/$(FW_ROBOT)
FW_DIR := examples/firmware
FW_BUILD ?= build/firmware$(if $(filter-out $(FW_DEFAULT_ROBOT),$(FW_ROBOT)),-$(FW_ROBOT))
FW_PY ?= $(or $(PYTHON),.venv/bin/python)
FW_PY_DEP = $(STAMP)
FW_CC ?= cc
FW_ARM ?= arm-none-eabi-
FW_QEMU ?= qemu-system-arm
FW_TIMEOUT ?= 60
FW_TICKS ?= 3000
# the generated function the firmware calls every tick: controller_step or ftc_tick
# (app/ftc_app.h); the host builds have both, the ARM build the one chosen here
FW_LAW_KIND ?= controller_step
FW_LAW := $(FW_ROBOT)_$(FW_LAW_KIND)
FW_HAS_TICK := $(shell grep -qs '$(FW_ROBOT)_ftc_tick_SZ_ARG' $(FW_GEN)/$(FW_ROBOT).h && echo 1)
FW_CPI ?= 2.0
FW_MHZ ?= 168
# $(call fw_tool,COMMAND): fwtool for this robot
fw_tool = $(FW_PY) $(FW_DIR)/tools/fwtool.py $(1) --robot $(FW_ROBOT)
# the robot's shipped scenario, which fwtool reads for any robot but the ED-7220C
FW_SCENARIO_SRC := $(wildcard scenarios/$(FW_ROBOT)/actuator_fault.toml)
FW_FIGURES := $(FW_DIR)/FIGURES$(if $(filter-out $(FW_DEFAULT_ROBOT),$(FW_ROBOT)),-$(FW_ROBOT)).md

FW_UC := $(shell echo $(FW_ROBOT) | tr a-z A-Z)
FW_ROBOT_DEFS := -DFTC_ROBOT=$(FW_ROBOT) -DFTC_ROBOT_UC=$(FW_UC) '-DFTC_ROBOT_HEADER="$(FW_ROBOT).h"'
FW_WARN := -Wall -Wextra -Werror -Wno-unused-parameter -Wdouble-promotion
# the library as ftc_core/build.py compiles it (-O2 -fPIC), so the double SIL equals Python
FW_LIB_HOST_CFLAGS := -std=c99 -pedantic -O2 -fPIC $(FW_WARN)
FW_HOST_CFLAGS := -std=c99 -pedantic -O2 $(FW_WARN)
FW_ARCH := -mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16
FW_ARM_BASE := -std=c99 -O2 $(FW_ARCH) -ffunction-sections -fdata-sections -fstack-usage $(FW_WARN)
FW_ARM_CFLAGS := $(FW_ARM_BASE) -pedantic
FW_SAN := -fsanitize=address,undefined,float-cast-overflow -fno-sanitize-recover=all -fno-omit-frame-pointer
FW_SAN_CFLAGS := -std=c99 -O0 -g $(FW_SAN) $(FW_WARN)

include $(FW_DIR)/ftc.mk
$(eval $(call ftc_add_robot,fw_host,$(FW_GEN),double,$(FW_CC),$(FW_LIB_HOST_CFLAGS),ar,$(FW_BUILD)/host/lib))
$(eval $(call ftc_add_robot,fw_hostf,$(FW_GEN),float,$(FW_CC),$(FW_LIB_HOST_CFLAGS),ar,$(FW_BUILD)/hostf/lib))
$(eval $(call ftc_add_robot,fw_san,$(FW_GEN),double,$(FW_CC),$(FW_SAN_CFLAGS),ar,$(FW_BUILD)/san/lib))
$(eval $(call ftc_add_robot,fw_sanf,$(FW_GEN),float,$(FW_CC),$(FW_SAN_CFLAGS),ar,$(FW_BUILD)/sanf/lib))
$(eval $(call ftc_add_robot,fw_arm,$(FW_GEN),float,$(FW_ARM)gcc,$(FW_ARM_CFLAGS),$(FW_ARM)ar,$(FW_BUILD)/arm/lib))

FW_HDRS := $(wildcard $(FW_DIR)/app/*.h $(FW_DIR)/host/*.h $(FW_DIR)/arm/*.h) $(FW_GEN)/$(FW_ROBOT).h
FW_PARAMS := $(FW_BUILD)/gen/ftc_params.h
FW_INC := -I $(FW_DIR)/app -I $(FW_DIR)/host -I $(FW_DIR)/arm -I $(FW_BUILD)/gen $(FW_ROBOT_DEFS)

# $(call fw_obj,OUT_DIR,SOURCE,COMPILER,CFLAGS,EXTRA_DEPS)
define fw_obj
$(1)/$(basename $(notdir $(2))).o: $(2) $(FW_HDRS) $(5)
	@mkdir -p $$(@D)
	$(3) $(4) -c $$< -o $$@
endef

# ---- host: double SIL and float firmware against the double plant -------------------------
FW_APP_SRC := $(FW_DIR)/app/ftc_app.c $(FW_DIR)/host/hal_host.c $(FW_DIR)/host/main.c
FW_HOST := $(FW_BUILD)/host/ftc_host
FW_HOST_FLOAT := $(FW_BUILD)/hostf/ftc_host_float
FW_HOST_OBJS := $(addprefix $(FW_BUILD)/host/,$(notdir $(FW_APP_SRC:.c=.o)))
FW_HOSTF_OBJS := $(addprefix $(FW_BUILD)/hostf/,$(notdir $(FW_APP_SRC:.c=.o)))
FW_SIM_OBJS := $(FW_BUILD)/host/sim_plant.o $(FW_BUILD)/host/plant_sim.o
$(foreach s,$(FW_APP_SRC),$(eval $(call fw_obj,$(FW_BUILD)/host,$(s),$(FW_CC),$(FW_HOST_CFLAGS) $(FW_INC) $(FTC_fw_host_CPPFLAGS))))
$(foreach s,$(FW_APP_SRC),$(eval $(call fw_obj,$(FW_BUILD)/hostf,$(s),$(FW_CC),$(FW_HOST_CFLAGS) $(FW_INC) $(FTC_fw_hostf_CPPFLAGS))))
$(eval $(call fw_obj,$(FW_BUILD)/host,$(FW_DIR)/host/sim_plant.c,$(FW_CC),$(FW_HOST_CFLAGS) $(FW_INC) $(FTC_fw_host_CPPFLAGS)))

# the simulated arm's plant step: the double library object with every symbol renamed
# <sym> -> ftcsim_<sym>, so it links next to a float firmware (and next to itself)
$(FW_BUILD)/host/plant_sim.o: $(FTC_fw_host_OBJ)
	nm --defined-only -g $< | awk 'NF == 3 { print $$3 " ftcsim_" $$3 }' > $@.syms
	objcopy --redefine-syms=$@.syms $< $@

$(FW_HOST): $(FW_HOST_OBJS) $(FW_SIM_OBJS) $(FTC_fw_host_LIB)
	$(FW_CC) -o $@ $^ -lm
$(FW_HOST_FLOAT): $(FW_HOSTF_OBJS) $(FW_SIM_OBJS) $(FTC_fw_hostf_LIB)
	$(FW_CC) -o $@ $^ -lm

# the same firmware running <robot>_ftc_tick (-DFTC_APP_FTC_TICK)
FW_HOST_TICK := $(FW_BUILD)/tick/ftc_host_tick
FW_HOST_TICK_FLOAT := $(FW_BUILD)/tickf/ftc_host_tick_float
FW_TICK_OBJS := $(addprefix $(FW_BUILD)/tick/,$(notdir $(FW_APP_SRC:.c=.o)))
FW_TICKF_OBJS := $(addprefix $(FW_BUILD)/tickf/,$(notdir $(FW_APP_SRC:.c=.o)))
$(foreach s,$(FW_APP_SRC),$(eval $(call fw_obj,$(FW_BUILD)/tick,$(s),$(FW_CC),$(FW_HOST_CFLAGS) -DFTC_APP_FTC_TICK $(FW_INC) $(FTC_fw_host_CPPFLAGS))))
$(foreach s,$(FW_APP_SRC),$(eval $(call fw_obj,$(FW_BUILD)/tickf,$(s),$(FW_CC),$(FW_HOST_CFLAGS) -DFTC_APP_FTC_TICK $(FW_INC) $(FTC_fw_hostf_CPPFLAGS))))
$(FW_HOST_TICK): $(FW_TICK_OBJS) $(FW_SIM_OBJS) $(FTC_fw_host_LIB)
	$(FW_CC) -o $@ $^ -lm
$(FW_HOST_TICK_FLOAT): $(FW_TICKF_OBJS) $(FW_SIM_OBJS) $(FTC_fw_hostf_LIB)
	$(FW_CC) -o $@ $^ -lm
FW_HOST_ALL := $(FW_HOST) $(FW_HOST_FLOAT) $(if $(FW_HAS_TICK),$(FW_HOST_TICK) $(FW_HOST_TICK_FLOAT))

# ---- compiled-in parameters (target build, fuzzer) ----------------------------------------
$(FW_PARAMS): $(FW_GEN)/manifest.json $(FW_DIR)/tools/fwtool.py $(FW_SCENARIO_SRC) $(FW_PY_DEP)
	@mkdir -p $(@D)
	$(call fw_tool,header) $@

# ---- sanitizers -----------------------------------------------------------------------------
FW_FUZZ := $(FW_BUILD)/san/ftc_fuzz
FW_FUZZ_FLOAT := $(FW_BUILD)/sanf/ftc_fuzz_float
FW_FUZZ_ITER ?= 20000
FW_FUZZ_DEFS := $(if $(FW_HAS_TICK),-DFTC_FUZZ_TICK)
$(eval $(call fw_obj,$(FW_BUILD)/san,$(FW_DIR)/host/fuzz.c,$(FW_CC),$(FW_SAN_CFLAGS) $(FW_FUZZ_DEFS) $(FW_INC) $(FTC_fw_san_CPPFLAGS),$(FW_PARAMS)))
$(eval $(call fw_obj,$(FW_BUILD)/sanf,$(FW_DIR)/host/fuzz.c,$(FW_CC),$(FW_SAN_CFLAGS) $(FW_FUZZ_DEFS) $(FW_INC) $(FTC_fw_sanf_CPPFLAGS),$(FW_PARAMS)))
$(FW_FUZZ): $(FW_BUILD)/san/fuzz.o $(FTC_fw_san_LIB)
	$(FW_CC) $(FW_SAN) -o $@ $^ -lm
$(FW_FUZZ_FLOAT): $(FW_BUILD)/sanf/fuzz.o $(FTC_fw_sanf_LIB)
	$(FW_CC) $(FW_SAN) -o $@ $^ -lm

# ---- Cortex-M4F -----------------------------------------------------------------------------
# build/firmware/arm (controller_step) or build/firmware/arm-ftc_tick; one float library for both
FW_ARM_DIR := $(FW_BUILD)/arm$(if $(filter ftc_tick,$(FW_LAW_KIND)),-ftc_tick)
FW_ARM_DEFS := $(if $(filter ftc_tick,$(FW_LAW_KIND)),-DFTC_APP_FTC_TICK)
FW_ELF := $(FW_ARM_DIR)/ftc_fw.elf
FW_LD := $(FW_DIR)/arm/mps2_an386.ld
FW_ARM_APP := $(FW_DIR)/app/ftc_app.c $(FW_DIR)/arm/main.c
FW_ARM_BOARD := $(FW_DIR)/arm/hal_mps2.c $(FW_DIR)/arm/startup_cm4.c $(FW_DIR)/arm/semihost.c
FW_ARM_OBJS := $(addprefix $(FW_ARM_DIR)/,$(notdir $(FW_ARM_APP:.c=.o) $(FW_ARM_BOARD:.c=.o)))
$(foreach s,$(FW_ARM_APP),$(eval $(call fw_obj,$(FW_ARM_DIR),$(s),$(FW_ARM)gcc,$(FW_ARM_CFLAGS) $(FW_ARM_DEFS) $(FW_INC) $(FTC_fw_arm_CPPFLAGS),$(FW_PARAMS) | firmware-toolchain)))
$(foreach s,$(FW_ARM_BOARD),$(eval $(call fw_obj,$(FW_ARM_DIR),$(s),$(FW_ARM)gcc,$(FW_ARM_BASE) $(FW_ARM_DEFS) $(FW_INC) $(FTC_fw_arm_CPPFLAGS) -DFTC_RUN_TICKS=$(FW_TICKS)u,$(FW_PARAMS) | firmware-toolchain)))
$(FTC_fw_arm_OBJ): | firmware-toolchain

$(FW_ELF): $(FW_ARM_OBJS) $(FTC_fw_arm_LIB) $(FW_LD)
	$(FW_ARM)gcc $(FW_ARCH) -nostartfiles -T $(FW_LD) -Wl,--gc-sections --specs=nano.specs \
	  -Wl,-Map=$(FW_ARM_DIR)/ftc_fw.map -o $@ $(FW_ARM_OBJS) $(FTC_fw_arm_LIB) -lm

# double maths in a float build: libm's double functions and the soft-double helpers
FW_DOUBLE_SYMS := (sin|cos|sincos|tan|asin|acos|atan|atan2|sinh|cosh|tanh|asinh|acosh|atanh|exp|exp2|expm1|log|log2|log10|log1p|sqrt|cbrt|hypot|pow|fabs|floor|ceil|round|trunc|rint|nearbyint|fmod|remainder|fmin|fmax|fdim|copysign|erf|erfc|tgamma|lgamma|__aeabi_d[a-z0-9]*|__aeabi_f2d|__aeabi_u?[il]2d|__aeabi_u?l2d)
FW_NM_CHECK := $(FW_ARM_DIR)/nm-check.txt
$(FW_NM_CHECK): $(FW_ARM_OBJS) $(FTC_fw_arm_OBJ) $(FW_ELF)
	@bad=$$($(FW_ARM)nm $(FW_ARM_OBJS) $(FTC_fw_arm_OBJ) $(FW_ELF) | awk 'NF >= 2 { print $$NF }' | grep -Ex '$(FW_DOUBLE_SYMS)' | sort -u | tr '\n' ' '); \
	if [ -n "$$bad" ]; then echo "firmware: double maths in the float ARM build: $$bad"; exit 1; fi; \
	echo "nm: no double libm symbol and no __aeabi double helper in the ARM objects or the ELF" | tee $@

FW_RUN := $(FW_BUILD)/run
FW_QEMU_LOG := $(FW_ARM_DIR)/qemu.log
FW_QEMU_CMD = $(FW_QEMU) -machine mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none \
	-semihosting-config enable=on,target=native -icount shift=0,align=off,sleep=off -kernel $(FW_ELF)

.PHONY: firmware firmware-host firmware-sil firmware-sanitize firmware-arm firmware-qemu \
	firmware-report firmware-toolchain firmware-qemu-install firmware-clean

firmware-host: $(FW_HOST_ALL)

firmware-sil: $(FW_HOST_ALL) $(FW_PY_DEP)
	@mkdir -p $(FW_RUN)
	$(call fw_tool,scenario) $(FW_RUN)/scenario.txt
	$(FW_HOST) $(FW_RUN)/scenario.txt $(FW_RUN)/host.csv
	$(call fw_tool,compare) $(FW_RUN)/scenario.txt $(FW_RUN)/host.csv
ifneq ($(FW_HAS_TICK),)
	$(call fw_tool,scenario) --law ftc_tick $(FW_RUN)/scenario_tick.txt
	$(FW_HOST_TICK) $(FW_RUN)/scenario_tick.txt $(FW_RUN)/host_tick.csv
	$(call fw_tool,compare) --law ftc_tick $(FW_RUN)/scenario_tick.txt $(FW_RUN)/host_tick.csv
endif

firmware-sanitize: $(FW_FUZZ) $(FW_FUZZ_FLOAT)
	$(FW_FUZZ) $(FW_FUZZ_ITER)
	$(FW_FUZZ_FLOAT) $(FW_FUZZ_ITER)

firmware-arm: $(FW_ELF) $(FW_NM_CHECK)
	$(FW_ARM)size $(FW_ELF)

firmware-qemu: $(FW_ELF) firmware-qemu-install
	@mkdir -p $(FW_RUN)
	@echo "$(FW_QEMU_CMD)"
	@timeout $(FW_TIMEOUT) $(FW_QEMU_CMD) > $(FW_QEMU_LOG) 2>&1; status=$$?; cat $(FW_QEMU_LOG); \
	if [ $$status -ne 0 ]; then echo "firmware: qemu run failed (status $$status; 124: timeout after $(FW_TIMEOUT) s)"; exit 1; fi

firmware-report: $(FW_ELF)
	$(call fw_tool,report) --elf $(FW_ELF) --su $(FW_ARM_DIR) --su $(dir $(FTC_fw_arm_OBJ)) --tick $(FW_LAW) \
	  --tick ftc_app_tick --prefix $(FW_ARM) --mhz $(FW_MHZ) --cpi $(FW_CPI) \
	  $(if $(wildcard $(FW_QEMU_LOG)),--qemu-log $(FW_QEMU_LOG)) --json $(FW_ARM_DIR)/report.json

# one step after the other (each step builds in parallel under -j), so the output reads in order
FW_SUB = $(MAKE) -f $(FW_SELF) --no-print-directory FW_ROBOT='$(FW_ROBOT)' FW_BUILD='$(FW_BUILD)' FW_PY='$(FW_PY)' STAMP='$(STAMP)'
firmware: $(FW_PY_DEP)
	@+$(FW_SUB) firmware-host firmware-arm $(FW_FUZZ) $(FW_FUZZ_FLOAT)
	@echo "== $(FW_ROBOT): host build vs ftc_core.simulate (default scenario, 3 s, actuator fault at 2 s)"
	@+$(FW_SUB) firmware-sil
	@echo "== sanitizers (ASan + UBSan), random and extreme inputs"
	@+$(FW_SUB) firmware-sanitize
	@echo "== Cortex-M4F ELF on qemu mps2-an386 ($(FW_LAW))"
	@+$(FW_SUB) firmware-qemu
	@echo "== report ($(FW_LAW))"
	@+$(FW_SUB) firmware-report
ifneq ($(FW_HAS_TICK),)
ifneq ($(FW_LAW_KIND),ftc_tick)
	@echo "== the same firmware running $(FW_ROBOT)_ftc_tick"
	@+$(FW_SUB) FW_LAW_KIND=ftc_tick firmware-arm
	@+$(FW_SUB) FW_LAW_KIND=ftc_tick firmware-qemu
	@echo "== report ($(FW_ROBOT)_ftc_tick)"
	@+$(FW_SUB) FW_LAW_KIND=ftc_tick firmware-report
	$(call fw_tool,figures) --json $(FW_BUILD)/arm/report.json \
	  --json $(FW_BUILD)/arm-ftc_tick/report.json --mhz $(FW_MHZ) --cpi $(FW_CPI) --out $(FW_FIGURES)
endif
endif

firmware-toolchain:
	@if command -v $(FW_ARM)gcc >/dev/null 2>&1 && echo '#include <math.h>' | $(FW_ARM)gcc -E -x c - >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "firmware: installing gcc-arm-none-eabi libnewlib-arm-none-eabi"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends gcc-arm-none-eabi libnewlib-arm-none-eabi; \
	else echo "firmware: $(FW_ARM)gcc with newlib is missing; as root: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi"; exit 1; fi

firmware-qemu-install:
	@if command -v $(FW_QEMU) >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "firmware: installing qemu-system-arm"; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends qemu-system-arm; \
	else echo "firmware: $(FW_QEMU) is missing; as root: apt-get install qemu-system-arm"; exit 1; fi

firmware-clean:
	rm -rf $(FW_BUILD)
