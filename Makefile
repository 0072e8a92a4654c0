# The README's two commands: `make demo` and `make test`.
# Each creates or updates .venv (re-installing when pyproject.toml changes) with every
# extra (dev, viewer, bench, video), then runs.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test fuzz report screenshots lint clean mutate

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev,viewer,bench,video]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/rif demo --out out/demo

test: $(STAMP)
	$(PY) -m pytest -q

# The fuzz suite at full size: every fuzz test's cases x FUZZ_SCALE (about 10,200 cases
# at the default 30); the last line is the summary (cases, failures, memory, time).
FUZZ_SCALE ?= 30
fuzz: $(STAMP)
	RIF_FUZZ_SCALE=$(FUZZ_SCALE) $(PY) -m pytest -q -p no:cacheprovider tests -k fuzz

report: $(STAMP)
	$(VENV)/bin/rif bench report --out docs/report --readme README.md

screenshots: $(STAMP)
	$(PY) -m app.viewer.screenshots --out docs/img

# Mutation testing of the NumPy core (slow: not part of `make test`). One worker, low priority;
# MUTANTS narrows it, e.g. `make mutate MUTANTS='rif.core.lights*'`. Results are cached in mutants/.
MUTANTS ?= rif.core.relight* rif.core.lights* rif.core.field* rif.io.fieldfile* rif.core.layers* \
           rif.theory.sampling* rif.theory.offplane* rif.theory.brdf* rif.recover.depth*
mutate: $(STAMP)
	$(PY) -m pip install --quiet -e '.[mutation]'
	RIF_NO_GL=1 nice -n 15 $(VENV)/bin/mutmut run --max-children 1 $(foreach m,$(MUTANTS),'$(m)') || true
	$(PY) -m tests.mutation.score

lint: $(STAMP)
	$(VENV)/bin/ruff check rif app tests

clean:
	rm -rf out build *.egg-info .pytest_cache
