//! MuJoCo harness: kinematic replay (set qpos, `mj_kinematics` + `mj_collision`, never
//! dynamics) and the contacts MuJoCo finds.
//!
//! With [`crate::mjcf`], the only module that touches mujoco-rs types. MuJoCo's split is kept:
//! one read-only `MjModel`, one [`Probe`] (owning its `MjData`) per thread.
//!
//! Entry points:
//! - [`Probe`] (`probe`): the contacts at one configuration.
//! - [`validate`]: plan validation (DESIGN §7), the pipeline below; [`check_plan_fits`] is
//!   its first step (and [`record`](crate::record::record)'s), [`bare_loop`] the baseline of
//!   its overhead.
//!
//! Submodules, in the order [`validate`] uses them:
//! - `fits`: whether the plan fits the model, number by number ([`check_plan_fits`]), and
//!   [`ValidateError`].
//! - `classify`: who owns each geom, and the contact [`Class`]es.
//! - `replay`: substeps per motion, interpolation, the parallel run over motions.
//! - `contacts`: the check at one configuration (MuJoCo's contacts, the parry3d
//!   cross-check, events and disagreements).
//! - `figures`: the figures at a plan step (closure residual, clearances).
//! - `report`: the [`Report`] types and the summary of the checks' results.

mod classify;
mod contacts;
mod figures;
mod fits;
mod probe;
mod replay;
mod report;

pub use classify::Class;
pub use fits::{
    MAX_CHECKS_PER_STEP, MAX_STEP_TURN, QUAT_TOLERANCE, ValidateError, check_plan_fits,
};
pub use probe::{Contact, HarnessError, Probe};
pub use replay::bare_loop;
pub use report::{
    ClassSummary, Clearance, Event, MAX_LISTED_EVENTS, REPORT_FORMAT, REPORT_VERSION,
    RangeViolation, Report,
};

use crate::mjcf::LoadedModel;
use crate::planfile::PlanFile;
use contacts::Ctx;
use probe::Names;
use replay::{Replay, substeps};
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
    if plan.steps.is_empty() {
        return Err(ValidateError::NoSteps);
    }
    fits::check_turns(model, plan)?;
    let scene = &model.scene;
    let ctx = Ctx::new(model, opts)?;
    let (step_len, subs) = substeps(model, plan, opts)?;
    let n = plan.steps.len();
    let checks: usize = subs.iter().sum();

    // Per motion, in parallel; results kept in step order.
    let per_motion = Replay { plan, subs: &subs }.run(&ctx);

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
