//! The cooperative stage: the work-piece's pose set (orientations, grasp offsets, keyframe
//! poses on the grid) and cooperative BFA ([`crate::coop`]) for the manipulators holding it.

use super::configs::{self, ConfigInputs, Projections};
use super::held_apart::{self, GroupInputs};
use super::held_together;
use super::keyframes::{AttitudeClear, ClosedKeyframe, snap_keyframe_pose};
use super::reasons::coop_no_path_info;
use super::single::Walks;
use super::tables::Tables;
use super::{PlanError, Progress};
use crate::clearance::{AttitudeTable, Obstacles};
use crate::coop::{
    CoopStep, CoopVerdict, Member, Pose, PoseSpace, solve_following as coop_solve_following,
};
use crate::grid::{Grid, Point, Shell, add};
use crate::planfile::Step;
use crate::scene::{Scene, Workpiece};
use crate::workpiece::{PoseSet, PoseSetError, snap_closed};

/// What the cooperative part produced.
pub(super) struct CoopRun {
    /// Work-piece pose per step of the cooperative walk.
    pub(super) poses: Vec<Pose>,
    /// Product nodes reached.
    pub(super) product_nodes: usize,
}

/// What the cooperative stage reads.
pub(super) struct CoopInputs<'a> {
    pub(super) scene: &'a Scene,
    pub(super) grid: &'a Grid,
    pub(super) shells: &'a [Vec<Shell>],
    pub(super) tables: &'a Tables,
    pub(super) obstacles: &'a Obstacles,
    pub(super) margin: f64,
    /// Manipulators holding the work-piece, in grasp order.
    pub(super) held: &'a [usize],
    /// Memory limit (bytes); the towers get what the tables leave.
    pub(super) limit: u64,
    /// The arm-arm margin, or `None` with `--allow-arm-contacts` (the plain following).
    pub(super) arm_margin: Option<f64>,
    /// The exact chains fitted so far.
    pub(super) fits: &'a Projections,
}

/// The work-piece's pose set with its keyframe poses snapped to the grid, and, when no
/// manipulator on its own has failed (`walks.no_path`), cooperative BFA: the held walks and
/// figures go into `walks`. `(None, None)` without a work-piece.
pub(super) fn plan_held<'a>(
    inp: &CoopInputs<'a>,
    walks: &mut Walks,
    progress: &mut dyn FnMut(Progress),
) -> Result<(Option<PoseSet<'a>>, Option<CoopRun>), PlanError> {
    let Some(wp) = &inp.scene.workpiece else {
        return Ok((None, None));
    };
    let (grid, tables) = (inp.grid, inp.tables);
    let mut ps = PoseSet::new(inp.scene, wp, grid, inp.margin).map_err(|e| match e {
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
    })?;
    // Per held manipulator (in grasp order): whether an attitude is clear. Only `snap_closed`
    // asks, at joints it has chained from the base: inside the tables' `read_region`.
    let attitude_clear: Vec<Box<AttitudeClear>> = inp
        .held
        .iter()
        .map(|&mi| {
            let tables: Vec<&AttitudeTable> = tables.table_of[mi]
                .iter()
                .map(|&ti| &tables.uniq[ti])
                .collect();
            Box::new(move |k: usize, p: Point, d: usize| {
                grid.contains(p) && tables[k].clear(grid.index(p), d)
            }) as Box<AttitudeClear>
        })
        .collect();
    snap_poses(inp, wp, &mut ps, &attitude_clear);
    if walks.no_path.is_some() {
        return Ok((Some(ps), None));
    }
    let members = members(inp, wp, &ps, &attitude_clear)?;
    let run = solve(inp, wp, &ps, members, walks, progress)?;
    Ok((Some(ps), Some(run)))
}

/// The plan's steps (the continuous stage's) of a candidate cooperative walk `steps`, the
/// other manipulators on the walks they have.
fn continuous_steps(
    inp: &CoopInputs,
    ps: &PoseSet,
    walks: &Walks,
    steps: &[CoopStep],
) -> Vec<Step> {
    let mut local = walks.walks.clone();
    for (gi, &mi) in inp.held.iter().enumerate() {
        local[mi] = steps.iter().map(|st| st.joints[gi].clone()).collect();
    }
    let run = CoopRun {
        poses: steps.iter().map(|st| st.pose).collect(),
        product_nodes: 0,
    };
    let ci = ConfigInputs {
        scene: inp.scene,
        grid: inp.grid,
        obstacles: inp.obstacles,
        walks: &local,
        offsets: &walks.offsets,
        held: inp.held,
        coop: Some(&run),
        pose_set: Some(ps),
        fits: inp.fits,
    };
    configs::build(&ci, true).steps
}

/// The work-piece's start and goal poses on the grid, chosen so the closed chains snap.
fn snap_poses(
    inp: &CoopInputs,
    wp: &Workpiece,
    ps: &mut PoseSet,
    attitude_clear: &[Box<AttitudeClear>],
) {
    let (scene, grid, shells) = (inp.scene, inp.grid, inp.shells);
    let chains = |key: &str| -> Vec<ClosedKeyframe> {
        inp.held
            .iter()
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
        inp.obstacles,
        wp.start.translation.vector,
        ps.start,
        &chains("start"),
    );
    ps.goal = snap_keyframe_pose(
        ps,
        grid,
        inp.obstacles,
        wp.goal.translation.vector,
        ps.goal,
        &chains("goal"),
    );
}

/// Every holding manipulator with its closed start and goal chains on the grid.
fn members<'a>(
    inp: &CoopInputs<'a>,
    wp: &Workpiece,
    ps: &PoseSet,
    attitude_clear: &[Box<AttitudeClear>],
) -> Result<Vec<Member<'a>>, PlanError> {
    let (scene, grid, shells) = (inp.scene, inp.grid, inp.shells);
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
            arms: inp.tables.arms(&shells[mi], mi),
            start,
            goal,
        });
    }
    Ok(members)
}

/// Cooperative BFA over the pose set; its walks and figures go into `walks`.
fn solve(
    inp: &CoopInputs,
    wp: &Workpiece,
    ps: &PoseSet,
    members: Vec<Member>,
    walks: &mut Walks,
    progress: &mut dyn FnMut(Progress),
) -> Result<CoopRun, PlanError> {
    let total_arms = inp.scene.total_arms();
    let clear = |w: Pose| ps.clear(w, inp.obstacles);
    let space = PoseSpace {
        orientations: ps.orientations,
        cyclic: ps.orientations > 1,
        grasp: ps.grasp.clone(),
        clear: &clear,
        start: ps.start,
        goal: ps.goal,
    };
    let budget = inp.limit.saturating_sub(inp.tables.bytes as u64);
    let towers_done = || {
        progress(Progress::Tower {
            done: total_arms,
            total: total_arms,
        })
    };
    let group = inp.arm_margin.map(|arm_margin| GroupInputs {
        scene: inp.scene,
        grid: inp.grid,
        margin: inp.margin,
        arm_margin,
        obstacles: inp.obstacles,
        held: inp.held,
        ps,
        ends: (members.iter())
            .map(|m| [m.start.clone(), m.goal.clone()])
            .collect(),
    });
    let continuous = |steps: &[CoopStep]| continuous_steps(inp, ps, walks, steps);
    let (verdict, f) = coop_solve_following(
        inp.grid,
        members,
        &space,
        budget,
        towers_done,
        |fol| match &group {
            Some(g) => held_apart::follow(g, fol, &continuous),
            None => Ok(fol.plain()),
        },
    )
    .map_err(|e| PlanError::tower(format!("{} (cooperative)", wp.body), e))?;
    // The figures, whatever the outcome (a refused following took its time too).
    walks.offline += f.tower_seconds;
    walks.realtime += f.product_seconds + f.follow_seconds;
    walks.tower_bytes = walks.tower_bytes.max(f.tower_bytes);
    for (gi, g) in wp.grasps.iter().enumerate() {
        let mf = &mut walks.figs[g.manipulator];
        mf.nodes_per_level = f.nodes_per_level.get(gi).cloned().unwrap_or_default();
        mf.edges_per_level = f.edges_per_level.get(gi).cloned().unwrap_or_default();
        mf.offline_seconds = f.tower_seconds;
        mf.realtime_seconds = f.product_seconds + f.follow_seconds;
    }
    let verdict = match verdict {
        Ok(v) => v,
        Err(refused) => {
            let g = group
                .as_ref()
                .expect("only the arm-apart following refuses");
            walks.no_path = Some(held_together::refused_info(g, &refused));
            return Ok(CoopRun {
                poses: Vec::new(),
                product_nodes: f.product_nodes,
            });
        }
    };
    Ok(match verdict {
        CoopVerdict::Path(steps) => {
            for (gi, g) in wp.grasps.iter().enumerate() {
                walks.walks[g.manipulator] = steps.iter().map(|st| st.joints[gi].clone()).collect();
                walks.figs[g.manipulator].steps = steps.len();
            }
            CoopRun {
                poses: steps.iter().map(|st| st.pose).collect(),
                product_nodes: f.product_nodes,
            }
        }
        CoopVerdict::NoPath(reason) => {
            walks.no_path = Some(coop_no_path_info(
                &reason, inp.scene, wp, ps, inp.grid, inp.margin,
            ));
            CoopRun {
                poses: Vec::new(),
                product_nodes: f.product_nodes,
            }
        }
    })
}
