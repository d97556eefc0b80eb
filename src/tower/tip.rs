//! The tip-rooted tower of one manipulator (DESIGN §4): built from the base up
//! ([`TipTower::build`]), configurations mapped to their nodes ([`TipTower::map_config`]),
//! and the walk of every level from a walk of tip nodes ([`TipTower::follow`]). The
//! cooperative planner builds one per manipulator.

use super::apart::{Budgets, LevelTest, Placed, StuckLevel, follow_levels};
use super::follow::expand;
use super::level::{ArmSpace, Level, MapError, check_config};
use super::ranged::holding;
use super::stack::{BuildError, Stacking, stack};
use crate::grid::{Grid, Point, sub};

/// The tip-rooted tower of one manipulator (DESIGN §4), the base-rooted
/// [`Tower`](super::Tower) built the other way round: level 0 is the single node at the base,
/// and level `k` is built from level `k-1` by arm `k` with the same four steps (the members of
/// `X` are the level-`(k-1)` nodes at `X + d`, `d` in the shell, whose attitude to `X` is
/// clear; shells are symmetric and a capsule is the same from either end, so the arm's
/// [`AttitudeTable`](crate::clearance::AttitudeTable) serves unchanged). A top-level node
/// `(P, C)` is a connected family of configurations with the base at the base and the tip at
/// `P`; an edge says the tip can step to an adjacent point while the arms below follow. Only
/// the part reachable from the start configuration is built (the argument of
/// [`build_reachable`](super::bulk::build_reachable) holds level by level: a reachable
/// level-`k` node's members are all connected, at level `k-1`, to the start's node).
///
/// Entry points: [`TipTower::build`], [`TipTower::map_config`], [`TipTower::follow`].
pub struct TipTower<'a> {
    /// The grid.
    pub grid: &'a Grid,
    /// Arm `k` (1-based) is `arms[k - 1]`.
    pub arms: Vec<ArmSpace<'a>>,
    /// `levels[k]`: nodes over the positions of joint `k`; `levels[0]` is the base alone and
    /// `levels[N]` is over tip positions.
    pub levels: Vec<Level>,
    /// Grid index of the base.
    pub base: usize,
    /// The start configuration's node at every level.
    pub start_nodes: Vec<u32>,
}

impl<'a> TipTower<'a> {
    /// Build the tower from the base up, restricted to what the start configuration `start`
    /// (grid points of joints 0..=N, base first) reaches. `progress` is called after each
    /// level with the number of levels done.
    pub fn build(
        grid: &'a Grid,
        arms: Vec<ArmSpace<'a>>,
        start: &[Point],
        budget_bytes: u64,
        progress: impl FnMut(usize),
    ) -> Result<TipTower<'a>, BuildError> {
        let (levels, start_nodes) =
            stack(grid, &arms, start, budget_bytes, Stacking::Up, progress)?;
        Ok(TipTower {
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

    /// The top level (over tip positions).
    pub fn top(&self) -> &Level {
        &self.levels[self.arms()]
    }

    /// Map a configuration (joints 0..=N, base first) to its node at every level, bottom-up.
    /// A configuration the start cannot reach maps to `Err(Unreachable { level })`, the lowest
    /// level at which it has no node.
    pub fn map_config(&self, joints: &[Point]) -> Result<Vec<u32>, MapError> {
        let n = self.arms();
        check_config(self.grid, &self.arms, self.base, joints)?;
        let mut nodes = vec![0u32; n + 1];
        for k in 1..=n {
            let x = self.grid.index(joints[k]);
            let lvl = &self.levels[k];
            // A level built inside the joint ranges ([`super::ranged::build_tip`]) keys its
            // nodes by the attitude of the arm above as well (the top level never does).
            let att = (!lvl.node_att.is_empty()).then(|| {
                let d = sub(joints[k], joints[k + 1]);
                self.arms[k].shell.find(d).expect("checked") as u32
            });
            match holding(lvl, x, att, nodes[k - 1]) {
                Some(c) => nodes[k] = c,
                None => return Err(MapError::Unreachable { level: k }),
            }
        }
        Ok(nodes)
    }

    /// The real-time part for one manipulator: given a walk of top-level nodes (consecutive
    /// nodes equal or joined) from `start[N]` to `goal[N]`, and the start and goal node chains
    /// (from [`TipTower::map_config`]), produce the walk of every level from the tip down to
    /// the base. Returns `steps[t][k]` (node of level `k`, base first) and, per step, the index
    /// of the walk step it belongs to (steps that move the arms while the tip holds still
    /// belong to the walk step they follow).
    pub fn follow(&self, walk: &[u32], start: &[u32], goal: &[u32]) -> (Vec<Vec<u32>>, Vec<usize>) {
        let n = self.arms();
        assert_eq!(walk.first(), Some(&start[n]), "walk starts at the start");
        assert_eq!(walk.last(), Some(&goal[n]), "walk ends at the goal");
        let mut steps: Vec<Vec<u32>> = walk.iter().map(|&u| vec![u]).collect();
        let mut origin: Vec<usize> = (0..walk.len()).collect();
        for k in (1..=n).rev() {
            (steps, origin) = expand(
                &self.levels[k],
                &self.levels[k - 1],
                &steps,
                &origin,
                start[k - 1],
                goal[k - 1],
            );
        }
        for s in &mut steps {
            s.reverse();
        }
        (steps, origin)
    }

    /// [`TipTower::follow`] keeping the arms apart (DESIGN §9): the levels are placed from the
    /// tip down ([`follow_levels`](super::apart::follow_levels)), so arm `k` is placed after
    /// arms `k + 1..=N`. `apart(i, joints, p, below, t)` says whether the `i`-th arm placed
    /// (arm `N + 1 - i`) may have its lower end at grid point `p` while the joints above stand
    /// at `joints` (tip first), at step `t` of the walk `below` (whose `origin[t]` is the step
    /// of `walk`). At most `budgets.0` states per level search, and `budgets.1` for the
    /// search of all levels at once where the levelwise following gives up (0: none; see
    /// [`follow_levels`](super::apart::follow_levels)). Returns the walk as
    /// [`TipTower::follow`] does, or where it stopped.
    pub fn follow_apart(
        &self,
        walk: &[u32],
        (start, goal): (&[u32], &[u32]),
        apart: &LevelTest,
        budgets: (usize, usize),
    ) -> Result<(Vec<Vec<u32>>, Vec<usize>), StuckLevel> {
        let n = self.arms();
        assert_eq!(walk.first(), Some(&start[n]), "walk starts at the start");
        assert_eq!(walk.last(), Some(&goal[n]), "walk ends at the goal");
        let placed = Placed {
            nodes: walk.iter().map(|&u| vec![u]).collect(),
            points: walk.iter().map(|&u| vec![self.point_of(n, u)]).collect(),
            origin: (0..walk.len()).collect(),
            below: Vec::new(),
        };
        let levels: Vec<&Level> = self.levels.iter().rev().collect();
        let rev = |c: &[u32]| c.iter().rev().copied().collect::<Vec<u32>>();
        let (s, g) = (rev(start), rev(goal));
        let placed = follow_levels(
            self.grid,
            &levels,
            (&s, &g),
            placed,
            apart,
            Budgets::new(budgets.0, budgets.1),
        )?;
        let steps = placed.nodes.into_iter().map(|c| rev(&c)).collect();
        Ok((steps, placed.origin))
    }

    /// Grid point of node `node` of level `k`.
    pub fn point_of(&self, k: usize, node: u32) -> Point {
        self.grid
            .point(self.levels[k].node_pos[node as usize] as usize)
    }

    /// Bytes used by the levels.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(Level::bytes).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tower::testkit::{free_arms, free_space, spaces};

    /// One arm of length 1 on a strip two points wide, base at (2, 0): the tip positions are
    /// the five points around the base, each one node holding the base, joined where the
    /// points are adjacent; following a tip walk keeps the base where it is.
    #[test]
    fn one_arm_tip_positions_around_the_base() {
        let grid = free_space([5, 2, 1]);
        let (shells, tables) = free_arms(&grid, &[1.0]);
        let start = [[2, 0, 0], [1, 0, 0]];
        let tower = TipTower::build(&grid, spaces(&shells, &tables), &start, u64::MAX, |_| {})
            .expect("the start is clear");
        assert_eq!(tower.levels[0].len(), 1);
        let top = tower.top();
        // Nodes 0..5 at (1,0), (3,0), (1,1), (2,1), (3,1): points 1, 3, 6, 7, 8.
        assert_eq!(top.node_pos, [1, 3, 6, 7, 8]);
        for n in 0..5 {
            assert_eq!(top.members(n), [0]);
        }
        let adj: [&[u32]; 5] = [&[2, 3], &[3, 4], &[0, 3], &[0, 1, 2, 4], &[1, 3]];
        for (n, want) in adj.iter().enumerate() {
            assert_eq!(top.neighbours(n as u32), *want, "node {n}");
        }
        assert_eq!(tower.start_nodes, [0, 0]);
        let goal = tower
            .map_config(&[[2, 0, 0], [3, 0, 0]])
            .expect("reachable");
        assert_eq!(goal, [0, 1]);
        let (steps, origin) = tower.follow(&[0, 3, 1], &tower.start_nodes, &goal);
        assert_eq!(steps, [[0, 0], [0, 3], [0, 1]]);
        assert_eq!(origin, [0, 1, 2]);
        assert_eq!(tower.point_of(1, 3), [2, 1, 0]);
    }

    /// The same arm on a strip one point wide: the tip cannot swing over the base, so the
    /// top level holds the start's tip position alone.
    #[test]
    fn one_arm_on_a_strip_keeps_its_side() {
        let grid = free_space([5, 1, 1]);
        let (shells, tables) = free_arms(&grid, &[1.0]);
        let start = [[2, 0, 0], [3, 0, 0]];
        let tower = TipTower::build(&grid, spaces(&shells, &tables), &start, u64::MAX, |_| {})
            .expect("the start is clear");
        assert_eq!(tower.top().node_pos, [3]);
        assert_eq!(tower.map_config(&start), Ok(vec![0, 0]));
        let left = [[2, 0, 0], [1, 0, 0]];
        assert_eq!(
            tower.map_config(&left),
            Err(MapError::Unreachable { level: 1 })
        );
    }

    /// The arm-apart following of a tip-rooted tower keeps the test at every step: two arms
    /// of two cells from the base (4, 4), the elbow kept at y >= 5 while the tip walks from
    /// (6, 6) to (2, 6); the walk starts and ends at the keyframes, moves every joint by at
    /// most a cell per step and repeats the tip walk in order. A test that refuses every
    /// elbow stops it at the top arm.
    #[test]
    fn the_arm_apart_following_keeps_its_test_from_the_tip_down() {
        let grid = free_space([9, 9, 1]);
        let (shells, tables) = free_arms(&grid, &[2.0, 2.0]);
        let start = [[4, 4, 0], [4, 6, 0], [6, 6, 0]];
        let tower = TipTower::build(&grid, spaces(&shells, &tables), &start, u64::MAX, |_| {})
            .expect("the start is clear");
        let goal = tower
            .map_config(&[[4, 4, 0], [4, 6, 0], [2, 6, 0]])
            .expect("reachable");
        // A shortest walk of top-level nodes (breadth-first).
        let top = tower.top();
        let mut parent = std::collections::HashMap::from([(tower.start_nodes[2], u32::MAX)]);
        let mut queue = std::collections::VecDeque::from([tower.start_nodes[2]]);
        while let Some(u) = queue.pop_front() {
            for &v in top.neighbours(u) {
                if let std::collections::hash_map::Entry::Vacant(e) = parent.entry(v) {
                    e.insert(u);
                    queue.push_back(v);
                }
            }
        }
        let mut walk = vec![goal[2]];
        while parent[walk.last().unwrap()] != u32::MAX {
            walk.push(parent[walk.last().unwrap()]);
        }
        walk.reverse();
        // The elbow is the lower end of the first arm placed (the top arm); the base, the
        // lower end of the second, stays where it is.
        let up = |i: usize, _: &[Point], p: Point, _: &Placed, _: usize| {
            if i != 1 || p[1] >= 5 { Ok(0) } else { Err(7) }
        };
        let (steps, origin) = tower
            .follow_apart(&walk, (&tower.start_nodes, &goal), &up, (1_000_000, 0))
            .expect("the elbow can stay up");
        let chain = |st: &Vec<u32>| -> Vec<Point> {
            st.iter()
                .enumerate()
                .map(|(k, &n)| tower.point_of(k, n))
                .collect()
        };
        assert_eq!(steps.first(), Some(&tower.start_nodes));
        assert_eq!(steps.last(), Some(&goal));
        for (t, st) in steps.iter().enumerate() {
            let c = chain(st);
            assert!(c[1][1] >= 5, "step {t}: elbow at {:?}", c[1]);
            assert_eq!(st[2], walk[origin[t]], "step {t}: the tip follows the walk");
            if t > 0 {
                let prev = chain(&steps[t - 1]);
                assert!(
                    c.iter()
                        .zip(&prev)
                        .all(|(a, b)| crate::grid::cheb(*a, *b) <= 1)
                );
                assert!(origin[t] == origin[t - 1] || origin[t] == origin[t - 1] + 1);
            }
        }
        assert_eq!(*origin.last().unwrap(), walk.len() - 1);
        let never = |_: usize, _: &[Point], _: Point, _: &Placed, _: usize| Err(7);
        let stuck = tower
            .follow_apart(&walk, (&tower.start_nodes, &goal), &never, (1_000_000, 0))
            .expect_err("no elbow is allowed");
        assert_eq!((stuck.i, stuck.stuck.step, stuck.origin), (1, 0, 0));
        assert_eq!(stuck.stuck.blocked_by, [7]);
    }
}
