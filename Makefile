# weave-sim: the commands of the README.
#   make demo      install everything, then run the furthest pipeline stage on a sample
#   make test      install everything, then run the fast tier of the tests (every command and module)
#   make validate  install everything, then run the heavy physics validation (tests marked validate)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
DEMO   := demo_out
SAMPLE := wif_samples/gingham.wif
# pytest workers (pytest-xdist): one per core; a file's tests stay on one worker (its module fixtures run once)
WORKERS ?= auto
PYTEST := $(BIN)/python -m pytest -q -n $(WORKERS) --dist loadfile --durations=15

.PHONY: setup demo test validate bench bench-tables clean

setup: $(STAMP)

$(STAMP): pyproject.toml scripts/setup.sh
	bash scripts/setup.sh
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/weave-sim info $(SAMPLE)
	$(BIN)/weave-sim run $(SAMPLE) -o $(DEMO)/gingham   # coloured: the sweep runs in llvm_ad_rgb

test: $(STAMP)
	$(PYTEST) -m "not validate"

validate: $(STAMP)
	$(PYTEST) -m validate

bench: $(STAMP)
	$(BIN)/python bench/run_all.py --out bench/results
	$(BIN)/python bench/tables.py

bench-tables:
	python3 bench/tables.py

clean:
	rm -rf $(DEMO) .pytest_cache
