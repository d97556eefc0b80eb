//! The tip-rooted tower of one manipulator (DESIGN §4): built from the base up
//! ([`TipTower::build`]), configurations mapped to their nodes ([`TipTower::map_config`]),
//! and the walk of every level from a walk of tip nodes ([`TipTower::follow`]). The
//! cooperative planner builds one per manipulator.

use super::follow::expand;
use super::level::{ArmSpace, Level, MapError, check_config};
use super::stack::{BuildError, Stacking, stack};
use crate::grid::{Grid, Point};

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
            let u = nodes[k - 1];
            match lvl
                .nodes_at(x)
                .find(|&c| lvl.members(c).binary_search(&u).is_ok())
            {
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
