# The C harness: a closed-loop simulator linked against one generated controller folder.
#   make GEN=../../generated/paper_example         -> build/paper_example/harness
#   make GEN=... BUILD=some/dir
# Run it from the folder that holds it (make -C DIR): it names its own source relative to
# that folder.  make splits every path at spaces, so GEN and BUILD must not contain one;
# give them relative to the working folder (no absolute path needed).  tfcbf-gen simulate
# --backend c copies this Makefile, tfcbf_harness.c and the generated folder into one cache
# folder and runs make there with GEN=<name> BUILD=build: no absolute path reaches make or
# the compiler, wherever the cache is.
GEN ?= ../../generated/paper_example
NAME ?= $(notdir $(patsubst %/,%,$(GEN)))
BUILD ?= build/$(NAME)
ifneq ($(words $(GEN))$(words $(BUILD)),11)
$(error GEN and BUILD must be paths without spaces (make splits words at spaces): give them relative to the working folder)
endif
CC ?= cc
CFLAGS ?= -O2
# The flags of the generated folder's own Makefile (rendered from tfcbf_gen/codegen/buildflags.py;
# -ffp-contract=off: no fused multiply-add, so the C loop computes what the Python loop does).
STRICT := $(shell sed -n 's/^STRICT = //p' $(GEN)/Makefile)
CASADI_FLAGS := $(shell sed -n 's/^CASADI_FLAGS = //p' $(GEN)/Makefile)
ifeq ($(strip $(STRICT)),)
$(error $(GEN)/Makefile has no STRICT flags: GEN must be a folder written by tfcbf-gen generate)
endif

HERE := $(dir $(lastword $(MAKEFILE_LIST)))
STRICT_SRC = $(GEN)/$(NAME).c $(GEN)/$(NAME)_team.c $(GEN)/tfcbf_step.c $(GEN)/tfcbf_qp.c \
             $(GEN)/tfcbf_status.c $(wildcard $(GEN)/tfcbf_qpn.c \
             $(GEN)/tfcbf_qpn_core.c $(GEN)/tfcbf_safety.c)
CASADI_SRC = $(GEN)/$(NAME)_fns.c $(GEN)/$(NAME)_plant.c
OBJ = $(patsubst $(GEN)/%.c,$(BUILD)/%.o,$(STRICT_SRC) $(CASADI_SRC)) $(BUILD)/tfcbf_harness.o

$(BUILD)/harness: $(OBJ)
	$(CC) $(CFLAGS) -o $@ $^ -lm

$(BUILD)/tfcbf_harness.o: $(HERE)tfcbf_harness.c $(wildcard $(GEN)/*.h) | $(BUILD)
	$(CC) $(CFLAGS) $(STRICT) -I$(GEN) -DTFCBF_TEAM_HEADER='"$(NAME)_team.h"' \
	    -DTFCBF_TEAM=$(NAME)_team -c $< -o $@

$(BUILD)/$(NAME)_fns.o $(BUILD)/$(NAME)_plant.o: $(BUILD)/%.o: $(GEN)/%.c $(wildcard $(GEN)/*.h) | $(BUILD)
	$(CC) $(CFLAGS) $(CASADI_FLAGS) -I$(GEN) -c $< -o $@

$(BUILD)/%.o: $(GEN)/%.c $(wildcard $(GEN)/*.h) | $(BUILD)
	$(CC) $(CFLAGS) $(STRICT) -I$(GEN) -c $< -o $@

$(BUILD):
	mkdir -p $@

clean:
	rm -rf build

.PHONY: clean
