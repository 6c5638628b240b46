# The README's commands.  Each one creates .venv and installs what it needs first.
PY ?= python3
VENV := .venv
PYTHON := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
ROBOT ?=

.PHONY: test codegen codegen-check bench demo results spread clean venv

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(PYTHON) -m pip install -q -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

# browser: Debian's headless Chromium for the report's screenshot test (mk/browser.mk)
test: $(STAMP) browser
	$(PYTHON) -m pytest -q

codegen: $(STAMP)
	$(PYTHON) -m codegen $(ROBOT)

# CI: the committed generated/ must be exactly what codegen/ writes.
codegen-check: $(STAMP)
	$(PYTHON) -m codegen --check

bench: $(STAMP)
	$(PYTHON) bench/run.py

# the README's main command: every paper scenario -> out/report.html, results.md, plots
demo: $(STAMP)
	$(VENV)/bin/ftc report --out out

# the same, and the README's results table rewritten from it
results: $(STAMP)
	$(VENV)/bin/ftc report --out out --readme README.md

# how far the results table moves over noise seeds and libm code paths -> tests/results_spread.json
# (the tolerance of the README check in tests/test_cli.py)
spread: $(STAMP)
	$(PYTHON) tools/results_spread.py --out tests/results_spread.json

clean:
	rm -rf out build .pytest_cache

# examples/firmware: host SIL, float build, sanitizers, Cortex-M4F ELF, qemu (see its README)
include mk/firmware.mk
include mk/browser.mk
