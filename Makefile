# Two commands work on a fresh machine:
#   make demo   - set up the environment, then run the workflow on the bundled toy pair (ours, its
#                 figures, results/bench/demo.html) and print a summary of the scores and files
#   make test   - set up the environment, then run the test suite
# `make setup` is idempotent: it only installs what is missing.

VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.nssm-installed

.PHONY: setup demo test dry-run clean-results

setup: $(STAMP)

$(STAMP): envs/requirements.txt pyproject.toml
	bash scripts/setup.sh "$(VENV)"
	touch $(STAMP)

demo: setup
	$(PY) -m snakemake --cores 2 demo

dry-run: setup
	$(PY) -m snakemake -n

test: setup
	$(PY) -m pytest -q --durations=15 tests

clean-results:
	rm -rf results .snakemake
