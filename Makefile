# The two jobs of the README, from a fresh clone: `make demo` and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: venv demo test bench

venv:
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'

demo: venv
	$(VENV)/bin/dfid demo --out dfid-report

test: venv
	cargo test
	$(VENV)/bin/pytest

bench: venv
	$(PY) benches/python/lms_compare.py
	$(PY) benches/python/methods_compare.py
	$(PY) benches/python/acoustic_compare.py
	$(PY) benches/python/scale.py
	cargo bench -p dfid-benches
