//! A proof that one step's whole motion is clear, made before the harness's count of checks
//! is known ([`proved_clear`]): where it holds, [`super::first_contact`] has nothing to
//! look for on that step, and skips the bound of the arms' speeds ([`arm_speeds`]) that the
//! count needs (about 150 forward kinematics per step of fig. 6).
//!
//! [`arm_speeds`]: crate::continuous::arm_speeds

use nalgebra::{UnitQuaternion, Vector3};

use crate::apart::axis_distance;
use crate::clearance::Obstacles;
use crate::continuous::{ChainTravel, forward, interpolate_qpos, travel_fraction};
use crate::scene::Manipulator;

/// How much more than its need every gap must be for [`proved_clear`] (metres; far more
/// than the rounding of the distances).
const SLACK: f64 = 1e-9;

/// The most configurations [`proved_clear`] looks at before it leaves the step to the
/// harness's checks.
const MOST: usize = 24;

/// The least share of the way one configuration must prove for [`proved_clear`] to go on.
const LEAST: f64 = 1.0 / 256.0;

/// Whether the motion of `m` from qpos `a` to `b` (as [`interpolate_qpos`] makes it) surely
/// keeps every pair of `pairs` (arms `j < k`, 0-based, and the gap each needs) more than its
/// need apart and every arm off every obstacle, at every point of the way, not only at the
/// harness's checks. By conservative advancement from the step's start: at a configuration,
/// a pair's gap shrinks no faster than [`ChainTravel::between`] (only the joints between the
/// two arms move one against the other), nor than the two arms' speeds there with what they
/// can change ([`travel_fraction`]); an arm's distance from an obstacle (the gap between
/// their bounding boxes where that already leaves the way to go, else measured) no faster
/// than its speed there with what it can change ([`ChainTravel::room_fraction`]). Every need is asked with [`SLACK`] to spare, so that
/// the checks' own rounding cannot find what the proof rules out. `false` says nothing: the
/// proof was not found within [`MOST`] configurations, or a configuration proves less than
/// [`LEAST`] of the way.
pub(super) fn proved_clear(
    m: &Manipulator,
    pairs: &[(usize, usize, f64)],
    obstacles: &Obstacles,
    (a, b): (&[f64], &[f64]),
) -> bool {
    let chain = ChainTravel::new(m, a, b);
    let mans = std::slice::from_ref(m);
    let mut f = 0.0;
    for _ in 0..MOST {
        let (pts, quats) = forward(m, &interpolate_qpos(mans, None, a, b, f));
        let rest = 1.0 - f;
        let Some(free) = room(m, &chain, (pairs, obstacles), (&pts, &quats), rest) else {
            return false;
        };
        if free >= rest {
            return true;
        }
        // (Also where a measure is not a number: nothing is proved.)
        if free < LEAST || free.is_nan() {
            return false;
        }
        f += free;
    }
    false
}

/// How much further along the way (a share of it, at most `rest`) every need of
/// [`proved_clear`] surely holds from the configuration `pts`, `quats`; `None` where one is
/// not met with [`SLACK`] to spare here.
fn room(
    m: &Manipulator,
    chain: &ChainTravel,
    (pairs, obstacles): (&[(usize, usize, f64)], &Obstacles),
    (pts, quats): (&[Vector3<f64>], &[UnitQuaternion<f64>]),
    rest: f64,
) -> Option<f64> {
    let mut free = rest;
    // Every arm's speed here, when one is needed.
    let mut speeds: Option<Vec<f64>> = None;
    let mut speed = |k: usize| speeds.get_or_insert_with(|| chain.speeds_at(pts, quats))[k];
    // Every arm's midpoint and half length, once: every point of an arm lies within half its
    // length of its midpoint.
    let mids: Vec<(Vector3<f64>, f64)> = (pts.windows(2))
        .map(|w| ((w[0] + w[1]) / 2.0, (w[1] - w[0]).norm() / 2.0))
        .collect();
    for &(j, k, need) in pairs {
        let (rj, rk) = (m.arms[j].radius, m.arms[k].radius);
        let rate = chain.between(j, k);
        let slack = rj + rk + need + SLACK;
        let ((mj, hj), (mk, hk)) = (mids[j], mids[k]);
        if (mj - mk).norm() - hj - hk - slack >= rate * free {
            continue;
        }
        let gap = axis_distance(&pts[j], &pts[j + 1], &pts[k], &pts[k + 1]) - slack;
        if gap <= 0.0 || gap.is_nan() {
            return None;
        }
        let mut h = gap / rate;
        if h < free {
            let bend = 0.5 * (chain.bend(j) + chain.bend(k));
            h = h.max(travel_fraction(speed(j) + speed(k), bend, gap));
        }
        free = free.min(h);
    }
    for (k, arm) in m.arms.iter().enumerate() {
        let (a, b) = (&pts[k], &pts[k + 1]);
        for i in 0..obstacles.len() {
            // The gap between bounding boxes first; where it leaves less than the way to
            // go, the exact distance (a box in closed form).
            let bound = obstacles.capsule_gap_bound(a, b, arm.radius, i) - SLACK;
            if bound >= chain.arm(k) * free {
                continue;
            }
            let room = obstacles.segment_nearest(a, b, i).0 - arm.radius - SLACK;
            if room <= 0.0 || room.is_nan() {
                return None;
            }
            free = free.min(chain.room_fraction(k, speed(k), room));
        }
    }
    Some(free)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// Random steps of fig. 6's chain by its corridor, each made to come within a hair of
    /// touching somewhere on its way: the pairs' need (or, with no pairs, every arm's radius)
    /// is set just above or just below the least gap that 400 points of the way reach. Every
    /// step [`proved_clear`] passes is clear at all 400, and it passes most of the clear
    /// steps whose first configuration is not the nearest.
    #[test]
    fn a_step_proved_clear_has_no_contact_anywhere_on_its_way() {
        let scene = crate::mjcf::bundled_scene("fig6_corridor_18arms_gap20");
        let obstacles = Obstacles::new(&scene.obstacles);
        let mut rng = StdRng::seed_from_u64(0x9_700f);
        let (mut clean, mut proved, samples) = (0, 0, 400);
        for case in 0..1000 {
            let mut m = scene.manipulators[0].clone();
            let n = m.arms.len();
            let a: Vec<f64> = (scene.start_qpos.iter())
                .map(|&x| x + rng.random_range(-0.15..0.15))
                .collect();
            let turn = rng.random_range(0.01..0.15);
            let b: Vec<f64> = a
                .iter()
                .map(|&x| x + rng.random_range(-turn..turn))
                .collect();
            let way: Vec<Vec<Vector3<f64>>> = (0..=samples)
                .map(|s| {
                    let f = s as f64 / samples as f64;
                    forward(
                        &m,
                        &interpolate_qpos(std::slice::from_ref(&m), None, &a, &b, f),
                    )
                    .0
                })
                .collect();
            // The least gap at each point of the way: between arm axes (less the radii), or
            // (odd cases) from an arm axis to a wall.
            let walls = case % 2 == 1;
            let least = |p: &[Vector3<f64>]| {
                if walls {
                    (0..n)
                        .flat_map(|k| {
                            let o = &obstacles;
                            (0..o.len())
                                .map(move |i| o.capsule_signed_distance(&p[k], &p[k + 1], 0.0, i))
                        })
                        .fold(f64::INFINITY, f64::min)
                } else {
                    (0..n)
                        .flat_map(|k| (0..k.saturating_sub(1)).map(move |j| (j, k)))
                        .map(|(j, k)| {
                            let radii = m.arms[j].radius + m.arms[k].radius;
                            axis_distance(&p[j], &p[j + 1], &p[k], &p[k + 1]) - radii
                        })
                        .fold(f64::INFINITY, f64::min)
                }
            };
            let gaps: Vec<f64> = way.iter().map(|p| least(p)).collect();
            let low = gaps.iter().copied().fold(f64::INFINITY, f64::min);
            if low <= 0.005 {
                continue;
            }
            // Just above or just below the least gap: the way touches, or misses by a hair.
            let level = low + rng.random_range(-0.003..0.003);
            let pairs: Vec<(usize, usize, f64)> = if walls {
                for arm in &mut m.arms {
                    arm.radius = level;
                }
                Vec::new()
            } else {
                (0..n)
                    .flat_map(|k| (0..k.saturating_sub(1)).map(move |j| (j, k, level)))
                    .collect()
            };
            let hit = gaps.iter().any(|&g| g < level);
            let ok = proved_clear(&m, &pairs, &obstacles, (&a, &b));
            assert!(
                !(ok && hit),
                "case {case}: proved clear, but the way comes within {low}"
            );
            if !hit && gaps[0] > low + 0.005 {
                clean += 1;
                proved += ok as usize;
            }
        }
        assert!(clean >= 100, "{clean} steps clear by a hair");
        assert!(2 * proved > clean, "{proved} of {clean} steps proved");
    }
}
