#!/usr/bin/env bash
# A long fuzz campaign (issue 20): the harness of tests/fuzz.rs with more cases than CI runs.
#   scripts/fuzz-long.sh [CASES [SEED]]     defaults: 20000 cases, seed 20 (CI's seed)
# BFA_FUZZ_TIMEOUT (seconds per run, default 20) and BFA_FUZZ_JOBS (default 2) pass through.
# The summary (cases, runs per command and exit code, broken invariants by kind: panics,
# hangs, signals, false clears, other) and the wall time print at the end; on failure, every
# class of broken invariant with its first case (mutations, command, exit code, output). The
# failing cases' inputs stay under $CARGO_TARGET_DIR/tmp/fuzz/seed-SEED/ (failures.txt lists
# them all); replay one with BFA_FUZZ_SEED=SEED BFA_FUZZ_CASE=N cargo test --release fuzz::mutated.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/bfa-target}"
export BFA_FUZZ_CASES="${1:-20000}"
export BFA_FUZZ_SEED="${2:-20}"
start=$(date +%s)
status=0
cargo test --release fuzz::mutated -- --nocapture || status=$?
echo "fuzz-long: $BFA_FUZZ_CASES cases, seed $BFA_FUZZ_SEED, wall time $(( $(date +%s) - start )) s (build included), exit $status"
exit "$status"
