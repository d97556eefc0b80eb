//! The continuous stage: every step of the grid walks as a real configuration (exact link
//! lengths by [`crate::continuous`]; held chains fitted together with the work-piece's pose),
//! written as MuJoCo qpos.

use std::sync::Mutex;
use std::time::Instant;

use nalgebra::Vector3;
use rayon::prelude::*;

use super::cooperative::CoopRun;
use crate::clearance::Obstacles;
use crate::continuous::{HeldChain, HeldFit, PoseFreedom, QposTracker, project, project_held};
use crate::grid::{Grid, Point};
use crate::planfile::{PoseInfo, Step};
use crate::scene::{Constraint, OrientationRule, Scene};
use crate::workpiece::{Pose, PoseSet};

/// The exact chains ([`project`]) of the grid configurations fitted so far, by manipulator:
/// the arm-apart following checks each walk in its continuous form, and the continuous stage
/// then writes the same fits instead of making them again. `project` is a pure function of
/// the grid configuration, so a kept fit is the one the stage would make, bit for bit.
/// The same for the held chains ([`project_held`], a pure function of the work-piece's grid
/// pose and the held chains' grid configurations): a held group's following checks its
/// candidate walks, and the stage then writes the one taken.
#[derive(Default)]
pub(super) struct Projections {
    fits: Mutex<Fits>,
    held: Mutex<HeldFits>,
}

/// The fits of [`Projections`], by (manipulator, grid configuration). Only looked up, never
/// iterated: its order cannot reach the plan.
type Fits = crate::FastMap<(usize, Vec<Point>), Vec<Vector3<f64>>>;

/// The held fits of [`Projections`], by (grid pose, the held chains' grid configurations in
/// grasp order). Only looked up, as [`Fits`].
type HeldFits = crate::FastMap<(Pose, Vec<Vec<Point>>), HeldFit>;

impl Projections {
    /// The exact chain of manipulator `mi` at grid configuration `chain` (joints base first).
    pub(super) fn get(
        &self,
        scene: &Scene,
        grid: &Grid,
        mi: usize,
        chain: &[Point],
    ) -> Vec<Vector3<f64>> {
        let key = (mi, chain.to_vec());
        if let Some(p) = self.lock().get(&key) {
            return p.clone();
        }
        let m = &scene.manipulators[mi];
        let lengths: Vec<f64> = m.arms.iter().map(|a| a.length).collect();
        let world: Vec<Vector3<f64>> = chain.iter().map(|p| grid.world(*p)).collect();
        let p = project(&world, m.base, &lengths, grid.ndim() == 2, 0.5 * grid.cell);
        self.lock().insert(key, p.clone());
        p
    }

    /// Fit the configurations `chains` of manipulator `mi` in parallel (those not fitted
    /// yet), so that [`Projections::get`] finds them.
    pub(super) fn fill(&self, scene: &Scene, grid: &Grid, mi: usize, chains: &[Vec<Point>]) {
        chains.par_iter().for_each(|c| {
            self.get(scene, grid, mi, c);
        });
    }

    /// The held fit at `key` (pose, chains), made by `fit` where there is none yet.
    fn held(&self, key: (Pose, Vec<Vec<Point>>), fit: impl FnOnce() -> HeldFit) -> HeldFit {
        let lock = || self.held.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(f) = lock().get(&key) {
            return f.clone();
        }
        let f = fit();
        lock().insert(key, f.clone());
        f
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Fits> {
        // A panic while holding the lock leaves a map of complete fits: still usable.
        self.fits.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// What the continuous stage reads.
pub(super) struct ConfigInputs<'a> {
    pub(super) scene: &'a Scene,
    pub(super) grid: &'a Grid,
    pub(super) obstacles: &'a Obstacles,
    /// Every manipulator's grid walk (scene order).
    pub(super) walks: &'a [Vec<Vec<Point>>],
    /// The plan step at which each walk begins (before it: the start; after it: the goal).
    pub(super) offsets: &'a [usize],
    /// Manipulators holding the work-piece, in grasp order.
    pub(super) held: &'a [usize],
    /// The cooperative walk's poses, when there is a work-piece.
    pub(super) coop: Option<&'a CoopRun>,
    pub(super) pose_set: Option<&'a PoseSet<'a>>,
    /// The fits made so far (the arm-apart following's checks).
    pub(super) fits: &'a Projections,
}

/// The continuous plan and its figures.
pub(super) struct Configs {
    pub(super) steps: Vec<Step>,
    /// Largest closure residual of a held chain (cooperative plans).
    pub(super) max_closure: Option<f64>,
    /// Largest distance of a projected joint from its grid point (metres).
    pub(super) max_dev: f64,
    pub(super) seconds: f64,
}

/// The exact chains of one plan step: the held chains' joint fit (with the work-piece's
/// pose), and every manipulator's joint positions (`None` at a keyframe).
type StepFit = (Option<HeldFit>, Vec<Option<Vec<Vector3<f64>>>>);

/// The steps of the plan (none when `path` is false: a no-path verdict).
pub(super) fn build(inp: &ConfigInputs, path: bool) -> Configs {
    let t2 = Instant::now();
    let mut out = Configs {
        steps: Vec::new(),
        max_closure: None,
        max_dev: 0.0,
        seconds: 0.0,
    };
    if path {
        write_steps(inp, &mut out);
    }
    out.seconds = t2.elapsed().as_secs_f64();
    out
}

/// Exact joint positions of step `t` (the steps are independent, so this runs in parallel).
/// `None` for a manipulator at a keyframe.
fn fit_step(
    inp: &ConfigInputs,
    lengths: &[Vec<f64>],
    freedom: Option<PoseFreedom>,
    t: usize,
) -> StepFit {
    let (scene, grid, walks, held) = (inp.scene, inp.grid, inp.walks, inp.held);
    let planar = grid.ndim() == 2;
    // The closed chains, fitted together with the work-piece's pose.
    let held_fit = match (&scene.workpiece, inp.coop, inp.pose_set, freedom) {
        (Some(wp), Some(run), Some(ps), Some(freedom)) if t > 0 && t + 1 < run.poses.len() => {
            let key = (
                run.poses[t],
                held.iter().map(|&mi| walks[mi][t].clone()).collect(),
            );
            Some(inp.fits.held(key, || {
                let chains: Vec<HeldChain> = held
                    .iter()
                    .enumerate()
                    .map(|(gi, &mi)| HeldChain {
                        base: scene.manipulators[mi].base,
                        lengths: &lengths[mi],
                        grid: walks[mi][t].iter().map(|p| grid.world(*p)).collect(),
                        grasp: wp.grasps[gi].local,
                    })
                    .collect();
                project_held(
                    &chains,
                    ps.iso(run.poses[t]),
                    planar,
                    grid.cell,
                    freedom,
                    &|iso| ps.blocker_at(iso, inp.obstacles, ps.margin).is_none(),
                )
            }))
        }
        _ => None,
    };
    let chains = (0..scene.manipulators.len())
        .map(|mi| {
            let w = &walks[mi];
            let tt = own_step(inp, mi, t);
            if tt == 0 || tt == w.len() - 1 {
                return None;
            }
            let grasp = held.iter().position(|&h| h == mi);
            Some(match (grasp, &held_fit) {
                (Some(gi), Some(fit)) => fit.chains[gi].clone(),
                _ => inp.fits.get(scene, grid, mi, &w[tt]),
            })
        })
        .collect();
    (held_fit, chains)
}

/// The step of manipulator `mi`'s own walk at plan step `t`: its first before its offset,
/// its last after its walk.
fn own_step(inp: &ConfigInputs, mi: usize, t: usize) -> usize {
    t.saturating_sub(inp.offsets[mi])
        .min(inp.walks[mi].len() - 1)
}

/// Fit every step in parallel, then write the qpos of each in order (the trackers that keep
/// hinge angles and quaternions continuous are sequential).
fn write_steps(inp: &ConfigInputs, out: &mut Configs) {
    let (scene, grid, walks) = (inp.scene, inp.grid, inp.walks);
    let total = walks
        .iter()
        .zip(inp.offsets)
        .map(|(w, o)| w.len() + o)
        .max()
        .unwrap_or(0);
    let lengths: Vec<Vec<f64>> = scene
        .manipulators
        .iter()
        .map(|m| m.arms.iter().map(|a| a.length).collect())
        .collect();
    let freedom = inp.pose_set.map(|ps| pose_freedom(scene, ps));
    let fits: Vec<_> = (0..total)
        .into_par_iter()
        .map(|t| fit_step(inp, &lengths, freedom, t))
        .collect();
    let mut trackers: Vec<QposTracker> = scene
        .manipulators
        .iter()
        .map(|m| QposTracker::new(m, &scene.start_qpos))
        .collect();
    for (t, (held_fit, chains)) in fits.into_iter().enumerate() {
        let mut qpos = scene.start_qpos.clone();
        let mut gridpts = Vec::new();
        if let Some(fit) = &held_fit {
            out.max_closure = Some(out.max_closure.unwrap_or(0.0).max(fit.residual));
        }
        for (mi, (m, chain)) in scene.manipulators.iter().zip(chains).enumerate() {
            let w = &walks[mi];
            let tt = own_step(inp, mi, t);
            let g = &w[tt];
            let exact = match chain {
                Some(y) => {
                    for (a, b) in y.iter().zip(g) {
                        out.max_dev = out.max_dev.max((a - grid.world(*b)).norm());
                    }
                    y
                }
                None if tt == 0 => m.start.clone(),
                None => m.goal.clone(),
            };
            if t > 0 {
                // (Step 0 is exactly the start keyframe.)
                trackers[mi].write(&exact, &mut qpos);
            }
            gridpts.push(g.clone());
        }
        let pose = workpiece_qpos(inp, t, held_fit.as_ref(), &mut qpos);
        if t == 0 {
            qpos.clone_from(&scene.start_qpos);
        }
        out.steps.push(Step {
            grid: gridpts,
            pose,
            qpos,
            t: None,
        });
    }
    // Other coordinates (none yet besides the manipulators) stay at the start keyframe.
}

/// Write the work-piece's free-joint qpos of step `t` (the goal keyframe's at the last step,
/// the fitted pose or else the grid pose in between) and return its grid pose.
fn workpiece_qpos(
    inp: &ConfigInputs,
    t: usize,
    held_fit: Option<&HeldFit>,
    qpos: &mut [f64],
) -> Option<PoseInfo> {
    let (Some(wp), Some(run), Some(ps)) = (&inp.scene.workpiece, inp.coop, inp.pose_set) else {
        return None;
    };
    let tt = t.min(run.poses.len() - 1);
    let a = wp.qpos_adr;
    if tt == run.poses.len() - 1 {
        qpos[a..a + 7].copy_from_slice(&inp.scene.goal_qpos[a..a + 7]);
    } else if tt > 0 {
        let iso = held_fit.map_or_else(|| ps.iso(run.poses[tt]), |f| f.iso);
        let q = iso.rotation.quaternion();
        let v = iso.translation.vector;
        qpos[a..a + 7].copy_from_slice(&[v.x, v.y, v.z, q.w, q.i, q.j, q.k]);
    }
    let w = run.poses[tt];
    Some(PoseInfo {
        point: w.point,
        orientation: w.orientation,
    })
}

/// How far the continuous plan may move the work-piece from its grid pose to bring the
/// closed chains' joints within a cell of their grid points: three quarters of a cell per coordinate, and
/// half an orientation step unless a work-piece constraint fixes or bounds the orientation.
fn pose_freedom(scene: &Scene, ps: &PoseSet) -> PoseFreedom {
    let bounded = scene.constraints.iter().any(|c| {
        matches!(
            c,
            Constraint::Workpiece {
                rule: OrientationRule::Fixed | OrientationRule::Angle { .. },
                ..
            }
        )
    });
    PoseFreedom {
        shift: 0.75 * ps.grid.cell,
        turn: if ps.orientations > 1 && !bounded {
            0.5 * ps.step
        } else {
            0.0
        },
    }
}
