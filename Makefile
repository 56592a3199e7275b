# The two jobs of the README, from a fresh clone: `make demo` and `make test`.
# `make venv` rebuilds only when pyproject.toml or the Rust sources changed.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.dfid-installed
RUST := Cargo.toml Cargo.lock $(shell find crates bindings -name '*.rs' -o -name Cargo.toml)

.PHONY: venv system-deps demo test test-quick bench acceptance

# The real-audio tests' system packages (a private PulseAudio server, PortAudio and ALSA's
# PulseAudio plugin), from the distribution: installed when this runs as root or with sudo;
# without them those tests are skipped (outside CI, where they fail).
AUDIO_DEBS := pulseaudio pulseaudio-utils libportaudio2 libasound2-plugins
system-deps:
	@if dpkg -s $(AUDIO_DEBS) >/dev/null 2>&1 || ! command -v apt-get >/dev/null; then exit 0; fi; \
	  if [ "$$(id -u)" = 0 ]; then SUDO=; elif sudo -n true 2>/dev/null; then SUDO=sudo; \
	  else echo "dfid: not root: the real-audio tests need apt-get install $(AUDIO_DEBS)"; exit 0; fi; \
	  echo "dfid: installing $(AUDIO_DEBS) for the real-audio tests"; \
	  $$SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$SUDO apt-get install -y -qq \
	    --no-install-recommends $(AUDIO_DEBS) >/dev/null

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
test: venv system-deps
	cargo test --release
	$(VENV)/bin/pytest

test-quick: venv
	cargo test --release
	$(VENV)/bin/pytest -m "not slow"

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
	cargo bench -p dfid-benches
