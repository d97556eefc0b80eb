//! Shortening and timing (the stage after the continuous one): the grid walk's continuous
//! form made shorter, with every guarantee of the plan it came from kept, and a time for
//! every step.
//!
//! **What may be shortened.** A shortcut replaces part of the plan by the straight line in
//! joint space (hinge angles linearly, ball joints by slerp: [`interpolate_qpos`], the same
//! interpolation the harness replays between steps). Members of the group holding the
//! work-piece, the work-piece itself and manipulators under a locus or attitude constraint
//! keep their motion: the plan is cut into runs where none of them moves, and only inside a
//! run is anything shortened (their closure and constraints hold because their steps are the
//! plan's own). The others move freely within a run, several at once where the plan moved
//! them one after another.
//!
//! **What a shortcut must keep** (checked on the motion, not on the grid), at samples close
//! enough that no arm point moves more than a quarter of the thinnest arm radius between two
//! of them (as the harness checks):
//! - every arm of a moving manipulator at least the planner's margin from every obstacle
//!   (parry3d), or as far as the unshortened plan came where that is closer;
//! - every pair of arms MuJoCo lets collide, one of them moving, at least the arm-arm margin
//!   apart (or as far as the unshortened plan came, where closer);
//! - joint ranges (hinges interpolate linearly and the ends are in range, so they hold on the
//!   line; ball ranges are checked at every sample).
//!
//! With `--allow-arm-contacts` only the obstacles are kept, as the plan itself does.
//!
//! **How.** Deterministic (no randomness, no threads): first every waypoint is joined to the
//! farthest later one a straight line reaches (doubling, then bisection), then shortcuts
//! between points inside the segments left, at a fixed low-discrepancy sequence of
//! positions, then the first pass again. The line is then cut into steps of at most about
//! one grid cell of joint motion at the tip.
//!
//! **Timing.** Every straight segment is a rest-to-rest move with a trapezoidal speed profile
//! under per-joint speed and acceleration limits (the slowest joint sets its duration); the
//! steps of an unshortened run are each such a move ([`super::timing`]).

use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

use crate::apart::axis_distance;
use crate::clearance::Obstacles;
use crate::continuous::{forward, interpolate_qpos};
use crate::grid::Grid;
use crate::planfile::{ShorteningFigures, Step};
use crate::scene::{Constraint, JointKind, Scene};

/// Default joint speed limit (rad/s) of the timing.
pub const DEFAULT_JOINT_SPEED: f64 = 1.0;
/// Default joint acceleration limit (rad/s²) of the timing.
pub const DEFAULT_JOINT_ACCEL: f64 = 2.0;

/// How many shortcuts between points inside segments are tried, per waypoint left after the
/// first pass (at most [`MAX_INNER`] in all).
const INNER_PER_WAYPOINT: usize = 6;
const MAX_INNER: usize = 400;

/// At most this many rounds of shortcuts inside segments (each followed by the first pass
/// again), while a round still cuts the length by [`ROUND_GAIN`].
const ROUNDS: usize = 3;
const ROUND_GAIN: f64 = 0.02;

/// The most a joint turns in one step of a shortcut (radians).
const MAX_TURN: f64 = 0.2;

/// Where along a shortcut [`Checker::segment_ok`] looks first for a broken need (fractions
/// of the way).
const PROBES: [f64; 7] = [1.0 / 64.0, 1.0 / 32.0, 1.0 / 16.0, 0.125, 0.25, 0.5, 0.75];

/// What the shortening reads.
pub(super) struct ShortenInputs<'a> {
    pub(super) scene: &'a Scene,
    pub(super) grid: &'a Grid,
    pub(super) obstacles: &'a Obstacles,
    /// The planner's clearance margin (metres).
    pub(super) margin: f64,
    /// The arm-arm margin (metres); `None` with `--allow-arm-contacts` (only obstacles kept).
    pub(super) arm_margin: Option<f64>,
    /// The manipulators holding the work-piece.
    pub(super) held: &'a [usize],
    /// Shorten (`false`: only time the plan as it is).
    pub(super) shorten: bool,
    /// Joint speed (rad/s) and acceleration (rad/s²) limits.
    pub(super) limits: (f64, f64),
}

impl<'a> ShortenInputs<'a> {
    /// The inputs of a planning run with `opts`: the clearance margin and the arm-arm
    /// margin (`None` with `--allow-arm-contacts`) in `margins`.
    pub(super) fn new(
        scene: &'a Scene,
        grid: &'a Grid,
        obstacles: &'a Obstacles,
        (margin, arm_margin): (f64, Option<f64>),
        held: &'a [usize],
        opts: &super::PlanOptions,
    ) -> ShortenInputs<'a> {
        ShortenInputs {
            scene,
            grid,
            obstacles,
            margin,
            arm_margin,
            held,
            shorten: !opts.no_shorten,
            limits: (
                opts.joint_speed.unwrap_or(DEFAULT_JOINT_SPEED),
                opts.joint_accel.unwrap_or(DEFAULT_JOINT_ACCEL),
            ),
        }
    }
}

/// The least gaps a motion keeps (metres): from obstacles, between arms.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Need {
    obstacle: f64,
    arms: f64,
}

/// The tests a shortcut must pass.
struct Checker<'a> {
    inp: &'a ShortenInputs<'a>,
    /// Per manipulator: whether a shortcut may move it.
    free: Vec<bool>,
    /// The qpos entries that must not change inside a run.
    frozen: Vec<usize>,
    /// Per manipulator: the distance along the chain from the base to each joint (arms + 1
    /// entries, base first).
    along: Vec<Vec<f64>>,
    /// Arm pairs (manipulator, arm) that may collide, one of them free, if arms are kept apart.
    pairs: Vec<((usize, usize), (usize, usize))>,
    /// Per step of the unshortened plan (the motion into the next): the least gap a shortcut
    /// over it keeps from obstacles and between arms.
    floors: Vec<Need>,
    /// The most an arm point may move between two samples (metres).
    sample_len: f64,
}

impl<'a> Checker<'a> {
    fn new(inp: &'a ShortenInputs<'a>) -> Checker<'a> {
        let scene = inp.scene;
        let constrained = |mi: usize| {
            scene.constraints.iter().any(|c| match c {
                Constraint::Arm { manipulator, .. } => *manipulator == mi,
                // It bounds the work-piece's poses: only its holders move it.
                Constraint::Workpiece { .. } => false,
            })
        };
        let free: Vec<bool> = (0..scene.manipulators.len())
            .map(|mi| !inp.held.contains(&mi) && !constrained(mi))
            .collect();
        let mut frozen = Vec::new();
        for (mi, m) in scene.manipulators.iter().enumerate() {
            if !free[mi] {
                for a in &m.arms {
                    let width = if m.kind == JointKind::Ball { 4 } else { 1 };
                    frozen.extend(a.qpos_adr..a.qpos_adr + width);
                }
            }
        }
        if let Some(w) = &scene.workpiece {
            frozen.extend(w.qpos_adr..w.qpos_adr + 7);
        }
        let along = (scene.manipulators.iter())
            .map(|m| {
                std::iter::once(0.0)
                    .chain(m.arms.iter().scan(0.0, |l, a| {
                        *l += a.length;
                        Some(*l)
                    }))
                    .collect()
            })
            .collect();
        let owner: Vec<(usize, usize)> = (scene.manipulators.iter().enumerate())
            .flat_map(|(mi, m)| (0..m.arms.len()).map(move |k| (mi, k)))
            .collect();
        let pairs = match inp.arm_margin {
            None => Vec::new(),
            Some(_) => (scene.arm_contacts.pairs.iter())
                .map(|&(a, b)| (owner[a], owner[b]))
                .filter(|(a, b)| free[a.0] || free[b.0])
                .collect(),
        };
        let thinnest = (scene.manipulators.iter())
            .flat_map(|m| m.arms.iter().map(|a| a.radius))
            .fold(f64::INFINITY, f64::min);
        Checker {
            inp,
            free,
            frozen,
            along,
            pairs,
            floors: Vec::new(),
            sample_len: 0.25 * thinnest,
        }
    }

    /// An upper bound of how far any arm point moves from `a` to `b`: the fastest arm's rate
    /// ([`Checker::rates`]).
    fn motion(&self, a: &[f64], b: &[f64]) -> f64 {
        self.rates(a, b)
            .iter()
            .flatten()
            .copied()
            .fold(0.0, f64::max)
    }

    /// The configuration a fraction `f` of the way from `a` to `b` (as the harness
    /// interpolates).
    fn at(&self, a: &[f64], b: &[f64], f: f64) -> Vec<f64> {
        let scene = self.inp.scene;
        interpolate_qpos(&scene.manipulators, scene.workpiece.as_ref(), a, b, f)
    }

    /// The farthest any joint point lies from where it was, between `a` and `b` (metres).
    fn chord(&self, a: &[f64], b: &[f64]) -> f64 {
        let (pa, pb) = (self.points(a), self.points(b));
        (pa.iter().flatten().zip(pb.iter().flatten()))
            .map(|(x, y)| (x - y).norm())
            .fold(0.0, f64::max)
    }

    /// How many plan steps the straight motion from `a` to `b` gets: no joint point moves
    /// more than a cell and no joint turns more than [`MAX_TURN`] in one.
    fn steps_between(&self, a: &[f64], b: &[f64], cell: f64) -> usize {
        let turn_most = (self.inp.scene.manipulators.iter())
            .flat_map(|m| m.arms.iter().map(|arm| turn(m.kind, arm.qpos_adr, a, b)))
            .fold(0.0, f64::max);
        let n = (self.chord(a, b) / cell).max(turn_most / MAX_TURN).ceil();
        (n as usize).max(1)
    }

    /// The least obstacle clearance and arm-arm gap of configuration `q` (over the free
    /// manipulators' arms; infinity where there is nothing to measure; obstacles only where
    /// they may come nearer than the need), and a lower bound of the obstacle clearance
    /// (exact where measured, the bounding boxes' gap elsewhere).
    fn gaps(&self, q: &[f64], need: Need) -> (f64, f64, f64) {
        let scene = self.inp.scene;
        let pts = self.points(q);
        let (mut obstacle, mut lower) = (f64::INFINITY, f64::INFINITY);
        for (mi, m) in scene.manipulators.iter().enumerate() {
            if !self.free[mi] {
                continue;
            }
            for (k, arm) in m.arms.iter().enumerate() {
                let (a, b) = (&pts[mi][k], &pts[mi][k + 1]);
                for i in 0..scene.obstacles.len() {
                    // Only what may come below the need counts (the bound is cheap).
                    let obstacles = self.inp.obstacles;
                    let bound = obstacles.capsule_gap_bound(a, b, arm.radius, i);
                    if bound >= need.obstacle {
                        lower = lower.min(bound);
                        continue;
                    }
                    let d = obstacles.capsule_signed_distance(a, b, arm.radius, i);
                    obstacle = obstacle.min(d);
                    lower = lower.min(d);
                }
            }
        }
        let mans = &scene.manipulators;
        let arms = (self.pairs.iter())
            .map(|&((ma, ka), (mb, kb))| {
                let (a, b) = (&pts[ma], &pts[mb]);
                axis_distance(&a[ka], &a[ka + 1], &b[kb], &b[kb + 1])
                    - mans[ma].arms[ka].radius
                    - mans[mb].arms[kb].radius
            })
            .fold(f64::INFINITY, f64::min);
        (obstacle, arms, lower)
    }

    /// Joint points of every manipulator at `q`.
    fn points(&self, q: &[f64]) -> Vec<Vec<Vector3<f64>>> {
        (self.inp.scene.manipulators.iter())
            .map(|m| forward(m, q).0)
            .collect()
    }

    /// Per manipulator, per arm: a bound of how fast any point of the arm moves along the
    /// straight motion from `a` to `b` (metres per unit of the way): each joint below it
    /// turns at a constant rate (hinges linearly, ball joints by slerp), times its distance
    /// to the arm's far end at most.
    fn rates(&self, a: &[f64], b: &[f64]) -> Vec<Vec<f64>> {
        (self.inp.scene.manipulators.iter().zip(&self.along))
            .map(|(m, along)| {
                // Arm k: the sum over j <= k of turn_j * (along[k + 1] - along[j]).
                let (mut turned, mut moment) = (0.0, 0.0);
                (m.arms.iter().enumerate())
                    .map(|(k, arm)| {
                        let t = turn(m.kind, arm.qpos_adr, a, b);
                        turned += t;
                        moment += t * along[k];
                        turned * along[k + 1] - moment
                    })
                    .collect()
            })
            .collect()
    }

    /// How far along the motion (a fraction of it, from configuration `q` at `f`) every need
    /// surely still holds, given the arms' `rates`; negative when one is broken at `q`.
    /// Where `least` is as far as it must go anyway, or an obstacle's bounding box alone shows
    /// that it cannot shorten the answer, the obstacle is not measured exactly.
    fn room_ahead(&self, q: &[f64], f: f64, rates: &[Vec<f64>], (least, need): (f64, Need)) -> f64 {
        let scene = self.inp.scene;
        let pts = self.points(q);
        let mans = &scene.manipulators;
        let mut ahead = 1.0 - f;
        for &((ma, ka), (mb, kb)) in &self.pairs {
            let (a, b) = (&pts[ma], &pts[mb]);
            let (ra, rb) = (&mans[ma].arms[ka], &mans[mb].arms[kb]);
            let rate = rates[ma][ka] + rates[mb][kb];
            let slack = ra.radius + rb.radius + need.arms;
            // A cheap lower bound first: the distance of the midpoints less the half lengths.
            let mid = ((a[ka] + a[ka + 1]) - (b[kb] + b[kb + 1])).norm() / 2.0;
            let bound = mid - (ra.length + rb.length) / 2.0 - slack;
            if bound >= 0.0 && (ahead <= least || bound >= rate * ahead) {
                continue;
            }
            let room = axis_distance(&a[ka], &a[ka + 1], &b[kb], &b[kb + 1]) - slack;
            if room < 0.0 {
                return -1.0;
            }
            ahead = ahead.min(room / rate);
        }
        let obstacles = self.inp.obstacles;
        for (mi, m) in mans.iter().enumerate() {
            if !self.free[mi] {
                continue;
            }
            for (k, arm) in m.arms.iter().enumerate() {
                if self.inp.arm_margin.is_some() && !in_range(m.kind, arm, q) {
                    return -1.0;
                }
                let (a, b, rate) = (&pts[mi][k], &pts[mi][k + 1], rates[mi][k]);
                for i in 0..scene.obstacles.len() {
                    let bound = obstacles.capsule_gap_bound(a, b, arm.radius, i) - need.obstacle;
                    if bound >= 0.0 && (ahead <= least || bound >= rate * ahead) {
                        continue;
                    }
                    let room =
                        obstacles.capsule_signed_distance(a, b, arm.radius, i) - need.obstacle;
                    if room < 0.0 {
                        return -1.0;
                    }
                    ahead = ahead.min(room / rate);
                }
            }
        }
        ahead
    }

    /// Whether the straight motion from `a` (which keeps every guarantee) to `b` keeps every
    /// guarantee and moves nothing frozen. Conservative advancement: no arm comes nearer to
    /// anything faster than its rate ([`Checker::rates`]), so the next configuration checked
    /// is as far on as the room at this one allows, and never farther than an arm point
    /// moving a quarter of the thinnest radius (the harness's check).
    fn segment_ok(&self, a: &[f64], b: &[f64], need: Need) -> bool {
        if self.frozen.iter().any(|&i| a[i] != b[i]) {
            return false;
        }
        let rates = self.rates(a, b);
        let fastest = rates.iter().flatten().copied().fold(0.0, f64::max);
        if fastest <= 0.0 {
            return true;
        }
        let least = self.sample_len / fastest;
        if self.room_ahead(b, 1.0, &rates, (least, need)) < 0.0 {
            return false;
        }
        // Most shortcuts that fail break a need soon after `a`: a few configurations,
        // densest near it, are asked first. The crawl below would reject any of them that is
        // broken, so the answer is the same, found sooner (fig6: a failing shortcut costs
        // about 3 configurations instead of 90).
        for f in PROBES {
            if self.room_ahead(&self.at(a, b, f), f, &rates, (least, need)) < 0.0 {
                return false;
            }
        }
        let mut f = 0.0;
        loop {
            let ahead = self.room_ahead(&self.at(a, b, f), f, &rates, (least, need));
            if ahead < 0.0 {
                return false;
            }
            f += ahead.max(least);
            if f >= 1.0 {
                return true;
            }
        }
    }

    /// What the plan itself asks: the planner's margin from obstacles and the arm-arm margin
    /// between arms.
    fn margins(&self) -> Need {
        Need {
            obstacle: self.inp.margin,
            arms: self.inp.arm_margin.unwrap_or(0.0),
        }
    }

    /// The floors of the unshortened plan `qs`: the margins, or as close as the plan itself
    /// comes in that step (less a hair) where it comes closer (measured at the harness's
    /// spacing, where the straight check at the margins does not pass).
    fn settle(&mut self, qs: &[Vec<f64>]) {
        let margins = self.margins();
        // Each step on its own (in parallel; collected in order, so the same on every run).
        self.floors = (qs.par_windows(2))
            .map(|w| {
                if self.segment_ok(&w[0], &w[1], margins) {
                    return margins;
                }
                let mut need = margins;
                // The gaps change no faster than the arms move ([`Checker::rates`]): a sample
                // that the last one measured keeps, at that rate, above the need (with a
                // hair to spare) cannot lower it, and is not measured. The floor is the same
                // as with every sample measured, found sooner.
                // Samples at 1/n, 2/n, ..., 1 of the way: no arm point moves more than the
                // sample length between two.
                let fastest = self.motion(&w[0], &w[1]);
                let n = ((fastest / self.sample_len).ceil() as usize).clamp(1, 100_000);
                let mut last: Option<(f64, f64, f64)> = None;
                for s in 0..=n {
                    let f = s as f64 / n as f64;
                    if let Some((f0, lower, arms)) = last {
                        let moved = fastest * (f - f0);
                        if lower - moved >= need.obstacle + 2e-9
                            && arms - 2.0 * moved >= need.arms + 2e-9
                        {
                            continue;
                        }
                    }
                    let q = if s == 0 {
                        w[0].clone()
                    } else {
                        self.at(&w[0], &w[1], f)
                    };
                    let (o, a, lower) = self.gaps(&q, need);
                    need.obstacle = need.obstacle.min(o - 1e-9);
                    need.arms = need.arms.min(a - 1e-9);
                    last = Some((f, lower, a));
                }
                need
            })
            .collect();
    }

    /// What a shortcut from position `from` to `to` of the unshortened plan (step index and
    /// fraction) keeps: the least floor of the steps it replaces.
    fn need(&self, from: f64, to: f64) -> Need {
        let (lo, hi) = (
            from.floor() as usize,
            (to.ceil() as usize).max(from as usize + 1),
        );
        (self
            .floors
            .get(lo..hi.min(self.floors.len()))
            .unwrap_or(&[])
            .iter())
        .fold(self.margins(), |n, f| Need {
            obstacle: n.obstacle.min(f.obstacle),
            arms: n.arms.min(f.arms),
        })
    }
}

/// How far joint `adr` of a manipulator of `kind` turns from `a` to `b` (radians).
pub(super) fn turn(kind: JointKind, adr: usize, a: &[f64], b: &[f64]) -> f64 {
    match kind {
        JointKind::Ball => quat(a, adr).angle_to(&quat(b, adr)),
        _ => (b[adr] - a[adr]).abs(),
    }
}

/// The unit quaternion at `q[adr..adr + 4]` (w x y z).
fn quat(q: &[f64], adr: usize) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        q[adr],
        q[adr + 1],
        q[adr + 2],
        q[adr + 3],
    ))
}

/// Whether `arm`'s joint is inside its range in `q`.
fn in_range(kind: JointKind, arm: &crate::scene::Arm, q: &[f64]) -> bool {
    let Some([lo, hi]) = arm.range else {
        return true;
    };
    match kind {
        JointKind::Ball => quat(q, arm.qpos_adr).angle() <= hi + 1e-9,
        _ => (lo - 1e-9..=hi + 1e-9).contains(&q[arm.qpos_adr]),
    }
}

/// Joint-space length of the motion through `qs` (radians: every joint's turn, summed in
/// quadrature per step).
pub(super) fn joint_length(scene: &Scene, qs: &[Vec<f64>]) -> f64 {
    (qs.windows(2))
        .map(|w| {
            (scene.manipulators.iter())
                .flat_map(|m| {
                    m.arms
                        .iter()
                        .map(|a| turn(m.kind, a.qpos_adr, &w[0], &w[1]))
                })
                .map(|d| d * d)
                .sum::<f64>()
                .sqrt()
        })
        .sum()
}

/// A waypoint of a shortened run: a configuration, and the plan's step it is, if it is one.
#[derive(Debug, Clone)]
struct Waypoint {
    q: Vec<f64>,
    /// Where it lies on the unshortened plan: step index, plus the fraction of the way to the
    /// next.
    pos: f64,
    step: Option<usize>,
}

/// The stage as the plan runs it: `steps` shortened (where allowed, unless asked not to)
/// and timed in place; its figures.
pub(super) fn stage(inp: &ShortenInputs, plan_steps: &mut Vec<Step>) -> ShorteningFigures {
    let t0 = Instant::now();
    let steps = std::mem::take(plan_steps);
    let scene = inp.scene;
    let qs: Vec<Vec<f64>> = steps.iter().map(|s| s.qpos.clone()).collect();
    let length_before = joint_length(scene, &qs);
    let mut checker = Checker::new(inp);
    let active = inp.shorten && checker.free.iter().any(|&f| f) && qs.len() > 2;
    if active {
        checker.settle(&qs);
    }
    let mut out: Vec<Step> = steps.first().cloned().into_iter().collect();
    let mut segments: Vec<(usize, usize)> = Vec::new();
    for run in runs(&checker, &qs) {
        let plain: Vec<Waypoint> = (run.clone())
            .map(|i| Waypoint {
                q: qs[i].clone(),
                pos: i as f64,
                step: Some(i),
            })
            .collect();
        let line = if active && run.len() > 2 {
            polyline(&checker, plain)
        } else {
            plain
        };
        for w in line.windows(2) {
            let from = out.len() - 1;
            match (w[0].step, w[1].step) {
                // A step of the plan kept as it is.
                (Some(i), Some(j)) if j == i + 1 => out.push(steps[j].clone()),
                _ => {
                    let n = checker.steps_between(&w[0].q, &w[1].q, inp.grid.cell);
                    for s in 1..=n {
                        let f = s as f64 / n as f64;
                        let q = checker.at(&w[0].q, &w[1].q, f);
                        out.push(step_at(inp, &steps[run.start], q));
                    }
                    if let Some(j) = w[1].step {
                        let last = out.len() - 1;
                        out[last] = steps[j].clone();
                    }
                }
            }
            segments.push((from, out.len() - 1));
        }
    }
    let duration = super::timing::time(inp, &mut out, &segments);
    let after: Vec<Vec<f64>> = out.iter().map(|s| s.qpos.clone()).collect();
    let length_after = joint_length(scene, &after);
    let steps_before = steps.len();
    *plan_steps = out;
    ShorteningFigures {
        shortened: inp.shorten,
        length_before,
        length_after,
        steps_before,
        duration_seconds: duration,
        joint_speed: inp.limits.0,
        joint_accel: inp.limits.1,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

/// The runs of steps (index ranges, each overlapping the next by one step) inside which no
/// frozen qpos entry changes.
fn runs(checker: &Checker, qs: &[Vec<f64>]) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..qs.len() {
        if checker.frozen.iter().any(|&j| qs[i - 1][j] != qs[i][j]) {
            if i - 1 > start {
                out.push(start..i);
            }
            out.push(i - 1..i + 1);
            start = i;
        }
    }
    if start < qs.len() - 1 || out.is_empty() {
        out.push(start..qs.len());
    }
    out
}

/// A step at configuration `q`, with the work-piece pose of `template` and the grid points
/// nearest its joints.
fn step_at(inp: &ShortenInputs, template: &Step, q: Vec<f64>) -> Step {
    let grid = (inp.scene.manipulators.iter())
        .zip(&template.grid)
        .map(|(m, old)| {
            let pts = forward(m, &q).0;
            (pts.iter().zip(old))
                .map(|(p, o)| inp.grid.nearest(p).unwrap_or(*o))
                .collect()
        })
        .collect();
    Step {
        grid,
        pose: template.pose,
        qpos: q,
        t: None,
    }
}

/// The shortened polyline of one run's waypoints.
fn polyline(checker: &Checker, line: Vec<Waypoint>) -> Vec<Waypoint> {
    let scene = checker.inp.scene;
    let length = |l: &[Waypoint]| {
        let qs: Vec<Vec<f64>> = l.iter().map(|w| w.q.clone()).collect();
        joint_length(scene, &qs)
    };
    let mut line = farthest_first(checker, &line);
    for _ in 0..ROUNDS {
        let before = length(&line);
        line = inner_shortcuts(checker, line);
        line = farthest_first(checker, &line);
        if length(&line) > (1.0 - ROUND_GAIN) * before {
            break;
        }
    }
    line
}

/// Join every waypoint to the farthest later one the straight line reaches (the next one
/// always: the segments given are valid).
fn farthest_first(checker: &Checker, line: &[Waypoint]) -> Vec<Waypoint> {
    let n = line.len() - 1;
    let mut out = vec![line[0].clone()];
    let mut i = 0;
    while i < n {
        let ok = |j: usize| {
            let need = checker.need(line[i].pos, line[j].pos);
            checker.segment_ok(&line[i].q, &line[j].q, need)
        };
        let best = if i + 1 == n || ok(n) {
            n
        } else {
            let (mut lo, mut d) = (i + 1, 2);
            while i + d < n && ok(i + d) {
                lo = i + d;
                d *= 2;
            }
            let mut hi = (i + d).min(n);
            while hi - lo > 1 {
                let mid = (lo + hi) / 2;
                if ok(mid) { lo = mid } else { hi = mid }
            }
            lo
        };
        out.push(line[best].clone());
        i = best;
    }
    out
}

/// Shortcuts between points inside the polyline's segments, at positions of the R2
/// low-discrepancy sequence along its joint-space length.
fn inner_shortcuts(checker: &Checker, mut line: Vec<Waypoint>) -> Vec<Waypoint> {
    let scene = checker.inp.scene;
    let tries = (INNER_PER_WAYPOINT * line.len()).min(MAX_INNER);
    let (g1, g2) = (0.754_877_666_246_692_8, 0.569_840_290_998_053_2);
    for k in 1..=tries {
        if line.len() < 3 {
            break;
        }
        let lens: Vec<f64> = (line.windows(2))
            .map(|w| joint_length(scene, &[w[0].q.clone(), w[1].q.clone()]))
            .collect();
        let total: f64 = lens.iter().sum();
        let (u, v) = ((0.5 + g1 * k as f64).fract(), (0.5 + g2 * k as f64).fract());
        let (ia, fa) = locate(&lens, u.min(v) * total);
        let (ib, fb) = locate(&lens, u.max(v) * total);
        if ib <= ia {
            continue;
        }
        let point = |i: usize, f: f64| Waypoint {
            q: checker.at(&line[i].q, &line[i + 1].q, f),
            pos: line[i].pos + f * (line[i + 1].pos - line[i].pos),
            step: None,
        };
        let (a, b) = (point(ia, fa), point(ib, fb));
        let direct = joint_length(scene, &[a.q.clone(), b.q.clone()]);
        let along = (1.0 - fa) * lens[ia] + lens[ia + 1..ib].iter().sum::<f64>() + fb * lens[ib];
        if direct >= along - 1e-9 || !checker.segment_ok(&a.q, &b.q, checker.need(a.pos, b.pos)) {
            continue;
        }
        let mut next = line[..=ia].to_vec();
        next.push(a);
        next.push(b);
        next.extend_from_slice(&line[ib + 1..]);
        line = next;
    }
    line
}

/// The segment and the fraction along it at length `x` of a polyline of segment lengths
/// `lens`.
fn locate(lens: &[f64], x: f64) -> (usize, f64) {
    let mut acc = 0.0;
    for (i, &l) in lens.iter().enumerate() {
        if x <= acc + l || i + 1 == lens.len() {
            return (
                i,
                if l > 0.0 {
                    ((x - acc) / l).clamp(0.0, 1.0)
                } else {
                    0.0
                },
            );
        }
        acc += l;
    }
    (0, 0.0)
}
