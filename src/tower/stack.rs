//! Stacking a tower: the start checks and the level loop shared by
//! [`Tower::build`](super::Tower::build) (top down) and
//! [`TipTower::build`](super::TipTower::build) (bottom up), and why a build fails
//! ([`BuildError`]).

use super::bulk::{Above, build_reachable};
use super::level::{ArmSpace, Level, MapError, base_level, top_level};
use super::pairs::Blocks;
use super::within::{Within, joint_sets, reach};
use crate::grid::{Grid, Point, sub};

/// Why a tower could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The start configuration has no node.
    #[error("the start configuration has no node: {0}")]
    Start(MapError),
    /// Level `level` grew past the memory budget (`bytes`) with `nodes` nodes found so far.
    #[error("level {level} grew past the memory budget of {bytes} bytes ({nodes} nodes so far)")]
    TooLarge {
        level: usize,
        nodes: usize,
        bytes: u64,
    },
}

/// Which way a tower's levels are stacked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Stacking {
    /// From the top level (one node per grid point) down to the base: arm `k` builds level
    /// `k-1` from level `k`, on the points where joint `k-1` can be ([`joint_sets`]). The
    /// base-rooted [`Tower`](super::Tower).
    Down,
    /// From the base alone up to the tip: arm `k` builds level `k` from level `k-1`, within
    /// the reach of arms `1..=k` from the base ([`reach`]). The
    /// [`TipTower`](super::TipTower).
    Up,
}

/// Build the levels of a tower the given way, restricted to what the start configuration
/// `start` (grid points of joints 0..=N, base first) reaches: `levels[k]` over the positions
/// of joint `k`, and the start's node at every level. `progress` is called after each level
/// with the number of levels done.
///
/// Fails with the start's [`MapError`] when the start configuration has no node (a joint
/// outside the grid, an arm offset not in its shell or not clear: each checked just before
/// the level that reads it), and with [`BuildError::TooLarge`] when a level grows past what
/// is left of `budget_bytes`.
pub(super) fn stack(
    grid: &Grid,
    arms: &[ArmSpace],
    start: &[Point],
    budget_bytes: u64,
    way: Stacking,
    mut progress: impl FnMut(usize),
) -> Result<(Vec<Level>, Vec<u32>), BuildError> {
    let n = arms.len();
    assert_eq!(start.len(), n + 1, "one point per joint");
    for (j, p) in start.iter().enumerate() {
        if !grid.contains(*p) {
            return Err(BuildError::Start(MapError::OutsideGrid { joint: j }));
        }
    }
    let base = grid.index(start[0]);
    let mut levels = vec![Level::default(); n + 1];
    let mut start_nodes = vec![0u32; n + 1];
    let first = match way {
        Stacking::Down => n,
        Stacking::Up => 0,
    };
    (levels[first], start_nodes[first]) = match way {
        Stacking::Down => (top_level(grid), grid.index(start[n]) as u32),
        Stacking::Up => (base_level(grid, base), 0),
    };
    let mut used = levels[first].bytes() as u64;
    // Down: joint k can only be where arms 1..k reach with clear attitudes.
    let mut joints = match way {
        Stacking::Down => joint_sets(grid, arms, base),
        Stacking::Up => Vec::new(),
    };
    // Up: joint k is within the reach of arms 1..k.
    let radii = match way {
        Stacking::Down => Vec::new(),
        Stacking::Up => reach(arms),
    };
    let mut blocks = Blocks::new(
        grid,
        &grid.points(),
        &levels[first],
        &grid.neighbour_offsets(),
    );
    for step in 1..=n {
        // Arm k builds level `to` (over joint `to`) from level `from`.
        let (k, from, to) = match way {
            Stacking::Down => (n - step + 1, n - step + 1, n - step),
            Stacking::Up => (step, step - 1, step),
        };
        let arm = &arms[k - 1];
        let x = grid.index(start[to]);
        let Some(di) = arm.shell.find(sub(start[from], start[to])) else {
            return Err(BuildError::Start(MapError::NotInShell { arm: k }));
        };
        if !arm.table.clear(x, di) {
            return Err(BuildError::Start(MapError::NotClear { arm: k }));
        }
        let left = budget_bytes.saturating_sub(used);
        let within = match way {
            Stacking::Down => Within::Set(std::mem::take(&mut joints[to])),
            Stacking::Up => Within::Disc {
                base: start[0],
                radius: radii[to] + 1e-9,
            },
        };
        let above = Above {
            level: &levels[from],
            blocks: &blocks,
            node: start_nodes[from],
        };
        let (level, s, b) = built(
            build_reachable(grid, arm, above, x, &within, left),
            k,
            to,
            used + left,
        )?;
        blocks = b;
        used += level.bytes() as u64;
        // (Only the base-rooted tower prints its levels.)
        if way == Stacking::Down && std::env::var_os("BFA_DEBUG_LEVELS").is_some() {
            eprintln!(
                "level {} nodes {} edges {} members {}",
                to,
                level.len(),
                level.edges(),
                level.mem.len()
            );
        }
        levels[to] = level;
        start_nodes[to] = s;
        progress(step);
    }
    Ok((levels, start_nodes))
}

/// [`build_reachable`]'s outcome as the tower's: no node for the start (arm `arm`), or level
/// `level` over the budget (`bytes`).
fn built(
    r: Result<Option<(Level, u32, Blocks)>, usize>,
    arm: usize,
    level: usize,
    bytes: u64,
) -> Result<(Level, u32, Blocks), BuildError> {
    match r {
        Ok(Some(b)) => Ok(b),
        Ok(None) => Err(BuildError::Start(MapError::NoNode { arm })),
        Err(nodes) => Err(BuildError::TooLarge {
            level,
            nodes,
            bytes,
        }),
    }
}
