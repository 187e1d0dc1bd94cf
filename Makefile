# Two commands on a fresh machine with only Python >= 3.10:
#   make demo   -> creates .venv, installs ehadata with its runtime dependencies, runs the demo
#   make test   -> creates .venv (if needed), installs the test extra, runs the test suite
# Each install has its own stamp, so `make demo` then `make test` installs the test extra on top,
# and `make test` alone installs everything it needs.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
RUNTIME_STAMP := $(VENV)/.installed-runtime
TEST_STAMP := $(VENV)/.installed-test
OUT := datasets

.PHONY: demo test clean-venv

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(RUNTIME_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

# the test extra pulls the runtime dependencies too, so it also stamps them
$(TEST_STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@ $(RUNTIME_STAMP)

demo: $(RUNTIME_STAMP)
	$(BIN)/ehadata generate generators/quickstart.toml -o $(OUT)/quickstart.h5 --workers 2 --resume
	$(BIN)/ehadata validate $(OUT)/quickstart.h5
	$(BIN)/ehadata report $(OUT)/quickstart.h5 -o $(OUT)/quickstart_report.html \
		--diagnosers fdtde-stored,fdtde-replay,pca,iforest,random-forest
	$(BIN)/ehadata reproduce ch4 --json $(OUT)/ch4.json --plots $(OUT)/plots
	@echo
	@echo "Done. Open:"
	@echo "  $(OUT)/quickstart.h5           the labelled dataset (ehadata info $(OUT)/quickstart.h5; datasets/README.md)"
	@echo "  $(OUT)/quickstart_report.html  the diagnosers compared on its held-out runs (a web browser)"
	@echo "  $(OUT)/ch4.json                chapter 4 of the thesis reproduced (docs/reproduction.md)"
	@echo "  $(OUT)/plots/ch4_fdtde.png     the FDTDE residual against its threshold, per controller"

test: $(TEST_STAMP)
	$(BIN)/python -m pytest -q

clean-venv:
	rm -rf $(VENV)
