//! The last word on joint ranges (issue 17): a plan whose continuous form takes a limited
//! joint outside its range is not returned. The arm-apart followings keep hinges inside their
//! ranges on the grid ([`super::apart`], [`super::held_apart`], whose continuous checks read
//! the hinges too); the projection to exact lengths may still push one out where they gave
//! up, and the ball joints of a chain bent at rest are not planned inside their ranges, so
//! every plan is checked here, at every step: hinge values interpolate linearly between steps and
//! ball-joint quaternions by slerp, whose rotation angle stays at most the larger of its ends'
//! (a ball of rotations about the identity is geodesically convex), so the steps bound the
//! motion between them.

use crate::continuous::range_measure;
use crate::planfile::{Step, VerdictInfo};
use crate::scene::{JointKind, Scene};

/// How far past its range a joint may be in the plan (radians): rounding.
pub(super) const TOL: f64 = 1e-9;

/// A path (`no_path` empty) whose `steps` leave a joint's range becomes the verdict of
/// [`refusal`], without steps.
pub(super) fn refuse(scene: &Scene, no_path: &mut Option<VerdictInfo>, steps: &mut Vec<Step>) {
    if no_path.is_none()
        && let Some(why) = refusal(scene, steps)
    {
        *no_path = Some(why);
        steps.clear();
    }
}

/// The first step of `steps` at which a limited joint of `scene` is outside its range, as
/// the verdict "no in-range path found" (exit 4); `None` when every step is inside.
fn refusal(scene: &Scene, steps: &[Step]) -> Option<VerdictInfo> {
    for (t, st) in steps.iter().enumerate() {
        for m in &scene.manipulators {
            for a in &m.arms {
                let Some([lo, hi]) = a.range else { continue };
                let (v, past) = range_measure(m.kind, [lo, hi], &st.qpos, a.qpos_adr);
                let what = match m.kind {
                    JointKind::Hinge { .. } => "value",
                    JointKind::Ball => "rotation angle",
                };
                if past > TOL {
                    return Some(VerdictInfo::NoPath {
                        reason: format!(
                            "no in-range path found: the obstacles alone allow a path, but the plan found takes joint '{}' of manipulator '{}' to {what} {v:.4} rad at step {t}, outside its range [{lo:.4}, {hi:.4}] (the planner keeps hinge ranges, and the ball-joint ranges of chains straight at rest, on the grid, but the continuous plan may differ from the grid: this is not a proof that no in-range path exists); `bfa plan --allow-arm-contacts` gives the plan that looks at the obstacles only",
                            a.joint, m.name
                        ),
                        manipulator: m.name.clone(),
                        level: None,
                        point: None,
                        reachable: Vec::new(),
                        arm_contact: true,
                    });
                }
            }
        }
    }
    None
}
