# gaitopt: the two commands of the README are `make run` and `make test`.
CARGO    ?= cargo
APT_PKGS := libmujoco-dev libclang-dev pkg-config
APT_PKGS += slurm-wlm munge
SUBJECT  ?= models/subjects/s01.toml
OUT      ?= out
GAIT     := target/release/gait
SUDO     := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
SHELL    := /bin/bash

.PHONY: run run-one test deps build urdfs lint bench clean

## Install the system packages that are missing (Debian).
deps:
	@missing=""; for p in $(APT_PKGS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

build: deps
	$(CARGO) build --release --locked

PRESET   ?= physical

## The whole pipeline for the nine subjects: optimize (in parallel) → MuJoCo validation → report. A subject
## that does not converge or is judged not feasible is reported as such; the report is written either way.
run: build
	@mkdir -p $(OUT)
	-$(GAIT) optimize --all --preset $(PRESET) --out $(OUT)
	@for d in $(OUT)/s0?; do [ -f $$d/trajectory.csv ] && { $(GAIT) validate $$d | tail -n 3 || true; }; done
	$(GAIT) report $(OUT) --out $(OUT)/report

## One subject's pipeline (SUBJECT=models/subjects/s05.toml).
run-one: build
	@mkdir -p $(OUT)
	n=$$(basename $(SUBJECT) .toml); \
	$(GAIT) optimize --subject $(SUBJECT) --preset $(PRESET) --out $(OUT)/$$n; \
	$(GAIT) validate $(OUT)/$$n || true

## URDFs of every subject in models/subjects (generated, never hand-edited).
urdfs: build
	@mkdir -p $(OUT)/models
	@for s in models/subjects/*.toml; do \
	  n=$$(basename $$s .toml); $(GAIT) model build --subject $$s --out $(OUT)/models/$$n.urdf || exit 1; \
	done

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets --locked -- -D warnings

## Every test, then one closing line with the totals over all test binaries (cargo's own last line is the
## doc-tests', often "0 passed"). Built with --release: the tests then share every compiled crate with the
## release binary that `make build`, the Python package and the pipeline use, so a clean clone compiles the
## workspace once instead of twice (`cargo test` without it uses the opt-level 2 test profile). --no-fail-fast:
## one failing test binary does not hide the results of the others (the exit status stays non-zero).
test: deps lint
	@set -o pipefail; log=$$(mktemp); \
	$(CARGO) test --workspace --locked --release --no-fail-fast 2>&1 | tee $$log; status=$$?; \
	awk '/^test result:/ { for (i = 1; i <= NF; i++) { if ($$(i+1) ~ /^passed/) p += $$i; if ($$(i+1) ~ /^failed/) f += $$i } } \
	     END { printf "tests: %d passed, %d failed\n", p, f }' $$log; \
	rm -f $$log; exit $$status

bench: build
	$(CARGO) bench -p gait-optimizer

clean:
	$(CARGO) clean
	rm -rf $(OUT)

## Python side: a virtualenv at .venv with OpenSim 4.6 (the check of the OpenSim export, tests/opensim_roundtrip.rs),
## from PyPI. `make test` installs it through `deps`.
VENV     ?= .venv
PY_PKGS  := opensim==4.6 numpy
.PHONY: pydeps
deps: pydeps
pydeps:
	@[ -x $(VENV)/bin/python ] || python3 -m venv $(VENV)
	@$(VENV)/bin/python -c "import opensim, numpy" 2>/dev/null || \
	  $(VENV)/bin/pip install -q $(PY_PKGS)
	@# Pinocchio (PyPI `pin`, ~10 s) for optimizer/tests/model_urdf.rs::pinocchio_agrees_when_available.
	@$(VENV)/bin/python -c "import pinocchio" 2>/dev/null || $(VENV)/bin/pip install -q pin

## Install `gait` into ~/.cargo/bin: it carries its default inputs (models/*.toml, presets, reference, font),
## so it runs from any directory (tests/cli_anywhere.rs).
.PHONY: install
install:
	$(CARGO) install --path . --locked

## The Python package `gaitopt` (python/, pyo3 + maturin): `make python` builds its wheel into target/wheels,
## `make pytest` installs it into a fresh virtualenv (target/pyenv, numpy, pytest and tqdm from PyPI) and runs
## python/tests against target/release/gait. `make test` runs them too.
PY_PKGS   += maturin pytest
PYENV     ?= target/pyenv
WHEELS    := target/wheels
.PHONY: python pytest python-deps
python-deps: pydeps
	@[ -x $(VENV)/bin/maturin ] || $(VENV)/bin/pip install -q maturin pytest
python: python-deps
	rm -f $(WHEELS)/gaitopt-*.whl
	CARGO_TARGET_DIR=$(CURDIR)/target $(VENV)/bin/maturin build --release --locked -m python/Cargo.toml \
	  -i $(VENV)/bin/python --compatibility linux --strip --out $(WHEELS)
pytest: build python
	@[ -x $(PYENV)/bin/pytest ] || { python3 -m venv $(PYENV) && $(PYENV)/bin/pip install -q numpy pytest tqdm; }
	$(PYENV)/bin/pip install -q --force-reinstall --no-deps $(WHEELS)/gaitopt-*.whl
	cd python/tests && GAIT=$(CURDIR)/$(GAIT) $(CURDIR)/$(PYENV)/bin/pytest -q -p no:cacheprovider .
test: pytest

## Headless Chromium for the 3D viewer's browser test (tests/report_viewer.rs).
APT_PKGS += chromium
