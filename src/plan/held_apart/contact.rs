//! The check of a held group's continuous motion ([`first_contact`], [`range_excess`]): the
//! plan of a candidate walk as the harness replays it, every pair of the group's arms that
//! MuJoCo lets collide, every arm and the work-piece, and every arm and the obstacles.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::{Arm, Group, GroupContact, Near};
use crate::apart::axis_distance;
use crate::continuous::{
    arm_speeds, free_joint_pose, interpolate_qpos, range_measure, workpiece_travel,
};
use crate::planfile::Step;

/// The pairs the continuous check looks at, each with the gap it needs: arm pairs, and arms
/// with the work-piece geoms they may touch.
type ContinuousPairs = (Vec<(Arm, Arm, f64)>, Vec<(Arm, Vec<usize>, f64)>);

/// Every pair the continuous check looks at, with the gap it needs (the arm-arm margin, or
/// the keyframes' own gap where that is smaller).
fn continuous_pairs(group: &Group) -> ContinuousPairs {
    let inp = group.inp;
    let scene = inp.scene;
    let arms: Vec<Arm> = (0..inp.held.len())
        .flat_map(|m| (0..group.radii[m].len()).map(move |k| (m, k)))
        .collect();
    let at = |q: &[f64]| group.joints_at(q);
    let keys = [at(&scene.start_qpos), at(&scene.goal_qpos)];
    let wp = scene
        .workpiece
        .as_ref()
        .expect("a held group has a work-piece");
    let key_isos = [
        free_joint_pose(&scene.start_qpos, wp.qpos_adr),
        free_joint_pose(&scene.goal_qpos, wp.qpos_adr),
    ];
    let gap = |x: Arm, y: Arm, pts: &[Vec<Vector3<f64>>]| {
        let (a, b) = (&pts[x.0], &pts[y.0]);
        axis_distance(&a[x.1], &a[x.1 + 1], &b[y.1], &b[y.1 + 1])
            - group.radii[x.0][x.1]
            - group.radii[y.0][y.1]
    };
    let mut pairs = Vec::new();
    for (ia, &x) in arms.iter().enumerate() {
        for &y in &arms[..ia] {
            let adjacent = x.0 == y.0 && x.1 == y.1 + 1;
            if !adjacent && group.touch(x, y) {
                let need = keys
                    .iter()
                    .fold(inp.arm_margin, |n, pts| n.min(gap(x, y, pts)));
                pairs.push((x, y, need));
            }
        }
    }
    let mut wps = Vec::new();
    for &x in &arms {
        let geoms = group.wp_geoms(x);
        if !geoms.is_empty() {
            let need = (0..2).fold(inp.arm_margin, |n, e| {
                let p = &keys[e][x.0];
                n.min(
                    group.wp_distance(&key_isos[e], &p[x.1], &p[x.1 + 1], &geoms, f64::INFINITY)
                        - group.radii[x.0][x.1],
                )
            });
            wps.push((x, geoms, need));
        }
    }
    (pairs, wps)
}

/// The first step at which the plan `steps` (the continuous stage's qpos) takes a limited
/// hinge of the group past its range (the grid test keeps the hinges inside on the grid; the
/// projection to exact lengths turns the arms a little): [`Near::Range`], the gap minus how
/// far. Hinges interpolate linearly, so the steps bound the motion (as `plan/ranges` checks
/// the whole plan).
pub(super) fn range_excess(group: &Group, steps: &[Step]) -> Option<GroupContact> {
    let inp = group.inp;
    for (t, st) in steps.iter().enumerate() {
        for (m, &mi) in inp.held.iter().enumerate() {
            if group.ranges[m].is_none() {
                continue;
            }
            let man = &inp.scene.manipulators[mi];
            for (k, a) in man.arms.iter().enumerate() {
                let Some(range) = a.range else { continue };
                let (_, past) = range_measure(man.kind, range, &st.qpos, a.qpos_adr);
                if past > super::super::ranges::TOL {
                    return Some(GroupContact {
                        step: t,
                        near: Near::Range((m, k)),
                        gap: -past,
                    });
                }
            }
        }
    }
    None
}

/// The first place where the plan `steps` (the continuous stage's qpos) brings two of the
/// group's arms, or an arm and the work-piece, closer than they must be, or an arm into an
/// obstacle, at the harness's checks.
pub(super) fn first_contact(group: &Group, steps: &[Step]) -> Option<GroupContact> {
    let inp = group.inp;
    let scene = inp.scene;
    let wp = scene
        .workpiece
        .as_ref()
        .expect("a held group has a work-piece");
    let (pairs, wps) = continuous_pairs(group);
    let step_len = 0.25
        * (scene.manipulators.iter())
            .flat_map(|m| m.arms.iter().map(|a| a.radius))
            .fold(f64::INFINITY, f64::min);
    let extent = wp.extent();
    let at = |q: &[f64]| group.joints_at(q);
    let check = |q: &[f64]| -> Option<(Near, f64)> {
        let pts = at(q);
        for &(x, y, need) in &pairs {
            let (a, b) = (&pts[x.0], &pts[y.0]);
            let (ra, rb) = (group.radii[x.0][x.1], group.radii[y.0][y.1]);
            // The midpoints' distance less the half lengths bounds the axes' distance from
            // below: a pair that far apart needs no exact distance.
            let (a0, a1, b0, b1) = (&a[x.1], &a[x.1 + 1], &b[y.1], &b[y.1 + 1]);
            let far =
                ((a0 + a1) - (b0 + b1)).norm() / 2.0 - ((a1 - a0).norm() + (b1 - b0).norm()) / 2.0;
            if far - ra - rb >= need + SLACK {
                continue;
            }
            let g = axis_distance(a0, a1, b0, b1) - ra - rb;
            if g < need {
                return Some((Near::Arms(x, y), g));
            }
        }
        let iso = free_joint_pose(q, wp.qpos_adr);
        for (x, geoms, need) in &wps {
            let (p, r) = (&pts[x.0], group.radii[x.0][x.1]);
            let g = group.wp_distance(&iso, &p[x.1], &p[x.1 + 1], geoms, need + r) - r;
            if g < *need {
                return Some((Near::Workpiece(*x), g));
            }
        }
        for (m, p) in pts.iter().enumerate() {
            for k in 0..p.len() - 1 {
                if let Some(o) = inp
                    .obstacles
                    .capsule_blocker(&p[k], &p[k + 1], group.radii[m][k])
                {
                    return Some((Near::Obstacle((m, k), scene.obstacles[o].name.clone()), 0.0));
                }
            }
        }
        None
    };
    // Every step on the pool, the first in order with a contact taken: the answer of one
    // step after another.
    (1..steps.len()).into_par_iter().find_map_first(|t| {
        let (qa, qb) = (&steps[t - 1].qpos, &steps[t].qpos);
        // The farthest an arm point travels on the way (as the harness counts its checks).
        let arms_motion = (scene.manipulators.iter())
            .flat_map(|m| arm_speeds(m, qa, qb))
            .fold(0.0, f64::max);
        let wp_motion = workpiece_travel(qa, qb, wp.qpos_adr, extent);
        let checks = ((arms_motion.max(wp_motion) / step_len).ceil() as usize).clamp(1, 10_000);
        for s in 1..=checks {
            let f = s as f64 / checks as f64;
            let q = interpolate_qpos(&scene.manipulators, Some(wp), qa, qb, f);
            if let Some((near, gap)) = check(&q) {
                return Some(GroupContact { step: t, near, gap });
            }
        }
        None
    })
}

/// How far beyond a gap's need a lower bound must be for the exact distance to be skipped
/// (metres; far more than the rounding of either).
pub(super) const SLACK: f64 = 1e-9;
