//! `bfa check`: the collision-regression suite over `validation/`.
//!
//! A case is one JSON file (format in `validation/README.md`): a model, optional planner
//! settings and the expected outcome — the verdict, the contact classes validation must show
//! (exactly), and optional bounds.
//!
//! Entry points, by submodule:
//! - `case`: the case format ([`CaseFile`], [`Expect`], ...), [`read_case`], and [`discover`],
//!   which reads the case files of folders;
//! - `runner`: [`select_shard`] splits the cases for a CI matrix, [`run`] plans and validates
//!   every case in parallel on one rayon pool (records a failing one), [`table`] and
//!   [`tally`] sum the results up;
//! - `expect`: [`compare`] lists what differs from the expectation, [`bless`] rewrites
//!   expectations from the results ([`blessed`], [`diff`]);
//! - `junit`: [`junit`] writes JUnit XML.
//!
//! Errors are one enum, [`CheckError`]; every message names the file. A broken case (its
//! error) is bad input, exit code 2; a case that runs but misses its expectation is a
//! regression, exit code 1 (the binary decides).
//!
//! Everything here is deterministic: cases are sorted by name, results come back in that
//! order, and the plans and reports are the same for any `--jobs`.

use std::path::PathBuf;

mod case;
mod expect;
mod junit;
mod runner;

pub use case::{
    CLASSES, Case, CaseFile, Count, Entry, Expect, NoPathExpect, PlanSettings, Verdict, discover,
    read_case,
};
pub use expect::{bless, blessed, compare, diff};
pub use junit::{junit, xml_escape};
pub use runner::{
    CaseResult, Observed, Outcome, RunOptions, Shard, run, select_shard, table, tally,
    without_timings,
};

/// Why a case file is broken, or why the suite could not run or write its files. Every
/// message names the file (or the case) at fault.
#[derive(Debug, thiserror::Error)]
pub enum CheckError {
    /// The case file could not be read.
    #[error("{path}: cannot read: {error}")]
    Read {
        path: PathBuf,
        error: std::io::Error,
    },
    /// The case file is not JSON of the case format.
    #[error("{path}: not a valid case file: {error}")]
    Parse {
        path: PathBuf,
        error: serde_json::Error,
    },
    /// The case's model file does not exist.
    #[error("{path}: model '{model}' not found (looked for {looked})")]
    ModelNotFound {
        path: PathBuf,
        model: String,
        looked: PathBuf,
    },
    /// `plan.cell` or `plan.margin` is not a valid length.
    #[error("{path}: plan.{what} {value} is not a valid number of metres")]
    BadSetting {
        path: PathBuf,
        what: &'static str,
        value: f64,
    },
    /// The expectation names a contact class the report does not have.
    #[error(
        "{path}: unknown contact class '{class}' (known: {})",
        case::class_list()
    )]
    UnknownClass { path: PathBuf, class: String },
    /// `expect.no_path` with the verdict `path`.
    #[error("{path}: expect.no_path is only for the verdict \"no-path\"")]
    NoPathForPath { path: PathBuf },
    /// The verdict `no-path` without `expect.no_path`.
    #[error("{path}: the verdict \"no-path\" needs expect.no_path (manipulator and reason)")]
    NoPathMissing { path: PathBuf },
    /// The verdict `no-path` with contacts or clearance bounds.
    #[error(
        "{path}: a no-path case has nothing to validate: leave contacts and min_clearance empty"
    )]
    NoPathBounds { path: PathBuf },
    /// A folder of case files could not be listed.
    #[error("{path}: cannot list: {error}")]
    List {
        path: PathBuf,
        error: std::io::Error,
    },
    /// A named path is neither a case file nor a folder.
    #[error("{path}: no such case file or folder of case files")]
    NotFound { path: PathBuf },
    /// Two case files have the same name.
    #[error("{path}: case name '{name}' is used twice (also {other})")]
    DuplicateName {
        path: PathBuf,
        name: String,
        other: PathBuf,
    },
    /// A `--shard` value that is not `I/N`.
    #[error("'{text}' is not a shard: write I/N with 1 <= I <= N, e.g. 2/3")]
    BadShard { text: String },
    /// The case's model could not be loaded.
    #[error("{case}: {error}")]
    Load {
        case: PathBuf,
        error: crate::mjcf::ModelError,
    },
    /// The planner rejected the case's model or settings. (Boxed: the planner's error is
    /// large, and every result of this module carries the enum.)
    #[error("{case}: {model}: {error}")]
    Plan {
        case: PathBuf,
        model: PathBuf,
        error: Box<crate::plan::PlanError>,
    },
    /// Validation rejected the plan.
    #[error("{case}: validation: {error}")]
    Validate {
        case: PathBuf,
        error: crate::harness::ValidateError,
    },
    /// A plan, report or case file could not be encoded as JSON.
    #[error("cannot encode {path}: {error}")]
    Encode {
        path: PathBuf,
        error: serde_json::Error,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {error}")]
    Write {
        path: PathBuf,
        error: std::io::Error,
    },
    /// An output folder could not be created.
    #[error("cannot create {path}: {error}")]
    CreateDir {
        path: PathBuf,
        error: std::io::Error,
    },
    /// The recording of a failing case could not be written (the message gives the whole
    /// cause chain).
    #[error("cannot record {path}: {}", chain(error))]
    Record {
        path: PathBuf,
        error: crate::record::RecordError,
    },
    /// The worker pool could not be started.
    #[error("cannot start {jobs} worker threads: {error}")]
    Pool {
        jobs: usize,
        error: rayon::ThreadPoolBuildError,
    },
}

/// An error and its sources, `: `-separated (as `anyhow` prints them with `{:#}`).
fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        s.push_str(&format!(": {c}"));
        cause = c.source();
    }
    s
}
