# The two jobs of the README, from a fresh clone: `make demo` and `make test`.
# `make venv` rebuilds only when pyproject.toml or the Rust sources changed.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.dfid-installed
RUST := Cargo.toml Cargo.lock $(shell find crates bindings -name '*.rs' -o -name Cargo.toml)
# The core is linked by zig against glibc 2.17, in the editable install and the wheel alike,
# so that `make wheel` reuses the editable install's build instead of compiling again.
CORE_BUILD := --zig --compatibility manylinux2014
# The wheel-only test run's venv: no cargo or rustc on its PATH.
WHEEL_VENV := build/wheel-venv
WITHOUT_RUST := tools/without_rust.sh
# pytest's workers (pytest-xdist): two suit the 2-core machines the times are measured on.
PYTEST_WORKERS ?= 2
XDIST = -n $(PYTEST_WORKERS) --dist worksteal

.PHONY: venv system-deps demo test test-quick test-wheel wheel bench acceptance

# The system packages of the tests against real things, from the distribution: a private
# PulseAudio server, PortAudio and ALSA's PulseAudio plugin (the real-audio tests), and a
# headless Chromium (the HTML report in a browser). Installed when this runs as root or with
# sudo; without them those tests are skipped (outside CI, where they fail).
AUDIO_DEBS := pulseaudio pulseaudio-utils libportaudio2 libasound2-plugins
BROWSER_DEBS := chromium-headless-shell
SYSTEM_DEBS := $(AUDIO_DEBS) $(BROWSER_DEBS)
system-deps:
	@if dpkg -s $(SYSTEM_DEBS) >/dev/null 2>&1 || ! command -v apt-get >/dev/null; then exit 0; fi; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; elif sudo -n true 2>/dev/null; then SUDO=sudo; \
	  else echo "dfid: not root: the tests against real things need apt-get install $(SYSTEM_DEBS)"; exit 0; fi; \
	  echo "dfid: installing $(SYSTEM_DEBS) for the real-audio and browser tests"; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq \
	    --no-install-recommends $(SYSTEM_DEBS) >/dev/null

venv: $(STAMP)

$(STAMP): pyproject.toml build_backend/dfid_build.py $(RUST)
	test -x $(PY) || python3 -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q --group build
	@echo "dfid: installing dfid[test]: the Python packages, then the Rust extension"
	@echo "dfid: (cold: about 5 min on 2 cores, most of it compiling; full log: $(VENV)/install.log)"
	@PATH="$(abspath $(VENV))/bin:$$PATH" MATURIN_PEP517_ARGS="$(CORE_BUILD)" \
	  $(PY) -m pip install -v --no-build-isolation -e '.[test]' 2>&1 | tee $(VENV)/install.log \
	  | grep --line-buffered -E '^ *(Collecting|Compiling|Finished|Successfully installed)'; \
	  status=$${PIPESTATUS[0]}; \
	  if [ $$status -ne 0 ]; then tail -40 $(VENV)/install.log; exit $$status; fi
	touch $(STAMP)

demo: venv
	$(VENV)/bin/dfid demo --out dfid-report

# The whole suite: the Rust tests, the slow tier against the editable install (its tests
# through the real sound server alone, one at a time: beside the parallel tier's numeric load
# the server dropped frames in every acquisition of a run), then the quick tier against the
# installed wheel (test-wheel). pytest's 5 is "no tests selected".
test: venv system-deps
	cargo test --release
	$(VENV)/bin/pytest -m "slow and not audio" $(XDIST)
	$(VENV)/bin/pytest -m "slow and audio" || [ $$? -eq 5 ]
	$(MAKE) --no-print-directory test-wheel

test-quick: venv
	cargo test --release
	$(VENV)/bin/pytest -m "not slow" $(XDIST)

# dist/: the abi3 manylinux_2_17 wheel (one for CPython 3.11+) and the sdist; the wheel reuses
# the editable install's compiled core. tools/check_wheel.py holds it to its platform tag,
# no external libraries and its size.
wheel: venv
	rm -rf dist
	PATH="$(abspath $(VENV))/bin:$$PATH" $(VENV)/bin/maturin build --release $(CORE_BUILD) --out dist
	PATH="$(abspath $(VENV))/bin:$$PATH" $(VENV)/bin/maturin sdist --out dist
	$(PY) tools/check_wheel.py dist

# As a user without Rust meets dfid: the wheel in a fresh venv with no cargo or rustc on PATH,
# `dfid demo` from an empty folder, the quick tier importing dfid from site-packages, and
# the sdist refused at once, in one line.
test-wheel: wheel system-deps
	rm -rf $(WHEEL_VENV)
	$(WITHOUT_RUST) python3 -m venv $(WHEEL_VENV)
	$(WITHOUT_RUST) $(WHEEL_VENV)/bin/python -m pip install -q --no-compile \
	  "$$(ls dist/*.whl)[plot,formats,sweep,test]"
	rm -rf build/demo && mkdir -p build/demo
	cd build/demo && $(abspath $(WITHOUT_RUST)) $(abspath $(WHEEL_VENV))/bin/dfid demo --out report
	test -s build/demo/report/report/summary.md
	$(WITHOUT_RUST) $(WHEEL_VENV)/bin/python tools/check_sdist.py dist
	DFID_TEST_INSTALLED=1 $(WITHOUT_RUST) $(WHEEL_VENV)/bin/pytest -m "not slow" $(XDIST) \
	  -p no:cacheprovider

# The matrix of randomised targets on every bench that defaults are chosen on (median and
# worst); about an hour on 2 cores. CI runs --quick.
acceptance: venv
	$(PY) benches/python/acceptance.py --json acceptance.json

bench: venv
	$(PY) benches/python/lms_compare.py
	$(PY) benches/python/methods_compare.py
	$(PY) benches/python/acoustic_compare.py
	$(PY) benches/python/stepping.py
	$(PY) benches/python/scale.py
	$(PY) benches/python/robustness.py
	$(PY) benches/python/watch_idle.py
	$(PY) benches/python/editing.py
	$(PY) benches/python/joins.py
	$(PY) benches/python/programme.py
	cargo bench -p dfid-benches
