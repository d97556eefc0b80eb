//! What can go wrong in a planning run: bad input, named.

use crate::tower::BuildError;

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
    /// The workspace holds more grid points than a run can index (a huge workspace or a tiny
    /// cell).
    #[error(
        "the grid would have {points:.3e} points at cell {cell:e} m over the workspace bounds ({:.3}, {:.3}, {:.3}) to ({:.3}, {:.3}, {:.3}), more than bfa can index ({max}); use a coarser --cell or smaller bounds (bfa_bounds)",
        min[0], min[1], min[2], max_corner[0], max_corner[1], max_corner[2]
    )]
    GridTooLarge {
        points: f64,
        max: u64,
        cell: f64,
        min: [f64; 3],
        max_corner: [f64; 3],
    },
    /// The clearance tables and towers would not fit in memory (estimated before any is
    /// built).
    #[error(
        "the clearance tables and towers need about {need_mib:.1} MiB at cell {cell} m, over the limit of {limit_mib:.1} MiB; use a coarser cell (about {suggest:.3} m fits) or raise --max-memory"
    )]
    MemoryLimit {
        need_mib: f64,
        limit_mib: f64,
        cell: f64,
        suggest: f64,
    },
    /// The tower outgrew the memory limit while it was being built.
    #[error(
        "the tower of manipulator '{manipulator}' grew past the memory limit of {limit_mib} MiB at level {level} ({nodes} nodes so far). Long narrow passages do this: arms that fold back onto each other inside them make very many distinct components (the tower counts every way the arms can lie past the obstacles; keeping them apart comes after it). Use a coarser --cell, a larger --margin, or raise --max-memory"
    )]
    TowerTooLarge {
        manipulator: String,
        level: usize,
        nodes: usize,
        limit_mib: u64,
    },
    /// The cooperative product search outgrew what the towers left of the memory limit.
    #[error(
        "the cooperative product graph of '{workpiece}' grew past the memory left by the towers ({limit_mib} MiB) with {nodes} product nodes seen: use a coarser --cell or raise --max-memory"
    )]
    ProductTooLarge {
        workpiece: String,
        nodes: usize,
        limit_mib: u64,
    },
}

impl PlanError {
    /// The error of a tower (of `manipulator`) that outgrew the memory limit. The planners
    /// report a start without a node as a verdict, so only [`BuildError::TooLarge`] reaches
    /// here; a `Start` would be a planner bug.
    pub(super) fn tower(manipulator: String, e: BuildError) -> PlanError {
        match e {
            BuildError::TooLarge {
                level,
                nodes,
                bytes,
            } => PlanError::TowerTooLarge {
                manipulator,
                level,
                nodes,
                limit_mib: bytes >> 20,
            },
            BuildError::ProductTooLarge { nodes, bytes } => PlanError::ProductTooLarge {
                workpiece: manipulator,
                nodes,
                limit_mib: bytes >> 20,
            },
            BuildError::Start(e) => unreachable!("a start without a node is a verdict: {e:?}"),
        }
    }
}
