//! The arms of one manipulator apart (DESIGN §9): the arm-apart following of a manipulator
//! planned on its own, and the check of its continuous motion.
//!
//! The following ([`crate::tower::Tower::follow_apart`]) keeps, on the grid, a gap between
//! every pair of arms that MuJoCo lets collide (never the two arms at one joint, which its
//! parent-child filter drops). The continuous plan differs from the grid walk (exact lengths,
//! joint angles interpolated between steps), so each walk is then checked as the harness will
//! replay it: the same projection and qpos as the continuous stage, the configurations at the
//! harness's checks (no arm point moving more than a quarter of the thinnest radius between
//! two), every pair at least the arm-arm margin apart. Between two checks two arms approach
//! by at most half the thinnest radius, which the default margin covers, so the harness finds
//! no contact. The same configurations are checked against the obstacles (parry3d), since an
//! arm-apart walk may swing an arm further from its grid attitude between steps than the
//! clearance margin was made for. Each grid walk is first looked for with cheaper prices
//! ([`QUICK`]: no preferred shape, then half of it and more room), and with the following's
//! own only where those give up. A walk that falls short is followed again with a wider grid gap (the rungs of
//! [`GRID_GAPS`]); when no rung gives a walk that passes, the outcome is "no arm-clear path
//! found", never a colliding plan.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::configs::Projections;
use crate::apart::{SelfApart, axis_distance};
use crate::clearance::Obstacles;
use crate::continuous::{
    HingeRanges, QposTracker, arm_speeds, forward, interpolate_qpos, range_measure,
};
use crate::grid::{Grid, Point};
use crate::planfile::VerdictInfo;
use crate::scene::{Manipulator, Scene};
use crate::tower::{BACKTRACKS, Budgets, JOINT_BUDGET, JOINT_LEVELS, STEP, StuckArm, Tower};

mod proof;

/// The grid gaps the following tries, as multiples of the clearance margin (which bounds how
/// far one arm of the continuous plan strays from its grid attitude): wide first, so a walk
/// that passes the continuous check is found early where there is room, then narrower where
/// the room is tight.
pub(super) const GRID_GAPS: [f64; 4] = [1.0, 0.5, 0.25, 0.0];

/// The room the following prefers beyond a rung's gap, as a multiple of the clearance margin.
pub(super) const ROOM: f64 = 2.0;

/// How many times a rung widens the grid gap of a pair that came too close in the continuous
/// plan.
pub(super) const WIDENINGS: usize = 6;

/// With `BFA_DEBUG_APART` set, print what each rung of the arm-apart following found.
pub(super) fn debug(text: impl FnOnce() -> String) {
    if std::env::var_os("BFA_DEBUG_APART").is_some() {
        eprintln!("arm-apart following: {}", text());
    }
}

/// States one level of the arm-apart following may expand.
pub(super) const STATE_BUDGET: usize = 4_000_000;

/// Where a continuous walk brings two arms too close.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Contact {
    /// The step of the walk (the motion into it when `fraction < 1`).
    pub(super) step: usize,
    /// Fraction of the motion into `step`.
    pub(super) fraction: f64,
    /// The two arms (1-based, lower first).
    pub(super) arms: (usize, usize),
    /// The gap between their capsules (metres; negative: they overlap).
    pub(super) gap: f64,
    /// Set when it is arm `arms.0` that touches this obstacle instead (the walk's continuous
    /// form strays further from the grid than the clearance margin covers).
    pub(super) obstacle: Option<String>,
    /// Set when it is arm `arms.0`'s joint that leaves its range instead: the joint, its
    /// value and the range.
    pub(super) range: Option<(String, f64, [f64; 2])>,
}

/// Why a manipulator got no arm-apart walk.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Refused {
    /// The following found no walk on the grid (at the narrowest gap).
    Stuck(StuckArm),
    /// Every walk found fell short of the margin in the continuous plan (the last one's
    /// closest approach).
    Continuous(Contact),
    /// The start or goal keyframe (`goal`) itself has two arms in contact (`arms`, 1-based;
    /// `gap` negative).
    Keyframe {
        goal: bool,
        arms: (usize, usize),
        gap: f64,
    },
}

/// What the arm-apart following of manipulator `mi` needs.
pub(super) struct SelfInputs<'a> {
    pub(super) scene: &'a Scene,
    pub(super) mi: usize,
    pub(super) grid: &'a Grid,
    /// The clearance margin of the obstacle test (metres).
    pub(super) margin: f64,
    /// The gap the continuous plan keeps between arm capsules (metres).
    pub(super) arm_margin: f64,
    /// The obstacles (the continuous plan is checked against them too).
    pub(super) obstacles: &'a Obstacles,
    /// The exact chains fitted so far (the continuous stage writes the same ones).
    pub(super) fits: &'a Projections,
}

/// Whether arms `j` and `k` (0-based) of manipulator `mi` may collide.
fn may_touch(scene: &Scene, mi: usize, j: usize, k: usize) -> bool {
    scene
        .arm_contacts
        .may_touch(scene.arm_index(mi, j), scene.arm_index(mi, k))
}

/// Follow a feasible verdict keeping the arms apart: the grid gaps of [`GRID_GAPS`] in turn,
/// each walk checked in its continuous form. Start and goal keep whatever gap they have: a
/// pair closer than the gap there asks only for its keyframe gap.
pub(super) fn follow(
    inp: &SelfInputs,
    tower: &Tower,
    start: &[u32],
    goal: &[u32],
) -> Result<Vec<Vec<u32>>, Refused> {
    let m = &inp.scene.manipulators[inp.mi];
    let radii: Vec<f64> = m.arms.iter().map(|a| a.radius).collect();
    let touch = |j: usize, k: usize| may_touch(inp.scene, inp.mi, j, k);
    let ranges = HingeRanges::new(m);
    if SelfApart::new(&radii, touch, 0.0).is_empty() && ranges.is_none() {
        return Ok(tower.follow(start, goal));
    }
    if let Some(why) = keyframe_contact(inp) {
        return Err(why);
    }
    let ends = [chain(tower, start), chain(tower, goal)];
    let mut last = None;
    for scale in GRID_GAPS {
        let gap = inp.arm_margin + scale * inp.margin;
        let mut keep = SelfApart::new(&radii, touch, gap)
            .within(inp.grid, &ends)
            .with_room(ROOM * inp.margin)
            .with_bends(inp.grid, &ends[0], &ends[1]);
        // A walk whose continuous form brings a pair too close is followed again with that
        // pair's grid gap widened, a few times, before the next rung.
        for widened in 0..=WIDENINGS {
            let test = GridTest {
                inp,
                ranges: &ranges,
                scale,
                keep: &keep,
            };
            // The joint search (exhaustive within its budget, and slow on a large grid) runs
            // once: where the narrowest rung's levelwise following gives up.
            let last_try = scale == 0.0 && widened == 0;
            let (nodes, checked) = match grid_walk(&test, tower, (start, goal), last_try) {
                Ok(n) => n,
                Err(stuck) => {
                    debug(|| format!("rung {scale}: {stuck:?}"));
                    last = Some(Refused::Stuck(stuck));
                    break;
                }
            };
            let walk: Vec<Vec<Point>> = nodes.iter().map(|st| chain(tower, st)).collect();
            let Some(c) = checked.unwrap_or_else(|| first_contact(inp, &walk)) else {
                return Ok(nodes);
            };
            debug(|| format!("rung {scale}: {} steps, {c:?}", walk.len()));
            if c.obstacle.is_some() || c.range.is_some() {
                last = Some(Refused::Continuous(c));
                break;
            }
            keep.widen(
                c.arms.0 - 1,
                c.arms.1 - 1,
                inp.arm_margin - c.gap + 0.5 * inp.margin,
            );
            last = Some(Refused::Continuous(c));
        }
    }
    Err(last.expect("at least one rung"))
}

/// The quick tries of [`grid_walk`], before the following's own prices: the weight of the
/// bend cost ([`SelfApart::with_bend_weight`]), the room in clearance margins
/// ([`SelfApart::with_room`]), and how many times each may backtrack. Where the chain can
/// take its way without keeping to the shape between start and goal, the first finds it with
/// a fraction of the states the shape costs (fig. 6 at 15 cm: 0.44 M successors instead of
/// 2.2 M); the second, with half the shape's weight and twice the room, finds the ways where
/// the first backtracks (fig. 6 at 60 cm; the first is then given up at its share of the
/// second's work, [`FIRST_SHARE`]). Each only adds a walk that passes the same grid test
/// before the following's own, which is run as before where both give up.
pub(super) const QUICK: [(f64, f64, usize); 2] = [(0.0, ROOM, 4), (0.5, 2.0 * ROOM, 4)];

/// The grid test of one try of [`follow`]: the pairs' gaps (`keep`) and, where the chain has
/// ranges, its hinges inside them (with room on the wide rungs, `scale`).
#[derive(Clone, Copy)]
struct GridTest<'a> {
    inp: &'a SelfInputs<'a>,
    ranges: &'a Option<HingeRanges>,
    scale: f64,
    keep: &'a SelfApart,
}

impl GridTest<'_> {
    /// The test of [`Tower::follow_apart`].
    fn test(&self, k: usize, joints: &[Point], p: Point, progress: f64) -> Result<usize, usize> {
        let (inp, m) = (self.inp, &self.inp.scene.manipulators[self.inp.mi]);
        if let Some(r) = self.ranges {
            let w = |i: usize| inp.grid.world(joints[i]);
            let below = (k >= 2).then(|| w(k - 1) - w(k - 2));
            // The projection turns an arm by up to about two clearance margins over its
            // length: the range is asked with that much room on the wide rungs.
            let shrink = self.scale * 2.0 * inp.margin / m.arms[k - 1].length;
            if !r.allows(
                k - 1,
                below.as_ref(),
                &(inp.grid.world(p) - w(k - 1)),
                shrink,
            ) {
                return Err(RANGE);
            }
        }
        self.keep.below(inp.grid, k, joints, p, progress, STEP)
    }
}

/// A grid walk, and its continuous check ([`first_contact`]) where it was made ahead.
type Walk = (Vec<Vec<u32>>, Option<Option<Contact>>);

/// The first quick try's share of the second's work: where the second finds its walk with
/// `w` tests, the first's walk is taken only if found within `FIRST_SHARE * w` tests (fig. 6
/// at 60 cm: the second finds its walk with 9,401 tests; the first gives up after 47,608).
pub(super) const FIRST_SHARE: usize = 2;

/// A try of [`grid_walk`] that has not found its walk (yet).
const NOT_FOUND: usize = usize::MAX;

/// One grid walk of [`follow`] under `t`: the quick tries of [`QUICK`], each without the joint
/// search, then the following's own prices with every backtrack and, on the `last_try`, the
/// joint search. The answer is the first quick try's walk where it finds one within
/// [`FIRST_SHARE`] times the tests the second needed for its own (without limit where the
/// second finds none), else the second's, else the following's own: the same on every run.
///
/// The quick tries run side by side, each counting its tests (in the order of its own
/// search, so the counts are the same on every run), and each gives up once it cannot be the
/// answer: the first when it has made more than the share of the second's walk, the second
/// when the first has found its walk within the share of the tests it made so far. A try
/// that gives up is not read. The second try, when it finds its walk while the first is
/// still searching, checks it in its continuous form meanwhile: the same check [`follow`]
/// would make next. Where every try gives up, the reason is the following's own.
fn grid_walk(
    t: &GridTest,
    tower: &Tower,
    (start, goal): (&[u32], &[u32]),
    last_try: bool,
) -> Result<Walk, StuckArm> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    const { assert!(QUICK.len() == 2, "the share compares two quick tries") };
    // The tests each try made to find its walk.
    let found_at = [AtomicUsize::new(NOT_FOUND), AtomicUsize::new(NOT_FOUND)];
    let quick_try = |i: usize| {
        let (weight, room, backtracks) = QUICK[i];
        let keep = t
            .keep
            .clone()
            .with_bend_weight(weight)
            .with_room(room * t.inp.margin);
        let quick = GridTest { keep: &keep, ..*t };
        let budgets = Budgets {
            states: STATE_BUDGET,
            joint: 0,
            backtracks,
        };
        let calls = std::cell::Cell::new(0usize);
        let test = |k: usize, joints: &[Point], p: Point, progress: f64| {
            let c = calls.get() + 1;
            calls.set(c);
            if cannot_win(i, c, found_at[1 - i].load(Ordering::Relaxed)) {
                return Err(usize::MAX);
            }
            quick.test(k, joints, p, progress)
        };
        let walk = tower.follow_apart(start, goal, &test, budgets);
        if walk.is_ok() {
            found_at[i].store(calls.get(), Ordering::Relaxed);
        }
        let waiting = i == 1 && found_at[0].load(Ordering::Relaxed) == NOT_FOUND;
        let walk = walk.map(|nodes| {
            let ahead = waiting.then(|| {
                let points: Vec<Vec<Point>> = nodes.iter().map(|st| chain(tower, st)).collect();
                first_contact(t.inp, &points)
            });
            (nodes, ahead)
        });
        (walk, calls.get())
    };
    let mut tries: Vec<_> = (0..QUICK.len()).into_par_iter().map(quick_try).collect();
    let (second, w1) = tries.pop().expect("two tries");
    let (first, c0) = tries.pop().expect("two tries");
    let counts = |w: &Result<_, _>, c: usize| w.is_ok().then_some(c);
    let winner = quick_winner(counts(&first, c0), counts(&second, w1));
    for (i, walk) in [first, second].into_iter().enumerate() {
        match walk {
            Ok(walk) if winner == Some(i) => return Ok(walk),
            Ok(_) => debug(|| format!("quick try {i}: walk past the share ({c0} tests)")),
            Err(stuck) => debug(|| format!("quick try {i}: {stuck:?}")),
        }
    }
    let budgets = Budgets::new(STATE_BUDGET, if last_try { JOINT_BUDGET } else { 0 });
    let test = |k: usize, joints: &[Point], p: Point, progress: f64| t.test(k, joints, p, progress);
    tower
        .follow_apart(start, goal, &test, budgets)
        .map(|nodes| (nodes, None))
}

/// Which quick try of [`grid_walk`] gives the walk, from the tests each made to find its own
/// (`None`: it found none): the first where it found one within [`FIRST_SHARE`] times the
/// second's, else the second.
fn quick_winner(first: Option<usize>, second: Option<usize>) -> Option<usize> {
    match (first, second) {
        (Some(c0), Some(w1)) if c0 > FIRST_SHARE * w1 => Some(1),
        (Some(_), _) => Some(0),
        (None, Some(_)) => Some(1),
        (None, None) => None,
    }
}

/// Whether quick try `i` (0 or 1), at its `c`-th test, can no longer be the
/// [`quick_winner`], the other having found its walk with `other` tests ([`NOT_FOUND`]: not
/// yet, or never).
fn cannot_win(i: usize, c: usize, other: usize) -> bool {
    other != NOT_FOUND
        && if i == 0 {
            c > FIRST_SHARE * other
        } else {
            FIRST_SHARE * c >= other
        }
}

/// Two arms in contact at the start or goal keyframe (no walk from or to it keeps them apart).
fn keyframe_contact(inp: &SelfInputs) -> Option<Refused> {
    let m = &inp.scene.manipulators[inp.mi];
    let n = m.arms.len();
    for (goal, pts) in [(false, &m.start), (true, &m.goal)] {
        for k in 0..n {
            for j in 0..k.saturating_sub(1) {
                let gap = axis_distance(&pts[j], &pts[j + 1], &pts[k], &pts[k + 1])
                    - m.arms[j].radius
                    - m.arms[k].radius;
                if gap < 0.0 && may_touch(inp.scene, inp.mi, j, k) {
                    return Some(Refused::Keyframe {
                        goal,
                        arms: (j + 1, k + 1),
                        gap,
                    });
                }
            }
        }
    }
    None
}

/// The grid points of a node chain.
fn chain(tower: &Tower, nodes: &[u32]) -> Vec<Point> {
    nodes
        .iter()
        .enumerate()
        .map(|(k, &n)| tower.point_of(k, n))
        .collect()
}

/// The first place where the continuous form of `walk` (manipulator `mi` on its own, as the
/// continuous stage writes it and the harness replays it) brings two arms that may collide
/// closer than the arm-arm margin (or than their keyframe gap, where that is smaller), takes
/// a hinge out of its range, or an arm onto an obstacle, at the harness's checks. The steps
/// are checked side by side; the answer is the first in order, whatever the thread count.
pub(super) fn first_contact(inp: &SelfInputs, walk: &[Vec<Point>]) -> Option<Contact> {
    let (scene, grid) = (inp.scene, inp.grid);
    let m = &scene.manipulators[inp.mi];
    let n = m.arms.len();
    let pairs: Vec<(usize, usize, f64)> = (0..n)
        .flat_map(|k| (0..k.saturating_sub(1)).map(move |j| (j, k)))
        .filter(|&(j, k)| may_touch(scene, inp.mi, j, k))
        .map(|(j, k)| {
            let gap = |p: &[Vector3<f64>]| {
                axis_distance(&p[j], &p[j + 1], &p[k], &p[k + 1])
                    - m.arms[j].radius
                    - m.arms[k].radius
            };
            (j, k, inp.arm_margin.min(gap(&m.start)).min(gap(&m.goal)))
        })
        .collect();
    let step_len = 0.25
        * scene
            .manipulators
            .iter()
            .flat_map(|m| m.arms.iter().map(|a| a.radius))
            .fold(f64::INFINITY, f64::min);
    let last = walk.len() - 1;
    // Every step's fit at once, in parallel (the steps are independent).
    if last >= 2 {
        inp.fits.fill(scene, grid, inp.mi, &walk[1..last]);
    }
    let exact = |t: usize| -> Vec<Vector3<f64>> {
        match t {
            0 => m.start.clone(),
            t if t == last => m.goal.clone(),
            t => inp.fits.get(scene, grid, inp.mi, &walk[t]),
        }
    };
    let mut tracker = QposTracker::new(m, &scene.start_qpos);
    let mans = std::slice::from_ref(m);
    // Every step's qpos in order (the tracker keeps the hinge angles continuous), then each
    // step's motion checked on its own, in parallel: the first step in order with a contact
    // is the answer, as checking them one after another finds it.
    let qs: Vec<Vec<f64>> = std::iter::once(scene.start_qpos.clone())
        .chain((1..=last).map(|t| {
            let mut q = scene.start_qpos.clone();
            tracker.write(&exact(t), &mut q);
            q
        }))
        .collect();
    let step_contact = |t: usize| -> Option<Contact> {
        let (prev_q, q) = (&qs[t - 1], &qs[t]);
        if let Some(c) = range_contact(m, q, t) {
            return Some(c);
        }
        // A step whose whole way is proved clear has no check in contact: the count of
        // checks, and the speeds it is counted from, are not needed.
        if proof::proved_clear(m, &pairs, inp.obstacles, (prev_q, q)) {
            return None;
        }
        // How fast each arm's points move on the way, and the farthest any travels (as the
        // harness counts its checks).
        let speeds = arm_speeds(m, prev_q, q);
        let motion = speeds.iter().copied().fold(0.0, f64::max);
        let checks = ((motion / step_len).ceil() as usize).clamp(1, 10_000);
        let along = Along {
            m,
            pairs: &pairs,
            obstacles: inp.obstacles,
            speeds: &speeds,
        };
        let mut s = 1;
        while s <= checks {
            let f = s as f64 / checks as f64;
            let pts = forward(m, &interpolate_qpos(mans, None, prev_q, q, f)).0;
            let contact = |arms, gap, obstacle| Contact {
                step: t,
                fraction: f,
                arms,
                gap,
                obstacle,
                range: None,
            };
            match along.clear(&pts, 1.0 - f) {
                Err(Hit::Pair(gap, arms)) => return Some(contact(arms, gap, None)),
                Err(Hit::Obstacle(k, o)) => {
                    let name = scene.obstacles[o].name.clone();
                    return Some(contact((k + 1, k + 1), 0.0, Some(name)));
                }
                // The checks after this one that lie within `free` of it are clear (with a
                // tenth to spare for rounding): the same first contact, fewer configurations.
                Ok(free) => s += 1 + (0.9 * free * checks as f64) as usize,
            }
        }
        None
    };
    (1..=last).into_par_iter().find_map_first(step_contact)
}

/// What [`Along::clear`] found at a configuration: the first pair closer than it needs (its
/// gap, the arms 1-based), or arm `.0` (0-based) on obstacle `.1`.
enum Hit {
    Pair(f64, (usize, usize)),
    Obstacle(usize, usize),
}

/// The checks of [`first_contact`] on one step's way: the manipulator, its pairs that may
/// collide with the gap each needs, the obstacles, and how fast each arm's points move
/// ([`arm_speeds`], metres per unit of the way).
struct Along<'a> {
    m: &'a Manipulator,
    pairs: &'a [(usize, usize, f64)],
    obstacles: &'a Obstacles,
    speeds: &'a [f64],
}

impl Along<'_> {
    /// At the configuration `pts` (joints base first): the first pair closer than it needs,
    /// then the first arm on an obstacle, as the harness's check finds them; else how much
    /// further along the way (a share of it, at most `rest`) every pair is sure to stay
    /// apart and every arm off the obstacles. A pair's gap shrinks no faster than its two
    /// arms' speeds together, an arm's distance from an obstacle (at least the gap between
    /// their bounding boxes) no faster than its own. Every point of an arm lies within half
    /// its length of its midpoint, so a pair whose midpoints lie farther apart than the two
    /// half lengths, radii and need, and what the arms can travel in `rest`, is not measured
    /// (it can neither touch nor shorten the answer).
    fn clear(&self, pts: &[Vector3<f64>], rest: f64) -> Result<f64, Hit> {
        let m = self.m;
        let mids: Vec<(Vector3<f64>, f64)> = (pts.windows(2))
            .map(|w| ((w[0] + w[1]) / 2.0, (w[1] - w[0]).norm() / 2.0))
            .collect();
        let mut free = rest;
        let mut bound_by = |slack: f64, rate: f64| {
            if rate > 0.0 {
                free = free.min(slack.max(0.0) / rate);
            }
        };
        for &(j, k, need) in self.pairs {
            let (rj, rk) = (m.arms[j].radius, m.arms[k].radius);
            let rate = self.speeds[j] + self.speeds[k];
            let reach = (mids[j].0 - mids[k].0).norm() - mids[j].1 - mids[k].1 - rj - rk;
            if reach - need >= rate * rest {
                continue;
            }
            let gap = axis_distance(&pts[j], &pts[j + 1], &pts[k], &pts[k + 1]) - rj - rk;
            if gap < need {
                return Err(Hit::Pair(gap, (j + 1, k + 1)));
            }
            bound_by(gap - need, rate);
        }
        for (k, arm) in m.arms.iter().enumerate() {
            let (a, b) = (&pts[k], &pts[k + 1]);
            let bound = (0..self.obstacles.len())
                .map(|i| self.obstacles.capsule_gap_bound(a, b, arm.radius, i))
                .fold(f64::INFINITY, f64::min);
            // A positive bound already proves the arm off every obstacle.
            if bound <= 0.0
                && let Some(o) = self.obstacles.capsule_blocker(a, b, arm.radius)
            {
                return Err(Hit::Obstacle(k, o));
            }
            bound_by(bound, self.speeds[k]);
        }
        Ok(free)
    }
}

/// The code of a state refused for its joint range in the following's blocker list (arms
/// are 1-based).
const RANGE: usize = 0;

/// A limited joint of `m` outside its range in qpos `q` (the plan's step `t`). Hinge values
/// interpolate linearly between steps, and a ball joint's slerp keeps its rotation angle
/// within the larger of its ends', so the steps bound them.
fn range_contact(m: &Manipulator, q: &[f64], t: usize) -> Option<Contact> {
    m.arms.iter().enumerate().find_map(|(k, a)| {
        let [lo, hi] = a.range?;
        let (v, past) = range_measure(m.kind, [lo, hi], q, a.qpos_adr);
        (past > 1e-9).then(|| Contact {
            step: t,
            fraction: 1.0,
            arms: (k + 1, k + 1),
            gap: 0.0,
            obstacle: None,
            range: Some((a.joint.clone(), v, [lo, hi])),
        })
    })
}

/// The verdict when manipulator `mi` got no arm-apart walk (exit 4): what stopped it, where.
pub(super) fn refused_info(inp: &SelfInputs, why: &Refused) -> VerdictInfo {
    let m = &inp.scene.manipulators[inp.mi];
    let list = |v: &[usize]| {
        v.iter()
            .map(|&a| match a {
                RANGE => "its joint's range".to_string(),
                a => format!("arm {a}"),
            })
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (what, point) = match why {
        Refused::Stuck(s) if s.exhaustive => (
            format!(
                "no walk on the grid keeps every pair of its arms {:.4} m apart (the arm-arm margin): the search of all its arms at once went through every such configuration they can reach from the start, so no arm-clear path exists at this grid resolution",
                inp.arm_margin
            ),
            None,
        ),
        Refused::Stuck(s) => {
            let at = inp.grid.world(s.joints[s.arm - 1]);
            let what = format!(
                "its arm {} finds no way that keeps apart from {} once the arms below it reach step {} of their walk (joint {} at ({:.3}, {:.3}, {:.3})){} (the following places the arms from the base up and goes back down to the arms below at most {} times, then searches all arms at once when there are at most {JOINT_LEVELS}, within {JOINT_BUDGET} states: this is not a proof that no arm-clear path exists)",
                s.arm,
                if s.stuck.blocked_by.is_empty() {
                    "the arms below it".to_string()
                } else {
                    list(&s.stuck.blocked_by)
                },
                s.stuck.step,
                s.arm - 1,
                at.x,
                at.y,
                at.z,
                if s.stuck.budget {
                    format!(" (search stopped after {STATE_BUDGET} states)")
                } else {
                    String::new()
                },
                BACKTRACKS
            );
            (what, Some(s.joints[s.arm - 1]))
        }
        Refused::Continuous(Contact {
            obstacle: Some(o),
            arms,
            step,
            ..
        }) => (
            format!(
                "in the continuous plan of the last walk found its arm {} touches '{o}' at step {step} (the walk strays further from the grid than the clearance margin covers; a finer --cell or a larger --margin may help)",
                arms.0
            ),
            None,
        ),
        Refused::Continuous(Contact {
            range: Some((joint, v, [lo, hi])),
            step,
            ..
        }) => (
            format!(
                "in the continuous plan of the last walk found joint '{joint}' takes {v:.4} rad at step {step}, outside its range [{lo:.4}, {hi:.4}]"
            ),
            None,
        ),
        Refused::Continuous(c) => (
            format!(
                "every walk found brings arms {} and {} within {:.4} m of each other (less than the arm-arm margin {:.4} m) in the continuous plan, at step {}",
                c.arms.0, c.arms.1, c.gap, inp.arm_margin, c.step
            ),
            None,
        ),
        Refused::Keyframe { goal, arms, gap } => (
            format!(
                "its arms {} and {} overlap by {:.4} m at the {} keyframe",
                arms.0,
                arms.1,
                -gap,
                if *goal { "goal" } else { "start" }
            ),
            None,
        ),
    };
    VerdictInfo::NoPath {
        reason: format!(
            "no arm-clear path found: the obstacles alone allow a path for manipulator '{}', but {what}; `bfa plan --allow-arm-contacts` gives the plan that ignores contacts between arms",
            m.name
        ),
        manipulator: m.name.clone(),
        level: None,
        point,
        reachable: Vec::new(),
        arm_contact: true,
    }
}

#[cfg(test)]
mod tests {
    /// A quick try gives up only when it cannot be the answer, whenever it learns the other's
    /// count: the winner is never stopped before it finds its walk, and the loser is stopped
    /// no later than its share allows.
    #[test]
    fn a_quick_try_gives_up_only_where_it_cannot_be_the_answer() {
        use super::{NOT_FOUND, cannot_win, quick_winner};
        let mut won = [0, 0];
        for c0 in (1..80).map(Some).chain([None]) {
            for w1 in (1..80).map(Some).chain([None]) {
                let counts = [c0, w1];
                let Some(w) = quick_winner(c0, w1) else {
                    assert!(c0.is_none() && w1.is_none());
                    continue;
                };
                won[w] += 1;
                let (own, other) = (counts[w].expect("the winner found"), counts[1 - w]);
                // The other's count known from the first test on: the earliest the winner
                // could be stopped.
                let seen = other.unwrap_or(NOT_FOUND);
                assert!(
                    (1..=own).all(|c| !cannot_win(w, c, seen)),
                    "{counts:?}: try {w} stopped before its walk"
                );
                if let Some(o) = other {
                    // The loser, knowing the winner's count, stops by then at the latest.
                    assert!(
                        cannot_win(1 - w, o, own),
                        "{counts:?}: try {} runs on",
                        1 - w
                    );
                }
            }
        }
        assert!(
            won[0] > 0 && won[1] > 0,
            "both tries win somewhere: {won:?}"
        );
    }

    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// On random motions of fig. 6's chain by its corridor, with gaps wide enough that many
    /// configurations break them, the checks that [`Along::clear`] lets [`first_contact`] skip
    /// hold nothing: checking every one finds the same first hit, or none.
    #[test]
    fn the_checks_skipped_on_a_step_hold_no_contact() {
        let scene = crate::mjcf::bundled_scene("fig6_corridor_18arms_gap20");
        let m = &scene.manipulators[0];
        let mans = std::slice::from_ref(m);
        let obstacles = Obstacles::new(&scene.obstacles);
        let n = m.arms.len();
        let mut rng = StdRng::seed_from_u64(0xa1_0c0c);
        let (mut hits, mut evaluated, checks) = (0, 0, 200);
        for case in 0..200 {
            let need = rng.random_range(0.0..0.15);
            let pairs: Vec<(usize, usize, f64)> = (0..n)
                .flat_map(|k| (0..k.saturating_sub(1)).map(move |j| (j, k, need)))
                .collect();
            let a: Vec<f64> = (scene.start_qpos.iter())
                .map(|&x| x + rng.random_range(-0.3..0.3))
                .collect();
            let b: Vec<f64> = a.iter().map(|&x| x + rng.random_range(-0.2..0.2)).collect();
            let speeds = arm_speeds(m, &a, &b);
            let along = Along {
                m,
                pairs: &pairs,
                obstacles: &obstacles,
                speeds: &speeds,
            };
            let at = |s: usize| {
                let f = s as f64 / checks as f64;
                let pts = forward(m, &interpolate_qpos(mans, None, &a, &b, f)).0;
                along.clear(&pts, 1.0 - f)
            };
            let dense = (1..=checks).find(|&s| at(s).is_err());
            let (mut s, mut skipping) = (1, None);
            while s <= checks {
                evaluated += 1;
                match at(s) {
                    Err(_) => {
                        skipping = Some(s);
                        break;
                    }
                    Ok(free) => s += 1 + (0.9 * free * checks as f64) as usize,
                }
            }
            assert_eq!(skipping, dense, "case {case}");
            hits += dense.is_some() as usize;
        }
        // Both kinds of motion were met, and the skips left most checks out.
        assert!((20..180).contains(&hits), "{hits} of 200 motions hit");
        assert!(evaluated < 200 * checks / 4, "{evaluated} configurations");
    }
}
