//! Timing: every segment of a plan a rest-to-rest move with a trapezoidal speed profile
//! under per-joint speed and acceleration limits (the slowest joint sets its duration); the
//! steps inside it get their times along it.
//!
//! A straight segment (in joint space) is parametrised by its joint-space length; the most
//! any joint turns over it is the distance the profile covers. A curved one (a held group's
//! shortcut, its chains closed onto the work-piece at every step) is parametrised by the
//! running sum, step by step, of the most any joint turns in that step: no joint turns
//! faster than that parameter, so the profile's speed limit holds for every joint.

use super::shorten::{Segment, ShortenInputs, joint_length, turn_most};
use crate::planfile::Step;

/// Give every step its time: each segment of `steps` a rest-to-rest move with a
/// trapezoidal profile under the joint limits. Returns the duration.
pub(super) fn time(inp: &ShortenInputs, steps: &mut [Step], segments: &[Segment]) -> f64 {
    let (v, a) = inp.limits;
    let mut clock = 0.0;
    if let Some(s) = steps.first_mut() {
        s.t = Some(0.0);
    }
    for &Segment { from, to, curved } in segments {
        if curved && to > from + 1 {
            let along: Vec<f64> = (from..to)
                .scan(0.0, |acc, i| {
                    *acc += turn_most(inp.scene, &steps[i].qpos, &steps[i + 1].qpos);
                    Some(*acc)
                })
                .collect();
            let d = along[along.len() - 1];
            for (i, x) in (from + 1..=to).zip(&along) {
                let f = if d > 0.0 { x / d } else { 1.0 };
                steps[i].t = Some(clock + time_at(d, v, a, f));
            }
            clock += time_at(d, v, a, 1.0);
            continue;
        }
        let d = turn_most(inp.scene, &steps[from].qpos, &steps[to].qpos);
        let along: Vec<f64> = (from..=to)
            .map(|i| {
                joint_length(
                    inp.scene,
                    &[steps[from].qpos.clone(), steps[i].qpos.clone()],
                )
            })
            .collect();
        let total = along[along.len() - 1];
        for (i, x) in (from + 1..=to).zip(&along[1..]) {
            let f = if total > 0.0 { x / total } else { 1.0 };
            steps[i].t = Some(clock + time_at(d, v, a, f));
        }
        clock += time_at(d, v, a, 1.0);
    }
    clock
}

/// The time at which a rest-to-rest move over `d` radians (the slowest joint's), speed limit
/// `v` and acceleration limit `a`, has covered the fraction `f` of its way.
fn time_at(d: f64, v: f64, a: f64, f: f64) -> f64 {
    if d <= 0.0 {
        return 0.0;
    }
    let x = f.clamp(0.0, 1.0) * d;
    let ramp = v * v / (2.0 * a);
    if 2.0 * ramp >= d {
        // Triangle: accelerate to the middle, then brake.
        let total = 2.0 * (d / a).sqrt();
        return if x <= d / 2.0 {
            (2.0 * x / a).sqrt()
        } else {
            total - (2.0 * (d - x) / a).sqrt()
        };
    }
    let total = d / v + v / a;
    if x <= ramp {
        (2.0 * x / a).sqrt()
    } else if x <= d - ramp {
        v / a + (x - ramp) / v
    } else {
        total - (2.0 * (d - x) / a).sqrt()
    }
}
