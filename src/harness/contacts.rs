//! The check at one configuration: MuJoCo's contacts, the parry3d cross-check of arms and
//! work-piece against the obstacles near them, and the events and disagreements they give
//! (DESIGN §7). At a plan step the check also measures the arm-obstacle clearance.

use mujoco_rs::wrappers::mj_model::{MjtGeomBase, MjtObjBase};
use nalgebra::Vector3;

use super::ValidateOptions;
use super::classify::{Class, Geoms, Owner, classify, geoms};
use super::fits::ValidateError;
use super::probe::{Names, Probe};
use super::report::{MotionResult, RawEvent};
use crate::clearance::{Obstacles, to_parry};
use crate::mjcf::LoadedModel;

/// What every check of a validation run shares.
pub(super) struct Ctx<'a> {
    pub(super) model: &'a LoadedModel,
    pub(super) g: Geoms,
    pub(super) obstacles: Obstacles,
    /// World bounding box (min, max) of every obstacle, for a lower bound on its distance.
    pub(super) obstacle_boxes: Vec<([f64; 3], [f64; 3])>,
    /// (tip site, work-piece body, grasp point in the body's frame) of every grasp.
    pub(super) grasp_sites: Vec<(usize, usize, Vector3<f64>)>,
    pub(super) opts: &'a ValidateOptions,
}

impl<'a> Ctx<'a> {
    /// The context of a run on `model` with `opts`. A geom, body or site of the scene not
    /// found by name in the MuJoCo model is an error.
    pub(super) fn new(
        model: &'a LoadedModel,
        opts: &'a ValidateOptions,
    ) -> Result<Self, ValidateError> {
        let scene = &model.scene;
        let g = geoms(model)?;
        let obstacles = Obstacles::new(&scene.obstacles);
        let missing = |what: &'static str, name: &str| ValidateError::NotInModel {
            what,
            name: name.to_string(),
        };
        let grasp_sites: Vec<(usize, usize, Vector3<f64>)> = match &scene.workpiece {
            Some(wp) => {
                let body = model
                    .mj
                    .name_to_id(MjtObjBase::mjOBJ_BODY, &wp.body)
                    .ok_or_else(|| missing("work-piece body", &wp.body))?;
                wp.grasps
                    .iter()
                    .map(|gr| {
                        let tip = scene
                            .manipulators
                            .get(gr.manipulator)
                            .map_or("", |m| m.tip_site.as_str());
                        let site = model
                            .mj
                            .name_to_id(MjtObjBase::mjOBJ_SITE, tip)
                            .ok_or_else(|| missing("tip site", tip))?;
                        Ok((site, body, gr.local))
                    })
                    .collect::<Result<_, ValidateError>>()?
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
        Ok(Ctx {
            model,
            g,
            obstacles,
            obstacle_boxes,
            grasp_sites,
            opts,
        })
    }
}

/// An arm for the arm-arm figures: (manipulator, arm, bounding-sphere centre and radius, axis
/// ends, capsule radius).
pub(super) type Seg = (usize, usize, Vector3<f64>, f64, [Vector3<f64>; 2], f64);

/// An arm-obstacle pair in range at a plan step: (arm geom, obstacle, segment ends, radius,
/// lower bound on the signed distance).
type StepPair = (usize, usize, Vector3<f64>, Vector3<f64>, f64, f64);

/// Buffers a chunk of motions reuses from one plan step to the next.
#[derive(Default)]
pub(super) struct Scratch {
    /// Per arm: (manipulator, arm, bounding-sphere centre and radius, axis ends, capsule
    /// radius).
    pub(super) segs: Vec<Seg>,
    /// A check's MuJoCo contacts: (geom pair, distance, position).
    seen: Vec<((usize, usize), f64, [f64; 3])>,
    /// A check's parry3d signed distances: (geom pair, distance).
    parry: Vec<((usize, usize), f64)>,
    /// At a plan step, the arm-obstacle pairs in range.
    step_pairs: Vec<StepPair>,
}

/// How far from an arm obstacles are measured for the clearance figures (metres).
const CLEARANCE_RANGE: f64 = 1.0;

/// One thread's checker: its probe (its own `MjData`), the run's context and its buffers.
pub(super) struct Checker<'a> {
    pub(super) probe: Probe<'a>,
    pub(super) ctx: &'a Ctx<'a>,
    pub(super) scratch: Scratch,
}

/// Where a check is on the path.
pub(super) struct At<'q> {
    /// The configuration checked.
    pub(super) q: &'q [f64],
    /// The plan step the motion heads to.
    pub(super) step: usize,
    /// The substep within the motion.
    pub(super) substep: usize,
    /// Path time in steps.
    pub(super) time: f64,
    /// Whether this is the motion's last check, at the plan step itself.
    pub(super) at_step: bool,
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

impl Checker<'_> {
    /// Check configuration `at.q`: its events and disagreements go to `out`, and the motion's
    /// smallest distances so far are lowered where it comes closer (at the plan step itself,
    /// the caller measures the work-piece and arm-arm ones, [`Checker::step_figures`]).
    pub(super) fn check(&mut self, at: &At, out: &mut MotionResult) {
        self.mujoco_contacts(at.q);
        self.arm_axes();
        self.parry_arms(out.step_obstacle_min.map(|m| m.0));
        self.step_obstacle_min(out);
        self.parry_workpiece();
        // one entry per (arm or work-piece geom, obstacle)
        self.scratch.parry.sort_unstable_by_key(|p| p.0);
        self.events(at, out);
        if !at.at_step {
            self.distance_figures(out);
        }
    }

    /// Kinematics and collision at `q`; MuJoCo's contacts, deepest per geom pair (the first
    /// of the deepest), by pair.
    fn mujoco_contacts(&mut self, q: &[f64]) {
        let probe = &mut self.probe;
        // `q` has the model's nq values: a plan step's (checked by `check_plan_fits`) or an
        // interpolation of two of them.
        probe.data.qpos_mut().copy_from_slice(q);
        probe.data.kinematics();
        probe.data.collision();
        let seen = &mut self.scratch.seen;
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
    }

    /// Every arm's capsule from MuJoCo's last kinematics, into [`Scratch::segs`]: its bounding
    /// sphere (about the capsule's centre), its axis' ends and its radius.
    pub(super) fn arm_axes(&mut self) {
        let Checker {
            probe,
            ctx,
            scratch,
        } = self;
        let (model, g) = (ctx.model, &ctx.g);
        let (xpos, xmat) = (probe.data.geom_xpos(), probe.data.geom_xmat());
        scratch.segs.clear();
        for (mi, man) in model.scene.manipulators.iter().enumerate() {
            for (k, a) in man.arms.iter().enumerate() {
                let ga = g.arm_geom[mi][k];
                debug_assert_eq!(model.mj.geom_type()[ga], MjtGeomBase::mjGEOM_CAPSULE);
                let c = Vector3::from(xpos[ga]);
                let z = Vector3::new(xmat[ga][2], xmat[ga][5], xmat[ga][8]);
                let half = model.mj.geom_size()[ga][1];
                let ends = [c - half * z, c + half * z];
                scratch
                    .segs
                    .push((mi, k, c, a.length / 2.0 + a.radius, ends, a.radius));
            }
        }
    }

    /// parry3d cross-check of every arm against the obstacles near it: MuJoCo's capsule-box
    /// collider can miss a deep penetration. The pairs in the clearance range are kept for
    /// [`Checker::step_obstacle_min`]: [`CLEARANCE_RANGE`] at the motion's first check, then
    /// only those that may come closer than `least`, the motion's smallest distance so far
    /// (or may touch).
    fn parry_arms(&mut self, least: Option<f64>) {
        let (ctx, scratch) = (self.ctx, &mut self.scratch);
        let (g, obstacles, opts) = (&ctx.g, &ctx.obstacles, ctx.opts);
        scratch.parry.clear();
        let step_pairs = &mut scratch.step_pairs;
        step_pairs.clear();
        for &(mi, k, _, _, [p0, p1], radius) in &scratch.segs {
            let ga = g.arm_geom[mi][k];
            let range = match least {
                None => CLEARANCE_RANGE,
                Some(d) => d.max(opts.tolerance).min(CLEARANCE_RANGE) + radius,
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
                let lb = box_gap(&ctx.obstacle_boxes, oi, &p0, &p1) - radius - 1e-9;
                step_pairs.push((ga, oi, p0, p1, radius, lb));
            }
        }
    }

    /// The smallest arm-obstacle signed distance of the motion so far, lowered by the pairs of
    /// this check in (arm, obstacle) order (the first of the smallest). A pair whose bound is
    /// above the tolerance (so no event) and above that of a measured pair, or not below the
    /// nearest found so far, cannot change it: its exact query is skipped. The pair of the
    /// smallest bound is measured first, for the tightest such distance.
    fn step_obstacle_min(&mut self, out: &mut MotionResult) {
        let (g, obstacles, opts) = (&self.ctx.g, &self.ctx.obstacles, self.ctx.opts);
        let (step_pairs, parry) = (&self.scratch.step_pairs, &mut self.scratch.parry);
        let first = step_pairs
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.5.total_cmp(&b.1.5))
            .map(|(i, &(_, oi, p0, p1, r, _))| {
                (i, obstacles.capsule_signed_distance(&p0, &p1, r, oi))
            });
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
    }

    /// The work-piece's geoms against the obstacles, the same way (MuJoCo's box and capsule
    /// colliders are not trusted alone for them either).
    fn parry_workpiece(&mut self) {
        let (model, g, obstacles, opts) = (
            self.ctx.model,
            &self.ctx.g,
            &self.ctx.obstacles,
            self.ctx.opts,
        );
        let Some(wp) = &model.scene.workpiece else {
            return;
        };
        let xpos = self.probe.data.geom_xpos();
        let xmat = self.probe.data.geom_xmat();
        let parry = &mut self.scratch.parry;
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

    /// Every pair either side saw, in pair order: an event where it is deeper than the
    /// tolerance, a disagreement where MuJoCo and parry3d are clearly on opposite sides of it
    /// (obstacle classes).
    fn events(&self, at: &At, out: &mut MotionResult) {
        let (g, opts) = (&self.ctx.g, self.ctx.opts);
        let names = Names(&self.ctx.model.mj);
        let xpos = self.probe.data.geom_xpos();
        let (seen, parry) = (&self.scratch.seen, &self.scratch.parry);
        let (step, substep) = (at.step, at.substep);
        let (mut i, mut j) = (0, 0);
        while i < seen.len() || j < parry.len() {
            let key = match (seen.get(i), parry.get(j)) {
                (Some(s), Some(p)) => s.0.min(p.0),
                (Some(s), None) => s.0,
                (None, Some(p)) => p.0,
                (None, None) => unreachable!("the loop runs while one of them has an entry"),
            };
            let mj_entry = seen.get(i).filter(|s| s.0 == key).map(|s| (s.1, s.2));
            let pa_entry = parry.get(j).filter(|p| p.0 == key).map(|p| p.1);
            i += usize::from(mj_entry.is_some());
            j += usize::from(pa_entry.is_some());
            let (g1, g2) = key;
            // Geom ids from MuJoCo's contacts and from `Geoms`: all below ngeom, the length of
            // `owner` (and of `xpos` below).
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
                    if (pd + opts.tolerance) * (md + opts.tolerance) < 0.0
                        || (pa.is_some() && !mj_any)
                    {
                        out.disagreements += 1;
                        if out.first_disagreement.is_none() {
                            out.first_disagreement = Some(format!(
                                "step {step} substep {substep}: {} - {}: MuJoCo {} , parry3d {}",
                                names.geom(g1),
                                names.geom(g2),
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
                t: at.time,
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
}
