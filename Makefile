# The README's commands.  Each one creates .venv and installs what it needs first.
PY ?= python3
VENV := .venv
PYTHON := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
ROBOT ?=

.PHONY: test codegen codegen-check bench bench-panel demo results spread panel panel-screenshot campaign clean venv

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(PYTHON) -m pip install -q -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

# browser: Debian's headless Chromium for the browser tests: the report's screenshot, the
# front panel (mk/browser.mk)
test: $(STAMP) browser
	$(PYTHON) -m pytest -q

codegen: $(STAMP)
	$(PYTHON) -m codegen $(ROBOT)

# CI: the committed generated/ must be exactly what codegen/ writes.
codegen-check: $(STAMP)
	$(PYTHON) -m codegen --check

BENCH_STAMP := $(VENV)/.bench-stamp

$(BENCH_STAMP): $(STAMP)
	$(PYTHON) -m pip install -q -e '.[dev,bench]'
	touch $(BENCH_STAMP)

bench: $(BENCH_STAMP) browser
	$(PYTHON) bench/run.py
	$(PYTHON) bench/panel_latency.py
	$(PYTHON) bench/campaign_throughput.py

# the front panel's Run-to-plots latency in headless Chromium (12 s, three variants)
bench-panel: $(STAMP) browser
	$(PYTHON) bench/panel_latency.py

# the README's main command: every paper scenario -> out/report.html, results.md, plots
demo: $(STAMP)
	$(VENV)/bin/ftc report --out out

# the same, and the results table of docs/results.md rewritten from it
results: $(STAMP)
	$(VENV)/bin/ftc report --out out --readme docs/results.md

# how far the results table moves over noise seeds and libm code paths -> tests/results_spread.json
# (the tolerance of the docs/results.md check in tests/test_cli.py)
spread: $(STAMP)
	$(PYTHON) tools/results_spread.py --out tests/results_spread.json

# the front panel on http://127.0.0.1:8050/ (PANEL_ARGS: --robot, --port, --host, --scenario)
panel: $(STAMP)
	$(VENV)/bin/ftc panel $(PANEL_ARGS)

# the README's screenshot, made by the browser test
panel-screenshot: $(STAMP) browser
	FTC_PANEL_SCREENSHOT=docs/panel.png $(PYTHON) -m pytest -q tests/test_panel_browser.py -k changing_a_fault

# the shipped ED-7220C fault campaign, sized to finish in about 5 minutes on 2 cores; rewrites the
# README's campaign table from its summary, kept as campaigns/ed7220c.summary.json (the table's
# figures; tests/test_campaign.py checks the README against it and re-simulates its sample runs)
CAMPAIGN_RUNS ?= 2000
campaign: $(STAMP)
	$(VENV)/bin/ftc campaign campaigns/ed7220c.toml --runs $(CAMPAIGN_RUNS) --out out/campaign --readme README.md
	cp out/campaign/summary.json campaigns/ed7220c.summary.json

clean:
	rm -rf out build .pytest_cache

# examples/firmware: host SIL, float build, sanitizers, Cortex-M4F ELF, qemu (see its README)
include mk/firmware.mk
include mk/browser.mk
