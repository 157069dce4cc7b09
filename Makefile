# a4wd1-codegen. `make help` lists the targets.
VENV ?= .venv
PYTHON ?= $(VENV)/bin/python
OUT ?= out
INSTALLED := $(VENV)/.installed
#: what the main job needs (the derivation and MuJoCo): a quicker first install than the dev extras
RUN_INSTALLED := $(VENV)/.installed-run
#: pip leaves the byte-compiling to each module's first import: the install of sympy, matplotlib
#: and MuJoCo takes about 15 s instead of 27 s, and the imports the project makes cost 3 s once
PIP_INSTALL := $(VENV)/bin/pip install -q --no-compile

.PHONY: help setup derive check-generated check-units mutation build test test-fast lint typecheck report manipulator bench docs examples fmu all clean

help:  ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-16s %s\n", $$1, $$2}'

setup: $(INSTALLED)  ## create .venv and install the project with its dev extras

$(INSTALLED): pyproject.toml
	python3 -m venv $(VENV)
	$(PIP_INSTALL) -e '.[dev]'
	touch $@ $(RUN_INSTALLED)

$(RUN_INSTALLED): pyproject.toml
	python3 -m venv $(VENV)
	$(PIP_INSTALL) -e '.[derive,mujoco]'
	touch $@

derive: $(RUN_INSTALLED)  ## regenerate generated/ from the SymPy derivation
	$(PYTHON) -m derive --out generated --build

check-generated: $(INSTALLED)  ## fail if generated/ differs from a fresh derivation
	$(PYTHON) -m derive.check

check-units: $(INSTALLED)  ## dimensional analysis of every derived and printed equation (a table; fails on a derived inconsistency)
	$(PYTHON) -m derive.units

build: $(INSTALLED)  ## compile the generated C into the runtime's cached shared library
	$(PYTHON) -c "from a4wd1_codegen.artifacts import compile_library; print(compile_library())"

test: lint typecheck  ## lint, types, then the whole test suite on both cores (what CI runs; a group of tests that share a long build runs on one core)
	$(PYTHON) -m pytest -n 2 --dist loadgroup

lint: $(INSTALLED)  ## ruff over the code (rules in pyproject.toml)
	$(VENV)/bin/ruff check src derive tests benchmarks examples docs/hooks

typecheck: $(INSTALLED)  ## mypy over the runtime (settings in pyproject.toml)
	$(VENV)/bin/mypy

test-fast: $(INSTALLED)  ## the test suite without the tests marked slow
	$(PYTHON) -m pytest -m "not slow"

report: $(RUN_INSTALLED)  ## simulate the paper's Tests 1-4: figures and the claimed-vs-measured table in $(OUT)/report
	$(PYTHON) -m a4wd1_codegen report --out $(OUT)/report

manipulator: $(RUN_INSTALLED)  ## the mobile manipulator: gripper on a world path, platform on the ellipse, model and MuJoCo, in $(OUT)/manipulator
	$(PYTHON) -m a4wd1_codegen manipulator --out $(OUT)/manipulator

all: derive  ## regenerate, then simulate and plot the paper's tests and the mobile manipulator (the two at once, on both cores)
	$(MAKE) --no-print-directory -j2 --output-sync=target report manipulator

mutation: $(INSTALLED)  ## run every mutant of tests/tools/mutation.py against the fast suite on both cores (one to two hours); writes docs/mutation.md
	$(PYTHON) tests/tools/mutation.py --markdown docs/mutation.md

bench: $(INSTALLED)  ## run the benchmarks (long) and rewrite the tables of docs/performance.md
	$(PYTHON) -m benchmarks.run --update docs/performance.md

docs: $(INSTALLED)  ## build the documentation site (strict) into $(OUT)/site
	NO_MKDOCS_2_WARNING=1 $(PYTHON) -m mkdocs build --strict --site-dir $(OUT)/site

fmu: $(INSTALLED)  ## build FMI 2 and FMI 3 FMUs, Model Exchange and Co-Simulation (each model; the paper's closed loop) in $(OUT)/fmu
	$(PYTHON) -m a4wd1_codegen fmu --out $(OUT)/fmu

examples: $(INSTALLED)  ## build and run every example
	$(PYTHON) examples/run_all.py

clean:  ## remove build products (never generated/)
	rm -rf $(OUT) build dist .pytest_cache
