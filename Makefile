# Two set-up commands on a fresh machine (Python 3.11+ and make):
#   make demo   - runs the default case and writes results/three-link
#   make test   - runs the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/finray run three-link --quick --out results/three-link --force

test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --maxprocesses=4 --dist loadfile

bench: $(STAMP)
	$(BIN)/python benchmarks/mbd_step.py

clean:
	rm -rf $(VENV) results
