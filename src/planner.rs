//! Single-manipulator BFA: off-line part (tower), verdict, and real-time part (following).
//!
//! Works on the discrete model only (grid, shells, attitude tables); see [`crate::plan`] for
//! the scene-level driver that builds those from a model and writes a plan.
//!
//! Entry points: [`solve`] / [`solve_within`] (build the tower, then [`decide`]), [`decide`]
//! (the verdict for a goal on a built tower), [`solve_following`] / [`decide_following`] (the
//! same with the real-time part given, e.g. the arm-apart following), [`check_walk`] (a path's validity, for tests;
//! its error is [`WalkError`]).

use std::time::Instant;

use crate::grid::{Grid, Point, cheb};
use crate::tower::ranged::{self, Bends};
use crate::tower::{ArmSpace, BuildError, MapError, Tower};

/// Why there is no path.
#[derive(Debug, Clone, PartialEq)]
pub enum NoPath {
    /// The start configuration has no node (a clear attitude is missing, or it lies off grid).
    StartInvalid(MapError),
    /// The goal configuration has no node.
    GoalInvalid(MapError),
    /// Start and goal fall into different components at `level`: joint `level` (0 = base)
    /// cannot get from `start_point` to `goal_point` while the arms above it follow.
    /// `reachable` counts the level's nodes reachable from the start.
    Disconnected {
        level: usize,
        start_point: Point,
        goal_point: Point,
        reachable: usize,
        /// Grid points of the nodes reachable from the start at every level `0..=N`
        /// (the paper's n-reachable sets), for review.
        reachable_points: Vec<Vec<Point>>,
    },
    /// The obstacles alone allow a path, but none stays inside the joint ranges: start and
    /// goal map to different base nodes of the tower inside the ranges
    /// ([`crate::tower::ranged`]), which is exact on the grid.
    OutsideRanges,
}

/// The planner's answer: `Path` gives, for every step, the grid point of every joint (base
/// first); `NoPath` says why there is none at this resolution.
pub type Verdict = crate::verdict::Verdict<Vec<Point>, NoPath>;

/// Measured figures of one run.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Figures {
    /// Seconds spent building the tower (off-line part).
    pub offline_seconds: f64,
    /// Seconds spent mapping keyframes and following (real-time part).
    pub realtime_seconds: f64,
    /// Nodes per level, 0 (base) to N (top).
    pub nodes_per_level: Vec<usize>,
    /// Edges per level.
    pub edges_per_level: Vec<usize>,
    /// Bytes held by the tower's levels.
    pub tower_bytes: usize,
}

/// Run BFA on one manipulator. `start` and `goal` are the joints' grid points, base first.
/// No memory limit; see [`solve_within`].
pub fn solve(
    grid: &Grid,
    arms: Vec<ArmSpace<'_>>,
    start: &[Point],
    goal: &[Point],
    progress: impl FnMut(usize),
) -> (Verdict, Figures) {
    solve_within(grid, arms, start, goal, u64::MAX, progress).expect("no budget")
}

/// [`solve`] with a memory budget for the tower (bytes). The error is always
/// [`BuildError::TooLarge`] (the tower outgrew the budget); a start without a node is the
/// verdict [`NoPath::StartInvalid`].
pub fn solve_within(
    grid: &Grid,
    arms: Vec<ArmSpace<'_>>,
    start: &[Point],
    goal: &[Point],
    budget_bytes: u64,
    progress: impl FnMut(usize),
) -> Result<(Verdict, Figures), BuildError> {
    let (verdict, figures) = solve_following(
        grid,
        arms,
        start,
        goal,
        budget_bytes,
        progress,
        plain_follow,
    )?;
    let Ok(verdict) = verdict;
    Ok((verdict, figures))
}

/// [`solve_within`] with the real-time part given: `follow(tower, start, goal)` walks a
/// feasible verdict (start and goal node chains with one base node, as
/// [`Tower::follow`] does) or says why it found no walk it accepts (`E`, for example
/// [`crate::tower::StuckArm`] when the arms cannot be kept apart). Its error is then the
/// inner `Err`: the obstacles allow a path, but the walk was refused.
pub fn solve_following<E>(
    grid: &Grid,
    arms: Vec<ArmSpace<'_>>,
    start: &[Point],
    goal: &[Point],
    budget_bytes: u64,
    progress: impl FnMut(usize),
    follow: impl FnOnce(&Tower, &[u32], &[u32]) -> Result<Vec<Vec<u32>>, E>,
) -> Result<(Result<Verdict, E>, Figures), BuildError> {
    let t0 = Instant::now();
    let tower = match Tower::build(grid, arms, start, budget_bytes, progress) {
        Ok(t) => t,
        Err(e) => return start_invalid(e, t0),
    };
    let offline = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let verdict = decide_following(&tower, goal, follow);
    Ok((verdict, figures(&tower, offline, t1)))
}

/// A tower build's error as the outcome of a solve: a start without a node is the verdict
/// [`NoPath::StartInvalid`] (`t0` when the build began); any other error stays one.
fn start_invalid<E>(
    e: BuildError,
    t0: Instant,
) -> Result<(Result<Verdict, E>, Figures), BuildError> {
    let BuildError::Start(e) = e else {
        return Err(e);
    };
    let f = Figures {
        offline_seconds: t0.elapsed().as_secs_f64(),
        ..Figures::default()
    };
    Ok((Ok(Verdict::NoPath(NoPath::StartInvalid(e))), f))
}

/// The figures of a solve on `tower`: `offline` seconds to build it, the real-time part since `t1`.
fn figures(tower: &Tower, offline: f64, t1: Instant) -> Figures {
    Figures {
        offline_seconds: offline,
        realtime_seconds: t1.elapsed().as_secs_f64(),
        nodes_per_level: tower.levels.iter().map(|l| l.len()).collect(),
        edges_per_level: tower.levels.iter().map(|l| l.edges()).collect(),
        tower_bytes: tower.bytes(),
    }
}

/// [`solve_following`] inside the joint ranges `bends`: the tower over (point, attitude) pairs
/// at limited joints ([`crate::tower::ranged`]), whose verdict is exact with the ranges; a
/// start or goal outside a range on the grid is [`MapError::OutOfRange`].
pub fn solve_ranged<E>(
    grid: &Grid,
    arms: Vec<ArmSpace<'_>>,
    bends: &Bends,
    (start, goal): (&[Point], &[Point]),
    budget_bytes: u64,
    follow: impl FnOnce(&Tower, &[u32], &[u32]) -> Result<Vec<Vec<u32>>, E>,
) -> Result<(Result<Verdict, E>, Figures), BuildError> {
    let t0 = Instant::now();
    // A goal outside a range on the grid needs no tower (where the start is valid; an invalid
    // start is the build's to name).
    let inside = |c: &[Point]| ranged::check_inside(grid, &arms, bends, start[0], c);
    if inside(start).is_ok()
        && let Err(e) = inside(goal)
    {
        let f = Figures {
            offline_seconds: t0.elapsed().as_secs_f64(),
            ..Figures::default()
        };
        return Ok((Ok(Verdict::NoPath(NoPath::GoalInvalid(e))), f));
    }
    let tower = match ranged::build(grid, arms, bends, start, budget_bytes, |_| {}) {
        Ok(t) => t,
        Err(e) => return start_invalid(e, t0),
    };
    let offline = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    // The goal is valid inside the ranges (checked above, the start being valid).
    let verdict = match tower.map_config(goal) {
        // A valid goal the start's part of the tower does not hold.
        Err(MapError::Unreachable { .. }) => Ok(Verdict::NoPath(NoPath::OutsideRanges)),
        Err(e) => Ok(Verdict::NoPath(NoPath::GoalInvalid(e))),
        Ok(g) if g[0] != tower.start_nodes[0] => Ok(Verdict::NoPath(NoPath::OutsideRanges)),
        Ok(g) => follow(&tower, &tower.start_nodes, &g).map(|steps| {
            let n = tower.arms();
            Verdict::Path(
                steps
                    .iter()
                    .map(|st| (0..=n).map(|k| tower.point_of(k, st[k])).collect())
                    .collect(),
            )
        }),
    };
    Ok((verdict, figures(&tower, offline, t1)))
}

/// Verdict for `goal` on a tower built from the start and, when a path exists, the walk.
pub fn decide(tower: &Tower, goal: &[Point]) -> Verdict {
    let Ok(verdict) = decide_following(tower, goal, plain_follow);
    verdict
}

/// The paper's following ([`Tower::follow`]), which never refuses a walk.
fn plain_follow(
    tower: &Tower,
    start: &[u32],
    goal: &[u32],
) -> Result<Vec<Vec<u32>>, std::convert::Infallible> {
    Ok(tower.follow(start, goal))
}

/// [`decide`] with the real-time part given (see [`solve_following`]).
pub fn decide_following<E>(
    tower: &Tower,
    goal: &[Point],
    follow: impl FnOnce(&Tower, &[u32], &[u32]) -> Result<Vec<Vec<u32>>, E>,
) -> Result<Verdict, E> {
    let s = &tower.start_nodes;
    let g = match tower.map_config(goal) {
        Ok(g) => g,
        Err(MapError::Unreachable { level }) => {
            let n = tower.arms();
            let reachable_points: Vec<Vec<Point>> = (0..=n)
                .map(|k| {
                    let mut v: Vec<Point> = (0..tower.levels[k].len() as u32)
                        .map(|i| tower.point_of(k, i))
                        .collect();
                    v.dedup(); // nodes are grouped by point
                    v
                })
                .collect();
            return Ok(Verdict::NoPath(NoPath::Disconnected {
                level,
                start_point: tower.point_of(level, s[level]),
                goal_point: goal[level],
                reachable: tower.levels[level].len(),
                reachable_points,
            }));
        }
        Err(e) => return Ok(Verdict::NoPath(NoPath::GoalInvalid(e))),
    };
    debug_assert_eq!(s[0], g[0], "level 0 holds one reachable node");
    let steps = follow(tower, s, &g)?;
    let n = tower.arms();
    let path = steps
        .iter()
        .map(|st| (0..=n).map(|k| tower.point_of(k, st[k])).collect())
        .collect();
    Ok(Verdict::Path(path))
}

/// The first way a path breaks the rules of a walk ([`check_walk`]). Steps count from 0;
/// joints from 0 (the base); arms from 1 (arm `k` joins joints `k - 1` and `k`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WalkError {
    /// The path does not begin at the start configuration (or is empty).
    #[error("first step is not the start")]
    NotAtStart,
    /// The path does not end at the goal configuration.
    #[error("last step is not the goal")]
    NotAtGoal,
    /// The base is not where the start has it.
    #[error("step {step}: base moved")]
    BaseMoved { step: usize },
    /// A joint lies outside the grid.
    #[error("step {step}: joint {joint} outside the grid")]
    OutsideGrid { step: usize, joint: usize },
    /// An arm's offset is not in its shell.
    #[error("step {step}: arm {arm} offset {offset:?} not in its shell")]
    NotInShell {
        step: usize,
        arm: usize,
        offset: Point,
    },
    /// An arm's attitude is not clear.
    #[error("step {step}: arm {arm} attitude not clear")]
    NotClear { step: usize, arm: usize },
    /// A joint moves more than one cell (Chebyshev) from the step before.
    #[error("step {step}: joint {joint} jumps from {from:?} to {to:?}")]
    Jump {
        step: usize,
        joint: usize,
        from: Point,
        to: Point,
    },
}

/// Check that `path` is a valid walk in the discrete configuration graph (DESIGN §2): first
/// and last steps equal `start` and `goal`, every joint moves at most one cell per step, every
/// attitude is in its shell and clear. Returns the first violation.
pub fn check_walk(
    grid: &Grid,
    arms: &[ArmSpace<'_>],
    start: &[Point],
    goal: &[Point],
    path: &[Vec<Point>],
) -> Result<(), WalkError> {
    if path.first().map(Vec::as_slice) != Some(start) {
        return Err(WalkError::NotAtStart);
    }
    if path.last().map(Vec::as_slice) != Some(goal) {
        return Err(WalkError::NotAtGoal);
    }
    for (t, c) in path.iter().enumerate() {
        if c[0] != start[0] {
            return Err(WalkError::BaseMoved { step: t });
        }
        for (k, arm) in arms.iter().enumerate() {
            if !grid.contains(c[k + 1]) {
                return Err(WalkError::OutsideGrid {
                    step: t,
                    joint: k + 1,
                });
            }
            let d = crate::grid::sub(c[k + 1], c[k]);
            let Some(di) = arm.shell.find(d) else {
                return Err(WalkError::NotInShell {
                    step: t,
                    arm: k + 1,
                    offset: d,
                });
            };
            if !arm.table.clear(grid.index(c[k]), di) {
                return Err(WalkError::NotClear {
                    step: t,
                    arm: k + 1,
                });
            }
        }
        if t > 0 {
            for (j, (a, b)) in path[t - 1].iter().zip(c).enumerate() {
                if cheb(*a, *b) > 1 {
                    return Err(WalkError::Jump {
                        step: t,
                        joint: j,
                        from: *a,
                        to: *b,
                    });
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tower::testkit::{free_arms, free_space, spaces};

    /// One arm of 2 cells on a free 9 x 5 planar grid: `check` gets the grid and a maker of
    /// the arm list.
    fn one_arm(check: impl for<'a> FnOnce(&'a Grid, &dyn Fn() -> Vec<ArmSpace<'a>>)) {
        let grid = free_space([9, 5, 1]);
        let (shells, tables) = free_arms(&grid, &[2.0]);
        let arms = || spaces(&shells, &tables);
        check(&grid, &arms);
    }

    #[test]
    fn a_free_half_turn_is_a_valid_walk() {
        one_arm(|grid, arms| {
            let start = [[4, 2, 0], [6, 2, 0]];
            let goal = [[4, 2, 0], [2, 2, 0]];
            let (v, f) = solve(grid, arms(), &start, &goal, |_| {});
            let Verdict::Path(path) = v else {
                panic!("expected a path, got {v:?}");
            };
            assert_eq!(check_walk(grid, &arms(), &start, &goal, &path), Ok(()));
            assert_eq!(f.nodes_per_level.len(), 2);
        });
    }

    #[test]
    fn a_tower_over_budget_is_the_towers_too_large_error() {
        one_arm(|grid, arms| {
            let start = [[4, 2, 0], [6, 2, 0]];
            let e = solve_within(grid, arms(), &start, &start, 1, |_| {}).unwrap_err();
            assert!(matches!(e, BuildError::TooLarge { level: 0, .. }), "{e:?}");
        });
    }

    #[test]
    fn check_walk_names_the_first_jump() {
        one_arm(|grid, arms| {
            let start = vec![[4, 2, 0], [6, 2, 0]];
            let goal = vec![[4, 2, 0], [2, 2, 0]];
            let e = check_walk(grid, &arms(), &start, &goal, &[start.clone(), goal.clone()]);
            assert_eq!(
                e,
                Err(WalkError::Jump {
                    step: 1,
                    joint: 1,
                    from: [6, 2, 0],
                    to: [2, 2, 0]
                })
            );
            assert_eq!(
                e.unwrap_err().to_string(),
                "step 1: joint 1 jumps from [6, 2, 0] to [2, 2, 0]"
            );
            let off = vec![[4, 2, 0], [5, 2, 0]];
            let e = check_walk(
                grid,
                &arms(),
                &start,
                &start,
                &[start.clone(), off, start.clone()],
            );
            assert_eq!(
                e.unwrap_err().to_string(),
                "step 1: arm 1 offset [1, 0, 0] not in its shell"
            );
        });
    }

    /// The messages read as the `String` errors they replaced did.
    #[test]
    fn walk_error_messages_are_unchanged() {
        let cases = [
            (WalkError::NotAtStart, "first step is not the start"),
            (WalkError::NotAtGoal, "last step is not the goal"),
            (WalkError::BaseMoved { step: 3 }, "step 3: base moved"),
            (
                WalkError::OutsideGrid { step: 3, joint: 2 },
                "step 3: joint 2 outside the grid",
            ),
            (
                WalkError::NotClear { step: 3, arm: 2 },
                "step 3: arm 2 attitude not clear",
            ),
        ];
        for (e, text) in cases {
            assert_eq!(e.to_string(), text);
        }
    }
}
