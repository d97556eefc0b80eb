//! Settings of a run: the grid (cell, bounds, origin on the first base), the safety margin,
//! the arms' shells, and the memory guard that refuses a grid before anything large is built.

use nalgebra::Vector3;

use super::{PlanError, PlanOptions};
use crate::grid::{Grid, Shell};
use crate::scene::{Bounds, Dim, Manipulator, Scene};

/// Settings resolved from the model and the options.
pub(super) struct Setup {
    pub(super) grid: Grid,
    pub(super) margin: f64,
}

/// The thinnest shell (tolerance 0.30 to 0.50 cells) that is still connected, so an arm in
/// free space can turn from any attitude to any other. Thinner shells keep grid lengths
/// closer to the true ones, which keeps the projection to exact lengths small.
pub(super) fn shell_for(length: f64, cell: f64, ndim: usize) -> (Shell, f64) {
    for f in [0.30, 0.35, 0.40, 0.45] {
        let s = Shell::new(length, cell, f * cell, ndim);
        if s.connected {
            return (s, f * cell);
        }
    }
    (Shell::new(length, cell, 0.5 * cell, ndim), 0.5 * cell)
}

pub(super) fn default_bounds(scene: &Scene, cell: f64) -> Bounds {
    let mut min = Vector3::repeat(f64::INFINITY);
    let mut max = Vector3::repeat(f64::NEG_INFINITY);
    for m in &scene.manipulators {
        let reach: f64 = m.arms.iter().map(|a| a.length).sum::<f64>() + cell;
        min = min.inf(&(m.base - Vector3::repeat(reach)));
        max = max.sup(&(m.base + Vector3::repeat(reach)));
    }
    if let Dim::Planar { z } = scene.dim {
        min.z = z;
        max.z = z;
    }
    Bounds { min, max }
}

/// The most grid points a run can index (grid indices are `i32`).
const MAX_POINTS: i64 = i32::MAX as i64;

fn grid_too_large(cell: f64, bounds: &Bounds, points: f64) -> PlanError {
    PlanError::GridTooLarge {
        points,
        max: MAX_POINTS as u64,
        cell,
        min: [bounds.min.x, bounds.min.y, bounds.min.z],
        max_corner: [bounds.max.x, bounds.max.y, bounds.max.z],
    }
}

pub(super) fn setup(scene: &Scene, opts: &PlanOptions) -> Result<Setup, PlanError> {
    let cell = opts.cell.or(scene.settings.cell).unwrap_or(0.05);
    if !cell.is_finite() || cell <= 0.0 {
        return Err(PlanError::BadCell(cell));
    }
    for m in &scene.manipulators {
        for a in &m.arms {
            if a.length < cell {
                return Err(PlanError::CellTooLarge {
                    cell,
                    manipulator: m.name.clone(),
                    arm: a.body.clone(),
                    length: a.length,
                    suggest: scene
                        .manipulators
                        .iter()
                        .map(Manipulator::shortest_arm)
                        .fold(f64::INFINITY, f64::min)
                        / 2.0,
                });
            }
        }
    }
    let ndim = scene.dim.grid_dims();
    let margin = opts
        .margin
        .unwrap_or(cell * ((ndim as f64).sqrt() / 2.0 + 0.3));
    if !margin.is_finite() || margin < 0.0 {
        return Err(PlanError::BadMargin(margin));
    }
    let bounds = scene
        .settings
        .bounds
        .unwrap_or_else(|| default_bounds(scene, cell));
    // Align the grid so the first manipulator's base is a grid point.
    let b0 = scene.manipulators[0].base;
    let mut origin = Vector3::zeros();
    let mut dims = [1i32; 3];
    // Points per axis as a real number first: a huge workspace or a tiny cell must be named
    // as such, not wrap an integer (grid indices are i32: at most `MAX_POINTS` points).
    let mut points = 1.0f64;
    for i in 0..3 {
        if i == 2 && ndim == 2 {
            origin[2] = b0.z;
            break;
        }
        origin[i] = b0[i] - cell * ((b0[i] - bounds.min[i]) / cell + 1e-9).floor();
        let n = (((bounds.max[i] - origin[i]) / cell + 1e-9).floor() + 1.0).max(1.0);
        points *= n;
        if n <= MAX_POINTS as f64 {
            dims[i] = n as i32;
        }
    }
    // (NaN comes from a non-finite bound.)
    if points.is_nan() || points > MAX_POINTS as f64 {
        return Err(grid_too_large(cell, &bounds, points));
    }
    Ok(Setup {
        grid: Grid { origin, cell, dims },
        margin,
    })
}

/// Every arm's shell and its tolerance (metres), per manipulator (shared by arms of equal
/// length).
pub(super) struct Shells {
    pub(super) shells: Vec<Vec<Shell>>,
    pub(super) tolerances: Vec<Vec<f64>>,
}

impl Shells {
    pub(super) fn new(scene: &Scene, grid: &Grid) -> Shells {
        let ndim = grid.ndim();
        let (shells, tolerances) = scene
            .manipulators
            .iter()
            .map(|m| {
                m.arms
                    .iter()
                    .map(|a| shell_for(a.length, grid.cell, ndim))
                    .unzip()
            })
            .unzip();
        Shells { shells, tolerances }
    }
}

/// The memory guard's figures: the estimate and the limit (bytes).
pub(super) struct Memory {
    pub(super) estimated: u64,
    pub(super) limit: u64,
}

/// The memory guard before any shell is built: shells at a fine cell are themselves large
/// and slow to build (a spatial shell holds about `8 pi (L/h)^2 tol` offsets), so a grid far
/// over the limit is refused from the shells' sizes as geometry gives them, before any table,
/// shell or tower is allocated. The sizes taken are a lower bound (the thinnest tolerance
/// tried, 0.3 cells, less a fifth for the lattice), so this never refuses a grid that
/// [`memory_guard`] would accept; that exact check follows once the shells exist.
pub(super) fn early_memory_guard(
    scene: &Scene,
    grid: &Grid,
    opts: &PlanOptions,
) -> Result<(), PlanError> {
    let ndim = grid.ndim();
    let sizes: Vec<Vec<usize>> = scene
        .manipulators
        .iter()
        .map(|m| {
            m.arms
                .iter()
                .map(|a| {
                    let (r, t) = (a.length / grid.cell, 0.3);
                    let shell = if ndim == 3 {
                        8.0 * std::f64::consts::PI * r * r * t
                    } else {
                        4.0 * std::f64::consts::PI * r * t
                    };
                    (0.8 * shell).floor() as usize
                })
                .collect()
        })
        .collect();
    check_limit(grid, estimate_bytes(grid, &sizes, ndim), opts).map(|_| ())
}

/// Refuse a grid whose tables and towers would not fit in `--max-memory` (default: the
/// available memory), before any of them is built.
pub(super) fn memory_guard(
    grid: &Grid,
    shells: &Shells,
    opts: &PlanOptions,
) -> Result<Memory, PlanError> {
    let ndim = grid.ndim();
    let sizes: Vec<Vec<usize>> = shells
        .shells
        .iter()
        .map(|v| v.iter().map(Shell::len).collect())
        .collect();
    let estimated = estimate_bytes(grid, &sizes, ndim);
    let limit = check_limit(grid, estimated, opts)?;
    Ok(Memory { estimated, limit })
}

/// The limit (`--max-memory`, default the available memory), or the refusal of `estimated`
/// bytes with a cell that fits: tables and towers grow as `V R`, points times shell offsets,
/// that is as `h^-(2D - 1)` for cell `h` in `D` dimensions.
fn check_limit(grid: &Grid, estimated: u64, opts: &PlanOptions) -> Result<u64, PlanError> {
    let ndim = grid.ndim();
    let limit = opts
        .max_memory
        .or_else(available_memory)
        .unwrap_or(u64::MAX);
    if estimated > limit {
        let factor = (estimated as f64 / limit as f64).powf(1.0 / (2.0 * ndim as f64 - 1.0));
        return Err(PlanError::MemoryLimit {
            need_mib: estimated as f64 / (1u64 << 20) as f64,
            limit_mib: limit as f64 / (1u64 << 20) as f64,
            cell: grid.cell,
            suggest: grid.cell * factor * 1.1,
        });
    }
    Ok(limit)
}

/// Estimated bytes of clearance tables and towers for this grid and these shells (tables
/// counted at every grid point: an upper bound, as each is built only where its arms can be).
pub(super) fn estimate_bytes(grid: &Grid, shells: &[Vec<usize>], ndim: usize) -> u64 {
    // In u128: at a fine cell the product overflows u64 (then it saturates).
    let v = grid.len() as u128;
    let deg = if ndim == 3 { 26 } else { 8 };
    let bytes = shells
        .iter()
        .flatten()
        .map(|&r| {
            let r = r as u128;
            // table bits + members (u32) + adjacency (u32) + per-node arrays
            v * (r.div_ceil(64) * 8 + 4 * r + 4 * deg + 16)
        })
        .sum::<u128>()
        + v * (4 * deg + 16) * shells.len() as u128;
    u64::try_from(bytes).unwrap_or(u64::MAX)
}

/// Available memory from /proc/meminfo (bytes), if readable.
pub fn available_memory() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// Peak resident memory of this process (bytes), if the OS reports it.
pub fn peak_rss() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
