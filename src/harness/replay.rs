//! Kinematic replay of a plan: the substeps of every motion (so no arm point moves more than
//! a fraction of the thinnest radius between checks), the interpolated configurations, and
//! the run over all motions in contiguous chunks, one [`Checker`] (one `MjData`) per chunk.
//! Also [`bare_loop`], the baseline of the harness's overhead.
//!
//! Every plan here passed [`check_plan_fits`] (each step has the model's nq finite values;
//! every joint's and the work-piece's coordinates are inside them), so the indexing of a
//! step's qpos below is in range; steps and `subs` have one entry per plan step.

use mujoco_rs::prelude::*;
use rayon::prelude::*;

use super::ValidateOptions;
use super::contacts::{At, Checker, Ctx, Scratch};
use super::fits::{MAX_CHECKS_PER_STEP, ValidateError, check_plan_fits};
use super::probe::Probe;
use super::report::MotionResult;
use crate::continuous::{arm_speeds, interpolate_qpos, workpiece_travel};
use crate::mjcf::LoadedModel;
use crate::planfile::PlanFile;

/// The largest motion allowed between two checks (metres) and the number of checks of every
/// motion: into step `t`, enough substeps that no arm point moves more than
/// `motion_fraction` of the thinnest capsule radius; motion 0 is the first configuration.
///
/// A motion that needs more than [`MAX_CHECKS_PER_STEP`] checks is an error naming the step
/// and what moves how far (a work-piece moved 1e9 m in one step would be an endless replay).
pub(super) fn substeps(
    model: &LoadedModel,
    plan: &PlanFile,
    opts: &ValidateOptions,
) -> Result<(f64, Vec<usize>), ValidateError> {
    let scene = &model.scene;
    let min_radius = scene
        .manipulators
        .iter()
        .flat_map(|m| m.arms.iter().map(|a| a.radius))
        .fold(f64::INFINITY, f64::min);
    let step_len = opts.motion_fraction * min_radius;
    // A work-piece point moves at most |translation| + extent * rotation angle.
    let workpiece_motion = |a: &[f64], b: &[f64]| -> f64 {
        // Its 7 coordinates are inside qpos (the loader's address).
        (scene.workpiece.as_ref())
            .map_or(0.0, |wp| workpiece_travel(a, b, wp.qpos_adr, wp.extent()))
    };
    // The largest motion into step `t` and what makes it: the farthest any arm point may
    // travel along the interpolated motion (not the distance between its two ends, which
    // joints that turn a long way and back make short).
    let motion = |t: usize| -> (f64, Mover) {
        let (a, b) = (&plan.steps[t - 1].qpos, &plan.steps[t].qpos);
        let mut most = (0.0, Mover::Nothing);
        for (mi, m) in scene.manipulators.iter().enumerate() {
            for (k, d) in arm_speeds(m, a, b).into_iter().enumerate() {
                if d > most.0 {
                    most = (d, Mover::Point(mi, k + 1));
                }
            }
        }
        let w = workpiece_motion(a, b);
        if w > most.0 {
            most = (w, Mover::Workpiece);
        }
        most
    };
    let subs = (0..plan.steps.len())
        .map(|t| {
            if t == 0 {
                return Ok(1);
            }
            let (d, mover) = motion(t);
            let checks = (d / step_len).ceil();
            // Over the cap, infinite or NaN (0 / 0 of an arm of radius 0 that moves nothing
            // is one check, as before).
            if checks > MAX_CHECKS_PER_STEP as f64 || (checks.is_nan() && d != 0.0) {
                return Err(ValidateError::StepTooLong {
                    step: t,
                    what: mover.describe(scene),
                    distance: d,
                    checks,
                    step_len,
                });
            }
            Ok((checks as usize).max(1))
        })
        .collect::<Result<_, _>>()?;
    Ok((step_len, subs))
}

/// What moves most in a motion: joint point `k` (0 the base) of manipulator `m`, or the
/// work-piece.
enum Mover {
    Nothing,
    Point(usize, usize),
    Workpiece,
}

impl Mover {
    fn describe(&self, scene: &crate::scene::Scene) -> String {
        match *self {
            Mover::Point(m, k) => {
                let man = &scene.manipulators[m]; // an index of the scene's manipulators
                match k.checked_sub(1).and_then(|a| man.arms.get(a)) {
                    Some(arm) => format!(
                        "the end of arm {k} (body '{}') of manipulator '{}'",
                        arm.body, man.name
                    ),
                    None => format!("the base of manipulator '{}'", man.name),
                }
            }
            Mover::Workpiece => match &scene.workpiece {
                Some(wp) => format!("the work-piece '{}'", wp.body),
                None => "the work-piece".to_string(),
            },
            Mover::Nothing => "nothing".to_string(),
        }
    }
}

/// A plan to replay: its steps and the checks of every motion ([`substeps`]).
pub(super) struct Replay<'a> {
    pub(super) plan: &'a PlanFile,
    pub(super) subs: &'a [usize],
}

impl Replay<'_> {
    /// Every motion checked, results in step order. Contiguous chunks of motions, one per
    /// thread and one `MjData` per chunk (an `MjData` is a large allocation; a new one per
    /// rayon split would cost more than the checks of a short plan).
    pub(super) fn run(&self, ctx: &Ctx) -> Vec<MotionResult> {
        let n = self.plan.steps.len();
        let chunk = n.div_ceil(rayon::current_num_threads()).max(1);
        let starts: Vec<usize> = (0..n).step_by(chunk).collect();
        starts
            .par_iter()
            .map(|&a| {
                let mut checker = Checker {
                    probe: Probe::new(&ctx.model.mj),
                    ctx,
                    scratch: Scratch::default(),
                };
                (a..(a + chunk).min(n))
                    .map(|t| self.motion(&mut checker, t))
                    .collect::<Vec<_>>()
            })
            .collect::<Vec<_>>()
            .into_iter()
            .flatten()
            .collect()
    }

    /// The checks of the motion into step `t` (motion 0: the first configuration alone),
    /// then the figures at step `t`.
    fn motion(&self, checker: &mut Checker, t: usize) -> MotionResult {
        let (plan, subs) = (self.plan, self.subs);
        let ctx = checker.ctx;
        let scene = &ctx.model.scene;
        let mut out = MotionResult::default();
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
            let at = At {
                q,
                step: t,
                substep: s,
                time,
                at_step,
            };
            checker.check(&at, &mut out);
            if at_step {
                checker.step_figures(q, &plan.steps[t].qpos, &mut out);
            }
        }
        out
    }
}

/// The baseline for the harness's overhead: the same configurations as
/// [`validate`](super::validate) checks (same substeps), through a bare loop of
/// `mj_kinematics` + `mj_collision` on one thread, nothing else. Returns (checks, seconds):
/// (0, 0.0) for a plan that [`validate`](super::validate) rejects (nothing is replayed).
pub fn bare_loop(model: &LoadedModel, plan: &PlanFile, opts: &ValidateOptions) -> (usize, f64) {
    let scene = &model.scene;
    let Some(first) = plan.steps.first() else {
        return (0, 0.0);
    };
    if check_plan_fits(model, plan).is_err() {
        return (0, 0.0);
    }
    let Ok((_, subs)) = substeps(model, plan, opts) else {
        return (0, 0.0);
    };
    let mut configs = vec![first.qpos.clone()];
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
