# steradian: two set-up-free commands on a fresh machine.
#   make render   set up, then render the default scene to out/
#   make test     set up, then run the test suite
#   make check-reports  every HTML report opened in headless Chromium at 1280 px (installs it on Debian as root)
# Set-up is idempotent: finished steps are skipped on a second run.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.steradian-installed
SCENE  ?= scenes/demo/showcase.xml
OUT    ?= out/$(basename $(notdir $(SCENE))).exr
PYTEST_ARGS ?= -n 2

.PHONY: setup llvm chromium render test check-reports check-real-luminaires gallery bench validate clean

setup: $(STAMP) llvm
	@$(MAKE) --no-print-directory chromium || true  # without it the browser tests fail (they do not skip)

# The virtual environment with the pinned packages and steradian itself (editable).
$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e ".[test]"
	@touch $(STAMP)

# A libLLVM >= 16 for Mitsuba's llvm_* variants (apt-get when root, else a message).
llvm:
	@sh .ci/ensure-llvm

# A headless Chromium for tests/test_reports_browser.py and tests/test_explore.py (Playwright drives it):
# apt-get when root, else a message; like llvm.
BROWSERS := chromium-headless-shell chromium chromium-browser
chromium:
	@for b in $(BROWSERS); do command -v $$b >/dev/null 2>&1 && exit 0; done; \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "steradian: installing chromium-headless-shell for the report checks"; \
	  export DEBIAN_FRONTEND=noninteractive; apt-get update -qq >/dev/null; \
	  apt-get install -y -qq chromium-headless-shell >/dev/null; \
	else \
	  echo "steradian: no headless Chromium found; run: sudo apt-get install -y chromium-headless-shell" >&2; exit 1; \
	fi

# The default picture: the showcase at 240 x 160, 392 spp in 8 passes of 49 (7^2) spp of Mitsuba's orthogonal
# sampler (orthogonal-array Latin hypercubes, each pass its own seed, so the EXR carries its error layer):
# median per-pixel relative standard error under 1 % (0.8 % over the pixels with noise) in about 4 s of
# rendering on 2 cores (measured: docs/performance.md, "make render"). The sampler is named: at 49 spp per
# pass render's auto keeps independent (orthogonal's error bars measured calibrated from 392 spp per pass).
ifeq ($(SCENE),scenes/demo/showcase.xml)
RENDER_ARGS ?= -D width=240 -D height=160 --spp 392 --passes 8 --sampler-type orthogonal
else
RENDER_ARGS ?= --passes 8
endif

render: setup
	$(PY) -m steradian render $(SCENE) -o $(OUT) $(RENDER_ARGS)

test: setup
	$(PY) -m pytest -q $(PYTEST_ARGS)

# The reports in a real browser: nothing wider than a 1280 px window, every image loads; screenshots kept
# in out/screenshots. Fails (not skips) when no browser could be installed.
check-reports: setup chromium
	STERADIAN_SCREENSHOTS=out/screenshots $(PY) -m pytest -q -rs tests/test_reports_browser.py

# The datasheet checks on real manufacturers' luminaire files, which are not shipped: put them in
# tests/data/luminaires/real/ first (tests/data/luminaires/SOURCES.md: where each is from, its licence).
check-real-luminaires: setup
	STERADIAN_REAL_LUMINAIRES=1 $(PY) -m pytest -q tests/test_datasheet_real.py

gallery: setup
	$(PY) -m steradian gallery -o out/gallery

bench: setup
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

validate: setup
	$(PY) -m steradian validate -o out/validation

clean:
	rm -rf out build dist *.egg-info
