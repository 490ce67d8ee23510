# canrig: `make demo`, `make test`, `make lint` and `make docs` set up their own virtual environment.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.canrig-installed
# mypy reads the sources as they install: a tree of links, canrig/<folder> -> <folder>, and the
# package canrig itself (its folder is tools/api: canrig/<file> -> tools/api/<file>); the examples
# (examples/*.py, checked against the law protocol) as top-level modules beside it
TYPECHECK := $(VENV)/typecheck
FOLDERS   := dbc firmware_py rig_sim runtime tools
API       := tools/api

.PHONY: demo test test-socketcan goldens lint format venv docs results clean mutate

DOCSTAMP := $(VENV)/.canrig-docs-installed

venv: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,lint]'
	touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/canrig demo

# The tests in two runs: those that do not depend on the wall clock in parallel (pytest-xdist,
# TEST_WORKERS processes), then the wall-clock ones (marker `realtime`, tests/conftest.py) one at a
# time on a machine otherwise left to them. Both always run; the target fails if either failed.
TEST_WORKERS ?= 2
test: $(STAMP)
	@status=0; \
	$(PY) -m pytest -q -m "not realtime" -n $(TEST_WORKERS) --dist loadfile || status=$$?; \
	$(PY) -m pytest -q -m realtime || status=$$?; \
	exit $$status

# the tests marked socketcan, in a VM with vcan0/vcan1 (installs QEMU, a kernel and virtme-ng if missing)
test-socketcan: $(STAMP)
	$(PY) tests/socketcan_vm.py

# record every lockstep golden trace again (tests/data/traces/; GOLDENS="sea/rise-fir ..." for some):
# only for a deliberate change of behaviour, named in the commit (docs/traces.md)
goldens: $(STAMP)
	$(PY) tests/golden.py --write $(GOLDENS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	@rm -rf $(TYPECHECK)/examples && mkdir -p $(TYPECHECK)/canrig $(TYPECHECK)/examples
	@for d in $(FOLDERS); do ln -sfn $(CURDIR)/$$d $(TYPECHECK)/canrig/$$d; done
	@for f in $(API)/*.py; do ln -sfn $(CURDIR)/$$f $(TYPECHECK)/canrig/$$(basename $$f); done
	@for f in examples/*.py; do ln -sfn $(CURDIR)/$$f $(TYPECHECK)/examples/$$(basename $$f); done
	cd $(TYPECHECK) && $(CURDIR)/$(VENV)/bin/mypy --config-file $(CURDIR)/pyproject.toml -p canrig -p examples

# mutation testing (slow, not in CI): one module at a time under nice -n 19; MODULES="firmware_py.limit ..."
mutate: $(STAMP)
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,mutate]'
	$(PY) tests/mutation/run.py $(MODULES)

format: $(STAMP)
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

# The documentation site: HTML in docs/_build/html (open docs/_build/html/index.html). Any Sphinx
# warning fails the build (-W --keep-going lists them all first).
$(DOCSTAMP): $(STAMP) pyproject.toml
	$(PY) -m pip install --quiet --disable-pip-version-check -e '.[test,lint,docs]'
	touch $(DOCSTAMP)

docs: $(DOCSTAMP)
	$(VENV)/bin/sphinx-build -b html -W --keep-going -q docs docs/_build/html
	@echo "docs: docs/_build/html/index.html"

# The results pages (docs/results/): runs `canrig report` and `canrig bench` and renders their
# output; slow (about a minute on a quiet machine), so `make docs` only reads what this committed.
results: $(STAMP)
	nice -n 10 $(PY) docs/_tools/results.py

clean:
	rm -rf $(VENV) runs mutants .pytest_cache .hypothesis .mypy_cache docs/_build
