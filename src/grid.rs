//! The discrete model of DESIGN §2: grid points, adjacency, and shells of arm offsets.
//!
//! Grid points are integer vectors `p` (2 or 3 components; planar grids use `p[2] = 0`),
//! stored linearly as `x + nx * (y + ny * z)`. World position = `origin + cell * p`.
//! Two points are adjacent when their Chebyshev distance is 1.

use nalgebra::Vector3;

/// A grid point in integer coordinates (`[x, y, z]`, `z = 0` on planar grids).
pub type Point = [i32; 3];

/// The grid: origin, cell size and dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// World position of grid point `[0, 0, 0]`.
    pub origin: Vector3<f64>,
    /// Cell size (metres).
    pub cell: f64,
    /// Number of points along each axis (`dims[2] == 1` on planar grids).
    pub dims: [i32; 3],
}

impl Grid {
    /// 2 for planar grids, 3 for spatial ones.
    pub fn ndim(&self) -> usize {
        if self.dims[2] == 1 { 2 } else { 3 }
    }

    /// Total number of grid points.
    pub fn len(&self) -> usize {
        self.dims.iter().map(|&d| d as usize).product()
    }

    /// Whether the grid has no points.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Whether `p` lies inside the grid.
    #[inline]
    pub fn contains(&self, p: Point) -> bool {
        // A negative coordinate wraps to a large unsigned number: one comparison per axis.
        ((p[0] as u32) < self.dims[0] as u32)
            & ((p[1] as u32) < self.dims[1] as u32)
            & ((p[2] as u32) < self.dims[2] as u32)
    }

    /// Whether every point within `reach[a]` cells of `p` along each axis `a` lies inside
    /// the grid (then `p + d` is, for every offset `d` with `|d[a]| <= reach[a]`).
    #[inline]
    pub fn contains_around(&self, p: Point, reach: [i32; 3]) -> bool {
        (0..3).all(|a| p[a] >= reach[a] && p[a] + reach[a] < self.dims[a])
    }

    /// Linear index of `p`. Precondition: `self.contains(p)`.
    #[inline]
    pub fn index(&self, p: Point) -> usize {
        (p[0] + self.dims[0] * (p[1] + self.dims[1] * p[2])) as usize
    }

    /// How far the linear index moves along the offset `d`: `index(p + d) = index(p) +
    /// step(d)` whenever `p` and `p + d` are both inside the grid.
    #[inline]
    pub fn step(&self, d: Point) -> isize {
        let [nx, ny, _] = self.dims.map(|n| n as isize);
        d[0] as isize + nx * (d[1] as isize + ny * d[2] as isize)
    }

    /// The point with linear index `i`.
    #[inline]
    pub fn point(&self, i: usize) -> Point {
        let i = i as i32;
        let x = i % self.dims[0];
        let r = i / self.dims[0];
        [x, r % self.dims[1], r / self.dims[1]]
    }

    /// World position of `p`.
    pub fn world(&self, p: Point) -> Vector3<f64> {
        self.origin + self.cell * Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
    }

    /// The coordinates of every grid point, by linear index (a lookup table for inner loops
    /// that would otherwise divide them out with [`Grid::point`]).
    pub fn points(&self) -> Vec<Point> {
        let mut out = Vec::with_capacity(self.len());
        for z in 0..self.dims[2] {
            for y in 0..self.dims[1] {
                for x in 0..self.dims[0] {
                    out.push([x, y, z]);
                }
            }
        }
        out
    }

    /// The grid points within `reach` cells of world position `w` in every coordinate (the
    /// grid's Chebyshev metric), inside the grid, in lexicographic order (z, y, x). Planar
    /// grids keep z = 0.
    pub fn around(&self, w: &Vector3<f64>, reach: f64) -> Vec<Point> {
        let q = (w - self.origin) / self.cell;
        let mut range = [(0i32, 0i32); 3];
        for (i, r) in range.iter_mut().enumerate().take(self.ndim()) {
            let lo = ((q[i] - reach - 1e-9).ceil().max(0.0)) as i32;
            let hi = ((q[i] + reach + 1e-9).floor().min(self.dims[i] as f64 - 1.0)) as i32;
            if !q[i].is_finite() || lo > hi {
                return Vec::new();
            }
            *r = (lo, hi);
        }
        let mut out = Vec::new();
        for z in range[2].0..=range[2].1 {
            for y in range[1].0..=range[1].1 {
                for x in range[0].0..=range[0].1 {
                    out.push([x, y, z]);
                }
            }
        }
        out
    }

    /// The grid point nearest to world position `w`, or `None` when it falls outside the grid
    /// (points outside are invalid, never clamped in). Rounds with `floor(x + 0.5)`, which is
    /// correct for negative coordinates too.
    pub fn nearest(&self, w: &Vector3<f64>) -> Option<Point> {
        let q = (w - self.origin) / self.cell;
        let mut p = [0i32; 3];
        for i in 0..self.ndim() {
            let f = (q[i] + 0.5).floor();
            if !f.is_finite() || f < 0.0 || f >= self.dims[i] as f64 {
                return None;
            }
            p[i] = f as i32;
        }
        Some(p)
    }

    /// Offsets to the adjacent points (8 in 2D, 26 in 3D), in a fixed order.
    pub fn neighbour_offsets(&self) -> Vec<Point> {
        let zr = if self.ndim() == 3 { -1..=1 } else { 0..=0 };
        let mut v = Vec::new();
        for dz in zr {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if (dx, dy, dz) != (0, 0, 0) {
                        v.push([dx, dy, dz]);
                    }
                }
            }
        }
        v
    }
}

/// Add two points.
#[inline]
pub fn add(a: Point, b: Point) -> Point {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Subtract two points.
#[inline]
pub fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Chebyshev distance.
#[inline]
pub fn cheb(a: Point, b: Point) -> i32 {
    (a[0] - b[0])
        .abs()
        .max((a[1] - b[1]).abs())
        .max((a[2] - b[2]).abs())
}

/// The shell of an arm: every integer offset `d` with `| cell*|d| - length | <= tol`.
///
/// Offsets are sorted (lexicographically by z, y, x) so everything built from them is
/// deterministic. `lookup` maps an offset inside the bounding cube `[-r, r]^D` to its index.
#[derive(Debug, Clone, PartialEq)]
pub struct Shell {
    /// The offsets.
    pub offsets: Vec<Point>,
    /// Half-width of the bounding cube.
    pub r: i32,
    /// Whether the offsets form one connected set under Chebyshev adjacency (an arm in free
    /// space can turn from any attitude to any other). The tower's free-space fast path
    /// relies on it.
    pub connected: bool,
    lookup: Vec<u32>,
    ndim: usize,
    /// Half-width of the cube along z (`r` in 3D, 0 in 2D), and the side lengths, so that
    /// [`Shell::slot`] is a few adds and compares on the hot paths of the tower.
    rz: i32,
    side: u32,
    side_z: u32,
}

const NONE: u32 = u32::MAX;

impl Shell {
    /// The shell for an arm of `length` on a grid of `cell` in `ndim` dimensions, with
    /// tolerance `tol` (metres).
    pub fn new(length: f64, cell: f64, tol: f64, ndim: usize) -> Shell {
        let r = ((length + tol) / cell).ceil() as i32 + 1;
        let zr = if ndim == 3 { -r..=r } else { 0..=0 };
        let mut offsets = Vec::new();
        for dz in zr {
            for dy in -r..=r {
                for dx in -r..=r {
                    let n = ((dx * dx + dy * dy + dz * dz) as f64).sqrt() * cell;
                    if (n - length).abs() <= tol {
                        offsets.push([dx, dy, dz]);
                    }
                }
            }
        }
        let side = (2 * r + 1) as usize;
        let mut lookup = vec![NONE; side * side * if ndim == 3 { side } else { 1 }];
        let rz = if ndim == 3 { r } else { 0 };
        let mut s = Shell {
            offsets: Vec::new(),
            r,
            connected: false,
            lookup: Vec::new(),
            ndim,
            rz,
            side: side as u32,
            side_z: (2 * rz + 1) as u32,
        };
        for (i, d) in offsets.iter().enumerate() {
            lookup[s.slot(*d).expect("inside the cube")] = i as u32;
        }
        s.offsets = offsets;
        s.lookup = lookup;
        s.connected = s.flood_count() == s.offsets.len();
        s
    }

    /// Number of offsets reachable from the first one through adjacent offsets.
    fn flood_count(&self) -> usize {
        if self.offsets.is_empty() {
            return 0;
        }
        let mut seen = vec![false; self.offsets.len()];
        let mut stack = vec![0usize];
        seen[0] = true;
        let mut count = 1;
        let zr = if self.ndim == 3 { -1..=1 } else { 0..=0 };
        while let Some(i) = stack.pop() {
            for dz in zr.clone() {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        if let Some(j) = self.find(add(self.offsets[i], [dx, dy, dz]))
                            && !seen[j]
                        {
                            seen[j] = true;
                            count += 1;
                            stack.push(j);
                        }
                    }
                }
            }
        }
        count
    }

    #[inline]
    fn slot(&self, d: Point) -> Option<usize> {
        // Shifted to 0..side (a negative value wraps to a large u32 and fails the test too).
        let x = d[0].wrapping_add(self.r) as u32;
        let y = d[1].wrapping_add(self.r) as u32;
        let z = d[2].wrapping_add(self.rz) as u32;
        if x >= self.side || y >= self.side || z >= self.side_z {
            return None;
        }
        Some((x + self.side * (y + self.side * z)) as usize)
    }

    /// Index of offset `d` in `offsets`, if it belongs to the shell.
    #[inline]
    pub fn find(&self, d: Point) -> Option<usize> {
        let s = self.slot(d)?;
        let v = self.lookup[s];
        (v != NONE).then_some(v as usize)
    }

    /// The linear index step of every offset on `grid` ([`Grid::step`]), for inner loops
    /// that follow offsets between points inside the grid.
    pub fn steps(&self, grid: &Grid) -> Vec<isize> {
        self.offsets.iter().map(|d| grid.step(*d)).collect()
    }

    /// Length of the longest offset, in cells (0 for an empty shell).
    pub fn longest(&self) -> f64 {
        self.offsets
            .iter()
            .map(|d| ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64).sqrt())
            .fold(0.0, f64::max)
    }

    /// Number of offsets.
    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    /// Whether the shell is empty.
    pub fn is_empty(&self) -> bool {
        self.offsets.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_floors_negative_coordinates_instead_of_truncating() {
        let g = Grid {
            origin: Vector3::new(-1.0, -1.0, 0.0),
            cell: 0.5,
            dims: [5, 5, 1],
        };
        assert_eq!(g.nearest(&Vector3::new(-0.8, -1.2, 0.0)), Some([0, 0, 0]));
        assert_eq!(
            g.nearest(&Vector3::new(-1.3, 0.0, 0.0)),
            None,
            "outside, not clamped"
        );
        assert_eq!(g.nearest(&Vector3::new(1.2, 1.0, 0.0)), Some([4, 4, 0]));
        assert_eq!(g.nearest(&Vector3::new(1.3, 1.0, 0.0)), None);
    }

    #[test]
    fn points_and_contains_agree_with_the_linear_index() {
        let g = Grid {
            origin: Vector3::zeros(),
            cell: 1.0,
            dims: [4, 3, 2],
        };
        let pts = g.points();
        assert_eq!(pts.len(), g.len());
        for (i, p) in pts.iter().enumerate() {
            assert_eq!(*p, g.point(i));
            assert_eq!(g.index(*p), i);
            assert!(g.contains(*p));
        }
        for p in [
            [-1, 0, 0],
            [4, 0, 0],
            [0, -1, 0],
            [0, 3, 0],
            [0, 0, 2],
            [i32::MIN, 0, 0],
        ] {
            assert!(!g.contains(p), "{p:?}");
        }
    }

    #[test]
    fn around_lists_the_points_within_reach_of_the_true_position_inside_the_grid() {
        let g = Grid {
            origin: Vector3::zeros(),
            cell: 1.0,
            dims: [5, 5, 1],
        };
        // 1.4 per coordinate: x in [0.4, 2.4] -> 1, 2; y in [-0.6, 1.4] -> 0, 1 (inside).
        let a = g.around(&Vector3::new(1.4, 0.4, 0.0), 1.0);
        assert_eq!(a, vec![[1, 0, 0], [2, 0, 0], [1, 1, 0], [2, 1, 0]]);
        for p in &a {
            let d = g.world(*p) - Vector3::new(1.4, 0.4, 0.0);
            assert!(d.x.abs() <= 1.0 && d.y.abs() <= 1.0);
        }
        // On a grid point: the 3 x 3 block around it; outside the grid: nothing.
        assert_eq!(g.around(&Vector3::new(2.0, 2.0, 0.0), 1.0).len(), 9);
        assert!(g.around(&Vector3::new(9.0, 2.0, 0.0), 1.0).is_empty());
    }

    #[test]
    fn shell_of_ten_cells_is_a_connected_ring() {
        let s = Shell::new(0.5, 0.05, 0.025, 2);
        assert!(s.len() > 50);
        assert!(s.connected);
        assert!(s.offsets.iter().all(|d| {
            let n = ((d[0] * d[0] + d[1] * d[1]) as f64).sqrt() * 0.05;
            (n - 0.5).abs() <= 0.025
        }));
    }

    #[test]
    fn a_too_thin_shell_is_reported_disconnected() {
        // Radius 10 cells with tolerance 0.05 cells keeps only a few lattice points.
        let s = Shell::new(0.5, 0.05, 0.0025, 2);
        assert!(!s.connected);
    }
}
