//! The clearance stage: one attitude table per distinct arm (length, radius; a constrained
//! arm gets one of its own), each built only at the grid points where an arm sharing it can
//! be asked about ([`read_region`]), over one lazily computed distance field.

use std::time::Instant;

use super::Progress;
use crate::clearance::{AttitudeTable, LazyField, Obstacles};
use crate::grid::{Grid, Shell};
use crate::scene::{Constraint, Manipulator, Scene};

/// The clearance tables of a run and how the arms share them.
pub(super) struct Tables {
    /// The distinct tables.
    pub(super) uniq: Vec<AttitudeTable>,
    /// Per manipulator and arm, its table's index in `uniq`.
    pub(super) table_of: Vec<Vec<usize>>,
    /// Seconds spent building them.
    pub(super) seconds: f64,
    /// Exact capsule queries they needed.
    pub(super) exact_queries: usize,
    /// Bytes they hold.
    pub(super) bytes: usize,
}

/// Per distinct table: its key, its first arm (manipulator, arm index), the arms sharing
/// it, and the union of their read regions.
struct TableUse {
    key: (u64, u64, usize),
    owner: (usize, usize),
    arms: usize,
    at: Vec<bool>,
}

/// What the tables are built from.
pub(super) struct TableInputs<'a> {
    pub(super) scene: &'a Scene,
    pub(super) grid: &'a Grid,
    pub(super) shells: &'a [Vec<Shell>],
    pub(super) obstacles: &'a Obstacles,
    pub(super) margin: f64,
    /// Manipulators holding the work-piece (in grasp order).
    pub(super) held: &'a [usize],
}

/// Which table every arm reads, and where each table is read.
fn table_uses(inp: &TableInputs) -> (Vec<TableUse>, Vec<Vec<usize>>) {
    let (scene, grid, shells, held) = (inp.scene, inp.grid, inp.shells, inp.held);
    let mut uses: Vec<TableUse> = Vec::new();
    let mut table_of: Vec<Vec<usize>> = Vec::new();
    for (mi, m) in scene.manipulators.iter().enumerate() {
        let mut row = Vec::new();
        for (k, a) in m.arms.iter().enumerate() {
            let constrained = scene.constraints.iter().any(|c| {
                matches!(c, Constraint::Arm { manipulator, arm, .. } if *manipulator == mi && *arm == k + 1)
            });
            // Constrained arms get a table of their own.
            let key = if constrained {
                (a.length.to_bits(), a.radius.to_bits(), mi * 1000 + k)
            } else {
                (a.length.to_bits(), a.radius.to_bits(), usize::MAX)
            };
            let idx = match uses.iter().position(|u| u.key == key) {
                Some(i) => i,
                None => {
                    uses.push(TableUse {
                        key,
                        owner: (mi, k),
                        arms: 0,
                        at: vec![false; grid.len()],
                    });
                    uses.len() - 1
                }
            };
            uses[idx].arms += 1;
            read_region(
                grid,
                &shells[mi],
                m,
                k,
                held.contains(&mi),
                &mut uses[idx].at,
            );
            row.push(idx);
        }
        table_of.push(row);
    }
    (uses, table_of)
}

/// Build every table (progress by arms done).
pub(super) fn build(inp: &TableInputs, progress: &mut dyn FnMut(Progress)) -> Tables {
    let (scene, grid, shells, obstacles) = (inp.scene, inp.grid, inp.shells, inp.obstacles);
    let planar = grid.ndim() == 2;
    let t0 = Instant::now();
    let total_arms = scene.total_arms();
    let (uses, table_of) = table_uses(inp);
    // One distance field for every table, exact as far as any of them compares it.
    let radius_of = |(mi, k): (usize, usize)| scene.manipulators[mi].arms[k].radius + inp.margin;
    let field_limit = uses
        .iter()
        .map(|u| {
            let (mi, k) = u.owner;
            AttitudeTable::field_limit(grid, &shells[mi][k], radius_of(u.owner))
        })
        .fold(0.0, f64::max);
    let field = LazyField::new(grid, obstacles, field_limit);
    let mut uniq: Vec<AttitudeTable> = Vec::with_capacity(uses.len());
    let mut done = 0;
    for u in &uses {
        let (mi, k) = u.owner;
        let radius = radius_of(u.owner);
        let shell = &shells[mi][k];
        let mut t = AttitudeTable::build_at(grid, shell, radius, obstacles, &field, &u.at);
        if u.key.2 != usize::MAX {
            let constrained: Vec<&Constraint> = scene
                .constraints
                .iter()
                .filter(|c| matches!(c, Constraint::Arm { manipulator, arm, .. } if *manipulator == mi && *arm == k + 1))
                .collect();
            t.restrict(grid, shell, |lo, hi| {
                constrained
                    .iter()
                    .all(|c| c.allows_attitude(mi, k + 1, lo, hi, planar))
            });
        }
        uniq.push(t);
        done += u.arms;
        progress(Progress::Clearance {
            done,
            total: total_arms,
        });
    }
    let seconds = t0.elapsed().as_secs_f64();
    let exact_queries = uniq.iter().map(|t| t.exact_queries).sum();
    let bytes: usize = uniq.iter().map(AttitudeTable::bytes).sum();
    Tables {
        uniq,
        table_of,
        seconds,
        exact_queries,
        bytes,
    }
}

impl Tables {
    /// The arms of manipulator `mi`, each with its shell and table.
    pub(super) fn arms<'a>(
        &'a self,
        shells: &'a [Shell],
        mi: usize,
    ) -> Vec<crate::tower::ArmSpace<'a>> {
        shells
            .iter()
            .zip(&self.table_of[mi])
            .map(|(shell, &ti)| crate::tower::ArmSpace {
                shell,
                table: &self.uniq[ti],
            })
            .collect()
    }
}

/// Mark in `at` the grid points where the clearance table of arm `k` (0-based) of manipulator
/// `m` is read: every grid point within `reach` cells (Euclidean) of the base's grid point,
/// `reach` the sum of the longest shell offsets of the arms below it (arms `0..k`), and of
/// arm `k` too when the manipulator holds the work-piece (`held`). A table shared by several
/// arms is built at the union of their regions. Tables are built at these points only
/// ([`AttitudeTable::build_at`]), and a read anywhere else panics instead of answering "not
/// clear", so the argument below is also checked on every run.
///
/// Why nothing reads arm `k`'s table elsewhere. Every reader looks up an attitude
/// `(X, X + d)` of arm `k` at a joint of a configuration whose joints are chained from the
/// base grid point by shell offsets of the arms below, so by the triangle inequality `X` is
/// within the sum of their longest offsets from the base:
/// - the base-rooted [`crate::tower::Tower`] (manipulators on their own) reads arm `k` at
///   joint `k`: at the start configuration (built by `snap`, joint by joint along shell
///   offsets, the base the grid point nearest the keyframe's base), at the points of its
///   breadth-first search (bounded by the same sum, `tower::reach`, plus 1e-9), and in
///   `map_config` for the goal, which checks the base and the lower arms' offsets first;
/// - the tip-rooted [`crate::tower::TipTower`] (cooperating manipulators) reads arm `k` at
///   joint `k + 1` as well, its level `k + 1` being over joint `k + 1`'s positions: hence the
///   extra arm for `held`; its start and goal come from `snap_closed`, which chains from the
///   base the same way and reads an attitude only at a joint it has reached from the base;
/// - the walk checkers (`planner::check_walk`, `coop::check_walk`) check the base and read
///   arm `k` at joint `k`.
///
/// The base grid point is the nearest to the keyframe's base (start and goal both marked;
/// one point for a fixed base); a keyframe whose base is off the grid is rejected before any
/// table is read. The sums are computed as the tower computes them; the 1e-6 cells of slack
/// cover rounding.
fn read_region(
    grid: &Grid,
    shells: &[Shell],
    m: &Manipulator,
    k: usize,
    held: bool,
    at: &mut [bool],
) {
    let arms = if held { k + 1 } else { k };
    let reach = shells[..arms]
        .iter()
        .fold(0.0f64, |r, shell| r + shell.longest())
        + 1e-6;
    let bases = [&m.start[0], &m.goal[0]].map(|b| grid.nearest(b));
    for (j, base) in bases.iter().enumerate() {
        let Some(c) = *base else { continue };
        if bases[..j].contains(base) {
            continue;
        }
        // The box of half-width `reach` around `c`, clipped to the grid.
        let r = reach.floor() as i32;
        let lo = |i: usize| (c[i] - r).max(0);
        let hi = |i: usize| (c[i] + r).min(grid.dims[i] - 1);
        for z in lo(2)..=hi(2) {
            for y in lo(1)..=hi(1) {
                for x in lo(0)..=hi(0) {
                    let d = [x - c[0], y - c[1], z - c[2]];
                    if ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64) <= reach * reach {
                        at[grid.index([x, y, z])] = true;
                    }
                }
            }
        }
    }
}
