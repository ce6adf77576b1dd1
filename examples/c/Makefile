# Build the example that loads an exported el_tensegrity model library at run time (dlopen).
#   make                        builds ./step_model
#   make run DIR=/path/to/export   runs it on an export (el-tensegrity export DIR)
CC ?= cc
CFLAGS ?= -O2 -std=c99 -Wall -Wextra
LDLIBS = -ldl -lm

step_model: step_model.c
	$(CC) $(CFLAGS) -o $@ $< $(LDLIBS)

run: step_model
	./step_model $(DIR) 0.05 1e-4

clean:
	rm -f step_model

.PHONY: run clean
