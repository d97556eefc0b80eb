#!/usr/bin/env bash
# A long fuzz campaign (issue 20): the harness of tests/fuzz.rs with more cases than CI runs.
#   scripts/fuzz-long.sh [CASES [SEED]]     defaults: 20000 cases, seed 20 (CI's seed)
# BFA_FUZZ_TIMEOUT (seconds per run, default 20) and BFA_FUZZ_JOBS (default 2) pass through.
# The summary and, on failure, every class of broken invariant with its first case (mutations,
# command, exit code, output) print at the end; the failing cases' inputs stay under
# $CARGO_TARGET_DIR/tmp/fuzz/seed-SEED/ (failures.txt lists them all).
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/bfa-target}"
export BFA_FUZZ_CASES="${1:-20000}"
export BFA_FUZZ_SEED="${2:-20}"
exec cargo test --release fuzz::mutated -- --nocapture
