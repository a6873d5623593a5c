# steradian: two set-up-free commands on a fresh machine.
#   make render   set up, then render the default scene to out/
#   make test     set up, then run the test suite
# Set-up is idempotent: finished steps are skipped on a second run.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.steradian-installed
SCENE  ?= scenes/demo/showcase.xml
OUT    ?= out/$(basename $(notdir $(SCENE))).exr
PYTEST_ARGS ?= -n 2

.PHONY: setup llvm render test bench validate clean

setup: $(STAMP) llvm

# The virtual environment with the pinned packages and steradian itself (editable).
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	@touch $(STAMP)

# A libLLVM >= 16 for Mitsuba's llvm_* variants (apt-get when root, else a message).
llvm:
	@sh .ci/ensure-llvm

render: setup
	$(PY) -m steradian render $(SCENE) -o $(OUT)

test: setup
	$(PY) -m pytest -q $(PYTEST_ARGS)

bench: setup
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

validate: setup
	$(PY) -m steradian validate -o out/validation

clean:
	rm -rf out build dist *.egg-info
