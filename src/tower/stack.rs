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
    /// The cooperative product search grew past what the towers left of the memory budget
    /// (`bytes`) with `nodes` product nodes seen.
    #[error(
        "the cooperative product graph grew past the memory budget of {bytes} bytes ({nodes} product nodes so far)"
    )]
    ProductTooLarge { nodes: usize, bytes: u64 },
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tower::testkit::{Instance, assert_well_formed, free_arms, free_space, spaces};
    use crate::tower::{TipTower, Tower};
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    /// Built top down or bottom up, a tower holds well-formed levels, reports every level
    /// done in order, maps the start to its start nodes, and both ways agree on which
    /// configurations the start reaches.
    #[test]
    fn both_ways_agree_on_what_the_start_reaches() {
        let mut rng = StdRng::seed_from_u64(51);
        let (mut reached, mut not) = (0, 0);
        for round in 0..30 {
            let dims = if round % 3 == 2 { [4, 4, 3] } else { [7, 6, 1] };
            let inst = Instance::random(&mut rng, dims, 1..=3, 5);
            let n = inst.shells.len();
            let (mut down, mut up) = (Vec::new(), Vec::new());
            let tower = Tower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |d| {
                down.push(d)
            })
            .expect("the start is clear");
            let tip = TipTower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |d| {
                up.push(d)
            })
            .expect("the start is clear");
            let all: Vec<usize> = (1..=n).collect();
            assert_eq!((&down, &up), (&all, &all));
            for lvl in tower.levels.iter().chain(&tip.levels) {
                assert_well_formed(lvl, inst.grid.len());
            }
            assert_eq!(tower.map_config(&inst.start), Ok(tower.start_nodes.clone()));
            assert_eq!(tip.map_config(&inst.start), Ok(tip.start_nodes.clone()));
            for _ in 0..20 {
                let Some(c) = inst.random_config(&mut rng) else {
                    continue;
                };
                let (a, b) = (tower.map_config(&c), tip.map_config(&c));
                assert_eq!(a.is_ok(), b.is_ok(), "round {round}: {c:?}");
                if a.is_ok() {
                    reached += 1;
                } else {
                    not += 1;
                    assert!(matches!(a, Err(MapError::Unreachable { .. })));
                    assert!(matches!(b, Err(MapError::Unreachable { .. })));
                }
            }
        }
        assert!(reached > 0 && not > 0, "reached {reached}, not {not}");
    }

    /// A start that has no node fails before any level that reads the failing joint or arm:
    /// top down the highest arm first, bottom up the lowest; an empty budget stops the first
    /// level built, the bytes being those of the first level.
    #[test]
    fn start_and_budget_errors() {
        let grid = free_space([7, 7, 1]);
        let (shells, tables) = free_arms(&grid, &[1.0, 1.0]);
        let arms = || spaces(&shells, &tables);
        let down =
            |start: &[Point], budget| Tower::build(&grid, arms(), start, budget, |_| {}).err();
        let up =
            |start: &[Point], budget| TipTower::build(&grid, arms(), start, budget, |_| {}).err();
        let start_err = |e| Some(BuildError::Start(e));
        let outside = [[3, 3, 0], [3, 4, 0], [3, 7, 0]];
        for got in [down(&outside, u64::MAX), up(&outside, u64::MAX)] {
            assert_eq!(got, start_err(MapError::OutsideGrid { joint: 2 }));
        }
        let first_bad = [[3, 3, 0], [3, 5, 0], [3, 6, 0]];
        for got in [down(&first_bad, u64::MAX), up(&first_bad, u64::MAX)] {
            assert_eq!(got, start_err(MapError::NotInShell { arm: 1 }));
        }
        let both_bad = [[3, 3, 0], [3, 5, 0], [3, 3, 0]];
        assert_eq!(
            down(&both_bad, u64::MAX),
            start_err(MapError::NotInShell { arm: 2 })
        );
        assert_eq!(
            up(&both_bad, u64::MAX),
            start_err(MapError::NotInShell { arm: 1 })
        );
        let ok = [[3, 3, 0], [3, 4, 0], [4, 5, 0]];
        let top = top_level(&grid).bytes() as u64;
        let base = base_level(&grid, grid.index(ok[0])).bytes() as u64;
        match down(&ok, 0) {
            Some(BuildError::TooLarge {
                level,
                nodes,
                bytes,
            }) => {
                assert_eq!((level, bytes), (1, top));
                assert!(nodes > 0);
            }
            other => panic!("{other:?}"),
        }
        match up(&ok, 0) {
            Some(BuildError::TooLarge {
                level,
                nodes,
                bytes,
            }) => {
                assert_eq!((level, bytes), (1, base));
                assert!(nodes > 0);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(down(&ok, u64::MAX), None);
        assert_eq!(up(&ok, u64::MAX), None);
    }
}
