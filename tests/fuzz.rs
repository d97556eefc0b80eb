//! The fuzz harness (issue 20): a seeded mutation run over bundled models and their plans,
//! each mutated input run through the `bfa` binary with a time limit.
//!
//! A case mutates either a model (1-3 mutations of its MJCF text: a number times 10^±k,
//! negated, 0, NaN or ±inf; an attribute deleted or emptied; an element duplicated or
//! removed; a value of another type; a number array cut or grown; rarely the file cut) or a
//! plan (the same on its JSON tree, plus a whole qpos column perturbed and a ball quaternion
//! scaled). Then:
//! - a model: `inspect`, `plan` (its own plan), `validate` and `record --save` of the base
//!   plan re-stamped with the mutated file's sha256 (without that every run would stop at
//!   "the plan was made for another model"), and `validate` of its own plan when there is one;
//! - a plan: `validate` against the base model and against the spiked base model (a box on
//!   the path, so every base plan has a replay with contacts), `record --save`.
//!
//! Invariants, every run: it ends within the limit (no hang) and under the memory limit,
//! not by a signal, with an exit code the README documents for that command (never 101, a
//! panic): `inspect` 0, 1 or 2, `plan` 0, 2, 3 or 4 (4: the obstacles allow a path, but none
//! was found that keeps the arms apart), `validate` 0, 1 or 2, `record` 0 or 2; no panic
//! text, and exit 2 comes with a message. `validate` is never clear where
//! the unmutated replay of the same geometry found a contact: the mutated plan holds a base
//! configuration or motion (the same numbers; a quaternion may be scaled, the same rotation)
//! that replayed with contacts. A model with a non-finite number in its geometry, or a
//! position or size beyond `bfa::mjcf::MAX_LENGTH`, is never clear (`inspect`, `validate`).
//! A `record` that fails leaves no .rrd behind.
//!
//! Environment: `BFA_FUZZ_SEED` (default [`SEED`]), `BFA_FUZZ_CASES` (default [`CASES`]),
//! `BFA_FUZZ_CASE` (replay that one case), `BFA_FUZZ_TIMEOUT` (seconds a run may take,
//! default 20), `BFA_FUZZ_JOBS` (cases in parallel, default 2). A failing case's inputs stay
//! in `$CARGO_TARGET_TMPDIR/fuzz/seed-S/case-N/`; the failure message prints the seed, each
//! class's first case with its mutations, command, exit code and output, and how to replay it.
//! `scripts/fuzz-long.sh` runs a long campaign.

mod base;
mod child;
mod json;
mod num;
mod props;
mod run;
mod xml;

/// The seed of the CI run.
pub const SEED: u64 = 20;
/// Inputs of the CI run (about 60 s on the two-core CI machine).
pub const CASES: u64 = 800;

#[test]
fn mutated_models_and_plans_never_panic_hang_or_falsely_clear() {
    let cfg = run::Config::from_env();
    let out = run::campaign(&cfg);
    eprintln!("{}", out.summary);
    assert!(out.failures.is_empty(), "{}", out.message(&cfg));
}
