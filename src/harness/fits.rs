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
//! 6. the reachable points of a no-path verdict inside the grid (a recording draws them);
//! 7. every step a short motion: no joint point and not the work-piece's origin moves more
//!    than [`MAX_STEP_CELLS`] cells of the plan's grid, and no hinge turns more than half a
//!    turn (a step of a bfa plan moves every joint about one cell; the replay's substeps grow
//!    with the motion, so an unbounded step would be an unbounded replay, and they are counted
//!    from the motion's ends, which a hinge going the long way round would fool).
//!
//! [`validate`](super::validate) then caps the checks of one step at
//! [`MAX_CHECKS_PER_STEP`] (only a grid cell far coarser than the arms reaches it).

use std::path::PathBuf;

use mujoco_rs::wrappers::mj_model::MjtJoint;
use nalgebra::Vector3;

use crate::continuous::forward;
use crate::mjcf::LoadedModel;
use crate::planfile::{FORMAT, PlanFile, VERSION, VerdictInfo};
use crate::scene::{JointKind, Manipulator};

/// How far from 1 the norm of a plan's quaternion may be. Plans bfa writes are unit to about
/// 1e-12; a hand-edited plan with quaternions rounded to 7 digits still passes.
pub const QUAT_TOLERANCE: f64 = 1e-6;

/// The most a plan step may move any joint point (base, arm ends) or the work-piece's origin,
/// in cells of the plan's grid, from one step to the next. A bfa plan moves every joint to a
/// neighbouring grid point (up to sqrt(3) cells) and projects it to the exact arm lengths (a
/// fraction of a cell): the bundled plans move at most 2.5 cells (arm points) and 1.8 cells
/// (work-piece), so 8 leaves a margin. The work-piece's turn needs no bound: it moves its
/// points at most half a turn times their distance from its origin, a length of the model.
pub const MAX_STEP_CELLS: f64 = 8.0;

/// The most checks (substeps) the replay runs for one plan step. The substeps of a step grow
/// with its motion over the thinnest arm radius; with every step within [`MAX_STEP_CELLS`]
/// only a grid cell far coarser than the arms reaches this (the bundled plans need at most
/// 54).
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
    /// A step moves a point of the model too far.
    #[error(
        "step {step} moves {what} by {} m ({} cells of {cell} m) from step {}; a step of a plan moves every joint about one cell, at most {MAX_STEP_CELLS} cells",
        short(*distance),
        short(*cells),
        step - 1
    )]
    StepTooLong {
        step: usize,
        what: String,
        distance: f64,
        cells: f64,
        cell: f64,
    },
    /// A step turns a hinge more than half a turn (the replay's interpolation would go the
    /// long way round).
    #[error(
        "step {step} turns joint '{joint}' of manipulator '{manipulator}' by {} rad from step {}; a step turns a hinge at most half a turn (bfa writes each angle nearest the previous step's)",
        short(*turn),
        step - 1
    )]
    LongTurn {
        step: usize,
        joint: String,
        manipulator: String,
        turn: f64,
    },
    /// A step needs more checks than the replay runs for one step.
    #[error(
        "step {step} needs {checks:.0} checks (no arm point may move more than {step_len:.4} m between two), more than {MAX_CHECKS_PER_STEP} per step: the plan's grid cell ({cell} m) is far coarser than the model's arms"
    )]
    TooManyChecks {
        step: usize,
        checks: f64,
        step_len: f64,
        cell: f64,
    },
    /// An element of the scene is not found by its name in the compiled MuJoCo model (the
    /// loader names every element it keeps; a model built otherwise may not).
    #[error(
        "the model's {what} '{name}' is not found by name in the compiled MuJoCo model; bfa needs it named"
    )]
    NotInModel { what: &'static str, name: String },
}

/// A length or count for a message: 4 decimals, or 4 digits in scientific notation when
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
    check_reachable(plan)?;
    check_motion(model, plan)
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

/// The first hinge of `man` that turns more than half a turn from `a` to `b`: (arm, turn).
/// The replay interpolates hinge angles linearly, so such a step goes the long way round;
/// bfa writes every angle as the representative nearest the previous step's.
fn long_turn(man: &Manipulator, a: &[f64], b: &[f64]) -> Option<(usize, f64)> {
    if !matches!(man.kind, JointKind::Hinge { .. }) {
        return None; // a ball joint's slerp takes the shortest way
    }
    man.arms.iter().enumerate().find_map(|(k, arm)| {
        let turn = b[arm.qpos_adr] - a[arm.qpos_adr];
        (turn.abs() > std::f64::consts::PI + 1e-9).then_some((k, turn))
    })
}

/// Whether a distance is over `limit` (NaN, from an overflow, is).
fn beyond(d: f64, limit: f64) -> bool {
    d > limit || d.is_nan()
}

/// Every step moves every arm point and the work-piece's origin within [`MAX_STEP_CELLS`]
/// cells, and turns no hinge more than half a turn.
fn check_motion(model: &LoadedModel, plan: &PlanFile) -> Result<(), ValidateError> {
    let scene = &model.scene;
    let cell = plan.grid.cell;
    let limit = MAX_STEP_CELLS * cell;
    let too_long = |step: usize, what: String, distance: f64| ValidateError::StepTooLong {
        step,
        what,
        distance,
        cells: distance / cell,
        cell,
    };
    for man in &scene.manipulators {
        let mut prev: Option<Vec<Vector3<f64>>> = None;
        for (t, st) in plan.steps.iter().enumerate() {
            let pts = forward(man, &st.qpos).0;
            if let Some(before) = &prev {
                let a = &plan.steps[t - 1].qpos;
                if let Some((k, turn)) = long_turn(man, a, &st.qpos) {
                    return Err(ValidateError::LongTurn {
                        step: t,
                        joint: man.arms[k].joint.clone(),
                        manipulator: man.name.clone(),
                        turn,
                    });
                }
                // Point 0 is the base; point k + 1 the end of arm k.
                let far = before
                    .iter()
                    .zip(&pts)
                    .map(|(u, v)| (u - v).norm())
                    .enumerate()
                    .find(|&(_, d)| beyond(d, limit));
                if let Some((k, d)) = far {
                    let what = match k.checked_sub(1).and_then(|a| man.arms.get(a)) {
                        Some(arm) => format!(
                            "the end of arm {k} (body '{}') of manipulator '{}'",
                            arm.body, man.name
                        ),
                        None => format!("the base of manipulator '{}'", man.name),
                    };
                    return Err(too_long(t, what, d));
                }
            }
            prev = Some(pts);
        }
    }
    if let Some(wp) = &scene.workpiece {
        let i = wp.qpos_adr;
        for (t, w) in plan.steps.windows(2).enumerate() {
            let (a, b) = (&w[0].qpos, &w[1].qpos);
            let d = (Vector3::new(b[i], b[i + 1], b[i + 2])
                - Vector3::new(a[i], a[i + 1], a[i + 2]))
            .norm();
            if beyond(d, limit) {
                let what = format!("the work-piece '{}'", wp.body);
                return Err(too_long(t + 1, what, d));
            }
        }
    }
    Ok(())
}
