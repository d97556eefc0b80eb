//! Test fixtures shared by the tower's unit tests: tiny grids in free space or among random
//! boxes, arms on them, random configurations, and plain graph searches to compare with.

use rand::Rng;
use rand::rngs::StdRng;

use super::level::{ArmSpace, Level};
use super::within::{Within, set_bit};
use crate::clearance::{AttitudeTable, Obstacles, distance_field};
use crate::grid::{Grid, Point, Shell, add};
use crate::scene::{Obstacle, Shape};
use nalgebra::{Isometry3, Vector3};

/// A grid of unit cells at the origin.
pub(crate) fn free_space(dims: [i32; 3]) -> Grid {
    Grid {
        origin: Vector3::zeros(),
        cell: 1.0,
        dims,
    }
}

/// Arms of the given lengths (shell tolerance 0.5 cells, radius 0.1) with no obstacles.
pub(crate) fn free_arms(grid: &Grid, lengths: &[f64]) -> (Vec<Shell>, Vec<AttitudeTable>) {
    arms_among(grid, lengths, &[])
}

/// Arms of the given lengths (shell tolerance 0.5 cells, radius 0.1) among `obstacles`.
pub(crate) fn arms_among(
    grid: &Grid,
    lengths: &[f64],
    obstacles: &[Obstacle],
) -> (Vec<Shell>, Vec<AttitudeTable>) {
    let obs = Obstacles::new(obstacles);
    let field = distance_field(grid, &obs);
    let shells: Vec<Shell> = lengths
        .iter()
        .map(|&l| Shell::new(l, grid.cell, 0.5, grid.ndim()))
        .collect();
    let tables = shells
        .iter()
        .map(|s| AttitudeTable::build(grid, s, 0.1, &obs, &field))
        .collect();
    (shells, tables)
}

/// The arms as the tower sees them.
pub(crate) fn spaces<'a>(shells: &'a [Shell], tables: &'a [AttitudeTable]) -> Vec<ArmSpace<'a>> {
    shells
        .iter()
        .zip(tables)
        .map(|(shell, table)| ArmSpace { shell, table })
        .collect()
}

/// A random instance: a grid, arms among random boxes, a base and a start configuration.
pub(super) struct Instance {
    pub grid: Grid,
    pub shells: Vec<Shell>,
    pub tables: Vec<AttitudeTable>,
    pub base: Point,
    pub start: Vec<Point>,
}

impl Instance {
    /// A number of arms in `arms`, of random lengths (1 to 2.2 cells) among up to `boxes` random boxes on a
    /// grid of `dims`, and a start configuration with clear attitudes (drawn again until
    /// there is one).
    pub fn random(
        rng: &mut StdRng,
        dims: [i32; 3],
        arms: std::ops::RangeInclusive<usize>,
        boxes: usize,
    ) -> Instance {
        let grid = free_space(dims);
        loop {
            let n_boxes = rng.random_range(0..=boxes);
            let obstacles: Vec<Obstacle> =
                (0..n_boxes).map(|i| random_box(rng, &dims, i)).collect();
            let n_arms = rng.random_range(arms.clone());
            let lengths: Vec<f64> = (0..n_arms).map(|_| rng.random_range(1.0..2.2)).collect();
            let (shells, tables) = arms_among(&grid, &lengths, &obstacles);
            let base = [
                rng.random_range(0..dims[0]),
                rng.random_range(0..dims[1]),
                rng.random_range(0..dims[2]),
            ];
            let mut inst = Instance {
                grid: grid.clone(),
                shells,
                tables,
                base,
                start: Vec::new(),
            };
            if let Some(start) = (0..20).find_map(|_| inst.random_config(rng)) {
                inst.start = start;
                return inst;
            }
        }
    }

    /// The arms as the tower sees them.
    pub fn arms(&self) -> Vec<ArmSpace<'_>> {
        spaces(&self.shells, &self.tables)
    }

    /// A configuration from the base with every attitude clear, chosen at random, if the
    /// random choices lead to one.
    pub fn random_config(&self, rng: &mut StdRng) -> Option<Vec<Point>> {
        let mut c = vec![self.base];
        for (shell, table) in self.shells.iter().zip(&self.tables) {
            let x = *c.last().expect("non-empty");
            let xi = self.grid.index(x);
            let ok: Vec<usize> = (0..shell.len()).filter(|&k| table.clear(xi, k)).collect();
            if ok.is_empty() {
                return None;
            }
            c.push(add(x, shell.offsets[ok[rng.random_range(0..ok.len())]]));
        }
        Some(c)
    }
}

/// A box of random size somewhere on a grid of `dims`.
fn random_box(rng: &mut StdRng, dims: &[i32; 3], i: usize) -> Obstacle {
    let at = |rng: &mut StdRng, d: i32| rng.random_range(0.0..d as f64);
    let c = Vector3::new(at(rng, dims[0]), at(rng, dims[1]), at(rng, dims[2]));
    let half = Vector3::new(
        rng.random_range(0.2..0.9),
        rng.random_range(0.2..0.9),
        if dims[2] == 1 {
            1.0
        } else {
            rng.random_range(0.2..0.9)
        },
    );
    Obstacle {
        name: format!("box{i}"),
        shape: Shape::Box { half },
        pose: Isometry3::translation(c.x, c.y, c.z),
    }
}

/// Connected components of the graph on `nodes` (sorted) whose edges are `joined(u, v)`, by
/// breadth-first search: each component sorted, components in order of their smallest node.
pub(super) fn bfs_components(nodes: &[u32], joined: impl Fn(u32, u32) -> bool) -> Vec<Vec<u32>> {
    let mut seen = vec![false; nodes.len()];
    let mut out = Vec::new();
    for s in 0..nodes.len() {
        if seen[s] {
            continue;
        }
        seen[s] = true;
        let mut comp = vec![nodes[s]];
        let mut queue = std::collections::VecDeque::from([s]);
        while let Some(a) = queue.pop_front() {
            for b in 0..nodes.len() {
                if !seen[b] && joined(nodes[a], nodes[b]) {
                    seen[b] = true;
                    comp.push(nodes[b]);
                    queue.push_back(b);
                }
            }
        }
        comp.sort_unstable();
        out.push(comp);
    }
    out
}

/// A shortest walk from `from` to `to` in a level (node after node, consecutive nodes
/// joined), if there is one.
pub(super) fn level_walk(lvl: &Level, from: u32, to: u32) -> Option<Vec<u32>> {
    let mut parent = vec![u32::MAX; lvl.len()];
    parent[from as usize] = from;
    let mut queue = std::collections::VecDeque::from([from]);
    while let Some(u) = queue.pop_front() {
        if u == to {
            let mut walk = vec![u];
            while *walk.last().expect("non-empty") != from {
                walk.push(parent[*walk.last().expect("non-empty") as usize]);
            }
            walk.reverse();
            return Some(walk);
        }
        for &w in lvl.neighbours(u) {
            if parent[w as usize] == u32::MAX {
                parent[w as usize] = u;
                queue.push_back(w);
            }
        }
    }
    None
}

/// Every level is well formed: nodes grouped by point in order, neighbour lists sorted and
/// symmetric, members sorted.
pub(super) fn assert_well_formed(lvl: &Level, points: usize) {
    assert_eq!(lvl.pos_first.len(), points + 1);
    assert_eq!(lvl.pos_first[points] as usize, lvl.len());
    for i in 0..points {
        for n in lvl.nodes_at(i) {
            assert_eq!(lvl.node_pos[n as usize] as usize, i);
        }
    }
    for n in 0..lvl.len() as u32 {
        let nb = lvl.neighbours(n);
        assert!(
            nb.windows(2).all(|w| w[0] < w[1]),
            "neighbours of {n} sorted"
        );
        for &w in nb {
            assert!(lvl.neighbours(w).contains(&n), "edge {n}-{w} both ways");
        }
        let m = lvl.members(n);
        assert!(m.windows(2).all(|w| w[0] < w[1]), "members of {n} sorted");
    }
}

/// A few `within`s for a level: everything, a random set, a disc around the base.
pub(super) fn withins(rng: &mut StdRng, grid: &Grid, base: Point) -> Vec<Within> {
    let words = grid.len().div_ceil(64);
    let mut some = vec![0u64; words];
    for i in 0..grid.len() {
        if rng.random_bool(0.6) {
            set_bit(&mut some, i);
        }
    }
    vec![
        Within::Set(vec![u64::MAX; words]),
        Within::Set(some),
        Within::Disc {
            base,
            radius: rng.random_range(1.0..4.0),
        },
    ]
}
