//! The joint search of an arm-apart following (DESIGN §9): every level still to place, searched
//! at once, where the level-by-level following ([`follow_levels`](super::apart::follow_levels))
//! gave up.
//!
//! A state is `(t, [u_1, ..., u_K])`: step `t` of the fixed walk below and one node per new
//! level, `u_1` a member of the walk's node at `t` and every `u_j` a member of `u_(j-1)` (one
//! configuration of the arms still to place). A move changes `t` by at most one and every
//! node to itself or a joined node: exactly one move of the discrete configuration graph of
//! DESIGN §2, with the walk below held to its course. A state is allowed when the caller's
//! test passes for every new level, each against the fixed arms and the new arms below it.
//! The search is the A* of [`expand_apart`](super::apart::expand_apart) over these states,
//! so it finds a walk of all new levels whenever one exists over the walk below, or, run out of
//! states within its budget, proves that none exists. Over the base's walk (one fixed base),
//! that is every arm-apart path of the manipulator: the exhaustive answer on a small chain.
//! Its states grow as the product of the levels' sizes, so the following only asks it for a
//! few levels ([`JOINT_LEVELS`]), a bounded number of states ([`JOINT_BUDGET`]) and of tests
//! ([`JOINT_TESTS_PER_STATE`] times that).

use super::apart::{Placed, STEP, Search, Stuck, extend, search};
use super::level::Level;
use crate::grid::{Grid, Point, cheb};

/// The most levels [`expand_joint`] searches at once.
pub const JOINT_LEVELS: usize = 6;

/// The most states the following's joint search expands.
pub const JOINT_BUDGET: usize = 100_000;

/// The most tests a joint search asks of the caller, over all its moves, per state of its
/// budget: a state's moves grow as the product of the levels' neighbours (26 a joint in
/// space), so the state budget alone does not bound its time (`spatial_6arms` with
/// `--arm-margin 0.5`: 2.3 s in all with this, minutes without). Past it the search stops as
/// if at its budget (no proof).
pub const JOINT_TESTS_PER_STATE: usize = 10;

/// The nodes of a joint search's new levels, lowest first (entries past the levels unused, 0).
type Nodes = [u32; JOINT_LEVELS];

/// The test of [`expand_joint`]: the new level (0-based, lowest first), the step of the walk
/// below, the joints of the new levels below it, its joint's grid point;
/// `Ok(cost)` (at most [`STEP`] counts) or `Err(arm in the way)`, as
/// [`ApartTest`](super::apart::ApartTest).
pub type JointTest<'a> = dyn Fn(usize, usize, &[Point], Point) -> Result<usize, usize> + 'a;

/// What the moves and prices of a joint search read.
struct Joint<'a> {
    grid: &'a Grid,
    /// The walk's level, then the new levels.
    levels: &'a [&'a Level],
    placed: &'a Placed,
    apart: &'a JointTest<'a>,
    /// Tests asked so far, and the most it may ask.
    tests: std::cell::Cell<usize>,
    max_tests: usize,
}

impl Joint<'_> {
    /// The number of new levels.
    fn k(&self) -> usize {
        self.levels.len() - 1
    }

    /// The grid point of node `u` of new level `j`.
    fn point(&self, j: usize, u: u32) -> Point {
        self.grid
            .point(self.levels[j + 1].node_pos[u as usize] as usize)
    }

    /// The nodes new level `j` may take below state `cur` at step `t`: the members of the
    /// walk's node (`j = 0`) or of the new level below's node.
    fn owners(&self, t: usize, cur: &Nodes, j: usize) -> &[u32] {
        match j {
            0 => self.levels[0].members(*self.placed.nodes[t].last().expect("non-empty step")),
            j => self.levels[j].members(cur[j - 1]),
        }
    }

    /// The states at step `t` one move from `from`, every level tested as it is placed
    /// (`cur`, `pts`: the nodes and joints placed so far, levels `0..j`).
    fn moves(
        &self,
        t: usize,
        from: &Nodes,
        (j, cur, pts): (usize, &mut Nodes, &mut Vec<Point>),
        out: &mut Vec<(usize, Nodes)>,
    ) {
        if j == self.k() {
            out.push((t, *cur));
            return;
        }
        let (lvl, owners) = (self.levels[j + 1], self.owners(t, cur, j));
        for w in std::iter::once(from[j]).chain(lvl.neighbours(from[j]).iter().copied()) {
            if owners.binary_search(&w).is_err() {
                continue;
            }
            if self.tests.get() >= self.max_tests {
                return;
            }
            self.tests.set(self.tests.get() + 1);
            let p = self.point(j, w);
            if (self.apart)(j, t, pts, p).is_err() {
                continue;
            }
            cur[j] = w;
            pts.push(p);
            self.moves(t, from, (j + 1, cur, pts), out);
            pts.pop();
        }
    }

    /// The price of state `(t, s)`: the largest of its levels' costs, or the first arm in the
    /// way (a state not in the configuration graph: `s` not a chain of members).
    fn price(&self, t: usize, s: &Nodes) -> Result<usize, usize> {
        let mut pts = Vec::with_capacity(self.k());
        let mut worst = 0;
        for j in 0..self.k() {
            if self.owners(t, s, j).binary_search(&s[j]).is_err() {
                return Err(usize::MAX);
            }
            let p = self.point(j, s[j]);
            worst = worst.max((self.apart)(j, t, &pts, p)?);
            pts.push(p);
        }
        Ok(worst.min(STEP))
    }
}

/// Every level of `levels[1..]` at once over the walk `placed` of `levels[0]`, from the nodes
/// `start` to `goal` (one per new level, lowest first), keeping `apart` at every state; at
/// most `budget` states expanded and [`JOINT_TESTS_PER_STATE`] times that many tests asked.
/// The walk found is `placed` with the new levels, or where the search got furthest
/// (`budget` set when it stopped at either limit: not exhausted).
pub(crate) fn expand_joint(
    grid: &Grid,
    levels: &[&Level],
    placed: &Placed,
    (start, goal): (&[u32], &[u32]),
    apart: &JointTest,
    budget: usize,
) -> Result<Placed, Stuck> {
    let k = levels.len() - 1;
    assert!(
        (1..=JOINT_LEVELS).contains(&k) && start.len() == k && goal.len() == k,
        "one start and goal node per new level, at most {JOINT_LEVELS} levels"
    );
    let fill = |nodes: &[u32]| {
        let mut s = [0; JOINT_LEVELS];
        s[..k].copy_from_slice(nodes);
        s
    };
    let joint = Joint {
        grid,
        levels,
        placed,
        apart,
        tests: std::cell::Cell::new(0),
        max_tests: budget.saturating_mul(JOINT_TESTS_PER_STATE),
    };
    let last = placed.nodes.len() - 1;
    let goal_points: Vec<Point> = (0..k).map(|j| joint.point(j, goal[j])).collect();
    let states = search(
        Search {
            last,
            start: fill(start),
            goal: fill(goal),
            budget,
        },
        |t, s| {
            let c = (0..k)
                .map(|j| cheb(joint.point(j, s[j]), goal_points[j]))
                .max()
                .unwrap_or(0) as usize;
            STEP * (last - t).max(c)
        },
        |t, s, out| {
            let mut cur = [0; JOINT_LEVELS];
            let mut pts = Vec::with_capacity(k);
            joint.moves(t, &s, (0, &mut cur, &mut pts), out);
            if t < last {
                joint.moves(t + 1, &s, (0, &mut cur, &mut pts), out);
            }
        },
        |t, s| joint.price(t, &s),
    )
    .map_err(|mut stuck| {
        // Out of tests, the moves stopped coming: not exhausted.
        stuck.budget |= joint.tests.get() >= joint.max_tests;
        stuck
    })?;
    Ok(extend(placed, &states, |s| {
        (0..k).map(|j| (s[j], joint.point(j, s[j]))).collect()
    }))
}
