//! Cooperating manipulators holding one work-piece (DESIGN §4, the paper's section III).
//!
//! Every manipulator gets a tip-rooted tower ([`TipTower`]): its top level is a graph over tip
//! positions whose nodes are connected families of configurations. The work-piece *pose* `w`
//! is a reference grid point plus one of `K` discrete orientations; it fixes every grasp
//! point `g_m(w) = point + grasp[orientation][m]` (rounded to the grid). The *product graph*
//! has one node `(w, C^1..C^M)` per pose and choice of tip node `C^m` of every manipulator at
//! `g_m(w)`, the work-piece clear at `w`. Adjacent poses (reference point equal or adjacent,
//! orientation equal or one step apart) are joined when every manipulator's tip node stays
//! (its grasp point did not move) or steps along a top-level edge. All manipulators holding
//! one point (paper III.A, Fig. 8) is the special case of one orientation and zero offsets;
//! several grasp points are the paper's virtual arm (III.B, Figs. 10 and 11).
//!
//! **Exactness.** Inside a product node every manipulator can move freely with its tip held
//! (that is what its tip node is), independently of the others (BFA ignores collisions
//! between arms). A joint move of all manipulators and the pose exists between two product
//! nodes iff every manipulator has a one-move transition between its two tip nodes, which is
//! the top-level edge. So a path exists in the joint discrete configuration space (every
//! manipulator plus the pose, tips on the grasp points, each joint moving at most one cell,
//! the pose moving as above) iff the product search from the start reaches the goal.
//!
//! **Following.** The product walk gives each manipulator a walk of top-level nodes; each
//! follows it down to its base ([`TipTower::follow`]). At every product step the
//! manipulators' inner moves (tips held) run side by side, the shorter ones holding still,
//! then all step to the next pose together. Keeping the arms apart, the caller follows
//! instead through a [`Follower`] ([`solve_following`]): the manipulators one after another,
//! each from its tip down ([`TipTower::follow_apart`]) under the caller's [`CoopTest`], in an
//! order the caller picks, and the product walk may be searched again avoiding poses
//! ([`Follower::reroute`]).
//!
//! Entry points: [`solve`] (the planner) and [`check_walk`] (a path's validity, for tests).
//! Works on the discrete model only. Rooms: this file holds the problem, its answer and the
//! steps of [`solve`] (build towers, map goals, search, blame or follow); the product graph
//! and its search, blame and following live in `product`; the work-piece's poses
//! ([`Pose`], [`PoseSpace`]) in [`crate::workpiece`], re-exported here.

use std::time::Instant;

use rayon::prelude::*;

use crate::grid::{Grid, Point, cheb};
use crate::tower::ranged::{self, Bends};
use crate::tower::{ArmSpace, BuildError, MapError, TipTower};
pub use crate::workpiece::{Pose, PoseSpace};

mod follower;
mod product;
mod together;

pub use follower::Follower;
pub use product::FirstFollows;
use product::Product;
pub use together::{FreeTest, TOGETHER_BUDGET, TOGETHER_FREE_BUDGET};

/// One manipulator of a cooperative problem: its arms and its start and goal configurations
/// (grid points of joints 0..=N, base first, tip last). Precondition: the tips sit on the
/// grasp points of the start and goal poses.
#[derive(Clone)]
pub struct Member<'a> {
    /// The arms (shell and clearance table each).
    pub arms: Vec<ArmSpace<'a>>,
    /// Start configuration.
    pub start: Vec<Point>,
    /// Goal configuration.
    pub goal: Vec<Point>,
    /// Its joint ranges on the grid, or `None` to plan over the obstacles alone: with them its
    /// tower is the one inside the ranges ([`ranged::build_tip`]), and the product search's
    /// verdict is exact with the ranges too (the argument above holds over its tip nodes).
    pub bends: Option<Bends>,
}

/// What blocks a cooperative motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blocker {
    /// Manipulator `m` (index): without it, the others could carry the work-piece.
    Manipulator(usize),
    /// The work-piece itself: with it allowed anywhere, the manipulators could carry it.
    Workpiece,
}

/// Why there is no cooperative path.
#[derive(Debug, Clone, PartialEq)]
pub enum CoopNoPath {
    /// The start configuration of manipulator `manipulator` has no node.
    StartInvalid { manipulator: usize, error: MapError },
    /// The goal configuration of manipulator `manipulator` has no node in its tower built from
    /// the start (its attitudes are infeasible, or the manipulator alone cannot reach it).
    GoalInvalid { manipulator: usize, error: MapError },
    /// The work-piece is not clear at the start pose.
    WorkpieceStart,
    /// The work-piece is not clear at the goal pose.
    WorkpieceGoal,
    /// Every part is feasible on its own, but the product search from the start does not reach
    /// the goal. `blockers` lists the parts whose removal alone would make the goal reachable
    /// (empty when no single part is to blame).
    Disconnected {
        /// Product nodes reached from the start.
        reached: usize,
        /// Parts to blame.
        blockers: Vec<Blocker>,
        /// Reference points of the poses reached (sorted, deduplicated), for review.
        reached_points: Vec<Point>,
    },
}

/// One step of a cooperative path.
#[derive(Debug, Clone, PartialEq)]
pub struct CoopStep {
    /// The work-piece pose.
    pub pose: Pose,
    /// Every manipulator's joints, base first.
    pub joints: Vec<Vec<Point>>,
}

/// The cooperative planner's answer: `Path` gives one [`CoopStep`] per step; `NoPath` says
/// why there is none at this resolution.
pub type CoopVerdict = crate::verdict::Verdict<CoopStep, CoopNoPath>;

/// Measured figures of a cooperative run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CoopFigures {
    /// Seconds spent building the towers (in parallel).
    pub tower_seconds: f64,
    /// Seconds spent in the product search.
    pub product_seconds: f64,
    /// Seconds spent following.
    pub follow_seconds: f64,
    /// Nodes per level of every manipulator's tower (base level first).
    pub nodes_per_level: Vec<Vec<usize>>,
    /// Edges per level of every manipulator's tower.
    pub edges_per_level: Vec<Vec<usize>>,
    /// Bytes held by the towers.
    pub tower_bytes: usize,
    /// Product nodes reached by the search.
    pub product_nodes: usize,
}

/// One manipulator's walk as an arm-apart following placed it: joint grid points per step
/// (base first), and the product step each step belongs to (non-decreasing).
#[derive(Debug, Clone, PartialEq)]
pub struct Followed {
    /// `points[t]`: the joints' grid points at step `t`, base first.
    pub points: Vec<Vec<Point>>,
    /// `origin[t]`: the product step of step `t`.
    pub origin: Vec<usize>,
}

/// The test of a cooperative arm-apart following: manipulator `m` (index among the members),
/// its `i`-th arm placed from the tip (arm `N + 1 - i`, 1-based), the joints above it (grid
/// points, tip first), the grid point `p` of its lower end, the product step, and the walks of
/// every manipulator by index: the walk of one already followed, else its start configuration
/// at the first product step and its goal at the last (`None`: nothing to keep from). `Ok(cost)` (up to [`crate::tower::STEP`]) or
/// `Err(code)`, the caller's code of what is in the way.
pub type CoopTest<'a> =
    dyn Fn(usize, usize, &[Point], Point, usize, &[Option<Followed>]) -> Result<usize, usize> + 'a;

/// Where a cooperative arm-apart following stopped: member `member`, and its level.
#[derive(Debug, Clone, PartialEq)]
pub struct CoopStuck {
    /// The manipulator (index among the members).
    pub member: usize,
    /// Its level that found no way (counted from the tip: `i = 1` is the top arm).
    pub level: crate::tower::StuckLevel,
}

/// Bytes one product node seen costs the search, at most: its entry (a 128-bit key, a 128-bit
/// parent and a 32-bit cost, hash-table overhead included) and its heap entry.
const PRODUCT_NODE_BYTES: u64 = 112;

/// Run cooperative BFA: build every manipulator's tip-rooted tower (in parallel), search the
/// product graph from the start pose to the goal pose, and follow. `budget_bytes` bounds the
/// towers' memory (shared evenly). `progress` is called once the towers are built.
///
/// The error is [`BuildError::TooLarge`] (a tower outgrew its share of the budget, or the
/// product nodes do not fit in 128 bits: then `level` is `usize::MAX`, `nodes` the sum of the
/// fields' sizes and `bytes` 0) or [`BuildError::ProductTooLarge`] (the product search saw more
/// nodes than what the towers left of the budget holds). A start or goal without a node is a
/// [`CoopNoPath`].
pub fn solve(
    grid: &Grid,
    members: Vec<Member<'_>>,
    poses: &PoseSpace<'_>,
    budget_bytes: u64,
    progress: impl FnOnce(),
) -> Result<(CoopVerdict, CoopFigures), BuildError> {
    let (verdict, figures) =
        solve_following(grid, members, poses, budget_bytes, progress, None, |f| {
            Ok::<_, std::convert::Infallible>(f.plain())
        })?;
    Ok((verdict.unwrap_or_else(|never| match never {}), figures))
}

/// [`solve`] with the following left to `follow`, which gets the product walk as a
/// [`Follower`] and returns the steps or its own refusal `E` (the arm-apart following of the
/// plan stage, which checks each candidate in its continuous form). With `roomy_cap`, the
/// walk [`Follower::roomy`] will ask for with that cap is searched beside the first search
/// (see `first_search`): for a `follow` that asks for it.
pub fn solve_following<E>(
    grid: &Grid,
    members: Vec<Member<'_>>,
    poses: &PoseSpace<'_>,
    budget_bytes: u64,
    progress: impl FnOnce(),
    roomy_cap: Option<usize>,
    follow: impl FnOnce(&mut Follower) -> Result<Vec<CoopStep>, E>,
) -> Result<(Result<CoopVerdict, E>, CoopFigures), BuildError> {
    let m_count = members.len();
    assert!(m_count >= 1, "at least one manipulator");
    assert_tips_on_grasps(&members, poses);
    let mut figures = CoopFigures::default();
    let goals: Vec<Vec<Point>> = members.iter().map(|m| m.goal.clone()).collect();
    let towers = match build_towers(grid, members, budget_bytes, &mut figures, progress)? {
        Ok(towers) => towers,
        Err(why) => return Ok((Ok(CoopVerdict::NoPath(why)), figures)),
    };
    let goal_chains = match map_goals(&towers, &goals, poses) {
        Ok(chains) => chains,
        Err(why) => return Ok((Ok(CoopVerdict::NoPath(why)), figures)),
    };

    let t1 = Instant::now();
    let mut product = Product::new(grid, &towers, poses)?;
    // What the towers leave of the budget bounds the search's tables.
    let left = budget_bytes.saturating_sub(figures.tower_bytes as u64);
    product.max_seen = usize::try_from(left / PRODUCT_NODE_BYTES).unwrap_or(usize::MAX);
    let start_nodes: Vec<u32> = towers
        .iter()
        .map(|t| *t.start_nodes.last().expect("top"))
        .collect();
    let goal_nodes: Vec<u32> = goal_chains
        .iter()
        .map(|c| *c.last().expect("top"))
        .collect();
    let start = product.state(poses.start, &start_nodes);
    let goal = product.state(poses.goal, &goal_nodes);
    let ((parent, found, capped), speculated) =
        follower::first_search(&product, (start, goal), roomy_cap);
    figures.product_nodes = parent.len();
    if capped {
        return Err(BuildError::ProductTooLarge {
            nodes: parent.len(),
            bytes: left,
        });
    }
    if !found {
        let why = product.who_blocks(start, goal, &parent);
        figures.product_seconds = t1.elapsed().as_secs_f64();
        return Ok((Ok(CoopVerdict::NoPath(why)), figures));
    }
    let walk = product.walk(&parent, start, goal);
    // Its states are not needed again: the following's searches get the memory back.
    drop(parent);
    figures.product_seconds = t1.elapsed().as_secs_f64();

    let t2 = Instant::now();
    let mut follower =
        Follower::new(&product, walk, goal_chains, (start, goal)).with_speculated(speculated);
    let steps = follow(&mut follower);
    figures.follow_seconds = t2.elapsed().as_secs_f64();
    Ok((steps.map(CoopVerdict::Path), figures))
}

/// The precondition of [`solve`]: every member's start and goal tips sit on its grasp points
/// of the start and goal poses.
fn assert_tips_on_grasps(members: &[Member<'_>], poses: &PoseSpace<'_>) {
    for (m, mem) in members.iter().enumerate() {
        assert_eq!(
            mem.start.last().copied(),
            Some(poses.grasp_point(poses.start, m)),
            "start tip of manipulator {m} on its grasp point"
        );
        assert_eq!(
            mem.goal.last().copied(),
            Some(poses.grasp_point(poses.goal, m)),
            "goal tip of manipulator {m} on its grasp point"
        );
    }
}

/// Build every member's tip-rooted tower in parallel, each within an even share of
/// `budget_bytes`, then call `progress`. Fills the tower figures of `figures`. The outer error
/// is a tower that outgrew its share; the inner one names the first member (in order) whose
/// start has no node.
fn build_towers<'a>(
    grid: &'a Grid,
    members: Vec<Member<'a>>,
    budget_bytes: u64,
    figures: &mut CoopFigures,
    progress: impl FnOnce(),
) -> Result<Result<Vec<TipTower<'a>>, CoopNoPath>, BuildError> {
    let m_count = members.len();
    let t0 = Instant::now();
    let share = budget_bytes / m_count as u64;
    let built: Vec<Result<TipTower, BuildError>> = members
        .into_par_iter()
        .map(|mem| match &mem.bends {
            Some(b) => ranged::build_tip(grid, mem.arms, b, &mem.start, share, |_| {}),
            None => TipTower::build(grid, mem.arms, &mem.start, share, |_| {}),
        })
        .collect();
    figures.tower_seconds = t0.elapsed().as_secs_f64();
    progress();
    let mut towers = Vec::with_capacity(m_count);
    for (m, b) in built.into_iter().enumerate() {
        match b {
            Ok(t) => towers.push(t),
            Err(BuildError::Start(error)) => {
                return Ok(Err(CoopNoPath::StartInvalid {
                    manipulator: m,
                    error,
                }));
            }
            Err(e) => return Err(e),
        }
    }
    figures.nodes_per_level = towers
        .iter()
        .map(|t| t.levels.iter().map(|l| l.len()).collect())
        .collect();
    figures.edges_per_level = towers
        .iter()
        .map(|t| t.levels.iter().map(|l| l.edges()).collect())
        .collect();
    figures.tower_bytes = towers.iter().map(TipTower::bytes).sum();
    Ok(Ok(towers))
}

/// Every member's goal configuration as a chain of nodes of its tower, after which the
/// work-piece must be clear at the start and the goal pose. The first failure, in that order,
/// is the reason there is no path.
fn map_goals(
    towers: &[TipTower<'_>],
    goals: &[Vec<Point>],
    poses: &PoseSpace<'_>,
) -> Result<Vec<Vec<u32>>, CoopNoPath> {
    let mut goal_chains = Vec::with_capacity(towers.len());
    for (m, t) in towers.iter().enumerate() {
        match t.map_config(&goals[m]) {
            Ok(c) => goal_chains.push(c),
            Err(error) => {
                return Err(CoopNoPath::GoalInvalid {
                    manipulator: m,
                    error,
                });
            }
        }
    }
    if !(poses.clear)(poses.start) {
        return Err(CoopNoPath::WorkpieceStart);
    }
    if !(poses.clear)(poses.goal) {
        return Err(CoopNoPath::WorkpieceGoal);
    }
    Ok(goal_chains)
}

/// The first way a cooperative path breaks the rules of a walk ([`check_walk`]). Steps and
/// manipulators count from 0; joints from 0 (the base); arms from 1 (arm `k` joins joints
/// `k - 1` and `k`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoopWalkError {
    /// The path has no step.
    #[error("empty path")]
    Empty,
    /// The first pose is not the start pose or the last is not the goal pose.
    #[error("path does not run from the start pose to the goal pose")]
    PoseEnds,
    /// A manipulator's first configuration is not its start.
    #[error("first step of manipulator {manipulator} is not its start")]
    NotAtStart { manipulator: usize },
    /// A manipulator's last configuration is not its goal.
    #[error("last step of manipulator {manipulator} is not its goal")]
    NotAtGoal { manipulator: usize },
    /// The work-piece is not clear at the step's pose.
    #[error("step {step}: work-piece not clear")]
    WorkpieceNotClear { step: usize },
    /// The pose is not adjacent to the step before's.
    #[error("step {step}: the work-piece pose jumps")]
    PoseJumps { step: usize },
    /// A manipulator's base is not where its start has it.
    #[error("step {step}: base of manipulator {manipulator} moved")]
    BaseMoved { step: usize, manipulator: usize },
    /// A manipulator's tip is not on its grasp point of the step's pose.
    #[error("step {step}: tip of manipulator {manipulator} off its grasp point")]
    TipOffGrasp { step: usize, manipulator: usize },
    /// A joint lies outside the grid.
    #[error("step {step}: manipulator {manipulator} joint {joint} off grid")]
    OffGrid {
        step: usize,
        manipulator: usize,
        joint: usize,
    },
    /// An arm's offset is not in its shell.
    #[error("step {step}: manipulator {manipulator} arm {arm} not in its shell")]
    NotInShell {
        step: usize,
        manipulator: usize,
        arm: usize,
    },
    /// An arm's attitude is not clear.
    #[error("step {step}: manipulator {manipulator} arm {arm} not clear")]
    NotClear {
        step: usize,
        manipulator: usize,
        arm: usize,
    },
    /// A joint moves more than one cell (Chebyshev) from the step before.
    #[error("step {step}: manipulator {manipulator} joint {joint} jumps")]
    Jump {
        step: usize,
        manipulator: usize,
        joint: usize,
    },
}

/// Check that `path` is a valid walk in the joint discrete configuration space of a
/// cooperative problem: first and last steps equal the start and goal (poses and joints),
/// consecutive poses adjacent, every joint moves at most one cell per step, bases fixed,
/// every attitude in its shell and clear, every tip on its grasp point, the work-piece clear.
/// Returns the first violation.
pub fn check_walk(
    grid: &Grid,
    members: &[Member<'_>],
    poses: &PoseSpace<'_>,
    path: &[CoopStep],
) -> Result<(), CoopWalkError> {
    use CoopWalkError as E;
    let (Some(first), Some(last)) = (path.first(), path.last()) else {
        return Err(E::Empty);
    };
    if first.pose != poses.start || last.pose != poses.goal {
        return Err(E::PoseEnds);
    }
    for (m, mem) in members.iter().enumerate() {
        if first.joints[m] != mem.start {
            return Err(E::NotAtStart { manipulator: m });
        }
        if last.joints[m] != mem.goal {
            return Err(E::NotAtGoal { manipulator: m });
        }
    }
    for (t, step) in path.iter().enumerate() {
        if !(poses.clear)(step.pose) {
            return Err(E::WorkpieceNotClear { step: t });
        }
        if t > 0 && !poses.adjacent(path[t - 1].pose, step.pose) {
            return Err(E::PoseJumps { step: t });
        }
        for (m, mem) in members.iter().enumerate() {
            let c = &step.joints[m];
            if c[0] != mem.start[0] {
                return Err(E::BaseMoved {
                    step: t,
                    manipulator: m,
                });
            }
            if c.last().copied() != Some(poses.grasp_point(step.pose, m)) {
                return Err(E::TipOffGrasp {
                    step: t,
                    manipulator: m,
                });
            }
            for (k, arm) in mem.arms.iter().enumerate() {
                if !grid.contains(c[k + 1]) {
                    return Err(E::OffGrid {
                        step: t,
                        manipulator: m,
                        joint: k + 1,
                    });
                }
                let Some(di) = arm.shell.find(crate::grid::sub(c[k + 1], c[k])) else {
                    return Err(E::NotInShell {
                        step: t,
                        manipulator: m,
                        arm: k + 1,
                    });
                };
                if !arm.table.clear(grid.index(c[k]), di) {
                    return Err(E::NotClear {
                        step: t,
                        manipulator: m,
                        arm: k + 1,
                    });
                }
            }
            if t > 0 {
                for (j, (a, b)) in path[t - 1].joints[m].iter().zip(c).enumerate() {
                    if cheb(*a, *b) > 1 {
                        return Err(E::Jump {
                            step: t,
                            manipulator: m,
                            joint: j,
                        });
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
