//! The held group's last resort and its refusal (DESIGN §9): where following the members
//! one after another finds no arm-apart walk, every member searched at once
//! ([`all_at_once`]), and the verdict when nothing passes ([`refused_info`]).

use nalgebra::Isometry3;

use super::held_apart::{
    Arm, Continuous, Group, GroupInputs, GroupRefused, Near, Needs, along, debug, rungs,
};
use crate::coop::{CoopStep, Followed, Follower, Pose, TOGETHER_BUDGET, TOGETHER_FREE_BUDGET};
use crate::grid::{Point, cheb};
use crate::planfile::VerdictInfo;
use crate::tower::BACKTRACKS;

/// Why the group got no arm-apart walk.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Refusal {
    /// The first following's refusal.
    pub(super) first: GroupRefused,
    /// Whether the search of every member at once over the whole product graph ran out of
    /// states at the narrowest grid gaps (no walk keeps them), rather than stopping at its
    /// budget or finding walks that fell short in the continuous plan.
    pub(super) exhausted: bool,
}

/// The last resort of [`follow`](super::held_apart::follow): every member at once on the rungs of grid gaps
/// ([`rungs`]), over the first product walk ([`Follower::together`]) and, where that finds
/// none, over the whole product graph ([`Follower::together_free`]). `Err(true)` when the
/// latter ran out of states at the narrowest gaps: then no walk keeps them.
pub(super) fn all_at_once(
    group: &Group,
    follower: &Follower,
    continuous: &Continuous,
) -> Result<Vec<CoopStep>, bool> {
    let inp = group.inp;
    let isos: Vec<Isometry3<f64>> = (follower.poses().iter())
        .map(|&w: &Pose| inp.ps.iso(w))
        .collect();
    let (start, goal) = (inp.ps.start, inp.ps.goal);
    let search = |needs: &Needs| -> Result<Vec<CoopStep>, (GroupRefused, usize)> {
        let test =
            |m: usize, i: usize, j: &[Point], p: Point, step: usize, d: &[Option<Followed>]| {
                group.test(needs, along(&isos, step), (m, i), j, p, step, d)
            };
        let over_walk = follower.together(&test, TOGETHER_BUDGET);
        debug(|| {
            let got = over_walk.as_ref().map(|f| f.as_ref().map(Vec::len));
            format!("held group, every member at once over the first walk: {got:?}")
        });
        if let Some(Ok(steps)) = over_walk {
            return Ok(steps);
        }
        let free = |m: usize, i: usize, j: &[Point], p: Point, w: Pose, d: &[Option<Followed>]| {
            let (s, g) = (cheb(w.point, start.point), cheb(w.point, goal.point));
            let progress = f64::from(s) / f64::from((s + g).max(1));
            group.test(needs, (&inp.ps.iso(w), progress), (m, i), j, p, 0, d)
        };
        let found = follower.together_free(&free, TOGETHER_FREE_BUDGET);
        debug(|| {
            let got = found.as_ref().map(|f| f.as_ref().map(Vec::len));
            format!("held group, every member at once over the product graph: {got:?}")
        });
        match found {
            Some(Ok(steps)) => Ok(steps),
            Some(Err(stuck)) => Err((
                GroupRefused::AllAtOnce {
                    exhausted: !stuck.budget,
                },
                0,
            )),
            // Too many levels for its states: not searched, no proof.
            None => Err((GroupRefused::AllAtOnce { exhausted: false }, 0)),
        }
    };
    // Only the narrowest rung's own refusal is a proof: a wider or widened rung asks more.
    rungs(group, continuous, &search).map_err(|(why, _, narrowest)| {
        narrowest && matches!(why, GroupRefused::AllAtOnce { exhausted: true })
    })
}

/// The verdict when the group got no arm-apart walk (exit 4): what stopped it, where.
pub(super) fn refused_info(inp: &GroupInputs, refusal: &Refusal) -> VerdictInfo {
    let why = &refusal.first;
    let scene = inp.scene;
    let name = |m: usize| scene.manipulators[inp.held[m]].name.clone();
    let arm = |(m, k): Arm| format!("arm {} of '{}'", k + 1, name(m));
    let decode = |code: usize| -> String {
        if code == scene.total_arms() {
            return "the work-piece".to_string();
        }
        if code == scene.total_arms() + 1 {
            return "the range of a joint".to_string();
        }
        (0..inp.held.len())
            .flat_map(|m| (0..scene.manipulators[inp.held[m]].arms.len()).map(move |k| (m, k)))
            .find(|&(m, k)| scene.arm_index(inp.held[m], k) == code)
            .map_or_else(|| format!("arm #{code}"), arm)
    };
    let (member, what) = match why {
        GroupRefused::Stuck(s) => {
            let n = scene.manipulators[inp.held[s.member]].arms.len();
            // The holding top arm never keeps from the work-piece itself: only its lower end
            // does, where the next arm starts.
            let at_lower_end = |c: usize| {
                if c == scene.total_arms() && s.level.i == 1 && n > 1 {
                    format!(
                        "{} (at its lower end, where arm {} starts)",
                        decode(c),
                        n - 1
                    )
                } else {
                    decode(c)
                }
            };
            let blockers = if s.level.stuck.blocked_by.is_empty() {
                "the arms placed before it".to_string()
            } else {
                s.level
                    .stuck
                    .blocked_by
                    .iter()
                    .map(|&c| at_lower_end(c))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            (
                s.member,
                format!(
                    "{} finds no way that keeps apart from {blockers} at step {} of the walk above it (the following places the arms from the tips down, one manipulator after another, goes back to the arms above in a manipulator at most {} times and never to a manipulator placed before: this is not a proof that no arm-clear path exists)",
                    arm((s.member, n - s.level.i)),
                    s.level.stuck.step,
                    BACKTRACKS
                ),
            )
        }
        // Never the first refusal: the rounds of following give the other two.
        GroupRefused::AllAtOnce { .. } => (0, "the manipulators find no way".to_string()),
        GroupRefused::Continuous(c) => match &c.near {
            Near::Arms(x, y) => (
                x.0,
                format!(
                    "every walk found brings {} and {} within {:.4} m of each other (less than the arm-arm margin {:.4} m) in the continuous plan, at step {}",
                    arm(*x),
                    arm(*y),
                    c.gap,
                    inp.arm_margin,
                    c.step
                ),
            ),
            Near::Workpiece(x) => (
                x.0,
                format!(
                    "every walk found brings {} within {:.4} m of the work-piece (less than the arm-arm margin {:.4} m) in the continuous plan, at step {}",
                    arm(*x),
                    c.gap,
                    inp.arm_margin,
                    c.step
                ),
            ),
            Near::Range(x) => (
                x.0,
                format!(
                    "every walk found takes the hinge of {} {:.4} rad past its range in the continuous plan, at step {} (the grid walk keeps it inside; the projection to exact lengths turns the arms a little, and asking more room of that range left no walk)",
                    arm(*x),
                    -c.gap,
                    c.step
                ),
            ),
            Near::Obstacle(x, o) => (
                x.0,
                format!(
                    "in the continuous plan of the last walk found {} touches '{o}' at step {} (the walk strays further from the grid than the clearance margin covers; a finer --cell or a larger --margin may help)",
                    arm(*x),
                    c.step
                ),
            ),
        },
    };
    let all = if refusal.exhausted {
        "; nor does any walk of the manipulators at once: their search over the whole product graph ran out of states, so no path at this resolution keeps even the narrowest grid gaps between the arms".to_string()
    } else {
        format!(
            "; the search of the manipulators at once found no walk that passes within its budget ({TOGETHER_BUDGET} states over the first walk, {TOGETHER_FREE_BUDGET} over the whole product graph)"
        )
    };
    VerdictInfo::NoPath {
        reason: format!(
            "no arm-clear path found: the obstacles alone allow the manipulators holding '{}' to carry it, but {what}{all}; `bfa plan --allow-arm-contacts` gives the plan that ignores contacts between arms",
            inp.ps.workpiece.body
        ),
        manipulator: name(member),
        level: None,
        point: None,
        reachable: Vec::new(),
        arm_contact: true,
    }
}
