//! The base-rooted tower of one manipulator with a fixed base (DESIGN §3): built from the top
//! level down ([`Tower::build`]), configurations mapped to their nodes
//! ([`Tower::map_config`]), and the walk of every level from a feasible verdict
//! ([`Tower::follow`]).

use super::apart::{ApartTest, Budgets, Placed, Stuck, follow_levels};
use super::follow::expand;
use super::level::{ArmSpace, Level, MapError, check_config};
use super::ranged::holding;
use super::stack::{BuildError, Stacking, stack};
use crate::grid::{Grid, Point, sub};

/// Where an arm-apart following ([`Tower::follow_apart`]) stopped: arm `arm` (1-based) found
/// no way with joints `0..arm` at `joints` (grid points, the step where it got furthest).
#[derive(Debug, Clone, PartialEq)]
pub struct StuckArm {
    pub arm: usize,
    pub joints: Vec<Point>,
    pub stuck: Stuck,
    /// The joint search of every arm at once ran out of states: no arm-apart walk exists on
    /// this tower (see [`super::StuckLevel::exhaustive`]).
    pub exhaustive: bool,
}

/// The tower of one manipulator: `levels[k]` for `k = 0..=N`.
pub struct Tower<'a> {
    /// The grid.
    pub grid: &'a Grid,
    /// Arm `k` (1-based in the paper) is `arms[k - 1]`.
    pub arms: Vec<ArmSpace<'a>>,
    /// The levels, 0 (base) to N (top).
    pub levels: Vec<Level>,
    /// Grid index of the base.
    pub base: usize,
    /// The start configuration's node at every level.
    pub start_nodes: Vec<u32>,
}

impl<'a> Tower<'a> {
    /// Build the tower, restricted to what is reachable from the start configuration
    /// `start` (grid points of joints 0..=N, base first). `progress` is called after each
    /// level with the number of levels done. Fails with the start's [`MapError`] when the
    /// start configuration has no node.
    pub fn build(
        grid: &'a Grid,
        arms: Vec<ArmSpace<'a>>,
        start: &[Point],
        budget_bytes: u64,
        progress: impl FnMut(usize),
    ) -> Result<Tower<'a>, BuildError> {
        let (levels, start_nodes) =
            stack(grid, &arms, start, budget_bytes, Stacking::Down, progress)?;
        Ok(Tower {
            grid,
            arms,
            levels,
            base: grid.index(start[0]),
            start_nodes,
        })
    }

    /// Number of arms.
    pub fn arms(&self) -> usize {
        self.arms.len()
    }

    /// Map a configuration (grid points of joints 0..=N, base first) to its node at every
    /// level, `nodes[k]` for `k = 0..=N`. The tower holds only what the start reaches, so a
    /// configuration that the start cannot reach maps to `Err(Unreachable { level })`, the
    /// highest level at which it has no node.
    pub fn map_config(&self, joints: &[Point]) -> Result<Vec<u32>, MapError> {
        let n = self.arms();
        check_config(self.grid, &self.arms, self.base, joints)?;
        let mut nodes = vec![0u32; n + 1];
        nodes[n] = self.grid.index(joints[n]) as u32;
        for k in (1..=n).rev() {
            let x = self.grid.index(joints[k - 1]);
            let lvl = &self.levels[k - 1];
            let u = nodes[k];
            // A level that carries attitudes ([`super::ranged`]) keys its nodes by the arm
            // below as well (level 0 never does).
            let att = (!lvl.node_att.is_empty()).then(|| {
                let d = sub(joints[k - 1], joints[k - 2]);
                self.arms[k - 2].shell.find(d).expect("checked") as u32
            });
            match holding(lvl, x, att, u) {
                Some(c) => nodes[k - 1] = c,
                None => return Err(MapError::Unreachable { level: k - 1 }),
            }
        }
        Ok(nodes)
    }

    /// The real-time part: given start and goal node chains (from [`Tower::map_config`]) with
    /// `start[0] == goal[0]`, produce the walk of every level from base to top. Returns the
    /// configuration at every step as the node of each level, `steps[t][k]`.
    ///
    /// Precondition: `start[0] == goal[0]` (the verdict is "path exists").
    pub fn follow(&self, start: &[u32], goal: &[u32]) -> Vec<Vec<u32>> {
        assert_eq!(start[0], goal[0], "follow needs a feasible verdict");
        let n = self.arms();
        let mut steps: Vec<Vec<u32>> = vec![vec![start[0]]];
        let mut origin = vec![0usize];
        for k in 1..=n {
            (steps, origin) = expand(
                &self.levels[k - 1],
                &self.levels[k],
                &steps,
                &origin,
                start[k],
                goal[k],
            );
        }
        steps
    }

    /// [`Tower::follow`] keeping the arms apart (DESIGN §9): arm `k` is placed after arms
    /// `1..k`, and `apart(k, joints, p)` says whether it may have its end at grid point `p`
    /// while joints `0..k` stand at `joints`, `progress` (0 to 1) of the way along the walk
    /// below (`Ok(cost)`: apart, `cost` up to
    /// [`super::apart::STEP`] for a tight pass; `Err(arm)`: the arm in its way). Each
    /// level is searched exhaustively for the given walk below it (at most `budgets.states`
    /// states), so a level fails only when the walk below leaves it no way; then the level
    /// below walks again together with it (both searched at once), and the following
    /// backtracks (at most `budgets.backtracks` times). Where that gives up on a chain of at
    /// most [`super::JOINT_LEVELS`] arms, all arms are searched at once (at most
    /// `budgets.joint` states; 0: not at all), which finds a walk whenever one
    /// exists. Returns the walk as [`Tower::follow`] does, or the arm that could not be placed,
    /// why, and the joints below it at the step where it stopped ([`StuckArm::exhaustive`]
    /// when the search of all arms proved that there is no walk).
    pub fn follow_apart(
        &self,
        start: &[u32],
        goal: &[u32],
        apart: &ApartTest,
        budgets: Budgets,
    ) -> Result<Vec<Vec<u32>>, StuckArm> {
        assert_eq!(start[0], goal[0], "follow needs a feasible verdict");
        let placed = Placed {
            nodes: vec![vec![start[0]]],
            points: vec![vec![self.point_of(0, start[0])]],
            origin: vec![0],
            below: Vec::new(),
        };
        let levels: Vec<&Level> = self.levels.iter().collect();
        let test = |k: usize, joints: &[Point], p: Point, below: &Placed, t: usize| {
            apart(
                k,
                joints,
                p,
                t as f64 / (below.nodes.len() - 1).max(1) as f64,
            )
        };
        follow_levels(self.grid, &levels, (start, goal), placed, &test, budgets)
            .map(|p| p.nodes)
            .map_err(|s| StuckArm {
                arm: s.i,
                joints: s.joints,
                stuck: s.stuck,
                exhaustive: s.exhaustive,
            })
    }

    /// Grid point of node `node` of level `k`.
    pub fn point_of(&self, k: usize, node: u32) -> Point {
        self.grid
            .point(self.levels[k].node_pos[node as usize] as usize)
    }

    /// Bytes used by the levels (clearance tables not included).
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(Level::bytes).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tower::testkit::{free_arms, free_space, spaces};

    /// One arm of length 1 on a strip one point wide, base in the middle: the tip can be
    /// left or right of the base but cannot swing from one side to the other, so the base
    /// holds two components of which the tower keeps the start's.
    #[test]
    fn on_a_strip_the_arm_cannot_swing_over() {
        let grid = free_space([5, 1, 1]);
        let (shells, tables) = free_arms(&grid, &[1.0]);
        let start = [[2, 0, 0], [1, 0, 0]];
        let tower = Tower::build(&grid, spaces(&shells, &tables), &start, u64::MAX, |_| {})
            .expect("the start is clear");
        assert_eq!(tower.levels[1].len(), 5, "the top holds every point");
        assert_eq!(tower.levels[1].neighbours(2), [1, 3]);
        let base = &tower.levels[0];
        assert_eq!((base.len(), base.node_pos[0]), (1, 2));
        assert_eq!(base.members(0), [1], "the left tip only");
        assert_eq!(tower.start_nodes, [0, 1]);
        assert_eq!(tower.map_config(&start), Ok(vec![0, 1]));
        let right = [[2, 0, 0], [3, 0, 0]];
        assert_eq!(
            tower.map_config(&right),
            Err(MapError::Unreachable { level: 0 })
        );
    }

    /// The same arm on a strip two points wide swings over the row above the base: one
    /// node at the base holding the five tip positions around it, and following from the
    /// left to the right goes through the point above the base (the only point next to both).
    #[test]
    fn on_a_wider_strip_the_arm_swings_over_the_top() {
        let grid = free_space([5, 2, 1]);
        let (shells, tables) = free_arms(&grid, &[1.0]);
        let start = [[2, 0, 0], [1, 0, 0]];
        let tower = Tower::build(&grid, spaces(&shells, &tables), &start, u64::MAX, |_| {})
            .expect("the start is clear");
        let base = &tower.levels[0];
        // (1,0), (3,0), (1,1), (2,1), (3,1) are points 1, 3, 6, 7, 8.
        assert_eq!(base.len(), 1);
        assert_eq!(base.members(0), [1, 3, 6, 7, 8]);
        let goal = tower
            .map_config(&[[2, 0, 0], [3, 0, 0]])
            .expect("reachable");
        assert_eq!(goal, [0, 3]);
        assert_eq!(
            tower.follow(&tower.start_nodes, &goal),
            [[0, 1], [0, 7], [0, 3]]
        );
        assert_eq!(tower.point_of(1, 7), [2, 1, 0]);
    }

    /// Two arms of length 1 on a strip one point wide, base in the middle: joint 1 left or
    /// right of the base, the tip left or right of joint 1; from the start (left, left) the
    /// tip cannot fold back over joint 1, nor joint 1 swing over the base.
    #[test]
    fn two_arms_on_a_strip_keep_to_the_start() {
        let grid = free_space([7, 1, 1]);
        let (shells, tables) = free_arms(&grid, &[1.0, 1.0]);
        let start = [[3, 0, 0], [2, 0, 0], [1, 0, 0]];
        let tower = Tower::build(&grid, spaces(&shells, &tables), &start, u64::MAX, |_| {})
            .expect("the start is clear");
        let mid = &tower.levels[1];
        assert_eq!((mid.len(), mid.node_pos[0]), (1, 2));
        assert_eq!(mid.members(0), [1]);
        assert_eq!(tower.levels[0].members(0), [0]);
        assert_eq!(tower.map_config(&start), Ok(vec![0, 0, 1]));
        let folded = [[3, 0, 0], [2, 0, 0], [3, 0, 0]];
        assert_eq!(
            tower.map_config(&folded),
            Err(MapError::Unreachable { level: 1 })
        );
        let over = [[3, 0, 0], [4, 0, 0], [5, 0, 0]];
        assert_eq!(
            tower.map_config(&over),
            Err(MapError::Unreachable { level: 1 })
        );
        assert_eq!(
            tower.bytes(),
            tower.levels.iter().map(Level::bytes).sum::<usize>()
        );
    }
}
