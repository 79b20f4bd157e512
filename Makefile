# `make demo` and `make test` set everything up on a fresh machine, then run.
VENV ?= .venv
export MUJOCO_GL ?= egl

.PHONY: setup demo test test-fast lint bench clean

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	VENV=$(VENV) bash scripts/setup.sh

setup: $(VENV)/.installed

demo: $(VENV)/.installed
	$(VENV)/bin/apvlm demo --overwrite  # runs/demo is the demo's own: a second `make demo` replaces it

# everything, as CI runs it
test: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -q

# the inner loop: all but the tests marked slow
test-fast: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -q -m "not slow"

# style, the import layers and the types of src/
lint: $(VENV)/.installed
	$(VENV)/bin/ruff check src tests benchmarks docs
	$(VENV)/bin/ruff format --check src tests benchmarks docs
	$(VENV)/bin/lint-imports
	$(VENV)/bin/mypy

# numbers, as JSON: the world's stages, then the framework's own cost (about 4 minutes)
bench: $(VENV)/.installed
	$(VENV)/bin/python benchmarks/world_stages.py
	$(VENV)/bin/python benchmarks/framework.py

clean:
	rm -rf $(VENV) runs .pytest_cache
