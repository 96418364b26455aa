# The C harness: a closed-loop simulator linked against one generated controller folder.
#   make GEN=../../generated/paper_example         -> build/paper_example/harness
#   make GEN=... BUILD=/some/cache/dir            (tfcbf-gen simulate --backend c does this)
GEN ?= ../../generated/paper_example
NAME ?= $(notdir $(abspath $(GEN)))
BUILD ?= build/$(NAME)
CC ?= cc
CFLAGS ?= -O2
# The flags of the generated folder's own Makefile (rendered from tfcbf_gen/buildflags.py;
# -ffp-contract=off: no fused multiply-add, so the C loop computes what the Python loop does).
STRICT := $(shell sed -n 's/^STRICT = //p' $(GEN)/Makefile)
CASADI_FLAGS := $(shell sed -n 's/^CASADI_FLAGS = //p' $(GEN)/Makefile)
ifeq ($(strip $(STRICT)),)
$(error $(GEN)/Makefile has no STRICT flags: GEN must be a folder written by tfcbf-gen generate)
endif

HERE := $(dir $(abspath $(lastword $(MAKEFILE_LIST))))
STRICT_SRC = $(GEN)/$(NAME).c $(GEN)/$(NAME)_team.c $(GEN)/tfcbf_step.c $(GEN)/tfcbf_qp.c \
             $(GEN)/tfcbf_status.c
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
