# The paper example end to end (README "Quick start"): every command of the tool on both
# specs of the paper's Section IV.  Outputs go to out/.
SPECS = specs/paper_example.toml specs/paper_example_04.toml
# The CLI through the interpreter, so that no PATH set-up (pyenv shims, venvs) is needed.
TFCBF = python3 -m tfcbf_gen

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
	python3 -m pytest -q

bench:
	python3 benchmarks/bench.py

clean:
	rm -rf out tfcbf_gen/harness/build
