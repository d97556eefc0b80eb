//! The cooperative stage: the work-piece's pose set (orientations, grasp offsets, keyframe
//! poses on the grid) and cooperative BFA ([`crate::coop`]) for the manipulators holding it.

use super::apart::debug;
use super::configs::{self, ConfigInputs, Projections};
use super::held_apart::{self, GroupInputs};
use super::held_together;
use super::keyframes::{AttitudeClear, ClosedKeyframe, snap_keyframe_pose};
use super::reasons::{coop_no_path_info, with_reason};
use super::single::{RANGED_FACTOR, RANGED_FLOOR, Walks, bends, outgrew_note};
use super::tables::Tables;
use super::{PlanError, Progress};
use crate::clearance::{AttitudeTable, Obstacles};
use crate::coop::{
    CoopFigures, CoopNoPath, CoopStep, CoopVerdict, Member, Pose, PoseSpace,
    solve_following as coop_solve_following,
};
use crate::grid::{Grid, Point, Shell, add};
use crate::planfile::{Step, VerdictInfo};
use crate::scene::{Scene, Workpiece};
use crate::tower::{BuildError, MapError};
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
            bends: None,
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
    let mut towers_done = || {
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
    let run = |members: Vec<Member>, budget: u64, done: &mut dyn FnMut()| {
        coop_solve_following(
            inp.grid,
            members,
            &space,
            budget,
            done,
            // The arm-apart following asks for the roomy walk where the first does not pass.
            group.as_ref().map(|_| held_apart::REROUTE_CAP),
            |fol| match &group {
                Some(g) => held_apart::follow(g, fol, &continuous),
                None => Ok(fol.plain()),
            },
        )
    };
    let ranged_members = group.as_ref().and_then(|_| with_bends(inp, &members));
    let (mut verdict, mut f) = run(members, budget, &mut towers_done)
        .map_err(|e| PlanError::tower(format!("{} (cooperative)", wp.body), e))?;
    let (mut outside_ranges, mut outgrew) = (false, None);
    if verdict.is_err()
        && let Some((v, blocks)) = inside_ranges(
            |m, b| run(m, b, &mut || {}),
            ranged_members,
            budget,
            (&mut f, &mut outgrew),
        )
    {
        outside_ranges = blocks;
        verdict = Ok(v);
    }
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
            walks.no_path = Some(outgrew_note(
                held_together::refused_info(g, &refused),
                outgrew,
            ));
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
            let info = coop_no_path_info(&reason, inp.scene, wp, ps, inp.grid, inp.margin);
            walks.no_path = Some(if outside_ranges {
                outside_ranges_info(info, wp)
            } else {
                info
            });
            CoopRun {
                poses: Vec::new(),
                product_nodes: f.product_nodes,
            }
        }
    })
}

/// Where the held following refused: it keeps hinges inside their ranges, but over the tip
/// towers of points it may find no way where one exists, or none exists. So the product graph
/// over the tip towers inside the ranges decides, as in `plan/single` (`members` with their
/// bends, `None` under --allow-arm-contacts or without a limited joint; run by `run` within a
/// bounded share of `budget`): its verdict, and whether the ranges are what blocks (a no-path
/// where start and goal are valid inside the ranges on the grid). `None` where its following
/// refused too, or its towers outgrew the share (then `outgrew` is set): the first refusal
/// stands (it never claims "no path"). Its figures are added to `f`.
fn inside_ranges<E>(
    run: impl FnOnce(Vec<Member>, u64) -> Result<(Result<CoopVerdict, E>, CoopFigures), BuildError>,
    members: Option<Vec<Member>>,
    budget: u64,
    (f, outgrew): (&mut CoopFigures, &mut Option<u64>),
) -> Option<(CoopVerdict, bool)> {
    let members = members?;
    let cap = (RANGED_FACTOR * f.tower_bytes as u64).max(RANGED_FLOOR);
    let (v, rf) = run(members, budget.min(cap))
        .map_err(|e| *outgrew = Some(budget.min(cap)).inspect(|_| debug(|| e.to_string())))
        .ok()?;
    f.tower_seconds += rf.tower_seconds;
    f.product_seconds += rf.product_seconds;
    f.follow_seconds += rf.follow_seconds;
    f.tower_bytes = f.tower_bytes.max(rf.tower_bytes);
    f.product_nodes = rf.product_nodes;
    let v = v.ok()?;
    let blocks = matches!(
        v,
        CoopVerdict::NoPath(
            CoopNoPath::Disconnected { .. }
                | CoopNoPath::GoalInvalid {
                    error: MapError::Unreachable { .. },
                    ..
                }
        )
    );
    Some((v, blocks))
}

/// The members with their joint ranges on the grid (`single::bends`), or `None` when no
/// member has a limited hinge it can read (then the tower over points was already exact).
fn with_bends<'a>(inp: &CoopInputs<'a>, members: &[Member<'a>]) -> Option<Vec<Member<'a>>> {
    let mut out = members.to_vec();
    let mut any = false;
    for (m, &mi) in out.iter_mut().zip(inp.held) {
        m.bends = bends(&inp.scene.manipulators[mi], &inp.shells[mi], mi, inp.tables);
        any |= m.bends.is_some();
    }
    any.then_some(out)
}

/// A no-path verdict of the product graph over the tip towers inside the ranges, said as
/// such: the obstacles alone let the group carry the work-piece (the tower over points found
/// a product walk), the ranges do not.
fn outside_ranges_info(info: VerdictInfo, wp: &Workpiece) -> VerdictInfo {
    with_reason(info, |reason| {
        format!(
            "no path inside the joint ranges for the manipulators holding '{}': the obstacles alone allow them to carry it, but every way on the grid takes a limited joint outside its range (exact at this resolution: the tip towers over points and attitudes at limited joints, DESIGN §9). Inside the ranges, {reason}; `bfa plan --allow-arm-contacts` gives the plan that looks at the obstacles only",
            wp.body
        )
    })
}
