//! Shortening and timing (the stage after the continuous one): the grid walk's continuous
//! form made shorter, with every guarantee of the plan it came from kept, and a time for
//! every step.
//!
//! **What may be shortened.** The plan is cut into runs by what moves: runs where only
//! manipulators that hold nothing and are under no arm constraint move (the free runs), and
//! runs where only the group holding the work-piece moves, with the work-piece (the held
//! runs; when no holder is under an arm constraint and every work-piece constraint is one a
//! straight motion keeps, `orientation=level`). A step where both move, or where a
//! constrained manipulator moves, is kept as it is. Inside a run:
//! - a free shortcut replaces part of the plan by the straight line in joint space (hinge
//!   angles linearly, ball joints by slerp: [`interpolate_qpos`](crate::continuous::interpolate_qpos),
//!   the same interpolation the harness replays between steps), several manipulators moving
//!   at once where the plan moved them one after another;
//! - a held shortcut moves the work-piece straight (origin linearly, orientation by slerp)
//!   and every holder's joints linearly, and closes every holder onto its grasp at every step
//!   by the least joint change ([`held`], [`crate::continuous::reach`]); between its steps
//!   the motion is again straight in joint space, as the harness replays it.
//!
//! **What a shortcut must keep** (checked on the motion, not on the grid), at samples close
//! enough that no arm point moves more than a quarter of the thinnest arm radius between two
//! of them (as the harness checks):
//! - every arm of a moving manipulator at least the planner's margin from every obstacle
//!   (parry3d), or as far as the unshortened plan came where that is closer;
//! - every pair of arms MuJoCo lets collide, one of them moving, at least the arm-arm margin
//!   apart (or as far as the unshortened plan came, where closer);
//! - joint ranges (hinges interpolate linearly and the ends are in range, so they hold on the
//!   line; ball ranges are checked at every sample);
//! - the work-piece at least the arm-arm margin from every arm that may touch it (not the
//!   holding top arms), and, in a held run, at least the planner's margin from every
//!   obstacle (or as far as the unshortened plan came), every holder's tip within 1e-9 m of
//!   its grasp at every step.
//!
//! With `--allow-arm-contacts` only the obstacles (and in held runs the closure) are kept,
//! as the plan itself does.
//!
//! **How.** Deterministic (no randomness, no threads): first every waypoint is joined to the
//! farthest later one a shortcut reaches (doubling, then bisection), then shortcuts
//! between points inside the segments left, at a fixed low-discrepancy sequence of
//! positions, then (held runs) the corners smoothed toward their neighbours' chord
//! ([`relax`]), then the first pass again. The line is then cut into steps of at most about
//! one grid cell of joint motion at the tip.
//!
//! **Timing.** Every straight segment is a rest-to-rest move with a trapezoidal speed profile
//! under per-joint speed and acceleration limits (the slowest joint sets its duration), a
//! held shortcut one such move along its steps; the steps of an unshortened run are each
//! such a move ([`super::timing`]).

use std::time::Instant;

use crate::clearance::Obstacles;
use crate::continuous::{forward, free_joint_pose, joint_turn};
use crate::grid::Grid;
use crate::planfile::{PoseInfo, ShorteningFigures, Step};
use crate::scene::Scene;

mod check;
mod held;

use check::Checker;
pub(in crate::plan) use check::turn_most;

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

/// For a held group (whose rounds also smooth, [`relax`]): at most this many rounds, while
/// one still cuts the length by [`HELD_ROUND_GAIN`].
const HELD_ROUNDS: usize = 8;
const HELD_ROUND_GAIN: f64 = 0.005;

/// At most this many sweeps of [`relax`] per round of a held group (a free run gets one, at
/// the end).
const RELAX_SWEEPS: usize = 8;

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
    /// The work-piece's turn step (radians) and orientation count, when it is planned.
    pub(super) pose_turn: Option<(f64, usize)>,
}

impl<'a> ShortenInputs<'a> {
    /// The inputs of a planning run with `opts`: the clearance margin and the arm-arm
    /// margin (`None` with `--allow-arm-contacts`) in `margins`, the holders and the
    /// work-piece's pose set (when it is planned) in `held`.
    pub(super) fn new(
        scene: &'a Scene,
        grid: &'a Grid,
        obstacles: &'a Obstacles,
        (margin, arm_margin): (f64, Option<f64>),
        (held, pose_set): (&'a [usize], Option<&crate::workpiece::PoseSet>),
        opts: &super::PlanOptions,
    ) -> ShortenInputs<'a> {
        ShortenInputs {
            scene,
            grid,
            obstacles,
            margin,
            arm_margin,
            held,
            pose_turn: pose_set.map(|ps| (ps.step, ps.orientations)),
            shorten: !opts.no_shorten,
            limits: (
                opts.joint_speed.unwrap_or(DEFAULT_JOINT_SPEED),
                opts.joint_accel.unwrap_or(DEFAULT_JOINT_ACCEL),
            ),
        }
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
                        .map(|a| joint_turn(m.kind, a.qpos_adr, &w[0], &w[1]))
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
    // The free manipulators' checker first, then the held group's (when its motion may be
    // shortened): a step goes to the first whose frozen entries it leaves alone.
    let mut checkers = vec![Checker::free(inp)];
    checkers.extend(Checker::held(inp));
    let long = inp.shorten && qs.len() > 2;
    let active: Vec<bool> = (checkers.iter())
        .map(|c| long && c.free.iter().any(|&f| f))
        .collect();
    for (c, &on) in checkers.iter_mut().zip(&active) {
        if on {
            c.settle(&qs);
        }
    }
    let mut out: Vec<Step> = steps.first().cloned().into_iter().collect();
    let mut segments: Vec<Segment> = Vec::new();
    for (run, by) in runs(&checkers, &qs) {
        let plain: Vec<Waypoint> = (run.clone())
            .map(|i| Waypoint {
                q: qs[i].clone(),
                pos: i as f64,
                step: Some(i),
            })
            .collect();
        let checker = by.map(|c| &checkers[c]);
        let line = match checker {
            Some(c) if active[by.unwrap_or(0)] && run.len() > 2 => polyline(c, plain),
            _ => plain,
        };
        for w in line.windows(2) {
            let from = out.len() - 1;
            let curved = checker.is_some_and(|c| c.holds());
            match (w[0].step, w[1].step, checker) {
                // A step of the plan kept as it is.
                (Some(i), Some(j), _) if j == i + 1 => out.push(steps[j].clone()),
                (_, _, Some(c)) => {
                    let qs = if curved {
                        c.shortcut_steps(&w[0].q, &w[1].q)
                            .expect("a shortcut taken has its steps")
                    } else {
                        let n = c.steps_between(&w[0].q, &w[1].q, inp.grid.cell);
                        (1..=n)
                            .map(|s| c.at(&w[0].q, &w[1].q, s as f64 / n as f64))
                            .collect()
                    };
                    for q in qs {
                        out.push(step_at(inp, &steps[run.start], q));
                    }
                    if let Some(j) = w[1].step {
                        let last = out.len() - 1;
                        out[last] = steps[j].clone();
                    }
                }
                _ => unreachable!("only a checker's run is shortened"),
            }
            segments.push(Segment {
                from,
                to: out.len() - 1,
                curved,
            });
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

/// A stretch of the timed plan, steps `from` to `to`, timed as one rest-to-rest move:
/// straight in joint space, or `curved` (a held group's shortcut, its holders closed onto
/// the work-piece at every step).
pub(in crate::plan) struct Segment {
    pub(in crate::plan) from: usize,
    pub(in crate::plan) to: usize,
    pub(in crate::plan) curved: bool,
}

/// The runs of steps (index ranges, each overlapping the next by one step), each with the
/// checker (index in `checkers`) whose frozen qpos entries none of its steps changes: the
/// first such checker of each step, consecutive steps of the same checker together. A step
/// that changes some frozen entry of every checker is a run of its own, with none.
fn runs(checkers: &[Checker], qs: &[Vec<f64>]) -> Vec<(std::ops::Range<usize>, Option<usize>)> {
    let owner = |i: usize| {
        (checkers.iter()).position(|c| c.frozen.iter().all(|&j| qs[i - 1][j] == qs[i][j]))
    };
    let mut out = Vec::new();
    let mut start = 0;
    let mut by = (qs.len() > 1).then(|| owner(1)).flatten();
    for i in 1..qs.len() {
        let o = owner(i);
        if o != by || o.is_none() {
            if i - 1 > start {
                out.push((start..i, by));
            }
            if o.is_none() {
                out.push((i - 1..i + 1, None));
                start = i;
            } else {
                start = i - 1;
            }
            by = o;
        }
    }
    if start < qs.len() - 1 || out.is_empty() {
        out.push((start..qs.len(), by));
    }
    out
}

/// A step at configuration `q`, with the grid points nearest its joints and the grid pose
/// nearest its work-piece's (that of `template` when the work-piece does not move).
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
    let pose = match (&inp.scene.workpiece, template.pose, inp.pose_turn) {
        (Some(w), Some(old), Some((step, turns))) => {
            let pose = free_joint_pose(&q, w.qpos_adr);
            let (at, rot) = (
                pose.translation.vector,
                pose.rotation * w.start.rotation.inverse(),
            );
            let turned = rot.scaled_axis().z;
            let orientation = if step > 0.0 && turns > 1 {
                ((turned / step).round() as i64).rem_euclid(turns as i64) as usize
            } else {
                old.orientation
            };
            Some(PoseInfo {
                point: inp.grid.nearest(&at).unwrap_or(old.point),
                orientation,
            })
        }
        (_, pose, _) => pose,
    };
    Step {
        grid,
        pose,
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
    let (rounds, gain) = if checker.holds() {
        (HELD_ROUNDS, HELD_ROUND_GAIN)
    } else {
        (ROUNDS, ROUND_GAIN)
    };
    for _ in 0..rounds {
        let before = length(&line);
        line = inner_shortcuts(checker, line);
        if checker.holds() {
            line = relax(checker, line, RELAX_SWEEPS);
        }
        line = farthest_first(checker, &line);
        if length(&line) > (1.0 - gain) * before {
            break;
        }
    }
    // A free run's corners are smoothed once, at the end: every sweep costs about as much as
    // the shortcuts before it, and the first gains most (fig. 6: 2-3 % of the length).
    if !checker.holds() {
        line = relax(checker, line, 1);
        line = farthest_first(checker, &line);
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
        let point = |i: usize, f: f64| {
            Some(Waypoint {
                q: checker.closed_at(&line[i].q, &line[i + 1].q, f)?,
                pos: line[i].pos + f * (line[i + 1].pos - line[i].pos),
                step: None,
            })
        };
        let (Some(a), Some(b)) = (point(ia, fa), point(ib, fb)) else {
            continue;
        };
        let direct = joint_length(scene, &[a.q.clone(), b.q.clone()]);
        let along = (1.0 - fa) * lens[ia] + lens[ia + 1..ib].iter().sum::<f64>() + fb * lens[ib];
        let ok =
            |x: &Waypoint, y: &Waypoint| checker.segment_ok(&x.q, &y.q, checker.need(x.pos, y.pos));
        // A held group's shortcut is not a straight line: the parts of the two segments it
        // keeps are shortcuts of their own, and are checked too.
        if direct >= along - 1e-9
            || !ok(&a, &b)
            || (checker.holds() && !(ok(&line[ia], &a) && ok(&b, &line[ib + 1])))
        {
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

/// Smoothing of what the shortcuts left (where straight lines cannot be joined end to end,
/// corners are what is left): every corner waypoint moved toward the straight line between
/// its neighbours (to the point at the same fraction of the way, then half, a quarter and an
/// eighth as far), the first move whose two segments keep every guarantee and shorten the
/// line taken; at most `sweeps` sweeps over the line, while one still gains
/// [`ROUND_GAIN`] / 4.
fn relax(checker: &Checker, mut line: Vec<Waypoint>, sweeps: usize) -> Vec<Waypoint> {
    let scene = checker.inp.scene;
    let len = |a: &Waypoint, b: &Waypoint| joint_length(scene, &[a.q.clone(), b.q.clone()]);
    let ok =
        |a: &Waypoint, b: &Waypoint| checker.segment_ok(&a.q, &b.q, checker.need(a.pos, b.pos));
    for _ in 0..sweeps {
        let (mut before, mut after) = (0.0, 0.0);
        for i in 1..line.len().saturating_sub(1) {
            let (p, w, n) = (&line[i - 1], &line[i], &line[i + 1]);
            let (l1, l2) = (len(p, w), len(w, n));
            before += l1;
            if l1 + l2 <= len(p, n) + 1e-9 {
                after += l1;
                continue;
            }
            let target = checker.at(&p.q, &n.q, l1 / (l1 + l2));
            let moved = [1.0, 0.5, 0.25, 0.125].iter().find_map(|&f| {
                let c = Waypoint {
                    q: checker.closed_at(&w.q, &target, f)?,
                    pos: w.pos,
                    step: None,
                };
                (len(p, &c) + len(&c, n) < l1 + l2 - 1e-9 && ok(p, &c) && ok(&c, n)).then_some(c)
            });
            if let Some(c) = moved {
                line[i] = c;
            }
            after += len(&line[i - 1], &line[i]);
        }
        if after > (1.0 - ROUND_GAIN / 4.0) * before {
            break;
        }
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
