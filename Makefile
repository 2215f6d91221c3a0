# Two commands for a new user: `make demo` runs the main job, `make test` runs the test suite.
# Each creates its own virtual environment (.venv) and installs what it needs.
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
OUT ?= drake_slip_out

.PHONY: demo test lint bench readme-images docs clean

$(BIN)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test,dev]'
	touch $@

demo: $(BIN)/.installed
	$(BIN)/drake-slip simulate --out $(OUT) --force

test: $(BIN)/.installed
	$(BIN)/ruff check drake_slip tests benchmarks examples diagrams
	$(BIN)/python -m pytest -q

lint: $(BIN)/.installed
	$(BIN)/ruff check drake_slip tests benchmarks examples diagrams

bench: $(BIN)/.installed
	$(BIN)/python benchmarks/run_all.py

docs: $(BIN)/.installed
	$(BIN)/python docs/tools/build_api.py --out docs/api

readme-images: $(BIN)/.installed
	$(BIN)/python examples/readme_images.py --out docs --force

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache docs/api
