//! Level data: a [`Level`] of the tower (nodes by grid point, adjacency, members), the
//! arm as the tower sees it ([`ArmSpace`]), the first level of either tower, and the checks
//! of a configuration before it is mapped to nodes ([`MapError`]).

use crate::clearance::AttitudeTable;
use crate::grid::{Grid, Point, Shell, add, sub};

/// One level of the tower: nodes grouped by grid point, adjacency, and (below the top) the
/// members of each node (sorted node ids of the level above).
#[derive(Debug, Clone, Default)]
pub struct Level {
    /// Nodes at grid point `i` are `pos_first[i]..pos_first[i + 1]`.
    pub pos_first: Vec<u32>,
    /// Grid index of every node.
    pub node_pos: Vec<u32>,
    /// Where the level carries attitudes (the joint above it is limited, [`super::ranged`]):
    /// the shell index of the arm below every node's point; nodes at a point are sorted by
    /// it. Empty on every other level.
    pub node_att: Vec<u32>,
    /// Neighbours of node `n` are `adj[adj_first[n]..adj_first[n + 1]]`, sorted.
    pub adj_first: Vec<u32>,
    /// Flattened neighbour lists.
    pub adj: Vec<u32>,
    /// Members of node `n` are `mem[mem_first[n]..mem_first[n + 1]]`, sorted (empty on the top).
    pub mem_first: Vec<u32>,
    /// Flattened member lists.
    pub mem: Vec<u32>,
    /// `complete[n]`: `n` is the only node at its point, every adjacent grid point holds at
    /// most one node, and `n` is joined to each of them. Lets the next level take a fast path
    /// in free space (and at the grid's walls, where some adjacent points hold none).
    pub complete: Vec<bool>,
}

impl Level {
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.node_pos.len()
    }
    /// Whether the level has no nodes.
    pub fn is_empty(&self) -> bool {
        self.node_pos.is_empty()
    }
    /// Nodes at grid index `i`.
    #[inline]
    pub fn nodes_at(&self, i: usize) -> std::ops::Range<u32> {
        self.pos_first[i]..self.pos_first[i + 1]
    }
    /// Neighbours of node `n`.
    #[inline]
    pub fn neighbours(&self, n: u32) -> &[u32] {
        &self.adj[self.adj_first[n as usize] as usize..self.adj_first[n as usize + 1] as usize]
    }
    /// Members of node `n`.
    #[inline]
    pub fn members(&self, n: u32) -> &[u32] {
        &self.mem[self.mem_first[n as usize] as usize..self.mem_first[n as usize + 1] as usize]
    }
    /// Number of edges (each counted once).
    pub fn edges(&self) -> usize {
        self.adj.len() / 2
    }
    /// Bytes used.
    pub fn bytes(&self) -> usize {
        4 * (self.pos_first.len()
            + self.node_pos.len()
            + self.node_att.len()
            + self.adj_first.len()
            + self.adj.len()
            + self.mem_first.len()
            + self.mem.len())
            + self.complete.len()
    }
}

/// An arm as the tower sees it: its shell and the clearance of its attitudes.
#[derive(Clone, Copy)]
pub struct ArmSpace<'a> {
    /// Offsets `d` with `|cell*|d| - L| <= tol`.
    pub shell: &'a Shell,
    /// Clearance of the attitudes (point, offset), evaluated wherever a tower can read them
    /// (within the reach of the arms below; reads elsewhere panic, see [`AttitudeTable`]).
    pub table: &'a AttitudeTable,
}

/// Why a configuration has no node at some level.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapError {
    /// Joint `joint` (0 = base) lies outside the grid.
    #[error("joint {joint} lies outside the grid")]
    OutsideGrid { joint: usize },
    /// The offset of arm `arm` (1-based) is not in its shell (length off by more than tol).
    #[error("the offset of arm {arm} is not in its shell")]
    NotInShell { arm: usize },
    /// Attitude of arm `arm` (1-based) is not clear.
    #[error("the attitude of arm {arm} is not clear")]
    NotClear { arm: usize },
    /// Arm `arm` (1-based) bends outside its joint's range on the grid.
    #[error("arm {arm} bends outside its joint's range")]
    OutOfRange { arm: usize },
    /// Arm `arm`'s attitude is clear but no configuration of the arms above it is feasible
    /// from there (it is not a member of any node).
    #[error("arm {arm} is clear but no configuration of the arms above it is feasible")]
    NoNode { arm: usize },
    /// The configuration is valid but not reachable from the start: it has no node at
    /// `level` (the highest such level) in the start's reachable part of the tower.
    #[error("the configuration is not reachable from the start (no node at level {level})")]
    Unreachable { level: usize },
}

/// Check a configuration before mapping it: every joint on the grid, the base at `base`,
/// every arm offset in its shell and its attitude clear (attitudes first, so an infeasible
/// attitude is reported as such rather than as unreachable).
pub fn check_config(
    grid: &Grid,
    arms: &[ArmSpace],
    base: usize,
    joints: &[Point],
) -> Result<(), MapError> {
    assert_eq!(joints.len(), arms.len() + 1, "one point per joint");
    for (j, p) in joints.iter().enumerate() {
        if !grid.contains(*p) {
            return Err(MapError::OutsideGrid { joint: j });
        }
    }
    if grid.index(joints[0]) != base {
        return Err(MapError::OutsideGrid { joint: 0 });
    }
    for (k, arm) in arms.iter().enumerate() {
        let Some(di) = arm.shell.find(sub(joints[k + 1], joints[k])) else {
            return Err(MapError::NotInShell { arm: k + 1 });
        };
        if !arm.table.clear(grid.index(joints[k]), di) {
            return Err(MapError::NotClear { arm: k + 1 });
        }
    }
    Ok(())
}

/// The base-rooted tower's level N: one node per grid point, edges between adjacent points.
///
/// Built row by row (the points of one `(y, z)`) in parallel: a point's degree follows from
/// its coordinates, so every row knows where its neighbour lists start before any is
/// written (spatial_6arms: 100,000 points, 2.5 M entries, 10 MB).
pub(super) fn top_level(grid: &Grid) -> Level {
    use rayon::prelude::*;
    let v = grid.len();
    let [nx, ny, nz] = grid.dims.map(|d| d as usize);
    let nbr = grid.neighbour_offsets();
    // The offsets come in (z, y, x) order, and linear indices follow that order between
    // points inside the grid, so every row comes out sorted.
    debug_assert!(
        nbr.windows(2)
            .all(|w| [w[0][2], w[0][1], w[0][0]] < [w[1][2], w[1][1], w[1][0]])
    );
    let steps: Vec<isize> = nbr.iter().map(|e| grid.step(*e)).collect();
    let reach = [1, 1, i32::from(grid.ndim() == 3)];
    // Coordinates along one axis that an offset of -1, 0 or +1 keeps inside the grid: the
    // point's own, and one more on each side it has a neighbour (none on a flat axis).
    let span = |c: usize, n: usize| 1 + usize::from(c > 0 && n > 1) + usize::from(c + 1 < n);
    let x_spans: usize = (0..nx).map(|x| span(x, nx)).sum();
    // A point's neighbours are the products of its spans, less itself.
    let mut row_first = Vec::with_capacity(ny * nz + 1);
    row_first.push(0usize);
    for r in 0..ny * nz {
        let d = span(r % ny, ny) * span(r / ny, nz) * x_spans - nx;
        row_first.push(row_first[r] + d);
    }
    let mut adj = vec![0u32; row_first[ny * nz]];
    let mut adj_first = vec![0u32; v + 1];
    let mut rows: Vec<&mut [u32]> = Vec::with_capacity(ny * nz);
    let mut rest = adj.as_mut_slice();
    for r in 0..ny * nz {
        let (row, tail) = rest.split_at_mut(row_first[r + 1] - row_first[r]);
        rows.push(row);
        rest = tail;
    }
    rows.into_par_iter()
        .zip(adj_first[1..].par_chunks_mut(nx))
        .enumerate()
        .for_each(|(r, (out, firsts))| {
            let (y, z) = ((r % ny) as i32, (r / ny) as i32);
            let mut at = 0;
            for (x, first) in firsts.iter_mut().enumerate() {
                let p = [x as i32, y, z];
                let i = grid.index(p);
                let from = at;
                if grid.contains_around(p, reach) {
                    // Every neighbour is inside the grid.
                    for (slot, &s) in out[at..at + steps.len()].iter_mut().zip(&steps) {
                        *slot = i.wrapping_add_signed(s) as u32;
                    }
                    at += steps.len();
                } else {
                    for e in &nbr {
                        let q = add(p, *e);
                        if grid.contains(q) {
                            out[at] = grid.index(q) as u32;
                            at += 1;
                        }
                    }
                }
                debug_assert!(out[from..at].is_sorted());
                *first = (row_first[r] + at) as u32;
            }
            debug_assert_eq!(at, out.len(), "row {r}: the degree counted");
        });
    // Every point holds one node, joined to the node at every adjacent point in the grid.
    let complete = vec![true; v];
    Level {
        pos_first: (0..=v as u32).collect(),
        node_pos: (0..v as u32).collect(),
        node_att: Vec::new(),
        adj_first,
        adj,
        mem_first: vec![0; v + 1],
        mem: Vec::new(),
        complete,
    }
}

/// The tip-rooted tower's level 0: one node, at the base (grid index `base`), no edges.
pub(super) fn base_level(grid: &Grid, base: usize) -> Level {
    let v = grid.len();
    let mut pos_first = vec![0u32; v + 1];
    for slot in pos_first.iter_mut().skip(base + 1) {
        *slot = 1;
    }
    Level {
        pos_first,
        node_pos: vec![base as u32],
        node_att: Vec::new(),
        adj_first: vec![0, 0],
        adj: Vec::new(),
        mem_first: vec![0, 0],
        mem: Vec::new(),
        complete: vec![false],
    }
}

/// A point is *simple* at a level when it holds one node and that node is complete: then it
/// is joined to the node at every adjacent point that holds one (and none holds more).
#[inline]
pub(super) fn simple(lvl: &Level, p: usize) -> bool {
    let r = lvl.nodes_at(p);
    r.len() == 1 && lvl.complete[r.start as usize]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::cheb;
    use crate::scene::{Obstacle, Shape};
    use crate::tower::testkit::{arms_among, free_arms, free_space, spaces};
    use nalgebra::{Isometry3, Vector3};

    /// The top level is the grid's own adjacency: node `i` at point `i`, joined to exactly the
    /// points at Chebyshev distance 1, every node complete.
    #[test]
    fn top_level_is_the_grid_graph() {
        for dims in [[4, 3, 1], [3, 3, 3], [1, 5, 1], [6, 5, 4], [2, 1, 1]] {
            let grid = free_space(dims);
            let lvl = top_level(&grid);
            assert_eq!(lvl.len(), grid.len());
            for i in 0..grid.len() {
                assert_eq!(lvl.nodes_at(i), i as u32..i as u32 + 1);
                let want: Vec<u32> = (0..grid.len() as u32)
                    .filter(|&j| cheb(grid.point(i), grid.point(j as usize)) == 1)
                    .collect();
                assert_eq!(lvl.neighbours(i as u32), want, "point {i} in {dims:?}");
                assert!(lvl.members(i as u32).is_empty());
                assert!(simple(&lvl, i));
            }
            assert_eq!(2 * lvl.edges(), lvl.adj.len());
        }
    }

    /// Level 0 of the tip tower holds one node, at the base, and nothing anywhere else.
    #[test]
    fn base_level_holds_the_base_alone() {
        let grid = free_space([4, 3, 2]);
        for base in [0, 7, grid.len() - 1] {
            let lvl = base_level(&grid, base);
            assert_eq!(lvl.len(), 1);
            for i in 0..grid.len() {
                assert_eq!(lvl.nodes_at(i).len(), usize::from(i == base), "point {i}");
            }
            assert_eq!(lvl.nodes_at(base), 0..1);
            assert!(lvl.neighbours(0).is_empty() && lvl.members(0).is_empty());
            assert!(!simple(&lvl, base));
        }
    }

    /// Each failure of a configuration is named by the first joint or arm that fails it.
    #[test]
    fn check_config_names_the_first_failure() {
        let grid = free_space([5, 5, 1]);
        let (shells, tables) = free_arms(&grid, &[1.0, 1.0]);
        let arms = spaces(&shells, &tables);
        let base = grid.index([2, 2, 0]);
        let ok = [[2, 2, 0], [3, 2, 0], [3, 3, 0]];
        assert_eq!(check_config(&grid, &arms, base, &ok), Ok(()));
        let outside = [[2, 2, 0], [3, 2, 0], [3, 5, 0]];
        assert_eq!(
            check_config(&grid, &arms, base, &outside),
            Err(MapError::OutsideGrid { joint: 2 })
        );
        let elsewhere = [[1, 2, 0], [2, 2, 0], [3, 2, 0]];
        assert_eq!(
            check_config(&grid, &arms, base, &elsewhere),
            Err(MapError::OutsideGrid { joint: 0 })
        );
        let long = [[2, 2, 0], [4, 2, 0], [4, 3, 0]];
        assert_eq!(
            check_config(&grid, &arms, base, &long),
            Err(MapError::NotInShell { arm: 1 })
        );
        // A post between the base and joint 1.
        let post = Obstacle {
            name: "post".into(),
            shape: Shape::Box {
                half: Vector3::new(0.3, 0.3, 1.0),
            },
            pose: Isometry3::translation(2.5, 2.0, 0.0),
        };
        let (shells, tables) = arms_among(&grid, &[1.0, 1.0], &[post]);
        let arms = spaces(&shells, &tables);
        assert_eq!(
            check_config(&grid, &arms, base, &ok),
            Err(MapError::NotClear { arm: 1 })
        );
        let around = [[2, 2, 0], [2, 3, 0], [3, 3, 0]];
        assert_eq!(check_config(&grid, &arms, base, &around), Ok(()));
    }
}
