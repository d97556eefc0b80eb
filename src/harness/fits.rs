//! Whether a plan fits a model, number by number, before anything is replayed or recorded:
//! [`check_plan_fits`] (called by [`validate`](super::validate) and by
//! [`record`](crate::record::record)) and its error, [`ValidateError`].
//!
//! What it requires of a plan, in this order (the first failure is the error):
//! 1. the format and version this bfa reads;
//! 2. the model's identity: its sha256, qpos size and joint names;
//! 3. a usable grid: a finite origin, a positive finite cell, at least one point per axis;
//! 4. at every step, exactly `nq` qpos values, each finite;
//! 5. at every step, every ball-joint and free-joint quaternion of unit norm within
//!    [`QUAT_TOLERANCE`] (a zero or scaled quaternion is rejected, never normalised: MuJoCo
//!    would silently turn a zero one into the identity, and a scaled one overflows);
//! 6. the reachable points of a no-path verdict inside the grid (a recording draws them).
//!
//! [`validate`](super::validate) then requires of every step a motion it can replay in bounded
//! time and check densely enough: no hinge turns more than [`MAX_STEP_TURN`] (the replay's
//! checks are counted from the motion's ends, which a hinge going round would fool), and at
//! most [`MAX_CHECKS_PER_STEP`] checks (they grow with the motion: a work-piece moved 1e9 m
//! in one step would be an endless replay).

use std::path::PathBuf;

use mujoco_rs::wrappers::mj_model::MjtJoint;

use crate::mjcf::LoadedModel;
use crate::planfile::{FORMAT, PlanFile, VERSION, VerdictInfo};
use crate::scene::JointKind;

/// How far from 1 the norm of a plan's quaternion may be. Plans bfa writes are unit to about
/// 1e-12; a hand-edited plan with quaternions rounded to 7 digits still passes.
pub const QUAT_TOLERANCE: f64 = 1e-6;

/// The most a plan step may turn a hinge (radians): three quarters of a turn. The replay
/// interpolates hinge angles linearly and counts a motion's checks from the distance its
/// points move end to end, with a 10% allowance for the bend; a turn of angle `a` moves a
/// point along an arc `(a / 2) / sin(a / 2)` times that distance, so up to three quarters of
/// a turn the checks are at most twice as far apart as the report says, and a full turn
/// (both ends alike) would be one check. bfa writes every angle as the representative
/// nearest the previous step's (at most half a turn; the bundled plans turn at most 1.6 rad).
pub const MAX_STEP_TURN: f64 = 1.5 * std::f64::consts::PI;

/// The most checks (substeps) the replay runs for one plan step. A motion's checks are its
/// largest point motion over a quarter of the thinnest arm radius; the bundled plans need at
/// most 54, an arm swung across its whole reach a few hundred, while a work-piece moved 1e4 m
/// in one step would need two million.
pub const MAX_CHECKS_PER_STEP: usize = 10_000;

/// Bad input for validation or recording: the plan does not fit the model or is not a plan.
/// Every variant names the step, joint or field and the value.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// Not a plan of this format and version.
    #[error(
        "this is a '{format}' file of version {version}; bfa reads '{FORMAT}' version {VERSION}"
    )]
    Version { format: String, version: u32 },
    /// The plan was made for a model of another sha256.
    #[error(
        "the plan was made for another model: model sha256 {plan} in the plan, {model} for {}",
        path.display()
    )]
    OtherSha256 {
        plan: String,
        model: String,
        path: PathBuf,
    },
    /// The plan was made for a model of other joints.
    #[error(
        "the plan was made for another model: qpos size {plan_nq} and joints {plan_joints:?} in the plan, {nq} and {joints:?} in the model"
    )]
    OtherJoints {
        plan_nq: usize,
        plan_joints: Vec<String>,
        nq: usize,
        joints: Vec<String>,
    },
    /// A no-path plan: there is nothing to replay.
    #[error("the plan has no steps (its verdict is no path): nothing to validate")]
    NoSteps,
    /// A field of the plan's grid is unusable.
    #[error("grid: '{field}' is {value}; it must be {need}")]
    Grid {
        field: &'static str,
        value: String,
        need: &'static str,
    },
    /// A step's qpos is of the wrong length.
    #[error("step {step} has {got} qpos values, the model has {nq}")]
    QposLength { step: usize, got: usize, nq: usize },
    /// A qpos value is NaN or infinite.
    #[error("step {step}: qpos[{index}] (joint '{joint}') is {value}, not a finite number")]
    NonFinite {
        step: usize,
        index: usize,
        joint: String,
        value: f64,
    },
    /// A ball-joint or free-joint quaternion is not of unit norm.
    #[error(
        "step {step}: the quaternion of joint '{joint}' (qpos[{index}..{}]) is {values:?}, of norm {norm:e}; a plan's quaternions must be of unit norm within {QUAT_TOLERANCE:e} (bfa does not normalise them)",
        index + 4
    )]
    Quaternion {
        step: usize,
        joint: String,
        index: usize,
        values: [f64; 4],
        norm: f64,
    },
    /// A reachable point of a no-path verdict is outside the grid.
    #[error(
        "verdict: reachable point {index} of level {level} is {point:?}, outside the plan's grid of {dims:?} points"
    )]
    ReachableOutside {
        level: usize,
        index: usize,
        point: [i32; 3],
        dims: [i32; 3],
    },
    /// A step turns a hinge more than [`MAX_STEP_TURN`].
    #[error(
        "step {step} turns joint '{joint}' of manipulator '{manipulator}' by {} rad from step {}; a step turns a hinge at most three quarters of a turn ({MAX_STEP_TURN:.4} rad)",
        short(*turn),
        step - 1
    )]
    LongTurn {
        step: usize,
        joint: String,
        manipulator: String,
        turn: f64,
    },
    /// A step moves a point so far that its replay would need more than
    /// [`MAX_CHECKS_PER_STEP`] checks.
    #[error(
        "step {step} moves {what} by up to {} m from step {}: {} checks no more than {step_len:.4} m apart, more than the {MAX_CHECKS_PER_STEP} a step may take (a step of a plan moves every joint about one grid cell)",
        short(*distance),
        step - 1,
        short(*checks)
    )]
    StepTooLong {
        step: usize,
        what: String,
        distance: f64,
        checks: f64,
        step_len: f64,
    },
    /// An element of the scene is not found by its name in the compiled MuJoCo model (the
    /// loader names every element it keeps; a model built otherwise may not).
    #[error(
        "the model's {what} '{name}' is not found by name in the compiled MuJoCo model; bfa needs it named"
    )]
    NotInModel { what: &'static str, name: String },
}

/// A length, angle or count for a message: 4 decimals, or 4 digits in scientific notation when
/// large (a work-piece moved 1e9 m is `1.000e9`, not ten digits).
fn short(x: f64) -> String {
    if x.abs() < 1e4 {
        format!("{x:.4}")
    } else {
        format!("{x:.3e}")
    }
}

/// Check that `plan` belongs to `model` and that every number of it can be replayed (see the
/// module's documentation for the list). A no-path plan (no steps) fits when the rest does.
pub fn check_plan_fits(model: &LoadedModel, plan: &PlanFile) -> Result<(), ValidateError> {
    if plan.format != FORMAT || plan.version != VERSION {
        return Err(ValidateError::Version {
            format: plan.format.clone(),
            version: plan.version,
        });
    }
    let s = &model.scene;
    if plan.model.sha256 != s.model_sha256 {
        return Err(ValidateError::OtherSha256 {
            plan: plan.model.sha256.clone(),
            model: s.model_sha256.clone(),
            path: model.path.clone(),
        });
    }
    if plan.model.nq != s.nq || plan.model.joint_names != s.joint_names {
        return Err(ValidateError::OtherJoints {
            plan_nq: plan.model.nq,
            plan_joints: plan.model.joint_names.clone(),
            nq: s.nq,
            joints: s.joint_names.clone(),
        });
    }
    check_grid(plan)?;
    check_qpos(model, plan)?;
    check_reachable(plan)
}

/// The grid: a finite origin, a positive finite cell, at least one point per axis.
fn check_grid(plan: &PlanFile) -> Result<(), ValidateError> {
    let g = &plan.grid;
    if g.origin.iter().any(|v| !v.is_finite()) {
        return Err(ValidateError::Grid {
            field: "origin",
            value: format!("{:?}", g.origin),
            need: "three finite numbers",
        });
    }
    if !(g.cell.is_finite() && g.cell > 0.0) {
        return Err(ValidateError::Grid {
            field: "cell",
            value: g.cell.to_string(),
            need: "a positive finite number of metres",
        });
    }
    if g.dims.iter().any(|&d| d < 1) {
        return Err(ValidateError::Grid {
            field: "dims",
            value: format!("{:?}", g.dims),
            need: "at least one point per axis",
        });
    }
    Ok(())
}

/// The joint of the model that owns qpos coordinate `index` (its name).
fn joint_of(model: &LoadedModel, index: usize) -> String {
    let adr = model.mj.jnt_qposadr();
    // Joints are in qpos order: the owner is the last joint starting at or before `index`.
    let j = adr.iter().rposition(|&a| a as usize <= index);
    j.and_then(|j| model.scene.joint_names.get(j))
        .cloned()
        .unwrap_or_else(|| format!("qpos#{index}"))
}

/// Every step: `nq` values, each finite, every quaternion of unit norm.
fn check_qpos(model: &LoadedModel, plan: &PlanFile) -> Result<(), ValidateError> {
    let nq = model.scene.nq;
    if let Some((step, st)) = plan
        .steps
        .iter()
        .enumerate()
        .find(|(_, st)| st.qpos.len() != nq)
    {
        return Err(ValidateError::QposLength {
            step,
            got: st.qpos.len(),
            nq,
        });
    }
    for (step, st) in plan.steps.iter().enumerate() {
        if let Some((index, &value)) = st.qpos.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ValidateError::NonFinite {
                step,
                index,
                joint: joint_of(model, index),
                value,
            });
        }
    }
    // Every quaternion of the model: a ball joint's 4 coordinates, a free joint's last 4.
    let m = &model.mj;
    let quats: Vec<(usize, usize)> = m
        .jnt_type()
        .iter()
        .zip(m.jnt_qposadr())
        .enumerate()
        .filter_map(|(j, (ty, &adr))| match *ty {
            MjtJoint::mjJNT_BALL => Some((j, adr as usize)),
            MjtJoint::mjJNT_FREE => Some((j, adr as usize + 3)),
            _ => None,
        })
        .collect();
    for (step, st) in plan.steps.iter().enumerate() {
        for &(j, index) in &quats {
            // In range: MuJoCo places every joint's coordinates inside qpos, whose length
            // was checked above.
            let v = &st.qpos[index..index + 4];
            let values = [v[0], v[1], v[2], v[3]];
            let norm = quat_norm(&values);
            if (norm - 1.0).abs() > QUAT_TOLERANCE || norm.is_nan() {
                return Err(ValidateError::Quaternion {
                    step,
                    joint: model
                        .scene
                        .joint_names
                        .get(j)
                        .cloned()
                        .unwrap_or_else(|| format!("joint#{j}")),
                    index,
                    values,
                    norm,
                });
            }
        }
    }
    Ok(())
}

/// The norm of a quaternion of finite values without overflow (scaled by its largest
/// coordinate: a quaternion of 1e155 has norm 2e155, not infinity).
fn quat_norm(v: &[f64; 4]) -> f64 {
    let big = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if big == 0.0 {
        return 0.0;
    }
    big * v.iter().map(|x| (x / big) * (x / big)).sum::<f64>().sqrt()
}

/// The reachable points of a no-path verdict are grid points.
fn check_reachable(plan: &PlanFile) -> Result<(), ValidateError> {
    let VerdictInfo::NoPath { reachable, .. } = &plan.verdict else {
        return Ok(());
    };
    let dims = plan.grid.dims;
    for (level, pts) in reachable.iter().enumerate() {
        if let Some((index, &point)) = pts
            .iter()
            .enumerate()
            .find(|(_, p)| (0..3).any(|i| p[i] < 0 || p[i] >= dims[i]))
        {
            return Err(ValidateError::ReachableOutside {
                level,
                index,
                point,
                dims,
            });
        }
    }
    Ok(())
}

/// No step turns a hinge more than [`MAX_STEP_TURN`] (a plan that passed
/// [`check_plan_fits`]).
pub(super) fn check_turns(model: &LoadedModel, plan: &PlanFile) -> Result<(), ValidateError> {
    for (t, w) in plan.steps.windows(2).enumerate() {
        let (a, b) = (&w[0].qpos, &w[1].qpos);
        for man in &model.scene.manipulators {
            if !matches!(man.kind, JointKind::Hinge { .. }) {
                continue; // a ball joint's slerp takes the shortest way: at most half a turn
            }
            for arm in &man.arms {
                let turn = b[arm.qpos_adr] - a[arm.qpos_adr];
                if turn.abs() > MAX_STEP_TURN {
                    return Err(ValidateError::LongTurn {
                        step: t + 1,
                        joint: arm.joint.clone(),
                        manipulator: man.name.clone(),
                        turn,
                    });
                }
            }
        }
    }
    Ok(())
}
