//! The figures of a motion, on the checker's `MjData`: at every check the smallest
//! work-piece-obstacle, self and inter-manipulator distances (MuJoCo's geom distance) so far,
//! and at the plan step (after the motion's last check) the closure residual of the grasps.

use nalgebra::Vector3;

use super::classify::Class;
use super::contacts::Checker;
use super::report::MotionResult;
use crate::apart::axis_distance;

impl Checker<'_> {
    /// The figures at a plan step, after the motion's last check (at `checked`, which may differ
    /// from the step's own `qpos` by rounding of the interpolation): MuJoCo's kinematics at the
    /// step's `qpos` (rerun only when they differ), then the closure residual and the
    /// smallest work-piece-obstacle and arm-arm distances ([`Checker::distance_figures`]).
    pub(super) fn step_figures(&mut self, checked: &[f64], qpos: &[f64], out: &mut MotionResult) {
        if checked
            .iter()
            .zip(qpos)
            .any(|(a, b)| a.to_bits() != b.to_bits())
        {
            // A plan step's qpos: the model's nq values (`check_plan_fits`).
            self.probe.data.qpos_mut().copy_from_slice(qpos);
            self.probe.data.kinematics();
            self.arm_axes();
        }
        let Checker { probe, ctx, .. } = self;
        // Closure: every holding tip against its grasp point, from MuJoCo's kinematics (site
        // and body ids from MuJoCo's names, in range of its arrays).
        for &(site, body, local) in &ctx.grasp_sites {
            let tip = probe.data.site_xpos()[site];
            let bp = probe.data.xpos()[body];
            let m = probe.data.xmat()[body];
            let rot = nalgebra::Matrix3::new(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]);
            let want = Vector3::new(bp[0], bp[1], bp[2]) + rot * local;
            let r = (Vector3::new(tip[0], tip[1], tip[2]) - want).norm();
            out.closure = Some(out.closure.unwrap_or(0.0).max(r));
        }
        self.distance_figures(out);
    }

    /// The motion's smallest work-piece-obstacle and arm-arm distances so far, lowered where
    /// the configuration of MuJoCo's last kinematics comes closer (MuJoCo's geom distance);
    /// only the pairs that may come closer than the smallest so far are measured.
    pub(super) fn distance_figures(&mut self, out: &mut MotionResult) {
        let Checker {
            probe,
            ctx,
            scratch,
        } = self;
        let g = &ctx.g;
        // The smallest distance of a class and the first pair (in measuring order) with it.
        let keep = |slot: &mut Option<(f64, usize, usize)>, d: f64, g1: usize, g2: usize| {
            if slot.is_none_or(|(best, _, _)| d < best) {
                *slot = Some((d, g1, g2));
            }
        };
        // Work-piece-obstacle: MuJoCo's geom distance over every pair (few geoms), up to the
        // smallest so far (never below 0: a deeper penetration must still be measured).
        for &gw in &g.workpiece_geom {
            for &go in &g.obstacle_geom {
                let most = out.step_min[0].map_or(10.0, |m| m.0);
                let d = probe.data.geom_distance(gw, go, most.max(0.0), None);
                if d < most {
                    keep(&mut out.step_min[0], d, gw, go);
                }
            }
        }
        // Arm-arm (self, inter-manipulator): MuJoCo's geom distance (capsule-capsule is
        // exact), for the pairs that may come closer than the smallest so far, in (arm, arm)
        // order: a pair whose bounding spheres (about MuJoCo's capsule centres) or whose
        // axes' distance (less the radii and an allowance) show it cannot is not asked of
        // MuJoCo.
        // (The arms' capsules are those of `Checker::arm_axes`, at MuJoCo's last kinematics.)
        let segs = &scratch.segs;
        for (slot, class) in [(1, Class::SelfCollision), (2, Class::InterManipulator)] {
            let mut best = out.step_min[slot].map_or(f64::INFINITY, |m| m.0);
            for (i, &(m1, k1, c1, r1, a, ra)) in segs.iter().enumerate() {
                for &(m2, k2, c2, r2, b, rb) in &segs[i + 1..] {
                    let same = m1 == m2;
                    if same != (class == Class::SelfCollision) || (same && k2 <= k1 + 1) {
                        continue; // other class, or the same or adjacent arm
                    }
                    if (c1 - c2).norm() - r1 - r2 > best {
                        continue;
                    }
                    // A micrometre of allowance for parry's closest points on near-parallel
                    // axes.
                    if axis_distance(&a[0], &a[1], &b[0], &b[1]) - ra - rb - 1e-6 >= best {
                        continue;
                    }
                    let (ga, gb) = (g.arm_geom[m1][k1], g.arm_geom[m2][k2]);
                    let d = probe.data.geom_distance(ga, gb, 10.0, None);
                    if d < best {
                        best = d;
                        keep(&mut out.step_min[slot], d, ga, gb);
                    }
                }
            }
        }
    }
}
