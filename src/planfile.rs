//! The plan file: what `bfa plan` writes and `bfa validate`, `bfa record` and `bfa check`
//! read (versioned JSON, serde). Plain data with no planning logic, so the readers of a plan
//! depend on this module and not on the planning pipeline ([`crate::plan`]).
//!
//! Compatibility: [`VERSION`] changes whenever a field changes meaning or is removed; readers
//! reject another version (see `harness::validate` and the command line).

use serde::{Deserialize, Serialize};

/// Plan file format name and version.
pub const FORMAT: &str = "bfa-plan";
/// Current plan file version.
pub const VERSION: u32 = 1;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GridInfo {
    /// World position of grid point (0, 0, 0).
    pub origin: [f64; 3],
    /// Cell size (metres).
    pub cell: f64,
    /// Points per axis.
    pub dims: [i32; 3],
}

/// Identity of the model a plan was made for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelInfo {
    /// MJCF model name.
    pub name: String,
    /// sha256 of the MJCF file.
    pub sha256: String,
    /// qpos size.
    pub nq: usize,
    /// Joint names in qpos order.
    pub joint_names: Vec<String>,
}

/// The verdict as written in a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum VerdictInfo {
    /// A path exists and is in `steps`.
    Path,
    /// No path at this resolution.
    NoPath {
        /// Human reason, the same as printed on stderr.
        reason: String,
        /// Manipulator that blocks.
        manipulator: String,
        /// Tower level at which start and goal separate (0 = base), when that is the cause.
        level: Option<usize>,
        /// Grid point of the stuck joint at the start, when known.
        point: Option<[i32; 3]>,
        /// Per level, the grid points reachable from the start (the n-reachable sets).
        reachable: Vec<Vec<[i32; 3]>>,
        /// The obstacles alone allow a path, but none was found that keeps the arms apart
        /// and the joints inside their ranges (exit 4); `bfa plan --allow-arm-contacts`
        /// gives the obstacle-only plan. Absent (false) for a proof of no path at this
        /// resolution.
        #[serde(default, skip_serializing_if = "std::ops::Not::not")]
        arm_contact: bool,
    },
}

/// One step of a plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Step {
    /// Grid point of every joint (base first), per manipulator.
    pub grid: Vec<Vec<[i32; 3]>>,
    /// The work-piece's grid pose (reference point, orientation index), when there is one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pose: Option<PoseInfo>,
    /// The continuous configuration: MuJoCo qpos with exact link lengths.
    pub qpos: Vec<f64>,
    /// Time of this step from the start (seconds), under the plan's joint speed and
    /// acceleration limits (absent in plans written before timing).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
}

/// A work-piece pose on the grid.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseInfo {
    /// Grid point of the work-piece body's origin.
    pub point: [i32; 3],
    /// Orientation index: a turn of `orientation * step_radians` about world z from the start
    /// orientation.
    pub orientation: usize,
}

/// How the work-piece was planned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorkpieceInfo {
    /// Work-piece body.
    pub body: String,
    /// Manipulators holding it, in grasp order.
    pub held_by: Vec<String>,
    /// Number of discrete orientations (turns about world z from the start orientation).
    pub orientations: usize,
    /// Angle of one orientation step (radians).
    pub step_radians: f64,
    /// Safety margin of the work-piece's clearance test (metres).
    pub margin: f64,
    /// Grasp offsets per orientation and grasp, in cells.
    pub grasp_offsets: Vec<Vec<[i32; 3]>>,
}

/// Per-manipulator figures.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ManipulatorFigures {
    /// Manipulator name.
    pub name: String,
    /// Steps of its own walk.
    pub steps: usize,
    /// Nodes per tower level, 0 (base) to N (top).
    pub nodes_per_level: Vec<usize>,
    /// Edges per tower level.
    pub edges_per_level: Vec<usize>,
    /// Off-line seconds (tower).
    pub offline_seconds: f64,
    /// Real-time seconds (mapping keyframes, following).
    pub realtime_seconds: f64,
}

/// Measured figures of a planning run.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanFigures {
    /// Seconds `bfa plan` took to read and check the model (0 in plans made from a model
    /// already loaded, and in plans written before it was kept).
    #[serde(default)]
    pub load_seconds: f64,
    /// Seconds for the clearance tables (part of the off-line part).
    pub clearance_seconds: f64,
    /// Seconds for the towers of all manipulators (off-line part).
    pub offline_seconds: f64,
    /// Seconds for verdicts and following (real-time part).
    pub realtime_seconds: f64,
    /// Seconds for projection to exact lengths and qpos.
    pub continuous_seconds: f64,
    /// Estimated bytes of towers + tables before allocation.
    pub estimated_bytes: u64,
    /// Bytes held by towers + tables at their peak.
    pub tower_bytes: u64,
    /// Peak resident memory of the process (VmHWM), when the OS reports it.
    pub peak_rss_bytes: Option<u64>,
    /// Exact capsule queries the clearance needed (the rest took the distance-field path).
    pub exact_clearance_queries: usize,
    /// Largest distance of a projected joint from its grid point (metres).
    pub max_joint_deviation: f64,
    /// Per manipulator.
    pub manipulators: Vec<ManipulatorFigures>,
    /// Nodes of the product graph (cooperative plans) reached by the search.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub product_nodes: Option<usize>,
    /// Largest distance of a holding tip from its grasp point over the plan's steps (metres;
    /// cooperative plans).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_closure_residual: Option<f64>,
    /// What the shortening and timing did (absent in plans written before them, and in
    /// no-path plans).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shortening: Option<ShorteningFigures>,
}

/// Figures of the shortening and timing stage.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ShorteningFigures {
    /// Whether shortening ran (`false` with `--no-shorten`: the steps are timed only).
    pub shortened: bool,
    /// Joint-space length of the motion before and after (radians: every joint's turn per
    /// step, summed in quadrature, over the steps).
    pub length_before: f64,
    pub length_after: f64,
    /// Steps before (the grid walk's) and after.
    pub steps_before: usize,
    /// The plan's duration under the limits (seconds; the last step's `t`).
    pub duration_seconds: f64,
    /// The joint speed (rad/s) and acceleration (rad/s²) limits the times obey.
    pub joint_speed: f64,
    pub joint_accel: f64,
    /// Seconds this stage took.
    pub seconds: f64,
}

/// A plan file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The model this plan is for.
    pub model: ModelInfo,
    /// The grid.
    pub grid: GridInfo,
    /// Safety margin used by the clearance test (metres).
    pub margin: f64,
    /// Shell tolerance per manipulator and arm (metres): an arm's grid offsets are within
    /// this of its length (the thinnest connected shell, 0.3 to 0.5 cells).
    pub shell_tolerance: Vec<Vec<f64>>,
    /// Manipulator names, in the order of `Step::grid`.
    pub manipulators: Vec<String>,
    /// The held work-piece, when the model has one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workpiece: Option<WorkpieceInfo>,
    /// The verdict.
    pub verdict: VerdictInfo,
    /// The steps (empty without a path).
    pub steps: Vec<Step>,
    /// Figures (times vary run to run; everything else is deterministic).
    pub figures: PlanFigures,
}

/// A plan file that cannot be read. Each names the file.
#[derive(Debug, thiserror::Error)]
pub enum PlanFileError {
    /// The file cannot be read.
    #[error("{}: cannot read the plan: {error}", path.display())]
    Read {
        path: std::path::PathBuf,
        error: std::io::Error,
    },
    /// The file is not JSON.
    #[error("{}: not a bfa plan (invalid JSON: {error})", path.display())]
    Json {
        path: std::path::PathBuf,
        error: serde_json::Error,
    },
    /// The file is of another format or version.
    #[error("{}: this is a '{format}' file of version {version}; bfa reads '{FORMAT}' version {VERSION}", path.display())]
    Version {
        path: std::path::PathBuf,
        format: String,
        version: u64,
    },
    /// The `format` or `version` field is missing or of the wrong type (a version must be a
    /// whole number: `"1"`, a string, is not version 1).
    #[error("{}: not a bfa plan: {what}", path.display())]
    Header {
        path: std::path::PathBuf,
        what: String,
    },
    /// The file is a plan of this version but a field is missing or of the wrong type.
    #[error("{}: not a valid bfa plan: {error}", path.display())]
    Invalid {
        path: std::path::PathBuf,
        error: serde_json::Error,
    },
}

/// Read a plan file: its format and version first (so a file of another version is named as
/// such rather than as a missing field), then the whole plan.
pub fn read(path: &std::path::Path) -> Result<PlanFile, PlanFileError> {
    let text = std::fs::read_to_string(path).map_err(|error| PlanFileError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|error| PlanFileError::Json {
            path: path.to_path_buf(),
            error,
        })?;
    let header = |what: String| PlanFileError::Header {
        path: path.to_path_buf(),
        what,
    };
    let format = match v.get("format") {
        Some(serde_json::Value::String(f)) => f.as_str(),
        Some(other) => return Err(header(format!("'format' is {other}, not a string"))),
        None => return Err(header("it has no 'format' field".to_string())),
    };
    let version = match v.get("version") {
        Some(n) => n.as_u64().ok_or_else(|| {
            header(format!(
                "'version' is {n}, not a whole number (this bfa reads version {VERSION})"
            ))
        })?,
        None => return Err(header("it has no 'version' field".to_string())),
    };
    if format != FORMAT || version != u64::from(VERSION) {
        return Err(PlanFileError::Version {
            path: path.to_path_buf(),
            format: format.to_string(),
            version,
        });
    }
    serde_json::from_value(v).map_err(|error| PlanFileError::Invalid {
        path: path.to_path_buf(),
        error,
    })
}
