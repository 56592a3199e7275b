# The two jobs of the README, from a fresh clone: `make demo` and `make test`.
# `make venv` rebuilds only when pyproject.toml or the Rust sources changed.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.dfid-installed
RUST := Cargo.toml Cargo.lock $(shell find crates bindings -name '*.rs' -o -name Cargo.toml)

.PHONY: venv demo test test-quick bench

venv: $(STAMP)

$(STAMP): pyproject.toml $(RUST)
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	@echo "dfid: installing dfid[test]: the Python packages, then the Rust extension"
	@echo "dfid: (cold: about 5 min on 2 cores, most of it compiling; full log: $(VENV)/install.log)"
	@$(PY) -m pip install -v -e '.[test]' 2>&1 | tee $(VENV)/install.log \
	  | grep --line-buffered -E '^ *(Collecting|Compiling|Finished|Successfully installed)'; \
	  status=$${PIPESTATUS[0]}; \
	  if [ $$status -ne 0 ]; then tail -40 $(VENV)/install.log; exit $$status; fi
	touch $(STAMP)

demo: venv
	$(VENV)/bin/dfid demo --out dfid-report

# Release profile: the dependencies the extension's build compiled are reused.
test: venv
	cargo test --release
	$(VENV)/bin/pytest

test-quick: venv
	cargo test --release
	$(VENV)/bin/pytest -m "not slow"

bench: venv
	$(PY) benches/python/lms_compare.py
	$(PY) benches/python/methods_compare.py
	$(PY) benches/python/acoustic_compare.py
	$(PY) benches/python/scale.py
	$(PY) benches/python/robustness.py
	cargo bench -p dfid-benches
