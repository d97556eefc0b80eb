//! Scene-level planning: settings -> grid -> shells and clearance -> BFA per manipulator ->
//! continuous configurations -> the plan file (versioned JSON).
//!
//! Core module: depends on the scene, grid, clearance, tower and continuous modules only.
//! Manipulators without a shared work-piece are planned independently (collisions between
//! arms are the harness's to report, as in the paper); their walks run side by side, a
//! finished manipulator holding its goal.

use std::time::Instant;

use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::clearance::{AttitudeTable, LazyField, Obstacles};
use crate::continuous::{HeldChain, HeldFit, PoseFreedom, QposTracker, project, project_held};
use crate::coop::{CoopNoPath, CoopVerdict, Member, Pose, PoseSpace, solve as coop_solve};
use crate::grid::{Grid, Point, Shell, add};
use crate::planner::{NoPath, Verdict, solve_within};
use crate::scene::{Bounds, Constraint, Dim, Manipulator, OrientationRule, Scene, Workpiece};
use crate::tower::{ArmSpace, MapError};
use crate::workpiece::{PoseSet, PoseSetError, snap_closed};

/// Plan file format name and version.
pub const FORMAT: &str = "bfa-plan";
/// Current plan file version.
pub const VERSION: u32 = 1;

/// Options of one planning run (command-line flags override the model's `<custom>` values).
#[derive(Debug, Clone, Default)]
pub struct PlanOptions {
    /// Grid cell (metres); default: the model's `bfa_cell`, else 0.05.
    pub cell: Option<f64>,
    /// Safety margin added to every arm radius in the clearance test (metres); default:
    /// `cell * (sqrt(D)/2 + 0.3)`, which covers the interpolation between grid steps and the
    /// projection to exact lengths.
    pub margin: Option<f64>,
    /// Memory limit for the tower (bytes); default: the machine's available memory.
    pub max_memory: Option<u64>,
}

/// Bad input found while setting up a plan. Each names the culprit.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The cell size is not a positive finite number.
    #[error("cell size {0} must be a positive number of metres")]
    BadCell(f64),
    /// The margin is not a non-negative finite number.
    #[error("margin {0} must be a non-negative number of metres")]
    BadMargin(f64),
    /// The cell is larger than an arm.
    #[error(
        "cell {cell} m is larger than arm '{arm}' of manipulator '{manipulator}' ({length} m); use a cell of at most {suggest} m"
    )]
    CellTooLarge {
        cell: f64,
        manipulator: String,
        arm: String,
        length: f64,
        suggest: f64,
    },
    /// A keyframe puts an arm into an obstacle.
    #[error(
        "keyframe '{key}': arm {arm} ('{geom}') of manipulator '{manipulator}' collides with obstacle '{obstacle}'"
    )]
    KeyframeCollision {
        key: String,
        manipulator: String,
        arm: usize,
        geom: String,
        obstacle: String,
    },
    /// A keyframe puts the work-piece into an obstacle.
    #[error("keyframe '{key}': work-piece geom '{geom}' collides with obstacle '{obstacle}'")]
    WorkpieceCollision {
        key: String,
        geom: String,
        obstacle: String,
    },
    /// The work-piece's reference point lies outside the workspace at a keyframe.
    #[error(
        "keyframe '{key}': work-piece '{body}' at ({x:.3}, {y:.3}, {z:.3}) is outside the workspace bounds"
    )]
    WorkpieceOutside {
        key: String,
        body: String,
        x: f64,
        y: f64,
        z: f64,
    },
    /// The goal orientation of the work-piece is not in its orientation set.
    #[error("keyframe 'goal': work-piece '{body}': {message}")]
    WorkpieceOrientation { body: String, message: String },
    /// A keyframe cannot be put on the grid with its tip on its grasp point.
    #[error(
        "keyframe '{key}': manipulator '{manipulator}' cannot be put on the grid with its tip on the grasp point (no chain of grid offsets near the keyframe closes); use a finer --cell"
    )]
    GraspSnap { key: String, manipulator: String },
    /// A keyframe breaks a constraint.
    #[error("keyframe '{key}' breaks constraint '{label}' ({what})")]
    KeyframeConstraint {
        key: String,
        label: String,
        what: String,
    },
    /// A keyframe joint lies outside the workspace bounds.
    #[error(
        "keyframe '{key}': joint {joint} of manipulator '{manipulator}' at ({x:.3}, {y:.3}, {z:.3}) is outside the workspace bounds"
    )]
    OutsideBounds {
        key: String,
        manipulator: String,
        joint: usize,
        x: f64,
        y: f64,
        z: f64,
    },
    /// The tower would not fit in memory.
    #[error(
        "the tower needs about {need_mib} MiB at cell {cell} m, over the limit of {limit_mib} MiB; use a coarser cell (about {suggest:.3} m fits) or raise --max-memory"
    )]
    MemoryLimit {
        need_mib: u64,
        limit_mib: u64,
        cell: f64,
        suggest: f64,
    },
    /// The tower outgrew the memory limit while it was being built.
    #[error(
        "the tower of manipulator '{manipulator}' grew past the memory limit of {limit_mib} MiB at level {level} ({nodes} nodes so far). Long narrow passages do this: arms that fold back onto each other inside them (BFA ignores collisions between arms) make very many distinct components. Use a coarser --cell, a larger --margin, or raise --max-memory"
    )]
    TowerTooLarge {
        manipulator: String,
        level: usize,
        nodes: usize,
        limit_mib: u64,
    },
}

/// The grid as written in a plan.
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

/// Progress events of a planning run.
#[derive(Debug, Clone, Copy)]
pub enum Progress {
    /// Building clearance tables: `done` of `total` arms.
    Clearance { done: usize, total: usize },
    /// Building towers: `done` of `total` levels over all manipulators.
    Tower { done: usize, total: usize },
}

/// Settings resolved from the model and the options.
struct Setup {
    grid: Grid,
    margin: f64,
}

/// The thinnest shell (tolerance 0.30 to 0.50 cells) that is still connected, so an arm in
/// free space can turn from any attitude to any other. Thinner shells keep grid lengths
/// closer to the true ones, which keeps the projection to exact lengths small.
fn shell_for(length: f64, cell: f64, ndim: usize) -> (Shell, f64) {
    for f in [0.30, 0.35, 0.40, 0.45] {
        let s = Shell::new(length, cell, f * cell, ndim);
        if s.connected {
            return (s, f * cell);
        }
    }
    (Shell::new(length, cell, 0.5 * cell, ndim), 0.5 * cell)
}

fn default_bounds(scene: &Scene, cell: f64) -> Bounds {
    let mut min = Vector3::repeat(f64::INFINITY);
    let mut max = Vector3::repeat(f64::NEG_INFINITY);
    for m in &scene.manipulators {
        let reach: f64 = m.arms.iter().map(|a| a.length).sum::<f64>() + cell;
        min = min.inf(&(m.base - Vector3::repeat(reach)));
        max = max.sup(&(m.base + Vector3::repeat(reach)));
    }
    if let Dim::Planar { z } = scene.dim {
        min.z = z;
        max.z = z;
    }
    Bounds { min, max }
}

fn setup(scene: &Scene, opts: &PlanOptions) -> Result<Setup, PlanError> {
    let cell = opts.cell.or(scene.settings.cell).unwrap_or(0.05);
    if !cell.is_finite() || cell <= 0.0 {
        return Err(PlanError::BadCell(cell));
    }
    for m in &scene.manipulators {
        for a in &m.arms {
            if a.length < cell {
                return Err(PlanError::CellTooLarge {
                    cell,
                    manipulator: m.name.clone(),
                    arm: a.body.clone(),
                    length: a.length,
                    suggest: scene
                        .manipulators
                        .iter()
                        .map(Manipulator::shortest_arm)
                        .fold(f64::INFINITY, f64::min)
                        / 2.0,
                });
            }
        }
    }
    let ndim = scene.dim.grid_dims();
    let margin = opts
        .margin
        .unwrap_or(cell * ((ndim as f64).sqrt() / 2.0 + 0.3));
    if !margin.is_finite() || margin < 0.0 {
        return Err(PlanError::BadMargin(margin));
    }
    let bounds = scene
        .settings
        .bounds
        .unwrap_or_else(|| default_bounds(scene, cell));
    // Align the grid so the first manipulator's base is a grid point.
    let b0 = scene.manipulators[0].base;
    let mut origin = Vector3::zeros();
    let mut dims = [1i32; 3];
    for i in 0..3 {
        if i == 2 && ndim == 2 {
            origin[2] = b0.z;
            break;
        }
        origin[i] = b0[i] - cell * ((b0[i] - bounds.min[i]) / cell + 1e-9).floor();
        dims[i] = (((bounds.max[i] - origin[i]) / cell + 1e-9).floor() as i32 + 1).max(1);
    }
    Ok(Setup {
        grid: Grid { origin, cell, dims },
        margin,
    })
}

/// Estimated bytes of clearance tables and towers for this grid and these shells (tables
/// counted at every grid point: an upper bound, as each is built only where its arms can be).
fn estimate_bytes(grid: &Grid, shells: &[Vec<usize>], ndim: usize) -> u64 {
    let v = grid.len() as u64;
    let deg = if ndim == 3 { 26 } else { 8 };
    shells
        .iter()
        .flatten()
        .map(|&r| {
            let r = r as u64;
            // table bits + members (u32) + adjacency (u32) + per-node arrays
            v * (r.div_ceil(64) * 8 + 4 * r + 4 * deg + 16)
        })
        .sum::<u64>()
        + v * (4 * deg + 16) * shells.len() as u64
}

/// Mark in `at` the grid points where the clearance table of arm `k` (0-based) of manipulator
/// `m` is read: every grid point within `reach` cells (Euclidean) of the base's grid point,
/// `reach` the sum of the longest shell offsets of the arms below it (arms `0..k`), and of
/// arm `k` too when the manipulator holds the work-piece (`held`). A table shared by several
/// arms is built at the union of their regions. Tables are built at these points only
/// ([`AttitudeTable::build_at`]), and a read anywhere else panics instead of answering "not
/// clear", so the argument below is also checked on every run.
///
/// Why nothing reads arm `k`'s table elsewhere. Every reader looks up an attitude
/// `(X, X + d)` of arm `k` at a joint of a configuration whose joints are chained from the
/// base grid point by shell offsets of the arms below, so by the triangle inequality `X` is
/// within the sum of their longest offsets from the base:
/// - the base-rooted [`crate::tower::Tower`] (manipulators on their own) reads arm `k` at
///   joint `k`: at the start configuration (built by `snap`, joint by joint along shell
///   offsets, the base the grid point nearest the keyframe's base), at the points of its
///   breadth-first search (bounded by the same sum, `tower::reach`, plus 1e-9), and in
///   `map_config` for the goal, which checks the base and the lower arms' offsets first;
/// - the tip-rooted [`crate::tower::TipTower`] (cooperating manipulators) reads arm `k` at
///   joint `k + 1` as well, its level `k + 1` being over joint `k + 1`'s positions: hence the
///   extra arm for `held`; its start and goal come from `snap_closed`, which chains from the
///   base the same way and reads an attitude only at a joint it has reached from the base;
/// - the walk checkers (`planner::check_walk`, `coop::check_walk`) check the base and read
///   arm `k` at joint `k`.
///
/// The base grid point is the nearest to the keyframe's base (start and goal both marked;
/// one point for a fixed base); a keyframe whose base is off the grid is rejected before any
/// table is read. The sums are computed as the tower computes them; the 1e-6 cells of slack
/// cover rounding.
fn read_region(
    grid: &Grid,
    shells: &[Shell],
    m: &Manipulator,
    k: usize,
    held: bool,
    at: &mut [bool],
) {
    let arms = if held { k + 1 } else { k };
    let reach = shells[..arms]
        .iter()
        .fold(0.0f64, |r, shell| r + shell.longest())
        + 1e-6;
    let bases = [&m.start[0], &m.goal[0]].map(|b| grid.nearest(b));
    for (j, base) in bases.iter().enumerate() {
        let Some(c) = *base else { continue };
        if bases[..j].contains(base) {
            continue;
        }
        // The box of half-width `reach` around `c`, clipped to the grid.
        let r = reach.floor() as i32;
        let lo = |i: usize| (c[i] - r).max(0);
        let hi = |i: usize| (c[i] + r).min(grid.dims[i] - 1);
        for z in lo(2)..=hi(2) {
            for y in lo(1)..=hi(1) {
                for x in lo(0)..=hi(0) {
                    let d = [x - c[0], y - c[1], z - c[2]];
                    if ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64) <= reach * reach {
                        at[grid.index([x, y, z])] = true;
                    }
                }
            }
        }
    }
}

/// Available memory from /proc/meminfo (bytes), if readable.
pub fn available_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Peak resident memory of this process (bytes), if the OS reports it.
pub fn peak_rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Snap a keyframe to a grid configuration: the base to its nearest grid point, then every
/// joint to the shell offset whose end is nearest the true joint.
fn snap(
    grid: &Grid,
    shells: &[Shell],
    pts: &[Vector3<f64>],
    key: &str,
    man: &Manipulator,
) -> Result<Vec<Point>, PlanError> {
    let outside = |joint: usize| {
        let p = pts[joint];
        PlanError::OutsideBounds {
            key: key.to_string(),
            manipulator: man.name.clone(),
            joint,
            x: p.x,
            y: p.y,
            z: p.z,
        }
    };
    let mut out = vec![grid.nearest(&pts[0]).ok_or_else(|| outside(0))?];
    for (k, shell) in shells.iter().enumerate() {
        // The true joint must itself be inside the workspace.
        grid.nearest(&pts[k + 1]).ok_or_else(|| outside(k + 1))?;
        let x = out[k];
        let best = shell
            .offsets
            .iter()
            .map(|d| add(x, *d))
            .filter(|q| grid.contains(*q))
            .min_by(|a, b| {
                let da = (grid.world(*a) - pts[k + 1]).norm();
                let db = (grid.world(*b) - pts[k + 1]).norm();
                da.total_cmp(&db)
            })
            .ok_or_else(|| outside(k + 1))?;
        out.push(best);
    }
    Ok(out)
}

fn describe_map_error(e: &MapError, key: &str, man: &Manipulator, margin: f64) -> String {
    match e {
        MapError::OutsideGrid { joint } => {
            format!(
                "{key} configuration: joint {joint} of manipulator '{}' is outside the grid",
                man.name
            )
        }
        MapError::NotInShell { arm } => format!(
            "{key} configuration: arm {arm} of manipulator '{}' does not fit the grid's shell",
            man.name
        ),
        MapError::NotClear { arm } => format!(
            "{key} attitude of arm {arm} ('{}') of manipulator '{}' is not feasible: on the grid it comes within the safety margin ({margin:.3} m) of an obstacle; use a finer --cell or a smaller --margin",
            man.arms[arm - 1].body,
            man.name
        ),
        MapError::Unreachable { level } => format!(
            "{key} configuration of manipulator '{}' is not reachable (level {level})",
            man.name
        ),
        MapError::NoNode { arm } => format!(
            "{key} attitude of arm {arm} ('{}') of manipulator '{}' is not feasible: the arms above it have no clear attitude from there",
            man.arms[arm - 1].body,
            man.name
        ),
    }
}

/// Plan every manipulator of `scene`. Returns the plan (with a path or a no-path verdict) or
/// a [`PlanError`] for bad input.
pub fn plan(
    scene: &Scene,
    opts: &PlanOptions,
    mut progress: impl FnMut(Progress),
) -> Result<PlanFile, PlanError> {
    let s = setup(scene, opts)?;
    let grid = &s.grid;
    let ndim = grid.ndim();
    let planar = ndim == 2;
    let obstacles = Obstacles::new(&scene.obstacles);

    // Keyframes must be clear of obstacles (exact capsules, no margin).
    for m in &scene.manipulators {
        for (key, pts) in [("start", &m.start), ("goal", &m.goal)] {
            for (k, a) in m.arms.iter().enumerate() {
                if let Some(o) = obstacles.capsule_blocker(&pts[k], &pts[k + 1], a.radius) {
                    return Err(PlanError::KeyframeCollision {
                        key: key.to_string(),
                        manipulator: m.name.clone(),
                        arm: k + 1,
                        geom: a.geom.clone(),
                        obstacle: obstacles.names[o].clone(),
                    });
                }
            }
        }
    }

    if let Some(wp) = &scene.workpiece {
        for (key, pose) in [("start", &wp.start), ("goal", &wp.goal)] {
            for g in &wp.geoms {
                if let Some(o) = obstacles.shape_blocker(&g.shape, &(pose * g.local), 0.0) {
                    return Err(PlanError::WorkpieceCollision {
                        key: key.to_string(),
                        geom: g.name.clone(),
                        obstacle: obstacles.names[o].clone(),
                    });
                }
            }
        }
    }
    // Keyframes must obey the arm constraints.
    for c in &scene.constraints {
        if let Constraint::Arm {
            manipulator, arm, ..
        } = c
        {
            let m = &scene.manipulators[*manipulator];
            for (key, pts) in [("start", &m.start), ("goal", &m.goal)] {
                if !c.allows_attitude(*manipulator, *arm, &pts[arm - 1], &pts[*arm], planar) {
                    return Err(PlanError::KeyframeConstraint {
                        key: key.to_string(),
                        label: c.label().to_string(),
                        what: format!("arm {arm} of manipulator '{}'", m.name),
                    });
                }
            }
        }
    }

    // Shells (shared by arms of equal length).
    let (shells, tolerances): (Vec<Vec<Shell>>, Vec<Vec<f64>>) = scene
        .manipulators
        .iter()
        .map(|m| {
            m.arms
                .iter()
                .map(|a| shell_for(a.length, grid.cell, ndim))
                .unzip()
        })
        .unzip();
    let sizes: Vec<Vec<usize>> = shells
        .iter()
        .map(|v| v.iter().map(Shell::len).collect())
        .collect();
    let estimated = estimate_bytes(grid, &sizes, ndim);
    let limit = opts
        .max_memory
        .or_else(available_memory)
        .unwrap_or(u64::MAX);
    if estimated > limit {
        let factor = (estimated as f64 / limit as f64).powf(1.0 / (ndim as f64 + 1.0));
        return Err(PlanError::MemoryLimit {
            need_mib: estimated >> 20,
            limit_mib: limit >> 20,
            cell: grid.cell,
            suggest: grid.cell * factor * 1.1,
        });
    }

    // Clearance tables, one per distinct (length, radius) (a constrained arm gets one of its
    // own), each evaluated only at the grid points where one of the arms sharing it can be
    // asked about (see `read_region`); the distance field is computed where they read it.
    let t0 = Instant::now();
    let total_arms = scene.total_arms();
    let held: Vec<usize> = scene
        .workpiece
        .as_ref()
        .map(|w| w.grasps.iter().map(|g| g.manipulator).collect())
        .unwrap_or_default();
    // Per distinct table: its key, its first arm (manipulator, arm index), the arms sharing
    // it, and the union of their read regions.
    struct TableUse {
        key: (u64, u64, usize),
        owner: (usize, usize),
        arms: usize,
        at: Vec<bool>,
    }
    let mut uses: Vec<TableUse> = Vec::new();
    let mut table_of: Vec<Vec<usize>> = Vec::new();
    for (mi, m) in scene.manipulators.iter().enumerate() {
        let mut row = Vec::new();
        for (k, a) in m.arms.iter().enumerate() {
            let constrained = scene.constraints.iter().any(|c| {
                matches!(c, Constraint::Arm { manipulator, arm, .. } if *manipulator == mi && *arm == k + 1)
            });
            // Constrained arms get a table of their own.
            let key = if constrained {
                (a.length.to_bits(), a.radius.to_bits(), mi * 1000 + k)
            } else {
                (a.length.to_bits(), a.radius.to_bits(), usize::MAX)
            };
            let idx = match uses.iter().position(|u| u.key == key) {
                Some(i) => i,
                None => {
                    uses.push(TableUse {
                        key,
                        owner: (mi, k),
                        arms: 0,
                        at: vec![false; grid.len()],
                    });
                    uses.len() - 1
                }
            };
            uses[idx].arms += 1;
            read_region(
                grid,
                &shells[mi],
                m,
                k,
                held.contains(&mi),
                &mut uses[idx].at,
            );
            row.push(idx);
        }
        table_of.push(row);
    }
    // One distance field for every table, exact as far as any of them compares it.
    let radius_of = |(mi, k): (usize, usize)| scene.manipulators[mi].arms[k].radius + s.margin;
    let field_limit = uses
        .iter()
        .map(|u| {
            let (mi, k) = u.owner;
            AttitudeTable::field_limit(grid, &shells[mi][k], radius_of(u.owner))
        })
        .fold(0.0, f64::max);
    let field = LazyField::new(grid, &obstacles, field_limit);
    let mut uniq: Vec<AttitudeTable> = Vec::with_capacity(uses.len());
    let mut done = 0;
    for u in &uses {
        let (mi, k) = u.owner;
        let radius = radius_of(u.owner);
        let shell = &shells[mi][k];
        let mut t = AttitudeTable::build_at(grid, shell, radius, &obstacles, &field, &u.at);
        if u.key.2 != usize::MAX {
            let constrained: Vec<&Constraint> = scene
                .constraints
                .iter()
                .filter(|c| matches!(c, Constraint::Arm { manipulator, arm, .. } if *manipulator == mi && *arm == k + 1))
                .collect();
            t.restrict(grid, shell, |lo, hi| {
                constrained
                    .iter()
                    .all(|c| c.allows_attitude(mi, k + 1, lo, hi, planar))
            });
        }
        uniq.push(t);
        done += u.arms;
        progress(Progress::Clearance {
            done,
            total: total_arms,
        });
    }
    let clearance_seconds = t0.elapsed().as_secs_f64();
    let exact_clearance_queries = uniq.iter().map(|t| t.exact_queries).sum();
    let table_bytes: usize = uniq.iter().map(AttitudeTable::bytes).sum();

    // BFA per manipulator.
    let mut walks: Vec<Vec<Vec<Point>>> = Vec::new();
    let mut figs = Vec::new();
    let mut tower_bytes = 0usize;
    let mut offline = clearance_seconds;
    let mut realtime = 0.0;
    let mut levels_done = 0;
    let mut no_path: Option<VerdictInfo> = None;
    for (mi, m) in scene.manipulators.iter().enumerate() {
        if held.contains(&mi) {
            walks.push(Vec::new());
            figs.push(ManipulatorFigures {
                name: m.name.clone(),
                ..ManipulatorFigures::default()
            });
            continue;
        }
        let start = snap(grid, &shells[mi], &m.start, "start", m)?;
        let goal = snap(grid, &shells[mi], &m.goal, "goal", m)?;
        let arms: Vec<ArmSpace> = shells[mi]
            .iter()
            .zip(&table_of[mi])
            .map(|(shell, &ti)| ArmSpace {
                shell,
                table: &uniq[ti],
            })
            .collect();
        let base_done = levels_done;
        let budget = limit.saturating_sub(table_bytes as u64);
        let (verdict, f) = solve_within(grid, arms, &start, &goal, budget, |l| {
            progress(Progress::Tower {
                done: base_done + l,
                total: total_arms,
            })
        })
        .map_err(|e| PlanError::TowerTooLarge {
            manipulator: m.name.clone(),
            level: e.level,
            nodes: e.nodes,
            limit_mib: e.bytes >> 20,
        })?;
        levels_done += m.arms.len();
        offline += f.offline_seconds;
        realtime += f.realtime_seconds;
        tower_bytes = tower_bytes.max(f.tower_bytes);
        let mut mf = ManipulatorFigures {
            name: m.name.clone(),
            steps: 0,
            nodes_per_level: f.nodes_per_level,
            edges_per_level: f.edges_per_level,
            offline_seconds: f.offline_seconds,
            realtime_seconds: f.realtime_seconds,
        };
        match verdict {
            Verdict::Path(p) => {
                mf.steps = p.len();
                walks.push(p);
            }
            Verdict::NoPath(reason) if no_path.is_none() => {
                no_path = Some(no_path_info(&reason, m, grid, s.margin));
                walks.push(Vec::new());
            }
            Verdict::NoPath(_) => walks.push(Vec::new()),
        }
        figs.push(mf);
    }

    // The work-piece and the manipulators holding it: cooperative BFA.
    let mut coop: Option<CoopRun> = None;
    let pose_set = match &scene.workpiece {
        Some(wp) => Some(
            PoseSet::new(scene, wp, grid, s.margin).map_err(|e| match e {
                PoseSetError::Outside { key, at } => PlanError::WorkpieceOutside {
                    key: key.to_string(),
                    body: wp.body.clone(),
                    x: at.x,
                    y: at.y,
                    z: at.z,
                },
                PoseSetError::Orientation(message) => PlanError::WorkpieceOrientation {
                    body: wp.body.clone(),
                    message,
                },
            })?,
        ),
        None => None,
    };
    // Per held manipulator (in grasp order): whether an attitude is clear. Only `snap_closed`
    // asks, at joints it has chained from the base: inside the tables' `read_region`.
    let attitude_clear: Vec<Box<AttitudeClear>> = held
        .iter()
        .map(|&mi| {
            let tables: Vec<&AttitudeTable> = table_of[mi].iter().map(|&ti| &uniq[ti]).collect();
            Box::new(move |k: usize, p: Point, d: usize| {
                grid.contains(p) && tables[k].clear(grid.index(p), d)
            }) as Box<AttitudeClear>
        })
        .collect();
    let mut pose_set = pose_set;
    if let (Some(wp), Some(ps)) = (&scene.workpiece, &mut pose_set) {
        let chains = |key: &str| -> Vec<ClosedKeyframe> {
            held.iter()
                .enumerate()
                .map(|(gi, &mi)| {
                    let m = &scene.manipulators[mi];
                    let pts = if key == "start" { &m.start } else { &m.goal };
                    (&shells[mi][..], &pts[..], &*attitude_clear[gi])
                })
                .collect()
        };
        ps.start = snap_keyframe_pose(
            ps,
            grid,
            &obstacles,
            wp.start.translation.vector,
            ps.start,
            &chains("start"),
        );
        ps.goal = snap_keyframe_pose(
            ps,
            grid,
            &obstacles,
            wp.goal.translation.vector,
            ps.goal,
            &chains("goal"),
        );
    }
    if let (Some(wp), Some(ps)) = (&scene.workpiece, &pose_set)
        && no_path.is_none()
    {
        let mut members = Vec::new();
        for (gi, g) in wp.grasps.iter().enumerate() {
            let mi = g.manipulator;
            let m = &scene.manipulators[mi];
            let clear = &*attitude_clear[gi];
            let mut ends = Vec::new();
            for (key, pts, pose) in [("start", &m.start, ps.start), ("goal", &m.goal, ps.goal)] {
                let tip = add(pose.point, ps.grasp[pose.orientation][gi]);
                let chain = if grid.contains(tip) {
                    snap_closed(grid, &shells[mi], clear, pts, tip)
                } else {
                    None
                };
                ends.push(chain.ok_or_else(|| PlanError::GraspSnap {
                    key: key.to_string(),
                    manipulator: m.name.clone(),
                })?);
            }
            let goal = ends.pop().expect("goal");
            let start = ends.pop().expect("start");
            members.push(Member {
                arms: shells[mi]
                    .iter()
                    .zip(&table_of[mi])
                    .map(|(shell, &ti)| ArmSpace {
                        shell,
                        table: &uniq[ti],
                    })
                    .collect(),
                start,
                goal,
            });
        }
        let clear = |w: Pose| ps.clear(w, &obstacles);
        let space = PoseSpace {
            orientations: ps.orientations,
            cyclic: ps.orientations > 1,
            grasp: ps.grasp.clone(),
            clear: &clear,
            start: ps.start,
            goal: ps.goal,
        };
        let budget = limit.saturating_sub(table_bytes as u64);
        let (verdict, f) = coop_solve(grid, members, &space, budget, || {
            progress(Progress::Tower {
                done: total_arms,
                total: total_arms,
            })
        })
        .map_err(|e| PlanError::TowerTooLarge {
            manipulator: format!("{} (cooperative)", wp.body),
            level: e.level,
            nodes: e.nodes,
            limit_mib: e.bytes >> 20,
        })?;
        offline += f.tower_seconds;
        realtime += f.product_seconds + f.follow_seconds;
        tower_bytes = tower_bytes.max(f.tower_bytes);
        for (gi, g) in wp.grasps.iter().enumerate() {
            let mf = &mut figs[g.manipulator];
            mf.nodes_per_level = f.nodes_per_level.get(gi).cloned().unwrap_or_default();
            mf.edges_per_level = f.edges_per_level.get(gi).cloned().unwrap_or_default();
            mf.offline_seconds = f.tower_seconds;
            mf.realtime_seconds = f.product_seconds + f.follow_seconds;
        }
        match verdict {
            CoopVerdict::Path(steps) => {
                for (gi, g) in wp.grasps.iter().enumerate() {
                    walks[g.manipulator] = steps.iter().map(|st| st.joints[gi].clone()).collect();
                    figs[g.manipulator].steps = steps.len();
                }
                coop = Some(CoopRun {
                    poses: steps.iter().map(|st| st.pose).collect(),
                    product_nodes: f.product_nodes,
                });
            }
            CoopVerdict::NoPath(reason) => {
                no_path = Some(coop_no_path_info(&reason, scene, wp, ps, grid, s.margin));
                coop = Some(CoopRun {
                    poses: Vec::new(),
                    product_nodes: f.product_nodes,
                });
            }
        }
    }

    // Continuous configurations.
    let t2 = Instant::now();
    let mut max_closure: Option<f64> = None;
    let mut steps = Vec::new();
    let mut max_dev: f64 = 0.0;
    if no_path.is_none() {
        let total = walks.iter().map(Vec::len).max().unwrap_or(0);
        let lengths: Vec<Vec<f64>> = scene
            .manipulators
            .iter()
            .map(|m| m.arms.iter().map(|a| a.length).collect())
            .collect();
        let freedom = pose_set.as_ref().map(|ps| pose_freedom(scene, ps));
        // Exact joint positions of every step, in parallel (the steps are independent); the
        // qpos tracking below is sequential. `None`: the manipulator is at a keyframe.
        let fit_step = |t: usize| -> StepFit {
            // The closed chains, fitted together with the work-piece's pose.
            let held_fit = match (&scene.workpiece, &coop, &pose_set, freedom) {
                (Some(wp), Some(run), Some(ps), Some(freedom))
                    if t > 0 && t + 1 < run.poses.len() =>
                {
                    let chains: Vec<HeldChain> = held
                        .iter()
                        .enumerate()
                        .map(|(gi, &mi)| HeldChain {
                            base: scene.manipulators[mi].base,
                            lengths: &lengths[mi],
                            grid: walks[mi][t].iter().map(|p| grid.world(*p)).collect(),
                            grasp: wp.grasps[gi].local,
                        })
                        .collect();
                    Some(project_held(
                        &chains,
                        ps.iso(run.poses[t]),
                        planar,
                        grid.cell,
                        freedom,
                        &|iso| ps.blocker_at(iso, &obstacles, ps.margin).is_none(),
                    ))
                }
                _ => None,
            };
            let chains = scene
                .manipulators
                .iter()
                .enumerate()
                .map(|(mi, m)| {
                    let w = &walks[mi];
                    let tt = t.min(w.len() - 1);
                    if tt == 0 || tt == w.len() - 1 {
                        return None;
                    }
                    let grasp = held.iter().position(|&h| h == mi);
                    Some(match (grasp, &held_fit) {
                        (Some(gi), Some(fit)) => fit.chains[gi].clone(),
                        _ => {
                            let world: Vec<Vector3<f64>> =
                                w[tt].iter().map(|p| grid.world(*p)).collect();
                            project(&world, m.base, &lengths[mi], planar, 0.5 * grid.cell)
                        }
                    })
                })
                .collect();
            (held_fit, chains)
        };
        let fits: Vec<_> = (0..total).into_par_iter().map(fit_step).collect();
        let mut trackers: Vec<QposTracker> = scene
            .manipulators
            .iter()
            .map(|m| QposTracker::new(m, &scene.start_qpos))
            .collect();
        for (t, (held_fit, chains)) in fits.into_iter().enumerate() {
            let mut qpos = scene.start_qpos.clone();
            let mut gridpts = Vec::new();
            if let Some(fit) = &held_fit {
                max_closure = Some(max_closure.unwrap_or(0.0).max(fit.residual));
            }
            for (mi, (m, chain)) in scene.manipulators.iter().zip(chains).enumerate() {
                let w = &walks[mi];
                let tt = t.min(w.len() - 1);
                let g = &w[tt];
                let exact = match chain {
                    Some(y) => {
                        for (a, b) in y.iter().zip(g) {
                            max_dev = max_dev.max((a - grid.world(*b)).norm());
                        }
                        y
                    }
                    None if tt == 0 => m.start.clone(),
                    None => m.goal.clone(),
                };
                if t > 0 {
                    // (Step 0 is exactly the start keyframe.)
                    trackers[mi].write(&exact, &mut qpos);
                }
                gridpts.push(g.clone());
            }
            let mut pose = None;
            if let (Some(wp), Some(run), Some(ps)) = (&scene.workpiece, &coop, &pose_set) {
                let tt = t.min(run.poses.len() - 1);
                let a = wp.qpos_adr;
                if tt == run.poses.len() - 1 {
                    qpos[a..a + 7].copy_from_slice(&scene.goal_qpos[a..a + 7]);
                } else if tt > 0 {
                    let iso = held_fit
                        .as_ref()
                        .map_or_else(|| ps.iso(run.poses[tt]), |f| f.iso);
                    let q = iso.rotation.quaternion();
                    let v = iso.translation.vector;
                    qpos[a..a + 7].copy_from_slice(&[v.x, v.y, v.z, q.w, q.i, q.j, q.k]);
                }
                let w = run.poses[tt];
                pose = Some(PoseInfo {
                    point: w.point,
                    orientation: w.orientation,
                });
            }
            if t == 0 {
                qpos.clone_from(&scene.start_qpos);
            }
            steps.push(Step {
                grid: gridpts,
                pose,
                qpos,
            });
        }
        // Other coordinates (none yet besides the manipulators) stay at the start keyframe.
    }
    let continuous_seconds = t2.elapsed().as_secs_f64();

    Ok(PlanFile {
        format: FORMAT.to_string(),
        version: VERSION,
        model: ModelInfo {
            name: scene.model_name.clone(),
            sha256: scene.model_sha256.clone(),
            nq: scene.nq,
            joint_names: scene.joint_names.clone(),
        },
        grid: GridInfo {
            origin: [grid.origin.x, grid.origin.y, grid.origin.z],
            cell: grid.cell,
            dims: grid.dims,
        },
        margin: s.margin,
        shell_tolerance: tolerances,
        manipulators: scene.manipulators.iter().map(|m| m.name.clone()).collect(),
        workpiece: match (&scene.workpiece, &pose_set) {
            (Some(wp), Some(ps)) => Some(WorkpieceInfo {
                body: wp.body.clone(),
                held_by: held
                    .iter()
                    .map(|&mi| scene.manipulators[mi].name.clone())
                    .collect(),
                orientations: ps.orientations,
                step_radians: ps.step,
                margin: ps.margin,
                grasp_offsets: ps.grasp.clone(),
            }),
            _ => None,
        },
        verdict: no_path.unwrap_or(VerdictInfo::Path),
        steps,
        figures: PlanFigures {
            clearance_seconds,
            offline_seconds: offline,
            realtime_seconds: realtime,
            continuous_seconds,
            estimated_bytes: estimated,
            tower_bytes: (tower_bytes + table_bytes) as u64,
            peak_rss_bytes: peak_rss(),
            exact_clearance_queries,
            max_joint_deviation: max_dev,
            manipulators: figs,
            product_nodes: coop.as_ref().map(|c| c.product_nodes),
            max_closure_residual: max_closure,
        },
    })
}

/// Whether attitude `d` of arm `k` at grid point `p` is clear.
type AttitudeClear<'a> = dyn Fn(usize, Point, usize) -> bool + 'a;

/// One closed chain at a keyframe: its shells, true joint positions and attitude test.
type ClosedKeyframe<'a> = (&'a [Shell], &'a [Vector3<f64>], &'a AttitudeClear<'a>);

/// The exact chains of one plan step: the held chains' joint fit (with the work-piece's
/// pose), and every manipulator's joint positions (`None` at a keyframe).
type StepFit = (Option<HeldFit>, Vec<Option<Vec<Vector3<f64>>>>);

/// The grid pose of the work-piece at a closed keyframe: among the grid points within one
/// cell of the body origin `at` (with the keyframe's orientation `nearest.orientation`), the
/// nearest pose whose closed chains snap to the grid (`snap_closed`) with every joint (tips
/// included) within one cell, clear poses first; when none does, the one with the smallest
/// worst deviation. Rounding the origin and
/// each grasp offset separately can leave a tip a cell from its grasp point, and the chain
/// then snaps up to two cells off; choosing the pose keeps it within a cell where the grid
/// allows. `nearest` (the rounded origin) when no candidate closes every chain.
fn snap_keyframe_pose(
    ps: &PoseSet,
    grid: &Grid,
    obstacles: &Obstacles,
    at: Vector3<f64>,
    nearest: Pose,
    chains: &[ClosedKeyframe],
) -> Pose {
    let cheb = |v: Vector3<f64>| v.x.abs().max(v.y.abs()).max(v.z.abs());
    let mut at = at;
    if grid.ndim() == 2 {
        at.z = grid.origin.z;
    }
    let o = nearest.orientation;
    let mut best: Option<((bool, bool, f64, f64), Pose)> = None;
    for q in grid.around(&at, 1.0) {
        let w = Pose {
            point: q,
            orientation: o,
        };
        let mut worst: f64 = 0.0;
        let mut closes = true;
        for (gi, (shells, pts, clear)) in chains.iter().enumerate() {
            let tip = add(q, ps.grasp[o][gi]);
            let snapped = if grid.contains(tip) {
                snap_closed(grid, shells, *clear, pts, tip)
            } else {
                None
            };
            let Some(c) = snapped else {
                closes = false;
                break;
            };
            for (g, p) in c.iter().zip(pts.iter()).skip(1) {
                worst = worst.max(cheb(grid.world(*g) - p));
            }
        }
        if !closes {
            continue;
        }
        let key = (
            !ps.clear(w, obstacles),
            worst > grid.cell * (1.0 + 1e-9),
            (grid.world(q) - at).norm_squared(),
            worst,
        );
        if best.as_ref().is_none_or(|(b, _)| key < *b) {
            best = Some((key, w));
        }
    }
    best.map_or(nearest, |(_, w)| w)
}

/// How far the continuous plan may move the work-piece from its grid pose to bring the
/// closed chains' joints within a cell of their grid points: three quarters of a cell per coordinate, and
/// half an orientation step unless a work-piece constraint fixes or bounds the orientation.
fn pose_freedom(scene: &Scene, ps: &PoseSet) -> PoseFreedom {
    let bounded = scene.constraints.iter().any(|c| {
        matches!(
            c,
            Constraint::Workpiece {
                rule: OrientationRule::Fixed | OrientationRule::Angle { .. },
                ..
            }
        )
    });
    PoseFreedom {
        shift: 0.75 * ps.grid.cell,
        turn: if ps.orientations > 1 && !bounded {
            0.5 * ps.step
        } else {
            0.0
        },
    }
}

fn no_path_info(reason: &NoPath, m: &Manipulator, grid: &Grid, margin: f64) -> VerdictInfo {
    let (text, level, point, reachable) = match reason {
        NoPath::StartInvalid(e) => (
            describe_map_error(e, "start", m, margin),
            None,
            None,
            Vec::new(),
        ),
        NoPath::GoalInvalid(e) => (
            describe_map_error(e, "goal", m, margin),
            None,
            None,
            Vec::new(),
        ),
        NoPath::Disconnected {
            level,
            start_point,
            goal_point,
            reachable,
            reachable_points,
        } => {
            let w = |p: &Point| {
                let v = grid.world(*p);
                format!("({:.3}, {:.3}, {:.3})", v.x, v.y, v.z)
            };
            let what = if *level == 0 {
                "with the base fixed, the arms cannot be brought from the start to the goal configuration"
                    .to_string()
            } else if *level == m.arms.len() {
                format!(
                    "the tip cannot get from {} to {}",
                    w(start_point),
                    w(goal_point)
                )
            } else if start_point == goal_point {
                format!(
                    "joint {level} (end of arm {level}) is at {} at the start and at the goal, but the arms above it cannot be brought from the start's attitudes to the goal's while every arm stays clear",
                    w(start_point)
                )
            } else {
                format!(
                    "joint {level} (end of arm {level}) cannot get from {} to {} while the arms above it stay clear",
                    w(start_point),
                    w(goal_point)
                )
            };
            (
                format!(
                    "no path for manipulator '{}': start and goal fall into different components at level {level}: {what} ({reachable} nodes reachable at that level)",
                    m.name
                ),
                Some(*level),
                Some(*start_point),
                reachable_points.clone(),
            )
        }
    };
    VerdictInfo::NoPath {
        reason: text,
        manipulator: m.name.clone(),
        level,
        point,
        reachable,
    }
}

/// What the cooperative part produced.
struct CoopRun {
    /// Work-piece pose per step of the cooperative walk.
    poses: Vec<Pose>,
    /// Product nodes reached.
    product_nodes: usize,
}

fn coop_no_path_info(
    reason: &CoopNoPath,
    scene: &Scene,
    wp: &Workpiece,
    ps: &PoseSet,
    grid: &Grid,
    margin: f64,
) -> VerdictInfo {
    let man = |gi: usize| &scene.manipulators[wp.grasps[gi].manipulator];
    let wname = format!("work-piece '{}'", wp.body);
    let w = |p: &Point| {
        let v = grid.world(*p);
        format!("({:.3}, {:.3}, {:.3})", v.x, v.y, v.z)
    };
    let (text, who, reachable) = match reason {
        CoopNoPath::StartInvalid { manipulator, error } => (
            describe_map_error(error, "start", man(*manipulator), margin),
            man(*manipulator).name.clone(),
            Vec::new(),
        ),
        CoopNoPath::GoalInvalid { manipulator, error } => {
            let m = man(*manipulator);
            let text = match error {
                MapError::Unreachable { level } => format!(
                    "the work-piece pose at the goal is not reachable by manipulator '{}': its tip cannot get from the start to the goal grasp point {} (no node at level {level} of its tower built from the start)",
                    m.name,
                    w(&ps.goal_grasp(*manipulator))
                ),
                e => describe_map_error(e, "goal", m, margin),
            };
            (text, m.name.clone(), Vec::new())
        }
        CoopNoPath::WorkpieceStart => (
            format!(
                "the {wname} is not clear at its start pose on the grid: it comes within its safety margin ({:.3} m) of an obstacle; use a finer --cell or a smaller --margin",
                ps.margin
            ),
            wname.clone(),
            Vec::new(),
        ),
        CoopNoPath::WorkpieceGoal => (
            format!(
                "the {wname} is not clear at its goal pose on the grid: it comes within its safety margin ({:.3} m) of an obstacle, or a constraint forbids that pose",
                ps.margin
            ),
            wname.clone(),
            Vec::new(),
        ),
        CoopNoPath::Disconnected {
            reached,
            blockers,
            reached_points,
        } => {
            let names: Vec<String> = blockers
                .iter()
                .map(|b| match b {
                    crate::coop::Blocker::Manipulator(i) => {
                        format!("manipulator '{}'", man(*i).name)
                    }
                    crate::coop::Blocker::Workpiece => wname.clone(),
                })
                .collect();
            let blame = if names.is_empty() {
                "no single manipulator or the work-piece alone is to blame: they block it together"
                    .to_string()
            } else {
                format!(
                    "blocked by {} (the goal pose becomes reachable when {} is ignored: a manipulator altogether, the work-piece's clearance and constraints)",
                    names.join(" and "),
                    if names.len() == 1 {
                        "it"
                    } else {
                        "any one of them"
                    }
                )
            };
            let who = names.first().cloned().unwrap_or_else(|| wname.clone());
            (
                format!(
                    "no path: the {wname} cannot be carried from its start pose to its goal pose at this resolution; {blame} ({reached} product nodes reachable from the start)"
                ),
                who,
                vec![reached_points.clone()],
            )
        }
    };
    VerdictInfo::NoPath {
        reason: text,
        manipulator: who,
        level: None,
        point: None,
        reachable,
    }
}
