# `make demo` and `make test` set everything up on a fresh machine, then run.
VENV ?= .venv
export MUJOCO_GL ?= egl

.PHONY: setup demo test bench clean

$(VENV)/.installed: pyproject.toml scripts/setup.sh
	VENV=$(VENV) bash scripts/setup.sh

setup: $(VENV)/.installed

demo: $(VENV)/.installed
	$(VENV)/bin/apvlm demo

test: $(VENV)/.installed
	$(VENV)/bin/python -m pytest -q

bench: $(VENV)/.installed
	$(VENV)/bin/python benchmarks/world_stages.py

clean:
	rm -rf $(VENV) runs .pytest_cache
