//! Keeping the arms of one manipulator apart (DESIGN §9), in plain geometry: the distance
//! between two arm axes ([`axis_distance`]) and the test the arm-apart following applies on
//! the grid ([`SelfApart`]).
//!
//! Two capsules of radii `r_a`, `r_b` along segments at distance `d` keep a gap of
//! `d - r_a - r_b`. The following asks, on the grid configurations, for the gap
//! `clearance`; the plan stage then checks the continuous plan (exact lengths, joint-angle
//! interpolation at the harness's checks) for the smaller gap the user asked for, and
//! follows again with a wider grid gap if the continuous plan falls short.

use nalgebra::{Point3, Vector3};
use parry3d_f64::query::details::closest_points_segment_segment_with_locations_nD;
use parry3d_f64::shape::SegmentPointLocation;

use crate::grid::{Grid, Point};

/// Distance between segments `a0`-`a1` and `b0`-`b1`.
pub fn axis_distance(
    a0: &Vector3<f64>,
    a1: &Vector3<f64>,
    b0: &Vector3<f64>,
    b1: &Vector3<f64>,
) -> f64 {
    let (a0, a1, b0, b1) = (
        Point3::from(*a0),
        Point3::from(*a1),
        Point3::from(*b0),
        Point3::from(*b1),
    );
    let (la, lb) = closest_points_segment_segment_with_locations_nD((&a0, &a1), (&b0, &b1));
    let at = |p0: &Point3<f64>, p1: &Point3<f64>, l: SegmentPointLocation| match l {
        SegmentPointLocation::OnVertex(0) => *p0,
        SegmentPointLocation::OnVertex(_) => *p1,
        SegmentPointLocation::OnEdge(w) => Point3::from(p0.coords * w[0] + p1.coords * w[1]),
    };
    (at(&a0, &a1, la) - at(&b0, &b1, lb)).norm()
}

/// Which arm pairs of one manipulator the following keeps apart, and how far: for every arm
/// `k` (0-based) the arms `j < k` it must keep from (never the arm it shares a joint with,
/// which MuJoCo does not collide) with the axis distance they need.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SelfApart {
    below: Vec<Vec<(usize, f64)>>,
    /// For arm `k` (0-based) below the top: the distance its far end needs from arm `k - 1`,
    /// where the next arm (which starts there) must keep apart from arm `k - 1`.
    ahead: Vec<Option<f64>>,
    /// How much more than its need a pair must have to count as roomy (metres).
    room: f64,
    /// For arm `k` (0-based, from 1): its bend against arm `k - 1` at the start and at the
    /// goal (radians; signed about z on a planar grid). Empty: no preferred shape.
    bends: Vec<(f64, f64)>,
    /// What a bend a quarter turn or more off the preferred shape costs, as a share of the
    /// cost of a tight pair (1 from [`SelfApart::new`]).
    bend_weight: f64,
}

/// The bend of the arm from `b` to `c` against the arm from `a` to `b` (radians): signed
/// about z when `planar`, else the angle between them.
fn bend(a: &Vector3<f64>, b: &Vector3<f64>, c: &Vector3<f64>, planar: bool) -> f64 {
    let (u, v) = (b - a, c - b);
    if planar {
        (u.x * v.y - u.y * v.x).atan2(u.x * v.x + u.y * v.y)
    } else {
        u.angle(&v)
    }
}

impl SelfApart {
    /// The pairs of arms with radii `radii` (0-based) that `may_touch`, each needing a gap
    /// of `gap` metres between the capsules.
    pub fn new(radii: &[f64], may_touch: impl Fn(usize, usize) -> bool, gap: f64) -> SelfApart {
        let below = (0..radii.len())
            .map(|k| {
                (0..k.saturating_sub(1))
                    .filter(|&j| may_touch(j, k))
                    .map(|j| (j, radii[j] + radii[k] + gap))
                    .collect()
            })
            .collect();
        let n = radii.len();
        let ahead = (0..n)
            .map(|k| {
                (k >= 1 && k + 1 < n && may_touch(k - 1, k + 1))
                    .then(|| radii[k - 1] + radii[k + 1] + gap)
            })
            .collect();
        SelfApart {
            below,
            ahead,
            room: 0.0,
            bends: Vec::new(),
            bend_weight: 1.0,
        }
    }

    /// The same, preferring (by [`SelfApart::below`]'s cost) that every arm bends against the
    /// one below it as the start configuration does, turning to the goal's bend in step with
    /// the walk below (grid configurations `start` and `goal`, joints base first). The chain
    /// then changes its shape evenly instead of crowding the arms of one end together.
    pub fn with_bends(mut self, grid: &Grid, start: &[Point], goal: &[Point]) -> SelfApart {
        let planar = grid.ndim() == 2;
        let w = |c: &[Point], i: usize| grid.world(c[i]);
        self.bends = (0..self.below.len())
            .map(|k| match k {
                0 => (0.0, 0.0),
                k => (
                    bend(&w(start, k - 1), &w(start, k), &w(start, k + 1), planar),
                    bend(&w(goal, k - 1), &w(goal, k), &w(goal, k + 1), planar),
                ),
            })
            .collect();
        self
    }

    /// The same, with a bend off the preferred shape ([`SelfApart::with_bends`]) costing
    /// `weight` times what it costs by default (0: no preferred shape).
    pub fn with_bend_weight(mut self, weight: f64) -> SelfApart {
        self.bend_weight = weight;
        self
    }

    /// The same, counting a pair as tight while its axes are less than `room` metres beyond
    /// what it needs ([`SelfApart::below`] then prices it).
    pub fn with_room(mut self, room: f64) -> SelfApart {
        self.room = room;
        self
    }

    /// The same pairs, each asking for no more than the axis distance it has in any of the
    /// grid configurations `ends` (joints base first): the start and the goal keep whatever
    /// gap they have.
    pub fn within(mut self, grid: &Grid, ends: &[Vec<Point>]) -> SelfApart {
        for (k, pairs) in self.below.iter_mut().enumerate() {
            for (j, need) in pairs.iter_mut() {
                for c in ends {
                    let w = |i: usize| grid.world(c[i]);
                    *need = need.min(axis_distance(&w(*j), &w(*j + 1), &w(k), &w(k + 1)));
                }
            }
        }
        for (k, need) in self.ahead.iter_mut().enumerate() {
            if let Some(need) = need {
                for c in ends {
                    let w = |i: usize| grid.world(c[i]);
                    *need = need.min(axis_distance(&w(k + 1), &w(k + 1), &w(k - 1), &w(k)));
                }
            }
        }
        self
    }

    /// Ask `extra` metres more of the pair of arms `j < k` (0-based), a pair the continuous
    /// plan brought too close; `j = k - 2` also widens the far-end test of arm `k - 1`.
    pub fn widen(&mut self, j: usize, k: usize, extra: f64) {
        if let Some(pair) = self.below[k].iter_mut().find(|(i, _)| *i == j) {
            pair.1 += extra;
        }
        if j + 2 == k
            && let Some(need) = &mut self.ahead[k - 1]
        {
            *need += extra;
        }
    }

    /// Whether no pair is kept apart (then the following need not look).
    pub fn is_empty(&self) -> bool {
        self.below.iter().all(Vec::is_empty)
    }

    /// For the base-rooted following: arm `k` (1-based) from `joints[k - 1]` to grid point
    /// `p`, with joints `0..k` at `joints`. `Err(j)` when it comes closer than it must to a
    /// lower arm `j` (1-based, the first found), or when `p` (where arm `k + 1` starts) is
    /// closer to arm `j = k - 1` than arm `k + 1` must keep from it; else `Ok(cost)`, from 0
    /// to `cost_max`: a pair short of its room, and a bend away from the preferred shape
    /// ([`SelfApart::with_bends`]) at `progress` (0 to 1) of the walk below, cost in
    /// proportion.
    pub fn below(
        &self,
        grid: &Grid,
        k: usize,
        joints: &[Point],
        p: Point,
        progress: f64,
        cost_max: usize,
    ) -> Result<usize, usize> {
        let pairs = &self.below[k - 1];
        let ahead = self.ahead[k - 1];
        if pairs.is_empty() && ahead.is_none() {
            return Ok(0);
        }
        let (a0, a1) = (grid.world(joints[k - 1]), grid.world(p));
        let mut tight: f64 = 0.0;
        let mut off_shape = 0.0;
        if k >= 2 && !self.bends.is_empty() && self.bend_weight > 0.0 {
            let (s, g) = self.bends[k - 1];
            let b = bend(&grid.world(joints[k - 2]), &a0, &a1, grid.ndim() == 2);
            let mut dev = (b - (s + progress * (g - s))).abs();
            if grid.ndim() == 2 {
                dev = dev.min(std::f64::consts::TAU - dev);
            }
            off_shape = self.bend_weight * (dev / std::f64::consts::FRAC_PI_2).min(1.0);
        }
        if let Some(need) = ahead {
            // The next arm starts at `p` and must keep from arm k - 1: a necessary condition,
            // checked now so that the following does not fold arm k back onto arm k - 1.
            let (b0, b1) = (grid.world(joints[k - 2]), a0);
            let d = axis_distance(&a1, &a1, &b0, &b1);
            if d < need {
                return Err(k - 1);
            }
            if self.room > 0.0 && d < need + self.room {
                tight = 1.0 - (d - need) / self.room;
            }
        }
        let (mid_a, half_a) = ((a0 + a1) * 0.5, (a1 - a0).norm() * 0.5);
        for &(j, need) in pairs {
            let (b0, b1) = (grid.world(joints[j]), grid.world(joints[j + 1]));
            // The midpoints' distance less the half lengths bounds the axes' distance from
            // below: a pair that far apart is roomy, with no need of the exact distance.
            let far = (mid_a - (b0 + b1) * 0.5).norm() - half_a - (b1 - b0).norm() * 0.5;
            if far > need + self.room + 1e-9 {
                continue;
            }
            let d = axis_distance(&a0, &a1, &b0, &b1);
            if d < need {
                return Err(j + 1);
            }
            if self.room > 0.0 && d < need + self.room {
                tight = tight.max(1.0 - (d - need) / self.room);
            }
        }
        Ok(((tight + off_shape).min(1.0) * cost_max as f64).ceil() as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_distance_of_crossing_parallel_and_skew_segments() {
        let v = |x: f64, y: f64, z: f64| Vector3::new(x, y, z);
        let (o, x) = (v(0.0, 0.0, 0.0), v(1.0, 0.0, 0.0));
        // Crossing in the plane.
        assert!(axis_distance(&o, &x, &v(0.5, -1.0, 0.0), &v(0.5, 1.0, 0.0)) < 1e-12);
        // Parallel, 0.3 apart.
        let d = axis_distance(&o, &x, &v(0.2, 0.3, 0.0), &v(0.8, 0.3, 0.0));
        assert!((d - 0.3).abs() < 1e-12, "{d}");
        // End to end along a line, 0.5 apart.
        let d = axis_distance(&o, &x, &v(1.5, 0.0, 0.0), &v(3.0, 0.0, 0.0));
        assert!((d - 0.5).abs() < 1e-12, "{d}");
        // Skew, one above the other.
        let d = axis_distance(&o, &x, &v(0.5, -1.0, 0.25), &v(0.5, 1.0, 0.25));
        assert!((d - 0.25).abs() < 1e-12, "{d}");
    }

    #[test]
    fn self_apart_skips_the_arms_that_share_a_joint_and_the_filtered_pairs() {
        let a = SelfApart::new(&[0.1; 4], |j, k| !(j == 0 && k == 3), 0.05);
        assert_eq!(a.below[0], vec![]);
        assert_eq!(a.below[1], vec![]);
        assert_eq!(a.below[2], vec![(0, 0.25)]);
        assert_eq!(a.below[3], vec![(1, 0.25)]);
        assert_eq!(a.ahead, vec![None, Some(0.25), Some(0.25), None]);
        assert!(!a.is_empty());
        assert!(SelfApart::new(&[0.1; 2], |_, _| true, 0.0).is_empty());
    }
}
