//! The validation report: its serde types, the raw results of the checks
//! ([`MotionResult`], [`RawEvent`]) and their summary into a [`Report`]'s classes, event list,
//! clearances, joint ranges and closure residual.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::classify::Class;
use super::probe::Names;
use crate::planfile::PlanFile;
use crate::scene::{JointKind, Scene};

/// The most events a report lists one by one (counts are always complete).
pub const MAX_LISTED_EVENTS: usize = 5000;

/// Report file format name and version.
pub const REPORT_FORMAT: &str = "bfa-report";
/// Current report version.
pub const REPORT_VERSION: u32 = 1;

/// One collision event: a contact deeper than the tolerance at one check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    /// Contact class.
    pub class: Class,
    /// Path time in steps (step index plus the substep fraction).
    pub t: f64,
    /// The plan step the motion is heading to (0 for the first configuration).
    pub step: usize,
    /// Substep within the motion into `step`.
    pub substep: usize,
    /// Geom names.
    pub geom1: String,
    /// Geom names.
    pub geom2: String,
    /// Body names.
    pub body1: String,
    /// Body names.
    pub body2: String,
    /// Penetration depth (metres, positive).
    pub depth: f64,
    /// World position.
    pub pos: [f64; 3],
    /// Who saw it: "mujoco", "parry" (MuJoCo's contact list missed it), or "both".
    pub seen_by: String,
}

/// Per-class summary.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ClassSummary {
    /// Number of events.
    pub count: usize,
    /// First event in path order.
    pub first: Option<Event>,
    /// Deepest event.
    pub worst: Option<Event>,
}

/// Smallest clearance of a class along the path: over every check (the plan's steps and the
/// substeps between them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clearance {
    /// Signed distance (metres; negative = penetration).
    pub distance: f64,
    /// The plan step whose motion (from the step before it) holds it, or the step itself.
    pub step: usize,
    /// The two geoms.
    pub geom1: String,
    /// The two geoms.
    pub geom2: String,
}

/// A joint outside its range at a plan step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RangeViolation {
    /// Joint name.
    pub joint: String,
    /// Plan step.
    pub step: usize,
    /// The joint's value.
    pub value: f64,
    /// Its range.
    pub range: [f64; 2],
}

/// The validation report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Report {
    /// Always [`REPORT_FORMAT`].
    pub format: String,
    /// [`REPORT_VERSION`].
    pub version: u32,
    /// sha256 of the model.
    pub model_sha256: String,
    /// Steps in the plan.
    pub steps: usize,
    /// Kinematics + collision checks run (substeps included).
    pub checks: usize,
    /// No arm point moves more than this between two checks (metres).
    pub max_motion_per_check: f64,
    /// Contacts shallower than this are not events (metres).
    pub tolerance: f64,
    /// Per class (all classes present, sorted by name).
    pub classes: BTreeMap<String, ClassSummary>,
    /// The contacts for review: per plan step and geom pair the deepest event of the motion
    /// into that step, in (step, geoms) order, at most [`MAX_LISTED_EVENTS`] (first and worst
    /// of every class always included).
    pub events: Vec<Event>,
    /// Whether `events` was cut at [`MAX_LISTED_EVENTS`].
    pub events_truncated: bool,
    /// Smallest clearance per class over every check, substeps included (classes that have
    /// pairs).
    pub min_clearance: BTreeMap<String, Clearance>,
    /// Smallest clearance per class over the motion into every plan step, the step included
    /// (for plots; none where the class has no pair near).
    pub step_clearance: BTreeMap<String, Vec<Option<f64>>>,
    /// Joints outside their range.
    pub joint_range_violations: Vec<RangeViolation>,
    /// Largest distance between a holding tip and its grasp point (none without work-pieces).
    pub closure_residual: Option<f64>,
    /// Arm-obstacle and work-piece-obstacle pairs where MuJoCo and parry3d disagree on
    /// penetration.
    pub disagreements: usize,
    /// The first disagreement, described.
    pub first_disagreement: Option<String>,
    /// True when there are no events and no range violations.
    pub clear: bool,
}

/// What the checks of one motion found, and the figures at its plan step (its last check).
#[derive(Default)]
pub(super) struct MotionResult {
    pub(super) events: Vec<RawEvent>,
    /// Checks where MuJoCo and parry3d disagree, and the first described.
    pub(super) disagreements: usize,
    pub(super) first_disagreement: Option<String>,
    /// Over the motion's checks (its substeps and the plan step itself): the smallest
    /// arm-obstacle signed distance and its geoms.
    pub(super) step_obstacle_min: Option<(f64, usize, usize)>,
    /// Over the motion's checks: the smallest work-piece-obstacle, self and
    /// inter-manipulator distance (MuJoCo's geom distance) and the first pair (in the order
    /// measured) that has it.
    pub(super) step_min: [Option<(f64, usize, usize)>; 3],
    /// At the plan step: the largest distance between a holding tip and its grasp point
    /// (none without work-pieces).
    pub(super) closure: Option<f64>,
}

/// The classes of [`MotionResult::step_min`], in its order.
pub(super) const STEP_MIN_CLASSES: [Class; 3] = [
    Class::WorkpieceObstacle,
    Class::SelfCollision,
    Class::InterManipulator,
];

/// An event before names are looked up (most events are only counted).
pub(super) struct RawEvent {
    pub(super) class: Class,
    pub(super) t: f64,
    pub(super) step: usize,
    pub(super) substep: usize,
    pub(super) g1: usize,
    pub(super) g2: usize,
    pub(super) depth: f64,
    pub(super) pos: [f64; 3],
    pub(super) seen_by: &'static str,
}

impl RawEvent {
    fn named(&self, names: Names) -> Event {
        Event {
            class: self.class,
            t: self.t,
            step: self.step,
            substep: self.substep,
            geom1: names.geom(self.g1),
            geom2: names.geom(self.g2),
            body1: names.body_of(self.g1),
            body2: names.body_of(self.g2),
            depth: self.depth,
            pos: self.pos,
            seen_by: self.seen_by.to_string(),
        }
    }
}

/// The events of a run, summarised (the report's fields of the same names).
pub(super) struct EventSummary {
    pub(super) classes: BTreeMap<String, ClassSummary>,
    pub(super) events: Vec<Event>,
    pub(super) events_truncated: bool,
    pub(super) disagreements: usize,
    pub(super) first_disagreement: Option<String>,
}

/// Per class the count, the first event and the deepest; the events listed for review (per
/// plan step and geom pair the deepest, then the first and worst of every class); the
/// disagreements. `per_motion` is in step order.
pub(super) fn summarise_events(per_motion: &[MotionResult], names: Names) -> EventSummary {
    let mut disagreements = 0;
    let mut first_disagreement = None;
    // Per class (by `Class as usize`): the count, the first event and the deepest (the first
    // of the deepest), as (motion, index) into `per_motion`.
    let mut count = [0usize; 5];
    let mut first: [Option<(usize, usize)>; 5] = [None; 5];
    let mut worst: [Option<(usize, usize, f64)>; 5] = [None; 5];
    // For the list: the deepest event per (step, geom pair) in (step, pair) order. All events
    // of a motion are at its step.
    let mut listed: Vec<(usize, usize)> = Vec::new();
    let mut deepest: Vec<((usize, usize), f64, usize)> = Vec::new();
    for (mi, r) in per_motion.iter().enumerate() {
        disagreements += r.disagreements;
        if first_disagreement.is_none() {
            first_disagreement = r.first_disagreement.clone();
        }
        deepest.clear();
        for (i, e) in r.events.iter().enumerate() {
            debug_assert_eq!(e.step, mi);
            let key = (e.g1.min(e.g2), e.g1.max(e.g2));
            match deepest.binary_search_by(|p| p.0.cmp(&key)) {
                Ok(j) => {
                    if e.depth > deepest[j].1 {
                        deepest[j] = (key, e.depth, i);
                    }
                }
                Err(j) => deepest.insert(j, (key, e.depth, i)),
            }
            let c = e.class as usize;
            count[c] += 1;
            if first[c].is_none() {
                first[c] = Some((mi, i));
            }
            if worst[c].is_none_or(|(_, _, d)| e.depth > d) {
                worst[c] = Some((mi, i, e.depth));
            }
        }
        listed.extend(deepest.iter().map(|p| (mi, p.2)));
    }
    let mut events_truncated = false;
    if listed.len() > MAX_LISTED_EVENTS {
        listed.truncate(MAX_LISTED_EVENTS);
        events_truncated = true;
    }
    let named = |(mi, i): (usize, usize)| per_motion[mi].events[i].named(names);
    let classes: BTreeMap<String, ClassSummary> = [
        Class::ArmObstacle,
        Class::SelfCollision,
        Class::InterManipulator,
        Class::WorkpieceObstacle,
        Class::WorkpieceArm,
    ]
    .iter()
    .map(|&c| {
        let k = c as usize;
        let summary = ClassSummary {
            count: count[k],
            first: first[k].map(named),
            worst: worst[k].map(|(mi, i, _)| named((mi, i))),
        };
        (c.name().to_string(), summary)
    })
    .collect();
    let mut events: Vec<Event> = listed.iter().map(|&p| named(p)).collect();
    for c in classes.values() {
        for e in c.first.iter().chain(c.worst.iter()) {
            if !events.contains(e) {
                events.push(e.clone());
            }
        }
    }
    events.sort_by(|a, b| {
        (a.step, &a.geom1, &a.geom2, a.substep).cmp(&(b.step, &b.geom1, &b.geom2, b.substep))
    });
    EventSummary {
        classes,
        events,
        events_truncated,
        disagreements,
        first_disagreement,
    }
}

/// The figures at the plan's steps, summarised (the report's fields of the same names).
pub(super) struct StepSummary {
    pub(super) min_clearance: BTreeMap<String, Clearance>,
    pub(super) step_clearance: BTreeMap<String, Vec<Option<f64>>>,
    pub(super) violations: Vec<RangeViolation>,
    pub(super) closure: Option<f64>,
}

/// Clearance over the motions and joint ranges at the plan's steps, from the figures of each
/// motion (`per_motion[t]` for the motion into step `t`).
pub(super) fn summarise_steps(
    scene: &Scene,
    plan: &PlanFile,
    per_motion: &[MotionResult],
    names: Names,
) -> StepSummary {
    let n = plan.steps.len();
    let mut min_clearance: BTreeMap<String, Clearance> = BTreeMap::new();
    let mut step_clearance: BTreeMap<String, Vec<Option<f64>>> = BTreeMap::new();
    let mut violations = Vec::new();
    let mut closure: Option<f64> = None;
    for (t, st) in plan.steps.iter().enumerate() {
        let fig = &per_motion[t]; // one result per plan step

        let (obstacle_min, step_min, step_closure) =
            (&fig.step_obstacle_min, &fig.step_min, &fig.closure);
        // Closure: every holding tip against its grasp point, from MuJoCo's kinematics.
        if let Some(r) = step_closure {
            closure = Some(closure.unwrap_or(0.0).max(*r));
        }
        let mut note = |class: Class, d: f64, g1: usize, g2: usize| {
            let per = step_clearance
                .entry(class.name().to_string())
                .or_insert_with(|| vec![None; n]);
            per[t] = Some(per[t].map_or(d, |v: f64| v.min(d)));
            let e = min_clearance.entry(class.name().to_string());
            let cur = e.or_insert(Clearance {
                distance: f64::INFINITY,
                step: t,
                geom1: String::new(),
                geom2: String::new(),
            });
            if d < cur.distance {
                *cur = Clearance {
                    distance: d,
                    step: t,
                    geom1: names.geom(g1),
                    geom2: names.geom(g2),
                };
            }
        };
        // Arm-obstacle: parry's exact signed distance (MuJoCo's mj_geomDistance is wrong for
        // a capsule piercing a box), measured at the motion's checks.
        if let Some((d, ga, go)) = *obstacle_min {
            note(Class::ArmObstacle, d, ga, go);
        }
        for (class, m) in STEP_MIN_CLASSES.iter().zip(step_min) {
            if let Some((d, g1, g2)) = *m {
                note(*class, d, g1, g2);
            }
        }
        for man in &scene.manipulators {
            for a in &man.arms {
                if let (Some([lo, hi]), JointKind::Hinge { .. }) = (a.range, man.kind) {
                    // In range: the step's qpos has the model's nq values (`check_plan_fits`).
                    let v = st.qpos[a.qpos_adr];
                    if v < lo - 1e-9 || v > hi + 1e-9 {
                        violations.push(RangeViolation {
                            joint: a.joint.clone(),
                            step: t,
                            value: v,
                            range: [lo, hi],
                        });
                    }
                }
            }
        }
    }
    min_clearance.retain(|_, c| c.distance.is_finite());
    StepSummary {
        min_clearance,
        step_clearance,
        violations,
        closure,
    }
}
