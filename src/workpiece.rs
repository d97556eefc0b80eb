//! The held work-piece on the grid: its discrete poses, grasp offsets, clearance and the
//! snapping of closed keyframes (DESIGN §4).
//!
//! A pose is the grid point of the work-piece body's origin plus an orientation index `o`:
//! a turn of `o * step` about world z applied to the start orientation (planar chains turn
//! about z anyway; spatial work-pieces keep their start's roll and pitch, which keeps a level
//! work-piece level). `K` orientations make a full turn; `K` is the smallest multiple of 4
//! for which one step moves no grasp point by more than one cell (chord `2 rho sin(pi/K) <=
//! cell`, `rho` the farthest grasp from the origin), so a rounded grasp point moves at most
//! one cell too. A `workpiece orientation=fixed` constraint without a region makes `K = 1`.
//!
//! [`Pose`] and [`PoseSpace`] are what the cooperative search ([`crate::coop`]) sees of the
//! work-piece: grid poses, grasp offsets, adjacency and a clearance test. [`PoseSet`] makes
//! them from a scene (orientation count, grasp offsets, margin, start and goal poses) and
//! holds the cached clearance test; [`snap_closed`] snaps a closed keyframe onto the grid.
//!
//! Core module: geometry and the grid only.

use std::sync::atomic::{AtomicU8, Ordering};

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::clearance::Obstacles;
use crate::grid::{Grid, Point, Shell, add, cheb};
use crate::scene::{Constraint, Dim, OrientationRule, Scene, Workpiece};

/// A discrete work-piece pose: reference grid point and orientation index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Pose {
    /// Reference point of the work-piece.
    pub point: Point,
    /// Orientation index, `0..orientations`.
    pub orientation: usize,
}

/// The work-piece's discrete poses and what they imply.
pub struct PoseSpace<'a> {
    /// Number of orientations `K` (1 for a fixed orientation).
    pub orientations: usize,
    /// Whether orientation `K-1` is next to orientation 0 (a full turn).
    pub cyclic: bool,
    /// `grasp[o][m]`: grid offset from the reference point to manipulator `m`'s grasp point
    /// at orientation `o`.
    pub grasp: Vec<Vec<Point>>,
    /// Whether the work-piece is clear of obstacles (and allowed by its constraints) at a pose.
    pub clear: &'a (dyn Fn(Pose) -> bool + Sync),
    /// The start pose.
    pub start: Pose,
    /// The goal pose.
    pub goal: Pose,
}

impl PoseSpace<'_> {
    /// Grasp point of manipulator `m` at pose `w`.
    pub fn grasp_point(&self, w: Pose, m: usize) -> Point {
        add(w.point, self.grasp[w.orientation][m])
    }

    /// Orientations next to `o` (itself first), deduplicated.
    pub(crate) fn orientation_moves(&self, o: usize) -> Vec<usize> {
        let k = self.orientations;
        let mut v = vec![o];
        if k > 1 {
            if o + 1 < k {
                v.push(o + 1);
            } else if self.cyclic {
                v.push(0);
            }
            if o > 0 {
                v.push(o - 1);
            } else if self.cyclic {
                v.push(k - 1);
            }
        }
        v.dedup();
        if v.len() == 3 && v[1] == v[2] {
            v.pop();
        }
        v
    }

    /// Whether `a` and `b` are the same pose or one move apart (reference point equal or
    /// adjacent, orientation equal or one step apart).
    pub fn adjacent(&self, a: Pose, b: Pose) -> bool {
        cheb(a.point, b.point) <= 1
            && self
                .orientation_moves(a.orientation)
                .contains(&b.orientation)
    }
}

/// The work-piece's pose set on a grid.
pub struct PoseSet<'s> {
    /// The work-piece.
    pub workpiece: &'s Workpiece,
    /// The grid.
    pub grid: Grid,
    /// Planar or spatial.
    pub dim: Dim,
    /// Number of orientations.
    pub orientations: usize,
    /// Angle of one orientation step (radians).
    pub step: f64,
    /// Height of the body origin (planar models keep it).
    pub z: f64,
    /// Margin of the work-piece's clearance test (metres).
    pub margin: f64,
    /// `grasp[o][g]`: grid offset of grasp `g` at orientation `o`.
    pub grasp: Vec<Vec<Point>>,
    /// The start and goal poses.
    pub start: Pose,
    /// The goal pose.
    pub goal: Pose,
    constraints: Vec<Constraint>,
    cache: Vec<AtomicU8>,
}

/// Why a pose set could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseSetError {
    /// The body origin lies outside the grid at keyframe `key`.
    #[error(
        "keyframe '{key}': the work-piece origin at ({:.3}, {:.3}, {:.3}) lies outside the grid",
        .at.x, .at.y, .at.z
    )]
    Outside { key: &'static str, at: Vector3<f64> },
    /// The goal orientation is not a turn about world z of the start orientation, or the
    /// constraints forbid it.
    #[error("{0}")]
    Orientation(String),
}

impl<'s> PoseSet<'s> {
    /// Build the pose set. `arm_margin` is the arms' clearance margin; the work-piece's adds
    /// half of the largest displacement one orientation step gives any of its points.
    pub fn new(
        scene: &'s Scene,
        workpiece: &'s Workpiece,
        grid: &Grid,
        arm_margin: f64,
    ) -> Result<PoseSet<'s>, PoseSetError> {
        let cell = grid.cell;
        let orientations = orientation_count(scene, workpiece, cell);
        let step = std::f64::consts::TAU / orientations as f64;
        let extent = workpiece.extent();
        let margin = if orientations > 1 {
            arm_margin + 0.5 * extent * 2.0 * (step / 2.0).sin()
        } else {
            arm_margin
        };
        let planar = matches!(scene.dim, Dim::Planar { .. });
        let grasp = grasp_offsets(workpiece, orientations, step, planar, cell);
        let point = |key: &'static str, at: Vector3<f64>| {
            let mut q = at;
            if planar {
                q.z = grid.origin.z;
            }
            grid.nearest(&q).ok_or(PoseSetError::Outside { key, at })
        };
        let start = Pose {
            point: point("start", workpiece.start.translation.vector)?,
            orientation: 0,
        };
        let o_goal = goal_orientation(workpiece, orientations, step)?;
        let goal = Pose {
            point: point("goal", workpiece.goal.translation.vector)?,
            orientation: o_goal,
        };
        let n = grid.len() * orientations;
        Ok(PoseSet {
            workpiece,
            grid: grid.clone(),
            dim: scene.dim,
            orientations,
            step,
            z: workpiece.start.translation.z,
            margin,
            grasp,
            start,
            goal,
            constraints: scene.constraints.clone(),
            cache: (0..n).map(|_| AtomicU8::new(0)).collect(),
        })
    }

    /// Grid point of grasp `g` at the goal pose.
    pub fn goal_grasp(&self, g: usize) -> Point {
        add(self.goal.point, self.grasp[self.goal.orientation][g])
    }

    /// World pose of the work-piece body at a grid pose.
    pub fn iso(&self, w: Pose) -> Isometry3<f64> {
        let mut p = self.grid.world(w.point);
        if matches!(self.dim, Dim::Planar { .. }) {
            p.z = self.z;
        }
        let rot =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), w.orientation as f64 * self.step)
                * self.workpiece.start.rotation;
        Isometry3::from_parts(Translation3::from(p), rot)
    }

    /// Exact world position of grasp `g` at pose `w`.
    pub fn grasp_world(&self, w: Pose, g: usize) -> Vector3<f64> {
        (self.iso(w) * Point3::from(self.workpiece.grasps[g].local)).coords
    }

    /// Whether the work-piece constraints allow pose `w`.
    pub fn allowed(&self, w: Pose) -> bool {
        let planar = matches!(self.dim, Dim::Planar { .. });
        let at = self.iso(w).translation.vector;
        let angle = {
            let a = w.orientation as f64 * self.step;
            (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
        };
        self.constraints.iter().all(|c| match c {
            Constraint::Workpiece { when, rule, .. } => {
                if let Some(r) = when
                    && !r.contains(&at, planar)
                {
                    return true;
                }
                match rule {
                    OrientationRule::Fixed => w.orientation == 0,
                    // Orientations turn about the vertical only; the start is checked level.
                    OrientationRule::Level => true,
                    OrientationRule::Angle { lo, hi } => angle >= lo - 1e-9 && angle <= hi + 1e-9,
                }
            }
            Constraint::Arm { .. } => true,
        })
    }

    /// Whether the work-piece, inflated by the margin, is clear of every obstacle at `w` and
    /// allowed by the constraints. Evaluated once per pose and cached.
    pub fn clear(&self, w: Pose, obstacles: &Obstacles) -> bool {
        let i = self.grid.index(w.point) * self.orientations + w.orientation;
        match self.cache[i].load(Ordering::Relaxed) {
            1 => return true,
            2 => return false,
            _ => {}
        }
        let ok = self.allowed(w) && self.blocker(w, obstacles, self.margin).is_none();
        self.cache[i].store(if ok { 1 } else { 2 }, Ordering::Relaxed);
        ok
    }

    /// The first (geom, obstacle) pair closer than `margin` at pose `w`.
    pub fn blocker(&self, w: Pose, obstacles: &Obstacles, margin: f64) -> Option<(usize, usize)> {
        self.blocker_at(&self.iso(w), obstacles, margin)
    }

    /// The first (geom, obstacle) pair closer than `margin` with the work-piece body at
    /// `iso` (any pose, on the grid or not).
    pub fn blocker_at(
        &self,
        iso: &Isometry3<f64>,
        obstacles: &Obstacles,
        margin: f64,
    ) -> Option<(usize, usize)> {
        self.workpiece
            .geoms
            .iter()
            .enumerate()
            .find_map(|(g, geom)| {
                obstacles
                    .shape_blocker(&geom.shape, &(iso * geom.local), margin)
                    .map(|o| (g, o))
            })
    }
}

/// Number of orientations `K` of a pose set: 1 when a `workpiece orientation=fixed`
/// constraint holds everywhere or every grasp lies on the vertical through the origin; else
/// the smallest multiple of 4 (at least 4) for which one step moves no grasp point by more
/// than one cell (`rho` the farthest grasp from the vertical, in cells).
fn orientation_count(scene: &Scene, workpiece: &Workpiece, cell: f64) -> usize {
    let r0 = workpiece.start.rotation;
    let fixed = scene.constraints.iter().any(|c| {
        matches!(
            c,
            Constraint::Workpiece {
                when: None,
                rule: OrientationRule::Fixed,
                ..
            }
        )
    });
    let rho = workpiece
        .grasps
        .iter()
        .map(|g| {
            let v = r0 * g.local;
            (v.x * v.x + v.y * v.y).sqrt() / cell
        })
        .fold(0.0, f64::max);
    if fixed || rho < 1e-9 {
        1
    } else {
        let need = std::f64::consts::PI / (1.0 / (2.0 * rho)).min(1.0).asin();
        (((need - 1e-9) / 4.0).ceil() as usize * 4).max(4)
    }
}

/// `grasp[o][g]`: grid offset (rounded, in cells) of grasp `g` from the origin at orientation
/// `o`, a turn of `o * step` about world z of the start orientation; z stays 0 when `planar`.
fn grasp_offsets(
    workpiece: &Workpiece,
    orientations: usize,
    step: f64,
    planar: bool,
    cell: f64,
) -> Vec<Vec<Point>> {
    let r0 = workpiece.start.rotation;
    (0..orientations)
        .map(|o| {
            let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), o as f64 * step) * r0;
            workpiece
                .grasps
                .iter()
                .map(|g| {
                    let v = rot * g.local / cell;
                    let r = |x: f64| (x + 0.5).floor() as i32;
                    [r(v.x), r(v.y), if planar { 0 } else { r(v.z) }]
                })
                .collect()
        })
        .collect()
}

/// The goal's orientation index: the goal orientation must be a turn about world z of the
/// start orientation, snapped to the nearest of the `orientations` steps; with one
/// orientation the turn must be zero.
fn goal_orientation(
    workpiece: &Workpiece,
    orientations: usize,
    step: f64,
) -> Result<usize, PoseSetError> {
    let r0 = workpiece.start.rotation;
    let turn = workpiece.goal.rotation * r0.inverse();
    let up = turn * Vector3::z();
    if (up - Vector3::z()).norm() > 1e-6 {
        return Err(PoseSetError::Orientation(format!(
            "the goal orientation is not a turn about world z of the start orientation (bfa's orientations turn about the vertical; the goal tilts it, world z goes to {up:?})"
        )));
    }
    let angle = {
        let x = turn * Vector3::x();
        x.y.atan2(x.x)
    };
    let o_goal = ((angle / step).round() as i64).rem_euclid(orientations as i64) as usize;
    let snapped = o_goal as f64 * step;
    let err = ((angle - snapped + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI)
        .abs();
    if orientations == 1 && err > 1e-6 {
        return Err(PoseSetError::Orientation(format!(
            "the orientation is fixed (constraint or point grasp), but the goal turns the work-piece by {:.2} deg",
            angle.to_degrees()
        )));
    }
    Ok(o_goal)
}

/// Snap a closed keyframe to the grid: the base to its nearest grid point, the tip to
/// `tip` (the grasp point's grid point), and every joint between to one of the grid points
/// within `reach` cells (per coordinate) of its true position, so that every arm offset is
/// in its shell; among those chains the one nearest the true joints (sum of squares),
/// preferring chains whose attitudes are all `clear`. The reach grows from one cell (thin
/// shells do not always close within one) to two. Dynamic programming over the joints.
/// `None` when no chain closes.
pub fn snap_closed(
    grid: &Grid,
    shells: &[Shell],
    clear: &dyn Fn(usize, Point, usize) -> bool,
    pts: &[Vector3<f64>],
    tip: Point,
) -> Option<Vec<Point>> {
    let n = shells.len();
    let base = grid.nearest(&pts[0])?;
    for (reach, require_clear) in [
        (1.0, true),
        (1.0, false),
        (1.5, true),
        (1.5, false),
        (2.0, true),
        (2.0, false),
    ] {
        // Candidates per joint.
        let mut cands: Vec<Vec<Point>> = vec![vec![base]];
        for p in &pts[1..n] {
            cands.push(grid.around(p, reach));
        }
        cands.push(vec![tip]);
        let cost = |j: usize, q: Point| (grid.world(q) - pts[j]).norm_squared();
        // best[j][i] = (cost, previous candidate index)
        let mut best: Vec<Vec<(f64, usize)>> = vec![vec![(0.0, 0)]];
        for j in 1..=n {
            let row: Vec<(f64, usize)> = cands[j]
                .iter()
                .map(|&q| {
                    let mut b = (f64::INFINITY, 0);
                    for (i, &p) in cands[j - 1].iter().enumerate() {
                        let prev = best[j - 1][i].0;
                        if !prev.is_finite() {
                            continue;
                        }
                        let Some(k) = shells[j - 1].find(crate::grid::sub(q, p)) else {
                            continue;
                        };
                        if require_clear && !clear(j - 1, p, k) {
                            continue;
                        }
                        let c = prev + cost(j, q);
                        if c < b.0 {
                            b = (c, i);
                        }
                    }
                    b
                })
                .collect();
            best.push(row);
        }
        if best[n][0].0.is_finite() {
            let mut out = vec![tip];
            let mut i = best[n][0].1;
            for j in (0..n).rev() {
                out.push(cands[j][i]);
                i = best[j][i].1;
            }
            out.reverse();
            return Some(out);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    static ANYWHERE: fn(Pose) -> bool = |_| true;

    fn space(orientations: usize, cyclic: bool) -> PoseSpace<'static> {
        let pose = |orientation| Pose {
            point: [0, 0, 0],
            orientation,
        };
        PoseSpace {
            orientations,
            cyclic,
            grasp: vec![vec![]; orientations],
            clear: &ANYWHERE,
            start: pose(0),
            goal: pose(0),
        }
    }

    #[test]
    fn orientation_moves_wrap_only_on_a_full_turn_and_never_repeat() {
        assert_eq!(space(1, true).orientation_moves(0), vec![0]);
        assert_eq!(space(2, true).orientation_moves(0), vec![0, 1]);
        assert_eq!(space(4, true).orientation_moves(0), vec![0, 1, 3]);
        assert_eq!(space(4, false).orientation_moves(0), vec![0, 1]);
        assert_eq!(space(4, true).orientation_moves(3), vec![3, 0, 2]);
    }

    #[test]
    fn adjacent_poses_are_one_cell_and_one_step_apart_at_most() {
        let s = space(4, true);
        let p = |point, orientation| Pose { point, orientation };
        assert!(s.adjacent(p([0, 0, 0], 0), p([1, 1, 0], 3)));
        assert!(!s.adjacent(p([0, 0, 0], 0), p([2, 0, 0], 0)));
        assert!(!s.adjacent(p([0, 0, 0], 0), p([0, 0, 0], 2)));
    }
}
