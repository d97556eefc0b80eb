# bfa: the two commands of the README.
#   make demo   run the main job on a bundled model
#   make test   fmt + layout limits + clippy (-D warnings) + the whole test suite +
#               `rerun rrd verify` of fresh recordings (what CI runs)
#   make check  the collision-regression suite: bfa check validation/ (CI runs it after test)
# Both first install MuJoCo 3.17.0 from its PyPI wheel into .mujoco/ (a no-op once done).

# Builds go to a persistent folder outside the clone so repeated runs (and CI) are incremental.
CARGO_TARGET_DIR ?= $(HOME)/.cache/bfa-target
export CARGO_TARGET_DIR

DEMO_MODEL ?= models/spatial_box_overhang.xml
BFA := $(CARGO_TARGET_DIR)/release/bfa

.PHONY: demo test check setup

setup:
	@scripts/setup-mujoco.sh

demo: setup
	cargo build --release --quiet
	$(BFA) inspect $(DEMO_MODEL)
	$(BFA) plan $(DEMO_MODEL) --out recordings/demo.plan.json
	$(BFA) validate $(DEMO_MODEL) recordings/demo.plan.json --report recordings/demo.report.json
	$(BFA) record $(DEMO_MODEL) recordings/demo.plan.json --report recordings/demo.report.json --save recordings/demo.rrd

test: setup
	cargo fmt --check
	scripts/structure-limits.py
	cargo clippy --release --all-targets --quiet -- -D warnings
	cargo test --release
	cargo build --release --quiet
	scripts/verify-recordings.sh

# CHECK_FLAGS adds flags, e.g. make check CHECK_FLAGS="--junit junit.xml --shard 1/3".
check: setup
	cargo build --release --quiet
	$(BFA) check validation/ $(CHECK_FLAGS)
