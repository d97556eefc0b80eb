//! The base-rooted tower of one manipulator with a fixed base (DESIGN §3): built from the top
//! level down ([`Tower::build`]), configurations mapped to their nodes
//! ([`Tower::map_config`]), and the walk of every level from a feasible verdict
//! ([`Tower::follow`]).

use super::follow::expand;
use super::level::{ArmSpace, Level, MapError, check_config};
use super::stack::{BuildError, Stacking, stack};
use crate::grid::{Grid, Point};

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
            match lvl
                .nodes_at(x)
                .find(|&c| lvl.members(c).binary_search(&u).is_ok())
            {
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
