//! Clearance of arm attitudes against the static obstacles (parry3d, exact distances).
//!
//! An attitude `(X, X + d)` of an arm of radius `r` is *clear* when its capsule, inflated by
//! the safety margin (so radius `r + margin`), keeps a positive distance from every obstacle.
//! [`AttitudeTable`] evaluates that once for every shell offset at every grid point, or at the
//! grid points a caller selects ([`AttitudeTable::build_at`]: the planner evaluates an arm only
//! where its joint can be), with a conservative fast path through a distance field at the grid
//! points (computed where it is read, [`LazyField`]): the segment lies in the two balls of
//! radius `|d|/2` around its ends, so it is clear when both ends are that far (plus the
//! inflated radius) from every obstacle, and blocked when an end is inside the inflated
//! radius; every attitude from a point is clear when the point is farther than the longest
//! attitude plus the inflated radius (the segment lies in the ball of radius `|d|` around it),
//! which decides most of the free space without reading the far ends. A second chance adds
//! the segment's midpoint: every point of the segment is within a quarter of its length of an
//! end or the midpoint. Only the rest needs an exact capsule query.

use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use parry3d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry3d_f64::query;
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, HalfSpace, SharedShape};
use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, Ordering};

mod segment_box;
pub use segment_box::{segment_box_distance, segment_box_nearest};

use crate::grid::{Grid, Shell, add};
use crate::scene::{Obstacle, Shape};

/// The obstacles as parry shapes.
pub struct Obstacles {
    shapes: Vec<(SharedShape, Isometry3<f64>)>,
    /// World bounding box of every shape (a half-space's is unbounded), for a cheap prefilter.
    aabbs: Vec<Aabb>,
    /// Obstacle names, index-aligned with the shapes.
    pub names: Vec<String>,
}

impl Obstacles {
    /// Convert the scene's obstacles (MuJoCo frames: capsules and cylinders along local z).
    pub fn new(obstacles: &[Obstacle]) -> Obstacles {
        let shapes = obstacles
            .iter()
            .map(|o| to_parry(&o.shape, &o.pose))
            .collect::<Vec<_>>();
        let aabbs = shapes.iter().map(|(s, iso)| s.compute_aabb(iso)).collect();
        Obstacles {
            shapes,
            aabbs,
            names: obstacles.iter().map(|o| o.name.clone()).collect(),
        }
    }

    /// The first obstacle (by index) within `margin` of `shape` placed at `pose` (MuJoCo
    /// frame conventions), if any.
    pub fn shape_blocker(
        &self,
        shape: &Shape,
        pose: &Isometry3<f64>,
        margin: f64,
    ) -> Option<usize> {
        let (s, iso) = to_parry(shape, pose);
        let aabb = s.compute_aabb(&iso).loosened(margin);
        (0..self.shapes.len()).find(|&i| {
            if !self.aabbs[i].intersects(&aabb) {
                return false;
            }
            let (o, oiso) = &self.shapes[i];
            query::distance(&iso, s.as_ref(), oiso, o.as_ref())
                .expect("parry supports every pair of box, ball, capsule, cylinder, half-space")
                <= margin
        })
    }

    /// Number of obstacles.
    pub fn len(&self) -> usize {
        self.shapes.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.shapes.is_empty()
    }

    /// Distance from a point to the nearest obstacle (0 inside one); infinity without obstacles.
    pub fn point_distance(&self, p: &Vector3<f64>) -> f64 {
        let pt = Point3::from(*p);
        self.shapes
            .iter()
            .map(|(s, iso)| s.distance_to_point(iso, &pt, true))
            .fold(f64::INFINITY, f64::min)
    }

    /// Distance from a point to the nearest obstacle where it is at most `limit`, else some
    /// value above `limit`: [`Obstacles::point_distance`] for a caller that only compares the
    /// distance with thresholds up to `limit`. Obstacles whose bounding box, widened by
    /// `limit` (and 1e-6 m for rounding), does not hold the point are skipped: every point of
    /// such an obstacle is farther than `limit`, so when the nearest obstacle is within
    /// `limit` it is kept and the result is its exact distance, bit for bit.
    pub fn point_distance_upto(&self, p: &Vector3<f64>, limit: f64) -> f64 {
        let pt = Point3::from(*p);
        let w = limit + 1e-6;
        self.shapes
            .iter()
            .zip(&self.aabbs)
            .filter(|(_, b)| (0..3).all(|j| pt[j] >= b.mins[j] - w && pt[j] <= b.maxs[j] + w))
            .map(|((s, iso), _)| s.distance_to_point(iso, &pt, true))
            .fold(f64::INFINITY, f64::min)
    }

    /// The first obstacle (by index) closer than `radius` to the segment `a`-`b`, if any.
    /// Obstacles whose bounding box is farther than `radius` from the segment's are skipped.
    pub fn capsule_blocker(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        radius: f64,
    ) -> Option<usize> {
        let seg_box = Aabb::new(Point3::from(a.inf(b)), Point3::from(a.sup(b))).loosened(radius);
        let seg = Capsule::new(Point3::from(*a), Point3::from(*b), 0.0);
        (0..self.shapes.len()).find(|&i| {
            if !self.aabbs[i].intersects(&seg_box) {
                return false;
            }
            self.segment_distance(&seg, i) <= radius
        })
    }

    /// Distance between the segment `seg` (a capsule of radius 0) and obstacle `i` (0 where
    /// they meet): in closed form for a box ([`segment_box_distance`]: GJK's iterations cost
    /// ten times more), else parry's.
    fn segment_distance(&self, seg: &Capsule, i: usize) -> f64 {
        let (s, iso) = &self.shapes[i];
        match s.as_cuboid() {
            Some(c) => segment_box_distance(
                &iso.inverse_transform_point(&seg.segment.a).coords,
                &iso.inverse_transform_point(&seg.segment.b).coords,
                &c.half_extents,
            ),
            None => query::distance(&Isometry3::identity(), seg, iso, s.as_ref())
                .expect("parry supports capsule against box, ball, capsule, cylinder, half-space"),
        }
    }

    /// A cheap lower bound of the gap between the capsule `a`-`b` of `radius` and obstacle
    /// `i` ([`Obstacles::capsule_signed_distance`]): the gap between their bounding boxes,
    /// less the radius; minus infinity where the boxes meet (the capsule may be inside the
    /// obstacle deeper than its radius).
    pub fn capsule_gap_bound(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        radius: f64,
        i: usize,
    ) -> f64 {
        let (lo, hi) = (a.inf(b), a.sup(b));
        let o = &self.aabbs[i];
        let d2: f64 = (0..3)
            .map(|k| {
                let g = (o.mins[k] - hi[k]).max(lo[k] - o.maxs[k]).max(0.0);
                g * g
            })
            .sum();
        if d2 == 0.0 {
            return f64::NEG_INFINITY;
        }
        d2.sqrt() - radius
    }

    /// Signed distance between the capsule `a`-`b` of `radius` and obstacle `i`: positive
    /// gap, or minus the penetration depth (exact, parry's contact query).
    pub fn capsule_signed_distance(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        radius: f64,
        i: usize,
    ) -> f64 {
        let (s, iso) = &self.shapes[i];
        // (The shortening asks this for every arm at every configuration it checks.)
        let d = self.segment_distance(&Capsule::new(Point3::from(*a), Point3::from(*b), 0.0), i);
        if d > 0.0 {
            return d - radius;
        }
        let cap = Capsule::new(Point3::from(*a), Point3::from(*b), radius);
        query::contact(&Isometry3::identity(), &cap, iso, s.as_ref(), 0.0)
            .expect("supported shape pair")
            .map(|c| c.dist)
            .unwrap_or(-radius)
    }

    /// The distance between the segment `a`-`b` and obstacle `i`
    /// ([`Obstacles::capsule_signed_distance`] plus the radius, bit for bit, where it is
    /// positive), and for a box the point of the segment that distance away (its closed form
    /// has it at no cost; [`Obstacles::segment_plane`] reads it).
    pub fn segment_nearest(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        i: usize,
    ) -> (f64, Option<Vector3<f64>>) {
        let (s, iso) = &self.shapes[i];
        match s.as_cuboid() {
            Some(c) => {
                let (la, lb) = (
                    iso.inverse_transform_point(&Point3::from(*a)).coords,
                    iso.inverse_transform_point(&Point3::from(*b)).coords,
                );
                let (d, t) = segment_box_nearest(&la, &lb, &c.half_extents);
                (d, Some(a + t * (b - a)))
            }
            None => {
                let seg = Capsule::new(Point3::from(*a), Point3::from(*b), 0.0);
                (self.segment_distance(&seg, i), None)
            }
        }
    }

    /// A plane that holds obstacle `i` on its far side, a unit normal `n` and offset `o` such
    /// that `n · x <= o` for every point `x` of the obstacle, through the obstacle's point
    /// nearest to `near` (a point of the segment `a`-`b` nearest to it,
    /// [`Obstacles::segment_nearest`]'s; parry's closest points where that is `None`). Every
    /// obstacle shape is convex, and the plane through a convex set's nearest point to a point
    /// `p` outside, normal to `p` less that point, holds the set on its far side. `None` where
    /// the segment meets the obstacle.
    pub fn segment_plane(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        i: usize,
        near: Option<Vector3<f64>>,
    ) -> Option<(Vector3<f64>, f64)> {
        let (s, iso) = &self.shapes[i];
        let p = match near {
            Some(p) => Point3::from(p),
            None => {
                let seg = Capsule::new(Point3::from(*a), Point3::from(*b), 0.0);
                let id = Isometry3::identity();
                match query::closest_points(&id, &seg, iso, s.as_ref(), f64::MAX) {
                    Ok(query::ClosestPoints::WithinMargin(p, _)) => p,
                    _ => return None,
                }
            }
        };
        let c = s.project_point(iso, &p, true).point;
        let n = (p - c).try_normalize(0.0)?;
        Some((n, n.dot(&c.coords)))
    }

    /// Obstacles within `range` of a shape at `pose` (a work-piece geom), each with its exact
    /// signed distance (positive gap, or minus the penetration depth; parry's contact query),
    /// by index. Obstacles whose bounding box is farther than `range` are skipped.
    pub fn shape_signed_distances(
        &self,
        shape: &Shape,
        pose: &Isometry3<f64>,
        range: f64,
    ) -> Vec<(usize, f64)> {
        let (s, iso) = to_parry(shape, pose);
        let aabb = s.compute_aabb(&iso).loosened(range);
        (0..self.shapes.len())
            .filter(|&i| self.aabbs[i].intersects(&aabb))
            .filter_map(|i| {
                let (o, oiso) = &self.shapes[i];
                query::contact(&iso, s.as_ref(), oiso, o.as_ref(), range)
                    .expect("parry supports the scene's convex shapes")
                    .map(|c| (i, c.dist))
            })
            .collect()
    }

    /// Indices of the obstacles whose bounding box comes within `radius` of the segment's.
    pub fn near(&self, a: &Vector3<f64>, b: &Vector3<f64>, radius: f64) -> Vec<usize> {
        let seg_box = Aabb::new(Point3::from(a.inf(b)), Point3::from(a.sup(b))).loosened(radius);
        (0..self.shapes.len())
            .filter(|&i| self.aabbs[i].intersects(&seg_box))
            .collect()
    }
}

/// A scene shape at a pose as a parry shape (MuJoCo's cylinders run along local z, parry's
/// along y).
pub fn to_parry(shape: &Shape, pose: &Isometry3<f64>) -> (SharedShape, Isometry3<f64>) {
    let y_to_z = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
    match *shape {
        Shape::Box { half } => (SharedShape::new(Cuboid::new(half)), *pose),
        Shape::Sphere { radius } => (SharedShape::new(Ball::new(radius)), *pose),
        Shape::Capsule {
            radius,
            half_length,
        } => (SharedShape::new(Capsule::new_z(half_length, radius)), *pose),
        Shape::Cylinder {
            radius,
            half_length,
        } => (
            SharedShape::new(Cylinder::new(half_length, radius)),
            pose * y_to_z,
        ),
        Shape::HalfSpace => (SharedShape::new(HalfSpace::new(Vector3::z_axis())), *pose),
    }
}

/// Distance from every grid point to the nearest obstacle.
pub fn distance_field(grid: &Grid, obstacles: &Obstacles) -> Vec<f64> {
    (0..grid.len())
        .into_par_iter()
        .map(|i| obstacles.point_distance(&grid.world(grid.point(i))))
        .collect()
}

/// Bits of a [`LazyField`] entry not computed yet (a NaN, which
/// [`Obstacles::point_distance_upto`] never returns: `f64::min` drops NaNs).
const NOT_YET: u64 = u64::MAX;

/// The distance field of [`distance_field`] up to a limit (exact where the distance is at most
/// `limit`, some value above it elsewhere: [`Obstacles::point_distance_upto`]), computed
/// point by point on first use and kept, so that clearance tables restricted to part of the
/// grid ([`AttitudeTable::build_at`]) pay only for the points they read, and for the
/// obstacles near them. Safe to share between threads: two threads that race on a point
/// compute the same value.
pub struct LazyField<'a> {
    grid: &'a Grid,
    obstacles: &'a Obstacles,
    limit: f64,
    values: Vec<AtomicU64>,
}

impl<'a> LazyField<'a> {
    /// An empty field over `grid`, exact up to `limit` (at least the
    /// [`AttitudeTable::field_limit`] of every table built from it).
    pub fn new(grid: &'a Grid, obstacles: &'a Obstacles, limit: f64) -> LazyField<'a> {
        LazyField {
            grid,
            obstacles,
            limit,
            values: (0..grid.len()).map(|_| AtomicU64::new(NOT_YET)).collect(),
        }
    }

    /// Distance from grid point `i` to the nearest obstacle, if at most the limit; else some
    /// value above the limit.
    #[inline]
    pub fn get(&self, i: usize) -> f64 {
        let v = self.values[i].load(Ordering::Relaxed);
        if v != NOT_YET {
            return f64::from_bits(v);
        }
        let d = self
            .obstacles
            .point_distance_upto(&self.grid.world(self.grid.point(i)), self.limit);
        self.values[i].store(d.to_bits(), Ordering::Relaxed);
        d
    }

    /// The distance up to which the field is exact.
    pub fn limit(&self) -> f64 {
        self.limit
    }

    /// Number of grid points computed so far.
    pub fn computed(&self) -> usize {
        self.values
            .iter()
            .filter(|v| v.load(Ordering::Relaxed) != NOT_YET)
            .count()
    }
}

/// Row of a grid point whose attitudes were not evaluated.
const NO_ROW: u32 = u32::MAX;

/// Clearance of the attitudes `(X, X + d)`, `d` a shell offset with `X + d` inside the grid,
/// for the grid points `X` it was built at (every point with [`AttitudeTable::build`], the
/// points a caller selects with [`AttitudeTable::build_at`]). Stored as bits, one row of
/// words per evaluated point, rows in grid order.
///
/// Reading an attitude at a point that was not evaluated panics rather than answering "not
/// clear": a table built for part of the grid must be built for every point its readers can
/// ask about (the planner's tables: see `read_region` in `plan`, which argues why).
#[derive(Debug, Clone)]
pub struct AttitudeTable {
    words_per_point: usize,
    /// Row of every grid point in `bits`, [`NO_ROW`] where not evaluated.
    row: Vec<u32>,
    bits: Vec<u64>,
    /// Number of attitudes that needed an exact capsule query (the rest took the fast path).
    pub exact_queries: usize,
}

impl AttitudeTable {
    /// Evaluate every attitude for an arm with `shell` and inflated radius `radius`, at every
    /// grid point (`field`: [`distance_field`]).
    pub fn build(
        grid: &Grid,
        shell: &Shell,
        radius: f64,
        obstacles: &Obstacles,
        field: &[f64],
    ) -> AttitudeTable {
        let points: Vec<u32> = (0..grid.len() as u32).collect();
        // Exact everywhere.
        let limit = f64::INFINITY;
        Self::evaluate(
            grid,
            shell,
            (radius, obstacles),
            (|i| field[i], limit),
            points,
        )
    }

    /// Evaluate the attitudes at the grid points `X` with `at[X]` only (the same verdicts as
    /// [`AttitudeTable::build`] there); the distance field is computed where it is read, at
    /// the ends `X` and `X + d`. `field` must be exact up to the table's
    /// [`AttitudeTable::field_limit`] (asserted).
    pub fn build_at(
        grid: &Grid,
        shell: &Shell,
        radius: f64,
        obstacles: &Obstacles,
        field: &LazyField,
        at: &[bool],
    ) -> AttitudeTable {
        assert_eq!(at.len(), grid.len(), "one flag per grid point");
        assert!(
            field.limit() >= Self::field_limit(grid, shell, radius),
            "the distance field is exact up to {} m, the table compares up to {} m",
            field.limit(),
            Self::field_limit(grid, shell, radius)
        );
        let points: Vec<u32> = (0..grid.len() as u32).filter(|&i| at[i as usize]).collect();
        let limit = field.limit();
        Self::evaluate(
            grid,
            shell,
            (radius, obstacles),
            (|i| field.get(i), limit),
            points,
        )
    }

    /// The largest distance the table's tests compare the distance field with: the far
    /// test's, the longest attitude plus the inflated radius ([`far_distance`]; every other
    /// test compares up to half of it). Beyond it only "farther" matters, which is what lets
    /// [`LazyField`] skip the obstacles farther than this.
    pub fn field_limit(grid: &Grid, shell: &Shell, radius: f64) -> f64 {
        far_distance(&half_lengths(grid, shell), radius)
    }

    /// The table at `points`, `field` the distance field: exact where at most `limit`, some
    /// value above it elsewhere.
    fn evaluate(
        grid: &Grid,
        shell: &Shell,
        (radius, obstacles): (f64, &Obstacles),
        (field, limit): (impl Fn(usize) -> f64 + Sync, f64),
        points: Vec<u32>,
    ) -> AttitudeTable {
        let wpp = shell.len().div_ceil(64).max(1);
        let half_len = half_lengths(grid, shell);
        let far = far_distance(&half_len, radius);
        let all = ShellRow::new(grid, shell, wpp);
        let mids = Midpoints::new(grid, shell);
        let mut bits = vec![0u64; points.len() * wpp];
        let exact_queries = bits
            .par_chunks_mut(wpp)
            .zip(points.par_iter())
            .map(|(words, &i)| {
                let i = i as usize;
                let x = grid.point(i);
                let fx = field(i);
                let wx = grid.world(x);
                let mut exact = 0;
                if fx <= radius {
                    // An end within the inflated radius blocks every attitude from here,
                    // whatever the other end: no far end's distance is needed.
                    return exact;
                }
                if fx > far {
                    // Every point of an attitude from here lies within its length of `X`, and
                    // the distance to the obstacles falls no faster than the distance moved:
                    // every attitude that ends inside the grid is clear.
                    all.fill(grid, shell, x, words);
                    return exact;
                }
                for (k, d) in shell.offsets.iter().enumerate() {
                    let y = add(x, *d);
                    if !grid.contains(y) {
                        continue;
                    }
                    let fy = field(grid.index(y));
                    let clear = if fy <= radius {
                        false
                    } else if fx > half_len[k] + radius && fy > half_len[k] + radius {
                        true
                    } else {
                        // Second chance: every point of the segment is within a quarter of
                        // its length of an end or of its midpoint.
                        let q = half_len[k] / 2.0 + radius;
                        if fx > q && fy > q && field(mids.at(i, k)).min(limit) - mids.gap[k] > q {
                            // The field at the grid point nearest the midpoint, less how
                            // far that is, already clears it (the distance falls no faster
                            // than the distance moved): the test below would say so too.
                            words[k / 64] |= 1 << (k % 64);
                            continue;
                        }
                        let wy = grid.world(y);
                        // (`fm` is only compared with `radius` and `q`: exact up to `q`.)
                        let fm = obstacles.point_distance_upto(&((wx + wy) / 2.0), q);
                        if fm <= radius {
                            false
                        } else if fx > q && fy > q && fm > q {
                            true
                        } else {
                            exact += 1;
                            obstacles.capsule_blocker(&wx, &wy, radius).is_none()
                        }
                    };
                    if clear {
                        words[k / 64] |= 1 << (k % 64);
                    }
                }
                exact
            })
            .sum();
        let mut row = vec![NO_ROW; grid.len()];
        for (r, &i) in points.iter().enumerate() {
            row[i as usize] = r as u32;
        }
        AttitudeTable {
            words_per_point: wpp,
            row,
            bits,
            exact_queries,
        }
    }

    /// Remove (mark not clear) every attitude `(X, X + d_k)` for which `allowed(X, X + d_k)`
    /// is false: how locus and attitude constraints are applied.
    pub fn restrict(
        &mut self,
        grid: &Grid,
        shell: &Shell,
        allowed: impl Fn(&Vector3<f64>, &Vector3<f64>) -> bool + Sync,
    ) {
        let wpp = self.words_per_point;
        let points: Vec<usize> = (0..self.row.len()).filter(|&i| self.evaluated(i)).collect();
        self.bits
            .par_chunks_mut(wpp)
            .enumerate()
            .for_each(|(r, words)| {
                let x = grid.point(points[r]);
                let wx = grid.world(x);
                for (k, d) in shell.offsets.iter().enumerate() {
                    if words[k / 64] >> (k % 64) & 1 == 1 {
                        let y = add(x, *d);
                        if !allowed(&wx, &grid.world(y)) {
                            words[k / 64] &= !(1 << (k % 64));
                        }
                    }
                }
            });
    }

    /// Whether attitude (point `i`, offset `k`) is clear.
    ///
    /// Panics when the table was not evaluated at point `i` (see [`AttitudeTable`]).
    #[inline]
    pub fn clear(&self, i: usize, k: usize) -> bool {
        let r = self.row[i];
        if r == NO_ROW {
            not_evaluated(i);
        }
        self.bits[r as usize * self.words_per_point + k / 64] >> (k % 64) & 1 == 1
    }

    /// The clear bits of every attitude at point `i` (offset `k` is bit `k % 64` of word
    /// `k / 64`), for a reader that asks about many offsets of one point.
    ///
    /// Panics when the table was not evaluated at point `i` (see [`AttitudeTable`]).
    #[inline]
    pub fn words(&self, i: usize) -> &[u64] {
        let r = self.row[i];
        if r == NO_ROW {
            not_evaluated(i);
        }
        let from = r as usize * self.words_per_point;
        &self.bits[from..from + self.words_per_point]
    }

    /// Whether the table was evaluated at grid point `i`.
    #[inline]
    pub fn evaluated(&self, i: usize) -> bool {
        self.row[i] != NO_ROW
    }

    /// Number of grid points the table was evaluated at.
    pub fn points(&self) -> usize {
        self.bits.len() / self.words_per_point
    }

    /// Bytes used.
    pub fn bytes(&self) -> usize {
        self.bits.len() * 8 + self.row.len() * 4
    }
}

/// Slack of the far test (metres): far above any rounding of the distances compared, far
/// below anything a grid resolves.
const FAR_SLACK: f64 = 1e-9;

/// The distance from the obstacles beyond which every attitude from a point is clear: the
/// longest attitude (twice the longest half length) plus the inflated radius, plus
/// [`FAR_SLACK`].
fn far_distance(half_len: &[f64], radius: f64) -> f64 {
    2.0 * half_len.iter().copied().fold(0.0, f64::max) + radius + FAR_SLACK
}

/// A table row with every attitude set, for the points whose attitudes all end inside the
/// grid (at least the shell's reach from every side), and the per-offset test elsewhere.
struct ShellRow {
    words: Vec<u64>,
    /// The shell's largest offset along each axis, in cells.
    reach: [i32; 3],
}

impl ShellRow {
    fn new(grid: &Grid, shell: &Shell, wpp: usize) -> ShellRow {
        let mut words = vec![0u64; wpp];
        for k in 0..shell.len() {
            words[k / 64] |= 1 << (k % 64);
        }
        let mut reach = [0i32; 3];
        for d in &shell.offsets {
            for a in 0..3 {
                reach[a] = reach[a].max(d[a].abs());
            }
        }
        debug_assert!((0..3).all(|a| reach[a] == 0 || grid.dims[a] > 1));
        ShellRow { words, reach }
    }

    /// Set the bit of every offset whose far end `x + d` lies inside the grid.
    fn fill(&self, grid: &Grid, shell: &Shell, x: crate::grid::Point, words: &mut [u64]) {
        if grid.contains_around(x, self.reach) {
            words.copy_from_slice(&self.words);
            return;
        }
        for (k, d) in shell.offsets.iter().enumerate() {
            if grid.contains(add(x, *d)) {
                words[k / 64] |= 1 << (k % 64);
            }
        }
    }
}

/// Per shell offset `d`: the grid point nearest the midpoint of an attitude `(X, X + d)`
/// (`X + floor(d / 2)`, between the two ends, so inside the grid with them), as an index step
/// from `X`, and at most how far it is from the midpoint (half a cell per odd coordinate of
/// `d`, squared and summed, plus 1e-9 m for rounding).
struct Midpoints {
    step: Vec<isize>,
    gap: Vec<f64>,
}

impl Midpoints {
    fn new(grid: &Grid, shell: &Shell) -> Midpoints {
        let (step, gap) = shell
            .offsets
            .iter()
            .map(|d| {
                let half = d.map(|c| c.div_euclid(2));
                let odd = d.iter().filter(|c| c.rem_euclid(2) == 1).count();
                (
                    grid.step(half),
                    0.5 * grid.cell * (odd as f64).sqrt() + 1e-9,
                )
            })
            .unzip();
        Midpoints { step, gap }
    }

    /// The grid index of the point nearest the midpoint of attitude `k` from grid index `i`.
    #[inline]
    fn at(&self, i: usize, k: usize) -> usize {
        i.wrapping_add_signed(self.step[k])
    }
}

/// Half the length of every shell offset (metres).
fn half_lengths(grid: &Grid, shell: &Shell) -> Vec<f64> {
    shell
        .offsets
        .iter()
        .map(|d| 0.5 * grid.cell * ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64).sqrt())
        .collect()
}

#[cold]
#[inline(never)]
fn not_evaluated(i: usize) -> ! {
    panic!(
        "attitude table read at grid point {i}, where it was not evaluated: its builder's mask \
         misses a point a reader can ask about"
    )
}

#[cfg(test)]
mod tests;
