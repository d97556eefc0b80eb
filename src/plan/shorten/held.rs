//! The work-piece in the shortening: its gaps from the obstacles and from the arms that may
//! touch it, how fast it moves along a motion, and, for the group that holds it, closing
//! every holder's chain onto its grasp at a pose between two of the plan's.
//!
//! **A held group's shortcut.** Between two closed configurations `a` and `b` of the group
//! the work-piece moves straight (its origin linearly, its orientation by slerp: the
//! harness's interpolation) and every holder's joints move linearly, then each holder is
//! closed onto its grasp point by the least joint change ([`crate::continuous::reach`]), at
//! every step of the shortcut. The steps are cut as for a free shortcut (about a cell of
//! motion each), and every pair of consecutive steps is then a straight motion in joint space
//! that the harness replays and the checker tests like any other. A shortcut whose closing
//! fails (a tip more than [`CLOSURE`] from its grasp), or whose steps jump (a joint point
//! moving more than 1.5 cells, a joint turning more than 1.5 times the step turn between two
//! steps), is not taken.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::query;
use parry3d_f64::shape::{Capsule, SharedShape};

use crate::clearance::{Obstacles, to_parry};
use crate::continuous::{free_joint_pose, reach, workpiece_travel};
use crate::scene::{Constraint, OrientationRule, Scene, Workpiece};

/// The most a holder's tip may lie from its grasp point at a step of a held shortcut
/// (metres): the plan promises 1e-6 m.
pub(super) const CLOSURE: f64 = 1e-9;

/// The work-piece's part in the checks.
pub(super) struct WpTerms<'a> {
    pub(super) wp: &'a Workpiece,
    /// Whether the motions checked move it (the held group's shortcuts).
    pub(super) moves: bool,
    /// Its geoms as parry shapes, with their pose in the body frame and their extent.
    shapes: Vec<(SharedShape, Isometry3<f64>, f64)>,
    /// Arms (manipulator, arm) and the geoms they may touch, where the checked motions may
    /// change their gap (the arm moves, or the work-piece does); never a holding top arm.
    pub(super) pairs: Vec<((usize, usize), usize)>,
    /// Farthest point of its geoms from the body origin (metres).
    extent: f64,
    /// The holders (manipulator, grasp point in the body frame), in grasp order.
    holders: Vec<(usize, Vector3<f64>)>,
}

impl<'a> WpTerms<'a> {
    /// The terms of `scene`'s work-piece (none without one) for motions of the manipulators
    /// marked `free`, the work-piece with them when `moves`.
    pub(super) fn new(scene: &'a Scene, free: &[bool], moves: bool) -> Option<WpTerms<'a>> {
        let wp = scene.workpiece.as_ref()?;
        let shapes = (wp.geoms.iter())
            .map(|g| {
                let (s, iso) = to_parry(&g.shape, &g.local);
                (s, iso, g.shape.extent())
            })
            .collect();
        let holding_top = |mi: usize, k: usize| {
            k + 1 == scene.manipulators[mi].arms.len()
                && wp.grasps.iter().any(|g| g.manipulator == mi)
        };
        let mut pairs = Vec::new();
        for (mi, m) in scene.manipulators.iter().enumerate() {
            for k in 0..m.arms.len() {
                if holding_top(mi, k) || !(moves || free[mi]) {
                    continue;
                }
                let a = scene.arm_index(mi, k);
                pairs.extend(
                    (0..wp.geoms.len())
                        .filter(|&g| scene.arm_contacts.may_touch_workpiece(a, g))
                        .map(|g| ((mi, k), g)),
                );
            }
        }
        Some(WpTerms {
            wp,
            moves,
            shapes,
            pairs,
            extent: wp.extent(),
            holders: wp.grasps.iter().map(|g| (g.manipulator, g.local)).collect(),
        })
    }

    /// Its pose in configuration `q`.
    pub(super) fn iso(&self, q: &[f64]) -> Isometry3<f64> {
        free_joint_pose(q, self.wp.qpos_adr)
    }

    /// A bound of how fast any of its points moves along the straight motion from `a` to `b`
    /// (metres per unit of the way): the origin's shift plus the extent times the turn.
    pub(super) fn rate(&self, a: &[f64], b: &[f64]) -> f64 {
        if !self.moves {
            return 0.0;
        }
        workpiece_travel(a, b, self.wp.qpos_adr, self.extent)
    }

    /// The least signed distance from its geoms at `iso` to the obstacles, or `range` where
    /// none comes within `range` (so always a lower bound, exact below `range`).
    pub(super) fn obstacle_gap(
        &self,
        iso: &Isometry3<f64>,
        obstacles: &Obstacles,
        range: f64,
    ) -> f64 {
        (self.wp.geoms.iter())
            .flat_map(|g| obstacles.shape_signed_distances(&g.shape, &(iso * g.local), range))
            .map(|(_, d)| d)
            .fold(range, f64::min)
    }

    /// A cheap lower bound of the gap between geom `g` at `iso` and the capsule `a`-`b` of
    /// `radius`: the distance between the segment's midpoint and the geom's origin, less the
    /// half length, the geom's extent and the radius.
    pub(super) fn arm_gap_bound(
        &self,
        iso: &Isometry3<f64>,
        (a, b, radius): (&Vector3<f64>, &Vector3<f64>, f64),
        g: usize,
    ) -> f64 {
        let (_, local, extent) = &self.shapes[g];
        let centre = (iso * local).translation.vector;
        ((a + b) / 2.0 - centre).norm() - (b - a).norm() / 2.0 - extent - radius
    }

    /// The signed distance between geom `g` at `iso` and the capsule `a`-`b` of `radius`:
    /// the gap, or minus the penetration depth (parry).
    pub(super) fn arm_gap(
        &self,
        iso: &Isometry3<f64>,
        (a, b, radius): (&Vector3<f64>, &Vector3<f64>, f64),
        g: usize,
    ) -> f64 {
        let (shape, local, _) = &self.shapes[g];
        let pose = iso * local;
        let axis = Capsule::new(Point3::from(*a), Point3::from(*b), 0.0);
        let d = query::distance(&Isometry3::identity(), &axis, &pose, &**shape)
            .expect("parry supports capsules against the work-piece's convex shapes");
        if d > 0.0 {
            return d - radius;
        }
        let cap = Capsule::new(Point3::from(*a), Point3::from(*b), radius);
        query::contact(&Isometry3::identity(), &cap, &pose, &**shape, 0.0)
            .expect("parry supports capsules against the work-piece's convex shapes")
            .map_or(-radius, |c| c.dist)
    }

    /// Close every holder's chain in `q` onto its grasp at the work-piece's pose in `q`;
    /// `None` when some tip stays more than [`CLOSURE`] away.
    pub(super) fn close(&self, scene: &Scene, mut q: Vec<f64>) -> Option<Vec<f64>> {
        let iso = self.iso(&q);
        for &(mi, local) in &self.holders {
            let target = (iso * Point3::from(local)).coords;
            if reach(&scene.manipulators[mi], &mut q, &target) > CLOSURE {
                return None;
            }
        }
        Some(q)
    }
}

/// Whether a held group's plan may be shortened: no holder under an arm constraint, and
/// every work-piece constraint one that a straight motion between two allowed poses keeps
/// (`orientation=level`: the poses turn about the vertical only, and so does the slerp
/// between two of them).
pub(super) fn held_shortenable(scene: &Scene, held: &[usize]) -> bool {
    !held.is_empty()
        && scene.constraints.iter().all(|c| match c {
            Constraint::Arm { manipulator, .. } => !held.contains(manipulator),
            Constraint::Workpiece { rule, .. } => matches!(rule, OrientationRule::Level),
        })
}
