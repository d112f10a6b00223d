# gaitopt: the two commands of the README are `make run` and `make test`.
CARGO    ?= cargo
APT_PKGS := libmujoco-dev libclang-dev pkg-config
SUBJECT  ?= models/subjects/s01.toml
OUT      ?= out
GAIT     := target/release/gait
SUDO     := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: run test deps build urdfs lint bench clean

## Install the system packages that are missing (Debian).
deps:
	@missing=""; for p in $(APT_PKGS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing:$$missing"; \
	  $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $$missing; \
	fi

build: deps
	$(CARGO) build --release --locked

## The default subject's pipeline (for now: build its model and describe it).
run: build
	@mkdir -p $(OUT)/models
	$(GAIT) model build --subject $(SUBJECT) --out $(OUT)/models/$(basename $(notdir $(SUBJECT))).urdf
	$(GAIT) model info $(OUT)/models/$(basename $(notdir $(SUBJECT))).urdf

## URDFs of every subject in models/subjects (generated, never hand-edited).
urdfs: build
	@mkdir -p $(OUT)/models
	@for s in models/subjects/*.toml; do \
	  n=$$(basename $$s .toml); $(GAIT) model build --subject $$s --out $(OUT)/models/$$n.urdf || exit 1; \
	done

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets --locked -- -D warnings

## Every test (heavy ones run with the optimized test profile of Cargo.toml).
test: deps lint
	$(CARGO) test --workspace --locked

bench: build
	$(CARGO) bench -p gait-optimizer

clean:
	$(CARGO) clean
	rm -rf $(OUT)
