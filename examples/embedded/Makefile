# Standalone build of the embedded NPID example: only the generated C and libm.
GEN ?= ../../generated/c
CC ?= cc
CFLAGS ?= -O2 -std=c99 -Wall -Wextra -Werror -pedantic
# CasADi's uniform calling convention passes (arg, res, iw, w, mem) to every generated
# function, used or not: -Wunused-parameter is silenced for the generated file only.
GEN_CFLAGS ?= $(CFLAGS) -Wno-unused-parameter
OUT ?= build

$(OUT)/npid_robot: npid_robot.c $(GEN)/a4wd1.c $(GEN)/a4wd1.h
	mkdir -p $(OUT)
	$(CC) $(CFLAGS) -I$(GEN) -c npid_robot.c -o $(OUT)/npid_robot.o
	$(CC) $(GEN_CFLAGS) -c $(GEN)/a4wd1.c -o $(OUT)/a4wd1.o
	$(CC) $(OUT)/npid_robot.o $(OUT)/a4wd1.o -lm -o $@

run: $(OUT)/npid_robot
	$(OUT)/npid_robot 20 10 > $(OUT)/trajectory.csv
	@tail -n 1 $(OUT)/trajectory.csv

clean:
	rm -rf $(OUT)

.PHONY: run clean
