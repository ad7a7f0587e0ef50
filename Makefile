# Two entry points: `make demo` and `make test`. Both create .venv and install everything.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# The CPU wheel lies on local disk on machines of this kind; override for a CUDA build,
# e.g. `make test TORCH_SPEC="torch==2.13.0 --index-url ..."`, or keep an installed one.
TORCH_SPEC ?= torch==2.13.0
export MUJOCO_GL ?= egl

.PHONY: venv demo test test-yarp bench clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q -U pip
	$(PY) -c "import torch" 2>/dev/null || $(PY) -m pip install -q $(TORCH_SPEC)
	$(PY) -m pip install -q -e ".[sim,lerobot,view,dev]"
	touch $@

venv: $(VENV)/.installed

demo: venv
	$(PY) -m xbg.cli.main demo

test: venv
	$(PY) -m pytest -q -p no:cacheprovider

# The YARP backend against real YARP ports; builds the bindings once into YARP_CACHE.
YARP_CACHE ?= $(HOME)/.cache/xbg/yarp
test-yarp: venv
	scripts/install-yarp-bindings.sh $(PY) $(YARP_CACHE)
	$(PY) -m pytest -q -p no:cacheprovider -m yarp tests/runtime

bench: venv
	for b in benchmarks/[!_]*.py; do $(PY) $$b || exit 1; done

clean:
	rm -rf $(VENV) demo_out
