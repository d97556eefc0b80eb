//! Single-manipulator BFA: off-line part (tower), verdict, and real-time part (following).
//!
//! Works on the discrete model only (grid, shells, attitude tables); see [`crate::plan`] for
//! the scene-level driver that builds those from a model and writes a plan.

use std::time::Instant;

use crate::grid::{Grid, Point, cheb};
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
}

/// The planner's answer.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    /// A path: for every step, the grid point of every joint (base first).
    Path(Vec<Vec<Point>>),
    /// No path at this resolution.
    NoPath(NoPath),
}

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

/// The tower outgrew its memory budget.
#[derive(Debug, Clone, PartialEq)]
pub struct TooLarge {
    /// Level that was being built.
    pub level: usize,
    /// Nodes found at that level so far.
    pub nodes: usize,
    /// The budget (bytes).
    pub bytes: u64,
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

/// [`solve`] with a memory budget for the tower (bytes).
pub fn solve_within(
    grid: &Grid,
    arms: Vec<ArmSpace<'_>>,
    start: &[Point],
    goal: &[Point],
    budget_bytes: u64,
    progress: impl FnMut(usize),
) -> Result<(Verdict, Figures), TooLarge> {
    let t0 = Instant::now();
    let tower = match Tower::build(grid, arms, start, budget_bytes, progress) {
        Ok(t) => t,
        Err(BuildError::TooLarge {
            level,
            nodes,
            bytes,
        }) => {
            return Err(TooLarge {
                level,
                nodes,
                bytes,
            });
        }
        Err(BuildError::Start(e)) => {
            let f = Figures {
                offline_seconds: t0.elapsed().as_secs_f64(),
                ..Figures::default()
            };
            return Ok((Verdict::NoPath(NoPath::StartInvalid(e)), f));
        }
    };
    let offline = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let verdict = decide(&tower, goal);
    let figures = Figures {
        offline_seconds: offline,
        realtime_seconds: t1.elapsed().as_secs_f64(),
        nodes_per_level: tower.levels.iter().map(|l| l.len()).collect(),
        edges_per_level: tower.levels.iter().map(|l| l.edges()).collect(),
        tower_bytes: tower.bytes(),
    };
    Ok((verdict, figures))
}

/// Verdict for `goal` on a tower built from the start and, when a path exists, the walk.
pub fn decide(tower: &Tower, goal: &[Point]) -> Verdict {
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
            return Verdict::NoPath(NoPath::Disconnected {
                level,
                start_point: tower.point_of(level, s[level]),
                goal_point: goal[level],
                reachable: tower.levels[level].len(),
                reachable_points,
            });
        }
        Err(e) => return Verdict::NoPath(NoPath::GoalInvalid(e)),
    };
    debug_assert_eq!(s[0], g[0], "level 0 holds one reachable node");
    let steps = tower.follow(s, &g);
    let n = tower.arms();
    let path = steps
        .iter()
        .map(|st| (0..=n).map(|k| tower.point_of(k, st[k])).collect())
        .collect();
    Verdict::Path(path)
}

/// Check that `path` is a valid walk in the discrete configuration graph (DESIGN §2): first
/// and last steps equal `start` and `goal`, every joint moves at most one cell per step, every
/// attitude is in its shell and clear. Returns a description of the first violation.
pub fn check_walk(
    grid: &Grid,
    arms: &[ArmSpace<'_>],
    start: &[Point],
    goal: &[Point],
    path: &[Vec<Point>],
) -> Result<(), String> {
    if path.first().map(Vec::as_slice) != Some(start) {
        return Err("first step is not the start".into());
    }
    if path.last().map(Vec::as_slice) != Some(goal) {
        return Err("last step is not the goal".into());
    }
    for (t, c) in path.iter().enumerate() {
        if c[0] != start[0] {
            return Err(format!("step {t}: base moved"));
        }
        for (k, arm) in arms.iter().enumerate() {
            if !grid.contains(c[k + 1]) {
                return Err(format!("step {t}: joint {} outside the grid", k + 1));
            }
            let d = crate::grid::sub(c[k + 1], c[k]);
            let Some(di) = arm.shell.find(d) else {
                return Err(format!(
                    "step {t}: arm {} offset {d:?} not in its shell",
                    k + 1
                ));
            };
            if !arm.table.clear(grid.index(c[k]), di) {
                return Err(format!("step {t}: arm {} attitude not clear", k + 1));
            }
        }
        if t > 0 {
            for (j, (a, b)) in path[t - 1].iter().zip(c).enumerate() {
                if cheb(*a, *b) > 1 {
                    return Err(format!("step {t}: joint {j} jumps from {a:?} to {b:?}"));
                }
            }
        }
    }
    Ok(())
}
