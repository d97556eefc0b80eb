//! MuJoCo harness: kinematic replay (set qpos, `mj_kinematics` + `mj_collision`, never
//! dynamics) and the contacts MuJoCo finds.
//!
//! With [`crate::mjcf`], the only module that touches mujoco-rs types. MuJoCo's split is kept:
//! one read-only `MjModel`, one [`Probe`] (owning its `MjData`) per thread.
//!
//! Entry points:
//! - [`Probe`] (`probe`): the contacts at one configuration.
//! - [`validate`]: plan validation (DESIGN §7), the pipeline below; [`check_plan_fits`] is
//!   its first step, [`bare_loop`] the baseline of its overhead.
//!
//! Submodules, in the order [`validate`] uses them:
//! - `classify`: who owns each geom, and the contact [`Class`]es.
//! - `replay`: substeps per motion, interpolation, the parallel run over motions.
//! - `contacts`: the check at one configuration (MuJoCo's contacts, the parry3d
//!   cross-check, events and disagreements).
//! - `figures`: the figures at a plan step (closure residual, clearances).
//! - `report`: the [`Report`] types and the summary of the checks' results.

mod classify;
mod contacts;
mod figures;
mod probe;
mod replay;
mod report;

pub use classify::Class;
pub use probe::{Contact, HarnessError, Probe};
pub use replay::bare_loop;
pub use report::{
    ClassSummary, Clearance, Event, MAX_LISTED_EVENTS, REPORT_FORMAT, REPORT_VERSION,
    RangeViolation, Report,
};

use crate::mjcf::LoadedModel;
use crate::planfile::{FORMAT, PlanFile, VERSION};
use contacts::Ctx;
use probe::Names;
use replay::{Replay, joint_points, substeps};
use report::{summarise_events, summarise_steps};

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
    let ctx = Ctx::new(model, opts);
    let points = joint_points(model, plan);
    let (step_len, subs) = substeps(model, plan, &points, opts);
    let n = plan.steps.len();
    let checks: usize = subs.iter().sum();

    // Per motion, in parallel; results kept in step order.
    let per_motion = Replay {
        plan,
        points: &points,
        subs: &subs,
    }
    .run(&ctx);

    let names = Names(&model.mj);
    let ev = summarise_events(&per_motion, names);
    let st = summarise_steps(scene, plan, &per_motion, names);
    let clear = ev.classes.values().all(|c| c.count == 0) && st.violations.is_empty();
    Ok(Report {
        format: REPORT_FORMAT.to_string(),
        version: REPORT_VERSION,
        model_sha256: scene.model_sha256.clone(),
        steps: n,
        checks,
        max_motion_per_check: step_len,
        tolerance: opts.tolerance,
        classes: ev.classes,
        events: ev.events,
        events_truncated: ev.events_truncated,
        min_clearance: st.min_clearance,
        step_clearance: st.step_clearance,
        joint_range_violations: st.violations,
        closure_residual: st.closure,
        disagreements: ev.disagreements,
        first_disagreement: ev.first_disagreement,
        clear,
    })
}
