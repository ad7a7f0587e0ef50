# Two entry points: `make demo` and `make test`. Both create .venv and install everything.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# The CPU wheel lies on local disk on machines of this kind; override for a CUDA build,
# e.g. `make test TORCH_SPEC="torch==2.13.0 --index-url ..."`, or keep an installed one.
TORCH_SPEC ?= torch==2.13.0
export MUJOCO_GL ?= egl

.PHONY: venv demo test bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -U pip
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install -q $(TORCH_SPEC)
	$(PY) -m pip install -q -e ".[sim,lerobot,dev]"
	touch $@

venv: $(VENV)/.installed

demo: venv
	$(PY) -m xbg.cli.main demo

test: venv
	$(PY) -m pytest -q -p no:cacheprovider

bench: venv
	for b in benchmarks/[!_]*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) demo_out
