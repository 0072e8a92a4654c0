# The README's two commands: `make demo` and `make test`.
# Each creates or updates .venv (re-installing when pyproject.toml changes) with every
# extra (dev, viewer, bench), then runs.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test report screenshots lint clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,viewer,bench]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/rif demo --out out/demo

test: $(STAMP)
	$(PY) -m pytest -q

report: $(STAMP)
	$(VENV)/bin/rif bench report --out docs/report --readme README.md

screenshots: $(STAMP)
	$(PY) -m app.viewer.screenshots --out docs/img

lint: $(STAMP)
	$(VENV)/bin/ruff check rif app tests

clean:
	rm -rf out build *.egg-info .pytest_cache
