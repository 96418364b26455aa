# The paper example end to end (README "Quick start"): every command of the tool on both
# specs of the paper's Section IV.  Outputs go to out/.
SPECS = specs/paper_example.toml specs/paper_example_04.toml
# The project's virtual environment (scripts/setup.sh creates it) when there is one, else
# python3; the CLI runs through the interpreter, so no PATH set-up is needed.
PYTHON ?= $(if $(wildcard .venv/bin/python),.venv/bin/python,python3)
TFCBF = $(PYTHON) -m tfcbf_gen

.PHONY: paper test bench generated clean

paper:
	@for s in $(SPECS); do \
	  n=$$(basename $$s .toml); \
	  echo "== $$n"; \
	  $(TFCBF) check $$s && \
	  $(TFCBF) bounds $$s && \
	  $(TFCBF) generate $$s --check && \
	  $(TFCBF) simulate $$s -o out/$$n/python.csv --plots out/$$n/plots && \
	  $(TFCBF) simulate $$s --backend c -o out/$$n/c.csv && \
	  $(TFCBF) compare $$s && \
	  $(TFCBF) robustness $$s out/$$n/python.csv || exit 1; \
	done

# Regenerate the checked-in C folders after a change of the generator or of a spec.
generated:
	@for s in $(SPECS); do $(TFCBF) generate $$s; done

test:
	$(PYTHON) -m pytest -q

bench:
	$(PYTHON) benchmarks/bench.py

clean:
	rm -rf out tfcbf_gen/harness/build
