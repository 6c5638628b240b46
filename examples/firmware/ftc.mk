# ftc.mk: generated/<robot>/ as a static library, for plain-make firmware projects.
#
#   include path/to/ftc.mk
#   $(eval $(call ftc_add_robot,ed7220c,generated/ed7220c,float))
#
#   app.elf: main.o $(FTC_ed7220c_LIB)          # link the library
#   main.o: CPPFLAGS += $(FTC_ed7220c_CPPFLAGS) # -I generated/ed7220c -Dcasadi_real=float
#
# $(call ftc_add_robot,ID,GEN_DIR,REAL[,CC[,CFLAGS[,AR[,OUT_DIR]]]])
#   ID       a make-variable-safe name for this library (one robot may be built several ways)
#   GEN_DIR  the generated/<robot>/ folder; <robot> is its last component
#   REAL     float or double: casadi_real.  Every source that includes <robot>.h must be
#            compiled with $(FTC_<ID>_CPPFLAGS) so it sees the same type.
#   CC, CFLAGS, AR   default to $(CC), $(CFLAGS) (or -std=c99 -O2 when empty), $(AR)
#   OUT_DIR  default build/ftc/ID
# Defines FTC_<ID>_LIB (the .a), FTC_<ID>_OBJ, FTC_<ID>_CPPFLAGS, FTC_<ID>_ROBOT, and the rules.
# The model C is one translation unit per function, <robot>_<function>.c (compiled in parallel
# under make -j), joined into one relocatable object FTC_<ID>_OBJ (ld -r: -ffunction-sections
# and --gc-sections work as on the separate objects), the library's one member.  Every
# <robot>_*.c except <robot>_sim.c goes in: <robot>_sim.c holds host simulation loops.

ftc_or = $(if $(strip $(1)),$(1),$(2))

define ftc_add_robot
FTC_$(1)_GEN := $(patsubst %/,%,$(2))
FTC_$(1)_ROBOT := $$(notdir $$(FTC_$(1)_GEN))
FTC_$(1)_OUT := $(call ftc_or,$(7),build/ftc/$(1))
FTC_$(1)_CC := $(call ftc_or,$(4),$(CC))
FTC_$(1)_CFLAGS := $(call ftc_or,$(5),$(call ftc_or,$(CFLAGS),-std=c99 -O2))
FTC_$(1)_AR := $(call ftc_or,$(6),$(AR))
FTC_$(1)_CPPFLAGS := -I $$(FTC_$(1)_GEN)$(if $(filter float,$(3)), -Dcasadi_real=float)
FTC_$(1)_SRCS := $$(filter-out %_sim.c,$$(wildcard $$(FTC_$(1)_GEN)/$$(FTC_$(1)_ROBOT)_*.c))
FTC_$(1)_UNITS := $$(patsubst $$(FTC_$(1)_GEN)/%.c,$$(FTC_$(1)_OUT)/%.o,$$(FTC_$(1)_SRCS))
FTC_$(1)_OBJ := $$(FTC_$(1)_OUT)/$$(FTC_$(1)_ROBOT).o
FTC_$(1)_LIB := $$(FTC_$(1)_OUT)/lib$$(FTC_$(1)_ROBOT).a
$$(FTC_$(1)_UNITS): $$(FTC_$(1)_OUT)/%.o: $$(FTC_$(1)_GEN)/%.c $$(FTC_$(1)_GEN)/$$(FTC_$(1)_ROBOT).h
	@mkdir -p $$(@D)
	$$(FTC_$(1)_CC) $$(FTC_$(1)_CFLAGS) $$(FTC_$(1)_CPPFLAGS) -c $$< -o $$@
$$(FTC_$(1)_OBJ): $$(FTC_$(1)_UNITS)
	$$(FTC_$(1)_CC) -r -nostdlib -o $$@ $$^
$$(FTC_$(1)_LIB): $$(FTC_$(1)_OBJ)
	rm -f $$@
	$$(FTC_$(1)_AR) rcs $$@ $$<
endef
