//! MuJoCo harness: kinematic replay (set qpos, `mj_kinematics` + `mj_collision`, never
//! dynamics) and the contacts MuJoCo finds.
//!
//! With [`crate::mjcf`], the only module that touches mujoco-rs types. MuJoCo's split is kept:
//! one read-only `MjModel`, one [`Probe`] (owning its `MjData`) per thread.

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

use crate::mjcf::obj_name;

/// One contact MuJoCo reported.
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    /// Name of the first geom.
    pub geom1: String,
    /// Name of the second geom.
    pub geom2: String,
    /// Name of the first geom's body.
    pub body1: String,
    /// Name of the second geom's body.
    pub body2: String,
    /// Signed distance: negative means penetration (depth = -dist).
    pub dist: f64,
    /// Contact position in the world.
    pub pos: [f64; 3],
}

/// Errors of the harness.
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    /// A configuration does not fit the model.
    #[error("configuration has {got} coordinates but the model's qpos has {expected}")]
    QposSize { expected: usize, got: usize },
}

/// Kinematics and collision at single configurations, on per-thread data.
pub struct Probe<'m> {
    model: &'m MjModel,
    pub(crate) data: MjData<&'m MjModel>,
}

impl<'m> Probe<'m> {
    /// New probe with its own `MjData`.
    pub fn new(model: &'m MjModel) -> Self {
        Probe {
            model,
            data: MjData::new(model),
        }
    }

    /// Set `qpos`, run kinematics and collision, and return every contact MuJoCo reports
    /// (including those within a geom margin, with `dist >= 0`).
    pub fn contacts_at(&mut self, qpos: &[f64]) -> Result<Vec<Contact>, HarnessError> {
        let nq = self.model.ffi().nq as usize;
        if qpos.len() != nq {
            return Err(HarnessError::QposSize {
                expected: nq,
                got: qpos.len(),
            });
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.kinematics();
        self.data.collision();
        let m = self.model;
        let body_of = |g: usize| {
            let b = m.geom_bodyid()[g] as usize;
            if b == 0 {
                "world".to_string()
            } else {
                obj_name(m, MjtObjBase::mjOBJ_BODY, b, "body")
            }
        };
        Ok(self
            .data
            .contact()
            .iter()
            .map(|c| {
                let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
                Contact {
                    geom1: obj_name(m, MjtObjBase::mjOBJ_GEOM, g1, "geom"),
                    geom2: obj_name(m, MjtObjBase::mjOBJ_GEOM, g2, "geom"),
                    body1: body_of(g1),
                    body2: body_of(g2),
                    dist: c.dist,
                    pos: c.pos,
                }
            })
            .collect())
    }
}

// ---------------------------------------------------------------------------------------
// Plan validation (DESIGN §7).

use std::collections::BTreeMap;

use mujoco_rs::wrappers::mj_model::MjtGeomBase;
use nalgebra::Vector3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::clearance::{Obstacles, to_parry};
use crate::continuous::{forward, interpolate_qpos};
use crate::mjcf::LoadedModel;
use crate::planfile::{FORMAT, PlanFile, VERSION};
use crate::scene::JointKind;

/// The most events a report lists one by one (counts are always complete).
pub const MAX_LISTED_EVENTS: usize = 5000;

/// Report file format name and version.
pub const REPORT_FORMAT: &str = "bfa-report";
/// Current report version.
pub const REPORT_VERSION: u32 = 1;

/// Contact classes, by the bodies a contact touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Class {
    /// An arm and a static obstacle.
    ArmObstacle,
    /// Two arms of one manipulator (not adjacent: MuJoCo filters parent-child pairs).
    #[serde(rename = "self")]
    SelfCollision,
    /// Arms of two different manipulators.
    InterManipulator,
    /// The work-piece and an obstacle.
    WorkpieceObstacle,
    /// The work-piece and an arm other than the tips holding it.
    WorkpieceArm,
}

impl Class {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Class::ArmObstacle => "arm-obstacle",
            Class::SelfCollision => "self",
            Class::InterManipulator => "inter-manipulator",
            Class::WorkpieceObstacle => "workpiece-obstacle",
            Class::WorkpieceArm => "workpiece-arm",
        }
    }
}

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

/// Smallest clearance of a class along the path (at the plan's steps).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Clearance {
    /// Signed distance (metres; negative = penetration).
    pub distance: f64,
    /// Step where it occurs.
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
    /// Smallest clearance per class at the plan's steps (classes that have pairs).
    pub min_clearance: BTreeMap<String, Clearance>,
    /// Smallest clearance per class at every plan step (for plots; none where the class has
    /// no pair near).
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

/// Bad input for validation: the plan does not fit the model or is not a plan.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// Not a bfa plan, or of another version.
    #[error("{0}")]
    BadPlan(String),
    /// The plan was made for another model.
    #[error("the plan was made for another model: {0}")]
    OtherModel(String),
}

/// Check that `plan` belongs to `model`.
pub fn check_plan_fits(model: &LoadedModel, plan: &PlanFile) -> Result<(), ValidateError> {
    if plan.format != FORMAT || plan.version != VERSION {
        return Err(ValidateError::BadPlan(format!(
            "this is a '{}' file of version {}; bfa reads '{FORMAT}' version {VERSION}",
            plan.format, plan.version
        )));
    }
    let s = &model.scene;
    if plan.model.sha256 != s.model_sha256 {
        return Err(ValidateError::OtherModel(format!(
            "model sha256 {} in the plan, {} for {}",
            plan.model.sha256,
            s.model_sha256,
            model.path.display()
        )));
    }
    if plan.model.nq != s.nq || plan.model.joint_names != s.joint_names {
        return Err(ValidateError::OtherModel(format!(
            "qpos size {} and joints {:?} in the plan, {} and {:?} in the model",
            plan.model.nq, plan.model.joint_names, s.nq, s.joint_names
        )));
    }
    if plan.steps.is_empty() {
        return Err(ValidateError::BadPlan(
            "the plan has no steps (its verdict is no path): nothing to validate".into(),
        ));
    }
    if let Some((i, st)) = plan
        .steps
        .iter()
        .enumerate()
        .find(|(_, st)| st.qpos.len() != s.nq)
    {
        return Err(ValidateError::BadPlan(format!(
            "step {i} has {} qpos values, the model has {}",
            st.qpos.len(),
            s.nq
        )));
    }
    if let Some(i) = plan
        .steps
        .iter()
        .position(|st| st.qpos.iter().any(|v| !v.is_finite()))
    {
        return Err(ValidateError::BadPlan(format!(
            "step {i} has a non-finite qpos value"
        )));
    }
    let _ = s;
    Ok(())
}

/// Who a geom belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Owner {
    Obstacle(usize),
    Arm {
        man: usize,
        arm: usize,
    },
    /// A geom of the held work-piece.
    Workpiece,
    Other,
}

struct Geoms {
    owner: Vec<Owner>,
    /// (manipulator, arm) pairs that hold the work-piece (the last arm of each grasping
    /// manipulator): their contacts with it are the grasp, not events.
    holding: Vec<(usize, usize)>,
    /// Geom ids of the work-piece.
    workpiece_geom: Vec<usize>,
    /// (manipulator, arm) -> geom id
    arm_geom: Vec<Vec<usize>>,
    /// obstacle index -> geom id
    obstacle_geom: Vec<usize>,
}

fn geoms(model: &LoadedModel) -> Geoms {
    let m = &model.mj;
    let ngeom = m.ffi().ngeom as usize;
    let mut owner = vec![Owner::Other; ngeom];
    let id = |n: &str| m.name_to_id(MjtObjBase::mjOBJ_GEOM, n);
    let mut arm_geom = Vec::new();
    for (mi, man) in model.scene.manipulators.iter().enumerate() {
        let mut row = Vec::new();
        for (k, a) in man.arms.iter().enumerate() {
            let g = id(&a.geom).expect("arm geoms are named by the loader");
            owner[g] = Owner::Arm { man: mi, arm: k };
            row.push(g);
        }
        arm_geom.push(row);
    }
    let mut obstacle_geom = Vec::new();
    for (oi, o) in model.scene.obstacles.iter().enumerate() {
        // Unnamed obstacles are called geom#<id> by the loader.
        let g = id(&o.name)
            .or_else(|| o.name.strip_prefix("geom#").and_then(|s| s.parse().ok()))
            .expect("obstacle geom exists");
        owner[g] = Owner::Obstacle(oi);
        obstacle_geom.push(g);
    }
    let mut holding = Vec::new();
    let mut workpiece_geom = Vec::new();
    if let Some(wp) = &model.scene.workpiece {
        for geom in &wp.geoms {
            let g = id(&geom.name).expect("work-piece geoms are named by the loader");
            owner[g] = Owner::Workpiece;
            workpiece_geom.push(g);
        }
        for gr in &wp.grasps {
            let arms = model.scene.manipulators[gr.manipulator].arms.len();
            holding.push((gr.manipulator, arms - 1));
        }
    }
    Geoms {
        owner,
        holding,
        workpiece_geom,
        arm_geom,
        obstacle_geom,
    }
}

fn classify(g: &Geoms, a: Owner, b: Owner) -> Option<Class> {
    use Owner::*;
    match (a, b) {
        (Arm { .. }, Obstacle(_)) | (Obstacle(_), Arm { .. }) => Some(Class::ArmObstacle),
        (Workpiece, Obstacle(_)) | (Obstacle(_), Workpiece) => Some(Class::WorkpieceObstacle),
        (Workpiece, Arm { man, arm }) | (Arm { man, arm }, Workpiece) => {
            (!g.holding.contains(&(man, arm))).then_some(Class::WorkpieceArm)
        }
        (Arm { man: m1, .. }, Arm { man: m2, .. }) if m1 == m2 => Some(Class::SelfCollision),
        (Arm { .. }, Arm { .. }) => Some(Class::InterManipulator),
        _ => None,
    }
}

/// Options of a validation run.
#[derive(Debug, Clone)]
pub struct ValidateOptions {
    /// Contacts shallower than this are not events (metres).
    pub tolerance: f64,
    /// No point of any arm moves more than this fraction of the thinnest capsule radius
    /// between two checks.
    pub motion_fraction: f64,
}

impl Default for ValidateOptions {
    fn default() -> Self {
        ValidateOptions {
            tolerance: 1e-4,
            motion_fraction: 0.25,
        }
    }
}

/// What the checks of one motion found, and the figures at its plan step (its last check).
struct MotionResult {
    events: Vec<RawEvent>,
    /// Checks where MuJoCo and parry3d disagree, and the first described.
    disagreements: usize,
    first_disagreement: Option<String>,
    /// At the plan step itself (the motion's last check): the smallest arm-obstacle signed
    /// distance and its geoms.
    step_obstacle_min: Option<(f64, usize, usize)>,
    /// At the plan step: the smallest work-piece-obstacle, self and inter-manipulator
    /// distance (MuJoCo's geom distance) and the first pair (in the order measured) that has
    /// it.
    step_min: [Option<(f64, usize, usize)>; 3],
    /// At the plan step: the largest distance between a holding tip and its grasp point
    /// (none without work-pieces).
    closure: Option<f64>,
}

/// The classes of [`MotionResult::step_min`], in its order.
const STEP_MIN_CLASSES: [Class; 3] = [
    Class::WorkpieceObstacle,
    Class::SelfCollision,
    Class::InterManipulator,
];

/// An arm-arm pair for the clearance at a plan step: (lower bound on the distance, geom,
/// geom). Ordered by bound, then geoms (`total_cmp`), reversed: a `BinaryHeap` of them pops
/// the smallest first.
struct Cand(f64, usize, usize);

impl Ord for Cand {
    fn cmp(&self, o: &Self) -> std::cmp::Ordering {
        (o.0.total_cmp(&self.0))
            .then(o.1.cmp(&self.1))
            .then(o.2.cmp(&self.2))
    }
}

impl PartialOrd for Cand {
    fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(o))
    }
}

impl PartialEq for Cand {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o).is_eq()
    }
}

impl Eq for Cand {}

/// An arm-obstacle pair in range at a plan step: (arm geom, obstacle, segment ends, radius,
/// lower bound on the signed distance).
type StepPair = (usize, usize, Vector3<f64>, Vector3<f64>, f64, f64);

/// Buffers a chunk of motions reuses from one plan step to the next.
#[derive(Default)]
struct Scratch {
    /// Per arm: (manipulator, arm, bounding-sphere centre, radius).
    segs: Vec<(usize, usize, Vector3<f64>, f64)>,
    /// Arm-arm pairs by their lower bound.
    cands: Vec<Cand>,
    /// A check's MuJoCo contacts: (geom pair, distance, position).
    seen: Vec<((usize, usize), f64, [f64; 3])>,
    /// A check's parry3d signed distances: (geom pair, distance).
    parry: Vec<((usize, usize), f64)>,
    /// At a plan step, the arm-obstacle pairs in range.
    step_pairs: Vec<StepPair>,
}

/// How far from an arm obstacles are measured for the clearance figures (metres).
const CLEARANCE_RANGE: f64 = 1.0;

/// An event before names are looked up (most events are only counted).
struct RawEvent {
    class: Class,
    t: f64,
    step: usize,
    substep: usize,
    g1: usize,
    g2: usize,
    depth: f64,
    pos: [f64; 3],
    seen_by: &'static str,
}

impl RawEvent {
    fn named(&self, m: &MjModel) -> Event {
        let body = |gid: usize| {
            let b = m.geom_bodyid()[gid] as usize;
            if b == 0 {
                "world".to_string()
            } else {
                obj_name(m, MjtObjBase::mjOBJ_BODY, b, "body")
            }
        };
        Event {
            class: self.class,
            t: self.t,
            step: self.step,
            substep: self.substep,
            geom1: obj_name(m, MjtObjBase::mjOBJ_GEOM, self.g1, "geom"),
            geom2: obj_name(m, MjtObjBase::mjOBJ_GEOM, self.g2, "geom"),
            body1: body(self.g1),
            body2: body(self.g2),
            depth: self.depth,
            pos: self.pos,
            seen_by: self.seen_by.to_string(),
        }
    }
}

/// The largest motion allowed between two checks (metres) and the number of checks of every
/// motion: into step `t`, enough substeps that no arm point moves more than
/// `motion_fraction` of the thinnest capsule radius; motion 0 is the first configuration.
///
/// `points[t][m]` are the joint positions of manipulator `m` at step `t` ([`joint_points`]).
fn substeps(
    model: &LoadedModel,
    plan: &PlanFile,
    points: &[Vec<Vec<Vector3<f64>>>],
    opts: &ValidateOptions,
) -> (f64, Vec<usize>) {
    let scene = &model.scene;
    let min_radius = scene
        .manipulators
        .iter()
        .flat_map(|m| m.arms.iter().map(|a| a.radius))
        .fold(f64::INFINITY, f64::min);
    let step_len = opts.motion_fraction * min_radius;
    // A work-piece point moves at most |translation| + extent * rotation angle.
    let workpiece_motion = |a: &[f64], b: &[f64]| -> f64 {
        let Some(wp) = &scene.workpiece else {
            return 0.0;
        };
        let i = wp.qpos_adr;
        let extent = wp
            .geoms
            .iter()
            .map(|g| g.local.translation.vector.norm() + shape_extent(&g.shape))
            .fold(0.0, f64::max);
        let quat = |v: &[f64]| {
            nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                v[i + 3],
                v[i + 4],
                v[i + 5],
                v[i + 6],
            ))
        };
        let dp = Vector3::new(b[i] - a[i], b[i + 1] - a[i + 1], b[i + 2] - a[i + 2]).norm();
        dp + extent * quat(a).angle_to(&quat(b))
    };
    let motion = |t: usize| -> f64 {
        points[t - 1]
            .iter()
            .zip(&points[t])
            .map(|(pa, pb)| {
                // Linear interpolation of the joints bounds every arm point's motion by its
                // joints'; angle interpolation bends it a little: 10% allowance.
                1.1 * pa
                    .iter()
                    .zip(pb)
                    .map(|(u, v)| (u - v).norm())
                    .fold(0.0, f64::max)
            })
            .fold(0.0, f64::max)
            .max(workpiece_motion(
                &plan.steps[t - 1].qpos,
                &plan.steps[t].qpos,
            ))
    };
    let subs = (0..plan.steps.len())
        .map(|t| {
            if t == 0 {
                1
            } else {
                ((motion(t) / step_len).ceil() as usize).max(1)
            }
        })
        .collect();
    (step_len, subs)
}

/// The joint positions (base first, tip last) of every manipulator at every plan step.
fn joint_points(model: &LoadedModel, plan: &PlanFile) -> Vec<Vec<Vec<Vector3<f64>>>> {
    plan.steps
        .iter()
        .map(|st| {
            model
                .scene
                .manipulators
                .iter()
                .map(|m| forward(m, &st.qpos).0)
                .collect()
        })
        .collect()
}

/// Radius of a shape's bounding sphere about its own origin.
fn shape_extent(shape: &crate::scene::Shape) -> f64 {
    use crate::scene::Shape;
    match *shape {
        Shape::Box { half } => half.norm(),
        Shape::Sphere { radius } => radius,
        Shape::Capsule {
            radius,
            half_length,
        } => radius + half_length,
        Shape::Cylinder {
            radius,
            half_length,
        } => (radius * radius + half_length * half_length).sqrt(),
        Shape::HalfSpace => 0.0,
    }
}

/// Replay `plan` on `model` kinematically and report every contact. Substeps are chosen per
/// motion so no arm point moves more than `motion_fraction` of the thinnest radius between
/// checks; chunks run in parallel (one `MjData` each) and the report is the same for any
/// thread count. The figures at the plan steps (clearance, closure residual) are measured in
/// the same pass, on the chunk's `MjData`, after the motion's last check.
pub fn validate(
    model: &LoadedModel,
    plan: &PlanFile,
    opts: &ValidateOptions,
) -> Result<Report, ValidateError> {
    check_plan_fits(model, plan)?;
    let scene = &model.scene;
    let g = geoms(model);
    let obstacles = Obstacles::new(&scene.obstacles);
    let points = joint_points(model, plan);
    let (step_len, subs) = substeps(model, plan, &points, opts);
    let n = plan.steps.len();
    let checks: usize = subs.iter().sum();
    let grasp_sites: Vec<(usize, usize, Vector3<f64>)> = match &scene.workpiece {
        Some(wp) => {
            let body = model
                .mj
                .name_to_id(MjtObjBase::mjOBJ_BODY, &wp.body)
                .expect("work-piece body is named");
            wp.grasps
                .iter()
                .map(|gr| {
                    let site = model
                        .mj
                        .name_to_id(
                            MjtObjBase::mjOBJ_SITE,
                            &scene.manipulators[gr.manipulator].tip_site,
                        )
                        .expect("tip site is named");
                    (site, body, gr.local)
                })
                .collect()
        }
        None => Vec::new(),
    };
    let obstacle_boxes = scene
        .obstacles
        .iter()
        .map(|o| {
            let (shape, pose) = to_parry(&o.shape, &o.pose);
            let b = shape.compute_aabb(&pose);
            (b.mins.coords.into(), b.maxs.coords.into())
        })
        .collect();
    let ctx = Ctx {
        model,
        g,
        obstacles,
        obstacle_boxes,
        grasp_sites,
        opts,
    };

    // Per motion, in parallel; results kept in step order.
    // Contiguous chunks of motions, one per thread and one MjData per chunk (an MjData is a
    // large allocation; a new one per rayon split would cost more than the checks of a short
    // plan).
    let motion = |probe: &mut Probe, scratch: &mut Scratch, t: usize| {
        let mut out = MotionResult {
            events: Vec::new(),
            disagreements: 0,
            first_disagreement: None,
            step_obstacle_min: None,
            step_min: [None; 3],
            closure: None,
        };
        for s in 1..=subs[t] {
            let interpolated;
            let (q, frac): (&[f64], f64) = if t == 0 {
                (&plan.steps[0].qpos, 0.0)
            } else {
                let f = s as f64 / subs[t] as f64;
                let (a, b) = (&plan.steps[t - 1].qpos, &plan.steps[t].qpos);
                interpolated =
                    interpolate_qpos(&scene.manipulators, scene.workpiece.as_ref(), a, b, f);
                (&interpolated, f)
            };
            let time = if t == 0 { 0.0 } else { (t - 1) as f64 + frac };
            let at_step = s == subs[t];
            check_one(probe, &ctx, q, t, s, time, at_step, scratch, &mut out);
            if at_step {
                step_figures(
                    probe,
                    &ctx,
                    q,
                    &plan.steps[t].qpos,
                    &points[t],
                    scratch,
                    &mut out,
                );
            }
        }
        out
    };
    let chunk = n.div_ceil(rayon::current_num_threads()).max(1);
    let starts: Vec<usize> = (0..n).step_by(chunk).collect();
    let per_motion: Vec<MotionResult> = starts
        .par_iter()
        .map(|&a| {
            let mut probe = Probe::new(&model.mj);
            let mut scratch = Scratch::default();
            (a..(a + chunk).min(n))
                .map(|t| motion(&mut probe, &mut scratch, t))
                .collect::<Vec<_>>()
        })
        .collect::<Vec<_>>()
        .into_iter()
        .flatten()
        .collect();

    let step_figures: Vec<_> = per_motion
        .iter()
        .map(|r| (r.step_obstacle_min, r.step_min, r.closure))
        .collect();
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
    let named = |(mi, i): (usize, usize)| per_motion[mi].events[i].named(&model.mj);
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

    // Clearance and joint ranges at the plan's steps.
    let mut min_clearance: BTreeMap<String, Clearance> = BTreeMap::new();
    let mut step_clearance: BTreeMap<String, Vec<Option<f64>>> = BTreeMap::new();
    let mut violations = Vec::new();
    let mut closure: Option<f64> = None;
    for (t, st) in plan.steps.iter().enumerate() {
        let (obstacle_min, step_min, step_closure) = &step_figures[t];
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
                    geom1: obj_name(&model.mj, MjtObjBase::mjOBJ_GEOM, g1, "geom"),
                    geom2: obj_name(&model.mj, MjtObjBase::mjOBJ_GEOM, g2, "geom"),
                };
            }
        };
        // Arm-obstacle: parry's exact signed distance (MuJoCo's mj_geomDistance is wrong for
        // a capsule piercing a box), measured by the check at the step itself.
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

    let clear = classes.values().all(|c| c.count == 0) && violations.is_empty();
    Ok(Report {
        format: REPORT_FORMAT.to_string(),
        version: REPORT_VERSION,
        model_sha256: scene.model_sha256.clone(),
        steps: n,
        checks,
        max_motion_per_check: step_len,
        tolerance: opts.tolerance,
        classes,
        events,
        events_truncated,
        min_clearance,
        step_clearance,
        joint_range_violations: violations,
        closure_residual: closure,
        disagreements,
        first_disagreement,
        clear,
    })
}

/// The figures at a plan step, after the motion's last check (at `checked`, which may differ
/// from the step's own `qpos` by rounding of the interpolation): MuJoCo's kinematics at the
/// step's `qpos` (rerun only when they differ), then the closure residual and the smallest
/// work-piece-obstacle and arm-arm distances.
#[allow(clippy::too_many_arguments)]
fn step_figures(
    probe: &mut Probe,
    ctx: &Ctx,
    checked: &[f64],
    qpos: &[f64],
    points: &[Vec<Vector3<f64>>],
    scratch: &mut Scratch,
    out: &mut MotionResult,
) {
    let (scene, g) = (&ctx.model.scene, &ctx.g);
    if checked
        .iter()
        .zip(qpos)
        .any(|(a, b)| a.to_bits() != b.to_bits())
    {
        probe.data.qpos_mut().copy_from_slice(qpos);
        probe.data.kinematics();
    }
    // Closure: every holding tip against its grasp point, from MuJoCo's kinematics.
    for &(site, body, local) in &ctx.grasp_sites {
        let tip = probe.data.site_xpos()[site];
        let bp = probe.data.xpos()[body];
        let m = probe.data.xmat()[body];
        let rot = nalgebra::Matrix3::new(m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]);
        let want = Vector3::new(bp[0], bp[1], bp[2]) + rot * local;
        let r = (Vector3::new(tip[0], tip[1], tip[2]) - want).norm();
        out.closure = Some(out.closure.unwrap_or(0.0).max(r));
    }
    // The smallest distance of a class and the first pair (in measuring order) with it.
    let keep = |slot: &mut Option<(f64, usize, usize)>, d: f64, g1: usize, g2: usize| {
        if slot.is_none_or(|(best, _, _)| d < best) {
            *slot = Some((d, g1, g2));
        }
    };
    // Work-piece-obstacle: MuJoCo's geom distance over every pair (few geoms).
    for &gw in &g.workpiece_geom {
        for &go in &g.obstacle_geom {
            let d = probe.data.geom_distance(gw, go, 10.0, None);
            if d < 10.0 {
                keep(&mut out.step_min[0], d, gw, go);
            }
        }
    }
    // Arm-arm (self, inter-manipulator): MuJoCo's geom distance (capsule-capsule is
    // exact), for the pairs that matter: in order of a cheap lower bound (bounding
    // spheres), stopping once the bound exceeds the smallest distance found.
    let segs = &mut scratch.segs;
    segs.clear();
    for (mi, man) in scene.manipulators.iter().enumerate() {
        let pts = &points[mi];
        for (k, a) in man.arms.iter().enumerate() {
            segs.push((
                mi,
                k,
                (pts[k] + pts[k + 1]) / 2.0,
                a.length / 2.0 + a.radius,
            ));
        }
    }
    for (slot, class) in [(1, Class::SelfCollision), (2, Class::InterManipulator)] {
        let cands = &mut scratch.cands;
        cands.clear();
        for (i, &(m1, k1, c1, r1)) in segs.iter().enumerate() {
            for &(m2, k2, c2, r2) in &segs[i + 1..] {
                let same = m1 == m2;
                if same != (class == Class::SelfCollision) || (same && k2 <= k1 + 1) {
                    continue; // other class, or the same or adjacent arm
                }
                let lb = (c1 - c2).norm() - r1 - r2;
                cands.push(Cand(lb, g.arm_geom[m1][k1], g.arm_geom[m2][k2]));
            }
        }
        // Popped in (bound, geoms) order; usually only a few before the bound passes the
        // nearest pair, so a heap beats sorting them all.
        let mut heap = std::collections::BinaryHeap::from(std::mem::take(cands));
        let mut best = f64::INFINITY;
        while let Some(Cand(lb, ga, gb)) = heap.pop() {
            if lb > best {
                break;
            }
            let d = probe.data.geom_distance(ga, gb, 10.0, None);
            if d < best {
                best = d;
                keep(&mut out.step_min[slot], d, ga, gb);
            }
        }
        scratch.cands = heap.into_vec();
    }
}

/// What every check of a validation run shares.
struct Ctx<'a> {
    model: &'a LoadedModel,
    g: Geoms,
    obstacles: Obstacles,
    /// World bounding box (min, max) of every obstacle, for a lower bound on its distance.
    obstacle_boxes: Vec<([f64; 3], [f64; 3])>,
    /// (tip site, work-piece body, grasp point in the body's frame) of every grasp.
    grasp_sites: Vec<(usize, usize, Vector3<f64>)>,
    opts: &'a ValidateOptions,
}

/// A lower bound on the distance between the segment `p0`-`p1` and obstacle `oi`: the gap
/// between their bounding boxes.
fn box_gap(boxes: &[([f64; 3], [f64; 3])], oi: usize, p0: &Vector3<f64>, p1: &Vector3<f64>) -> f64 {
    let (lo, hi) = &boxes[oi];
    (0..3)
        .map(|i| {
            let (a, b) = (p0[i].min(p1[i]), p0[i].max(p1[i]));
            let gap = (lo[i] - b).max(a - hi[i]).max(0.0);
            gap * gap
        })
        .sum::<f64>()
        .sqrt()
}

/// The largest gap along one axis between the bounding boxes of the segment `p0`-`p1` and of
/// an obstacle (a lower bound on their distance).
fn axis_gap(b: &([f64; 3], [f64; 3]), p0: &Vector3<f64>, p1: &Vector3<f64>) -> f64 {
    let (lo, hi) = b;
    (0..3)
        .map(|i| (lo[i] - p0[i].max(p1[i])).max(p0[i].min(p1[i]) - hi[i]))
        .fold(0.0, f64::max)
}

#[allow(clippy::too_many_arguments)]
fn check_one(
    probe: &mut Probe,
    ctx: &Ctx,
    q: &[f64],
    step: usize,
    substep: usize,
    time: f64,
    at_step: bool,
    scratch: &mut Scratch,
    out: &mut MotionResult,
) {
    let (model, g, obstacles, opts) = (ctx.model, &ctx.g, &ctx.obstacles, ctx.opts);
    let m = &model.mj;
    probe.data.qpos_mut().copy_from_slice(q);
    probe.data.kinematics();
    probe.data.collision();
    let gname = |gid: usize| obj_name(m, MjtObjBase::mjOBJ_GEOM, gid, "geom");
    // MuJoCo's contacts, deepest per geom pair (the first of the deepest), by pair.
    let seen = &mut scratch.seen;
    seen.clear();
    for c in probe.data.contact() {
        let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
        seen.push(((g1.min(g2), g1.max(g2)), c.dist, c.pos));
    }
    seen.sort_by_key(|c| c.0); // stable: contact order within a pair
    seen.dedup_by(|later, kept| {
        let same = later.0 == kept.0;
        if same && later.1 < kept.1 {
            (kept.1, kept.2) = (later.1, later.2);
        }
        same
    });
    // parry3d cross-check of every arm against the obstacles near it: MuJoCo's capsule-box
    // collider can miss a deep penetration.
    let xpos = probe.data.geom_xpos();
    let xmat = probe.data.geom_xmat();
    let parry = &mut scratch.parry;
    parry.clear();
    let step_pairs = &mut scratch.step_pairs;
    step_pairs.clear();
    for (mi, man) in model.scene.manipulators.iter().enumerate() {
        for (k, a) in man.arms.iter().enumerate() {
            let ga = g.arm_geom[mi][k];
            debug_assert_eq!(m.geom_type()[ga], MjtGeomBase::mjGEOM_CAPSULE);
            let c = Vector3::from(xpos[ga]);
            let z = Vector3::new(xmat[ga][2], xmat[ga][5], xmat[ga][8]);
            let half = m.geom_size()[ga][1];
            let (p0, p1) = (c - half * z, c + half * z);
            // At the plan step itself also measure the clearance of farther obstacles.
            let range = if at_step {
                CLEARANCE_RANGE
            } else {
                a.radius + opts.tolerance
            };
            // `near` is a bounding-box test along each axis; skip it when no obstacle's box
            // is close along some axis (most checks of most arms).
            if !ctx
                .obstacle_boxes
                .iter()
                .any(|b| axis_gap(b, &p0, &p1) <= range + 1e-9)
            {
                continue;
            }
            for oi in obstacles.near(&p0, &p1, range) {
                if at_step {
                    let lb = box_gap(&ctx.obstacle_boxes, oi, &p0, &p1) - a.radius - 1e-9;
                    step_pairs.push((ga, oi, p0, p1, a.radius, lb));
                    continue;
                }
                let d = obstacles.capsule_signed_distance(&p0, &p1, a.radius, oi);
                let go = g.obstacle_geom[oi];
                parry.push(((ga.min(go), ga.max(go)), d));
            }
        }
    }
    // At the plan step: the smallest signed distance, over the pairs in (arm, obstacle) order
    // (the first of the smallest). A pair whose bound is above the tolerance (so no event)
    // and above that of a measured pair, or not below the nearest found so far, cannot
    // change it: its exact query is skipped. The pair of the smallest bound is measured
    // first, for the tightest such distance.
    let first = step_pairs
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.5.total_cmp(&b.1.5))
        .map(|(i, &(_, oi, p0, p1, r, _))| (i, obstacles.capsule_signed_distance(&p0, &p1, r, oi)));
    for (i, &(ga, oi, p0, p1, r, lb)) in step_pairs.iter().enumerate() {
        if lb > opts.tolerance
            && (first.is_some_and(|(_, d)| lb > d)
                || out.step_obstacle_min.is_some_and(|(b, _, _)| lb >= b))
        {
            continue;
        }
        let d = match first {
            Some((j, d)) if j == i => d,
            _ => obstacles.capsule_signed_distance(&p0, &p1, r, oi),
        };
        let go = g.obstacle_geom[oi];
        parry.push(((ga.min(go), ga.max(go)), d));
        if out.step_obstacle_min.is_none_or(|(best, _, _)| d < best) {
            out.step_obstacle_min = Some((d, ga, go));
        }
    }
    // The work-piece's geoms the same way (MuJoCo's box and capsule colliders are not
    // trusted alone for them either).
    if let Some(wp) = &model.scene.workpiece {
        for (geom, &gw) in wp.geoms.iter().zip(&g.workpiece_geom) {
            let (x, r) = (xpos[gw], xmat[gw]);
            let rot = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(
                r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8],
            ));
            let pose = nalgebra::Isometry3::from_parts(
                nalgebra::Translation3::new(x[0], x[1], x[2]),
                nalgebra::UnitQuaternion::from_rotation_matrix(&rot),
            );
            for (oi, d) in obstacles.shape_signed_distances(&geom.shape, &pose, opts.tolerance) {
                let go = g.obstacle_geom[oi];
                parry.push(((gw.min(go), gw.max(go)), d));
            }
        }
    }
    parry.sort_unstable_by_key(|p| p.0); // one entry per (arm or work-piece geom, obstacle)
    // Every pair either side saw, in pair order.
    let (mut i, mut j) = (0, 0);
    while i < seen.len() || j < parry.len() {
        let key = match (seen.get(i), parry.get(j)) {
            (Some(s), Some(p)) => s.0.min(p.0),
            (Some(s), None) => s.0,
            (None, Some(p)) => p.0,
            (None, None) => unreachable!(),
        };
        let mj_entry = seen.get(i).filter(|s| s.0 == key).map(|s| (s.1, s.2));
        let pa_entry = parry.get(j).filter(|p| p.0 == key).map(|p| p.1);
        i += usize::from(mj_entry.is_some());
        j += usize::from(pa_entry.is_some());
        let (g1, g2) = key;
        let Some(class) = classify(g, g.owner[g1], g.owner[g2]) else {
            continue;
        };
        let mj = mj_entry.filter(|(d, _)| -d > opts.tolerance);
        let pa = pa_entry.filter(|d| -d > opts.tolerance);
        if matches!(class, Class::ArmObstacle | Class::WorkpieceObstacle) {
            let mj_any = mj_entry.is_some();
            if pa.is_some() != mj.is_some() {
                // A disagreement only when the other side is clearly on the other side of
                // the tolerance (both near zero is the same verdict).
                let pd = pa_entry.unwrap_or(f64::INFINITY);
                let md = mj_entry.map(|x| x.0).unwrap_or(f64::INFINITY);
                if (pd + opts.tolerance) * (md + opts.tolerance) < 0.0 || (pa.is_some() && !mj_any)
                {
                    out.disagreements += 1;
                    if out.first_disagreement.is_none() {
                        out.first_disagreement = Some(format!(
                            "step {step} substep {substep}: {} - {}: MuJoCo {} , parry3d {}",
                            gname(g1),
                            gname(g2),
                            if mj_any {
                                format!("depth {:.4}", -md)
                            } else {
                                "no contact".into()
                            },
                            if pd.is_finite() {
                                format!("signed distance {pd:.4}")
                            } else {
                                "not near".into()
                            }
                        ));
                    }
                }
            }
        }
        let (depth, pos, seen_by) = match (mj, pa) {
            (Some((d, p)), Some(pd)) => ((-d).max(-pd), p, "both"),
            (Some((d, p)), None) => (-d, p, "mujoco"),
            (None, Some(pd)) => (-pd, [f64::NAN; 3], "parry"),
            (None, None) => continue,
        };
        // parry-only events (MuJoCo saw nothing) are placed at the centre of the arm's (or
        // the work-piece's) geom.
        let pos = if pos[0].is_nan() {
            let arm = if matches!(g.owner[g1], Owner::Obstacle(_)) {
                g2
            } else {
                g1
            };
            xpos[arm]
        } else {
            pos
        };
        out.events.push(RawEvent {
            class,
            t: time,
            step,
            substep,
            g1,
            g2,
            depth,
            pos,
            seen_by,
        });
    }
}

/// The baseline for the harness's overhead: the same configurations as [`validate`] checks
/// (same substeps), through a bare loop of `mj_kinematics` + `mj_collision` on one thread,
/// nothing else. Returns (checks, seconds).
pub fn bare_loop(model: &LoadedModel, plan: &PlanFile, opts: &ValidateOptions) -> (usize, f64) {
    let scene = &model.scene;
    let (_, subs) = substeps(model, plan, &joint_points(model, plan), opts);
    let mut configs = vec![plan.steps[0].qpos.clone()];
    for (w, &n) in plan.steps.windows(2).zip(&subs[1..]) {
        for s in 1..=n {
            let f = s as f64 / n as f64;
            configs.push(interpolate_qpos(
                &scene.manipulators,
                scene.workpiece.as_ref(),
                &w[0].qpos,
                &w[1].qpos,
                f,
            ));
        }
    }
    let mut data = MjData::new(&model.mj);
    let t0 = std::time::Instant::now();
    let mut contacts = 0usize;
    for q in &configs {
        data.qpos_mut().copy_from_slice(q);
        data.kinematics();
        data.collision();
        contacts += data.contact().len();
    }
    let secs = t0.elapsed().as_secs_f64();
    std::hint::black_box(contacts);
    (configs.len(), secs)
}
