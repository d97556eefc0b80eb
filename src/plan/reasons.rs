//! The words of a no-path verdict: what blocks, where, named for the user (the same text goes
//! to the plan file and to stderr).

use crate::coop::CoopNoPath;
use crate::grid::{Grid, Point};
use crate::planfile::VerdictInfo;
use crate::planner::NoPath;
use crate::scene::{Manipulator, Scene, Workpiece};
use crate::tower::MapError;
use crate::workpiece::PoseSet;

pub(super) fn describe_map_error(
    e: &MapError,
    key: &str,
    man: &Manipulator,
    margin: f64,
) -> String {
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
        MapError::OutOfRange { arm } => format!(
            "{key} configuration: on the grid, the joint of arm {arm} ('{}') of manipulator '{}' bends outside its range (the keyframe is inside it; snapped to the grid it is not): use a finer --cell",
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

pub(super) fn no_path_info(
    reason: &NoPath,
    m: &Manipulator,
    grid: &Grid,
    margin: f64,
) -> VerdictInfo {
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
        NoPath::OutsideRanges => (
            format!(
                "no path for manipulator '{}' inside its joint ranges: the obstacles alone allow a path, but every way from the start to the goal on the grid takes a limited joint outside its range (exact at this resolution: the tower over points and attitudes at limited joints, DESIGN §9); `bfa plan --allow-arm-contacts` gives the plan that looks at the obstacles only",
                m.name
            ),
            Some(0),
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
        arm_contact: false,
    }
}

pub(super) fn coop_no_path_info(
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
        arm_contact: false,
    }
}

/// A no-path verdict with its reason rewritten by `f`; any other verdict as it is.
pub(super) fn with_reason(info: VerdictInfo, f: impl FnOnce(String) -> String) -> VerdictInfo {
    match info {
        VerdictInfo::NoPath {
            reason,
            manipulator,
            level,
            point,
            reachable,
            arm_contact,
        } => VerdictInfo::NoPath {
            reason: f(reason),
            manipulator,
            level,
            point,
            reachable,
            arm_contact,
        },
        other => other,
    }
}
