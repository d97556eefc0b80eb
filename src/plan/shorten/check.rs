//! The tests a shortcut must pass ([`Checker`]): for the manipulators a shortcut may move,
//! the obstacles at the planner's margin, the arm pairs MuJoCo lets collide at the arm-arm
//! margin, joint ranges, and the work-piece ([`super::held`]): its gap from the arms that may
//! touch it, and, when it moves with its holders, from the obstacles and its grasps closed.

use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

use super::held::{WpTerms, held_shortenable};
use super::{MAX_TURN, PROBES, ShortenInputs};
use crate::apart::axis_distance;
use crate::continuous::{
    ChainTravel, forward, interpolate_qpos, joint_turn, quat_at, travel_fraction,
};
use crate::scene::{Constraint, JointKind, Scene};

mod floor;

/// How many times [`Checker::shortcut_steps`] halves a step of a held shortcut at most.
const SPLITS: usize = 5;

/// How many even fractions of a held shortcut [`Checker::segment_ok`] closes and checks at
/// once (on the pool) before it looks at the next ones.
const BATCH: usize = 8;

/// The least gaps a motion keeps (metres): from obstacles, between arms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Need {
    /// Arms from obstacles.
    pub(super) obstacle: f64,
    /// The work-piece from obstacles (when it moves).
    pub(super) piece: f64,
    pub(super) arms: f64,
}

/// One manipulator's arm frames at a configuration ([`forward`]'s second half).
type Frames = Vec<UnitQuaternion<f64>>;

/// How fast every arm (per manipulator, per arm) and the work-piece move along a straight
/// motion (metres per unit of the way, bounds: [`Checker::rates`], [`WpTerms::rate`]).
struct Rates {
    arms: Vec<Vec<f64>>,
    wp: f64,
    /// Per pair of [`Checker`]'s `pairs`: how fast their distance may change (two arms of one
    /// manipulator: [`ChainTravel::between`], else the two arms' rates summed).
    pairs: Vec<f64>,
    /// Per manipulator: the terms of its motion ([`ChainTravel::room_fraction`]).
    chains: Vec<ChainTravel>,
}

impl Rates {
    fn fastest(&self) -> f64 {
        self.arms.iter().flatten().copied().fold(self.wp, f64::max)
    }
}

/// The tests a shortcut must pass.
pub(super) struct Checker<'a> {
    pub(super) inp: &'a ShortenInputs<'a>,
    /// Per manipulator: whether a shortcut may move it.
    pub(super) free: Vec<bool>,
    /// The qpos entries that must not change inside a run.
    pub(super) frozen: Vec<usize>,
    /// Arm pairs (manipulator, arm) that may collide, one of them free, if arms are kept apart.
    pairs: Vec<((usize, usize), (usize, usize))>,
    /// Per step of the unshortened plan (the motion into the next): the least gap a shortcut
    /// over it keeps from obstacles and between arms.
    floors: Vec<Need>,
    /// The most an arm point may move between two samples (metres).
    sample_len: f64,
    /// The work-piece's terms, when there is one.
    wp: Option<WpTerms<'a>>,
    /// The answers of [`Checker::segment_ok`] so far, by the bits of its ends and needs: the
    /// rounds of the shortening ask some shortcuts again (fig. 6 at 25 cm: 103 of 937).
    asked: std::sync::Mutex<crate::FastMap<Vec<u64>, bool>>,
}

impl<'a> Checker<'a> {
    /// The checker of the manipulators that hold nothing and are under no arm constraint
    /// (the work-piece stays where it is).
    pub(super) fn free(inp: &'a ShortenInputs<'a>) -> Checker<'a> {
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
        Checker::with(inp, free, false)
    }

    /// The checker of the group holding the work-piece (the work-piece moving with it), when
    /// its motion may be shortened ([`held_shortenable`]).
    pub(super) fn held(inp: &'a ShortenInputs<'a>) -> Option<Checker<'a>> {
        let scene = inp.scene;
        if scene.workpiece.is_none() || !held_shortenable(scene, inp.held) {
            return None;
        }
        let free = (0..scene.manipulators.len())
            .map(|mi| inp.held.contains(&mi))
            .collect();
        Some(Checker::with(inp, free, true))
    }

    /// The checker of motions of the manipulators marked `free`, the work-piece with them
    /// when `wp_moves`.
    fn with(inp: &'a ShortenInputs<'a>, free: Vec<bool>, wp_moves: bool) -> Checker<'a> {
        let scene = inp.scene;
        let mut frozen = Vec::new();
        for (mi, m) in scene.manipulators.iter().enumerate() {
            if !free[mi] {
                for a in &m.arms {
                    let width = if m.kind == JointKind::Ball { 4 } else { 1 };
                    frozen.extend(a.qpos_adr..a.qpos_adr + width);
                }
            }
        }
        if let Some(w) = &scene.workpiece
            && !wp_moves
        {
            frozen.extend(w.qpos_adr..w.qpos_adr + 7);
        }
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
        // The work-piece's gaps from arms count where arms are kept apart.
        let wp = (WpTerms::new(scene, &free, wp_moves)).map(|mut w| {
            if inp.arm_margin.is_none() {
                w.pairs.clear();
            }
            w
        });
        Checker {
            inp,
            free,
            frozen,
            pairs,
            floors: Vec::new(),
            sample_len: 0.25 * thinnest,
            wp,
            asked: Default::default(),
        }
    }

    /// Whether the checked motions move the work-piece (and close its holders onto it).
    pub(super) fn holds(&self) -> bool {
        self.wp.as_ref().is_some_and(|w| w.moves)
    }

    /// The configuration a fraction `f` of the way from `a` to `b` (as the harness
    /// interpolates).
    pub(super) fn at(&self, a: &[f64], b: &[f64], f: f64) -> Vec<f64> {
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
    pub(super) fn steps_between(&self, a: &[f64], b: &[f64], cell: f64) -> usize {
        let n = (self.chord(a, b) / cell)
            .max(turn_most(self.inp.scene, a, b) / MAX_TURN)
            .ceil();
        (n as usize).max(1)
    }

    /// The configuration a fraction `f` of the way from `a` to `b` along a shortcut: the
    /// straight motion, with the holders then closed onto the work-piece when it moves
    /// (`None` when a chain cannot be closed).
    pub(super) fn closed_at(&self, a: &[f64], b: &[f64], f: f64) -> Option<Vec<f64>> {
        let q = self.at(a, b, f);
        match &self.wp {
            Some(w) if w.moves => w.close(self.inp.scene, q),
            _ => Some(q),
        }
    }

    /// The steps of the shortcut from `a` to `b` after `a`, `b` last: [`Checker::closed_at`]
    /// at [`Checker::steps_between`] even fractions, and where two consecutive steps lie
    /// more than 1.25 cells or 1.25 times [`MAX_TURN`] apart (the closing bends the motion
    /// away from the straight one the count was taken from), at the halves between them,
    /// [`SPLITS`] times at most. `None` when a chain cannot be closed or a step stays too
    /// long (the closing jumps).
    pub(super) fn shortcut_steps(&self, a: &[f64], b: &[f64]) -> Option<Vec<Vec<f64>>> {
        let mut out: Vec<Vec<f64>> = Vec::new();
        self.steps_in_batches(a, b, |_, steps| {
            out.extend_from_slice(steps);
            true
        })?;
        Some(out)
    }

    /// [`Checker::shortcut_steps`] made [`BATCH`] even fractions at a time: `visit` gets each
    /// batch's steps with the step before them (`a` before the first), in order, and stops
    /// the making by returning `false`. `None` where a chain cannot be closed or a step stays
    /// too long, else whether every batch was visited: the steps of a batch are the ones
    /// [`Checker::shortcut_steps`] makes, whether or not the batches after it are made.
    fn steps_in_batches(
        &self,
        a: &[f64],
        b: &[f64],
        mut visit: impl FnMut(&[f64], &[Vec<f64>]) -> bool,
    ) -> Option<bool> {
        let n = self.steps_between(a, b, self.inp.grid.cell);
        let (mut prev, mut from) = (a.to_vec(), 0.0);
        for lo in (1..=n).step_by(BATCH) {
            let hi = (lo + BATCH - 1).min(n);
            // The closings at the batch's even fractions on the pool (each on its own), then
            // the halves, where needed, one after another: the same steps as closing them in
            // turn.
            let evens: Vec<Option<Vec<f64>>> = (lo..=hi)
                .into_par_iter()
                .map(|s| self.closed_to((a, b), s as f64 / n as f64))
                .collect();
            let mut out: Vec<Vec<f64>> = Vec::with_capacity(evens.len());
            for (s, q) in (lo..=hi).zip(evens) {
                let to = s as f64 / n as f64;
                self.steps_to((a, b), (from, to), q?, SPLITS, (&prev, &mut out))?;
                from = to;
            }
            if !visit(&prev, &out) {
                return Some(false);
            }
            prev = out.pop().expect("a batch has a step");
        }
        Some(true)
    }

    /// [`Checker::closed_at`] a fraction `to` of the way along the shortcut `ends` (the end
    /// itself at 1).
    fn closed_to(&self, ends: (&[f64], &[f64]), to: f64) -> Option<Vec<f64>> {
        if to >= 1.0 {
            Some(ends.1.to_vec())
        } else {
            self.closed_at(ends.0, ends.1, to)
        }
    }

    /// Push onto `out` the steps of the shortcut `ends` from fraction `from` (the last step
    /// in `out`, or `before`) to `to` (where it is `q`), halving the way up to `splits` times
    /// while a step is too long ([`Checker::shortcut_steps`]).
    fn steps_to(
        &self,
        ends: (&[f64], &[f64]),
        (from, to): (f64, f64),
        q: Vec<f64>,
        splits: usize,
        (before, out): (&[f64], &mut Vec<Vec<f64>>),
    ) -> Option<()> {
        let prev = out.last().map_or(before, |p| p.as_slice());
        let cell = self.inp.grid.cell;
        if self.chord(prev, &q) <= 1.25 * cell
            && turn_most(self.inp.scene, prev, &q) <= 1.25 * MAX_TURN
        {
            out.push(q);
            return Some(());
        }
        if splits == 0 {
            return None;
        }
        let mid = (from + to) / 2.0;
        let at_mid = self.closed_to(ends, mid)?;
        self.steps_to(ends, (from, mid), at_mid, splits - 1, (before, out))?;
        self.steps_to(ends, (mid, to), q, splits - 1, (before, out))
    }

    /// The least obstacle clearance of arm `k` of manipulator `mi` at joint points `pts`
    /// where it may come below `floor` (infinity where nothing does), and a lower bound of
    /// it (exact where measured, the bounding boxes' gap elsewhere).
    fn obstacle_gaps(
        &self,
        pts: &[Vec<Vector3<f64>>],
        (mi, k): (usize, usize),
        floor: f64,
    ) -> (f64, f64) {
        let obstacles = self.inp.obstacles;
        let arm = &self.inp.scene.manipulators[mi].arms[k];
        let (a, b) = (&pts[mi][k], &pts[mi][k + 1]);
        let (mut least, mut lower) = (f64::INFINITY, f64::INFINITY);
        for i in 0..obstacles.len() {
            // Only what may come below the floor counts (the bound is cheap).
            let bound = obstacles.capsule_gap_bound(a, b, arm.radius, i);
            if bound >= floor {
                lower = lower.min(bound);
                continue;
            }
            let d = obstacles.capsule_signed_distance(a, b, arm.radius, i);
            least = least.min(d);
            lower = lower.min(d);
        }
        (least, lower)
    }

    /// The gap between the capsules of arm pair `p` (of `pairs`) at joint points `pts`.
    fn pair_gap(&self, pts: &[Vec<Vector3<f64>>], p: usize) -> f64 {
        let ((ma, ka), (mb, kb)) = self.pairs[p];
        let mans = &self.inp.scene.manipulators;
        let (a, b) = (&pts[ma], &pts[mb]);
        axis_distance(&a[ka], &a[ka + 1], &b[kb], &b[kb + 1])
            - mans[ma].arms[ka].radius
            - mans[mb].arms[kb].radius
    }

    /// The least gap between the work-piece and the arms that may touch it at `q` (joint
    /// points `pts`; infinity where there is none).
    fn wp_arm_gap(&self, w: &WpTerms, q: &[f64], pts: &[Vec<Vector3<f64>>]) -> f64 {
        let iso = w.iso(q);
        let mans = &self.inp.scene.manipulators;
        (w.pairs.iter())
            .map(|&((mi, k), g)| {
                w.arm_gap(
                    &iso,
                    (&pts[mi][k], &pts[mi][k + 1], mans[mi].arms[k].radius),
                    g,
                )
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Joint points of every manipulator at `q`.
    fn points(&self, q: &[f64]) -> Vec<Vec<Vector3<f64>>> {
        (self.inp.scene.manipulators.iter())
            .map(|m| forward(m, q).0)
            .collect()
    }

    /// Per manipulator, per arm: a bound of how fast any point of the arm moves along the
    /// straight motion from `a` to `b` (metres per unit of the way,
    /// [`crate::continuous::arm_travel`]), and per arm pair how fast their distance changes.
    fn rates(&self, a: &[f64], b: &[f64]) -> Rates {
        let chains: Vec<ChainTravel> = (self.inp.scene.manipulators.iter())
            .map(|m| ChainTravel::new(m, a, b))
            .collect();
        let arms: Vec<Vec<f64>> = (self.inp.scene.manipulators.iter().zip(&chains))
            .map(|(m, c)| (0..m.arms.len()).map(|k| c.arm(k)).collect())
            .collect();
        let pairs = (self.pairs.iter())
            .map(|&((ma, ka), (mb, kb))| {
                if ma == mb && ka != kb {
                    chains[ma].between(ka.min(kb), ka.max(kb))
                } else {
                    arms[ma][ka] + arms[mb][kb]
                }
            })
            .collect();
        let wp = self.wp.as_ref().map_or(0.0, |w| w.rate(a, b));
        Rates {
            arms,
            wp,
            pairs,
            chains,
        }
    }

    /// How far along the motion (a fraction of it, from configuration `q` at `f`) every need
    /// surely still holds, given the arms' `rates`; negative when one is broken at `q`.
    /// Where `least` is as far as it must go anyway, or an obstacle's bounding box alone shows
    /// that it cannot shorten the answer, the obstacle is not measured exactly.
    fn room_ahead(&self, q: &[f64], f: f64, all: &Rates, (least, need): (f64, Need)) -> f64 {
        // Joint points and arm frames of every manipulator, once (the frames for the arms'
        // speeds near an obstacle).
        let (pts, quats): (Vec<_>, Vec<_>) = (self.inp.scene.manipulators.iter())
            .map(|m| forward(m, q))
            .unzip();
        // The obstacles first: near a wall they leave the least room, and the less room is
        // left, the more arm pairs their cheap bound lets pass unmeasured.
        let ahead = self.obstacle_room((q, &pts), &quats, all, (least, need), 1.0 - f);
        if ahead < 0.0 {
            return ahead;
        }
        let ahead = self.pair_room((&pts, &quats), all, (least, need), ahead);
        match &self.wp {
            Some(w) if ahead >= 0.0 => self.wp_room(w, (q, &pts), all, (least, need), ahead),
            _ => ahead,
        }
    }

    /// [`Checker::room_ahead`] for every free arm's obstacles and joint range, `ahead` the
    /// room left so far.
    fn obstacle_room(
        &self,
        (q, pts): (&[f64], &[Vec<Vector3<f64>>]),
        quats: &[Frames],
        all: &Rates,
        (least, need): (f64, Need),
        mut ahead: f64,
    ) -> f64 {
        let obstacles = self.inp.obstacles;
        for (mi, m) in self.inp.scene.manipulators.iter().enumerate() {
            if !self.free[mi] {
                continue;
            }
            // Every arm's end velocities here, when they are needed.
            let mut velocities: Option<Vec<[Vector3<f64>; 2]>> = None;
            let mut accelerations: Option<Vec<Vector3<f64>>> = None;
            for (k, arm) in m.arms.iter().enumerate() {
                if self.inp.arm_margin.is_some() && !in_range(m.kind, arm, q) {
                    return -1.0;
                }
                let (a, b, rate) = (&pts[mi][k], &pts[mi][k + 1], all.arms[mi][k]);
                for i in 0..obstacles.len() {
                    let bound = obstacles.capsule_gap_bound(a, b, arm.radius, i) - need.obstacle;
                    if bound >= 0.0 && (ahead <= least || bound >= rate * ahead) {
                        continue;
                    }
                    let chain = &all.chains[mi];
                    let [va, vb] = velocities
                        .get_or_insert_with(|| chain.velocities_at(&pts[mi], &quats[mi]))[k];
                    let speed = va.norm().max(vb.norm());
                    // The room is at least `bound`, and the step grows with the room: where
                    // even `bound` gives the step left, the obstacle cannot shorten it.
                    if bound >= 0.0 && chain.room_fraction(k, speed, bound) >= ahead {
                        continue;
                    }
                    let (d, near) = obstacles.segment_nearest(a, b, i);
                    let room = if d > 0.0 {
                        d - arm.radius
                    } else {
                        obstacles.capsule_signed_distance(a, b, arm.radius, i)
                    } - need.obstacle;
                    if room < 0.0 {
                        return -1.0;
                    }
                    let mut h = chain.room_fraction(k, speed, room);
                    // The arm's ends above the plane that holds the obstacle away, moving
                    // toward it only with the parts of their velocity and acceleration along
                    // its normal: never less room than the speed's bound.
                    if h < ahead
                        && let Some((n, o)) = obstacles.segment_plane(a, b, i, near)
                    {
                        let acc = accelerations
                            .get_or_insert_with(|| chain.accelerations_at(&pts[mi], &quats[mi]));
                        let off = o + arm.radius + need.obstacle;
                        let ends = [
                            (n.dot(a) - off, n.dot(&va), n.dot(&acc[k])),
                            (n.dot(b) - off, n.dot(&vb), n.dot(&acc[k + 1])),
                        ];
                        h = h.max(chain.plane_fraction(k, ends, ahead));
                    }
                    ahead = ahead.min(h);
                }
            }
        }
        ahead
    }

    /// [`Checker::room_ahead`] for the arm pairs, `ahead` the room left so far.
    fn pair_room(
        &self,
        (pts, quats): (&[Vec<Vector3<f64>>], &[Frames]),
        all: &Rates,
        (least, need): (f64, Need),
        mut ahead: f64,
    ) -> f64 {
        let mans = &self.inp.scene.manipulators;
        // Per manipulator, every arm's speed here, when one is needed.
        let mut speeds: Vec<Option<Vec<f64>>> = vec![None; mans.len()];
        for (&((ma, ka), (mb, kb)), &rate) in self.pairs.iter().zip(&all.pairs) {
            let (a, b) = (&pts[ma], &pts[mb]);
            let (ra, rb) = (&mans[ma].arms[ka], &mans[mb].arms[kb]);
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
            let mut h = room / rate;
            if h < ahead {
                // Each arm's points travel at most `speed h + bend h² / 2` from here
                // (`ChainTravel::room_fraction`), and the gap shrinks by no more than the two
                // travels summed.
                let mut speed = |m: usize, k: usize| {
                    speeds[m].get_or_insert_with(|| all.chains[m].speeds_at(&pts[m], &quats[m]))[k]
                };
                let (ca, cb) = (&all.chains[ma], &all.chains[mb]);
                h = h.max(travel_fraction(
                    speed(ma, ka) + speed(mb, kb),
                    0.5 * (ca.bend(ka) + cb.bend(kb)),
                    room,
                ));
            }
            ahead = ahead.min(h);
        }
        ahead
    }

    /// [`Checker::room_ahead`] for the work-piece, `ahead` the room the arms left: its gap
    /// from the arms that may touch it, and from the obstacles when it moves.
    fn wp_room(
        &self,
        w: &WpTerms,
        (q, pts): (&[f64], &[Vec<Vector3<f64>>]),
        rates: &Rates,
        (least, need): (f64, Need),
        mut ahead: f64,
    ) -> f64 {
        let iso = w.iso(q);
        let mans = &self.inp.scene.manipulators;
        for &((mi, k), g) in &w.pairs {
            let arm = (&pts[mi][k], &pts[mi][k + 1], mans[mi].arms[k].radius);
            let rate = rates.arms[mi][k] + rates.wp;
            let bound = w.arm_gap_bound(&iso, arm, g) - need.arms;
            if bound >= 0.0 && (ahead <= least || bound >= rate * ahead) {
                continue;
            }
            let room = w.arm_gap(&iso, arm, g) - need.arms;
            if room < 0.0 {
                return -1.0;
            }
            ahead = ahead.min(room / rate);
        }
        if w.moves {
            // Obstacles farther than the way left at its rate cannot shorten the answer.
            let range = need.piece + rates.wp * ahead.max(least) + 1e-9;
            let room = w.obstacle_gap(&iso, self.inp.obstacles, range) - need.piece;
            if room < 0.0 {
                return -1.0;
            }
            if rates.wp > 0.0 {
                ahead = ahead.min(room / rates.wp);
            }
        }
        ahead
    }

    /// Whether the shortcut from `a` (which keeps every guarantee) to `b` keeps every
    /// guarantee and moves nothing frozen: the straight motion ([`Checker::straight_ok`]),
    /// or, when the work-piece moves, every straight motion between its steps
    /// ([`Checker::shortcut_steps`]).
    pub(super) fn segment_ok(&self, a: &[f64], b: &[f64], need: Need) -> bool {
        let key: Vec<u64> = (a.iter().chain(b))
            .chain(&[need.obstacle, need.piece, need.arms])
            .map(|x| x.to_bits())
            .collect();
        if let Some(&ok) = self.asked.lock().expect("no check panics").get(&key) {
            return ok;
        }
        let ok = self.segment_ok_anew(a, b, need);
        self.asked.lock().expect("no check panics").insert(key, ok);
        ok
    }

    /// [`Checker::segment_ok`], worked out.
    fn segment_ok_anew(&self, a: &[f64], b: &[f64], need: Need) -> bool {
        if !self.holds() {
            return self.straight_ok(a, b, need);
        }
        if self.frozen.iter().any(|&i| a[i] != b[i]) {
            return false;
        }
        // Batch by batch, from `a` on (a shortcut that fails mostly fails near `a`), every
        // step of a batch on its own (each starts where the one before ends, checked there),
        // on the pool: the same answer as making every step and checking them one after
        // another (fig. 10: 774 of the 2,418 steps of its held shortcuts are checked).
        let passed = self.steps_in_batches(a, b, |prev, steps| {
            let starts = std::iter::once(prev).chain(steps.iter().map(Vec::as_slice));
            let moves: Vec<(&[f64], &[f64])> =
                starts.zip(steps.iter().map(Vec::as_slice)).collect();
            moves.par_iter().all(|&(p, q)| self.straight_ok(p, q, need))
        });
        passed == Some(true)
    }

    /// Whether the straight motion from `a` (which keeps every guarantee) to `b` keeps every
    /// guarantee and moves nothing frozen. Conservative advancement: no arm comes nearer to
    /// anything faster than its rate ([`Checker::rates`]; near an obstacle, its speed at the
    /// configuration, [`ChainTravel::room_fraction`]), so the next configuration checked is
    /// as far on as the room at this one allows, and at least as far as an arm point moving
    /// a quarter of the thinnest radius (the harness's check).
    fn straight_ok(&self, a: &[f64], b: &[f64], need: Need) -> bool {
        if self.frozen.iter().any(|&i| a[i] != b[i]) {
            return false;
        }
        let rates = self.rates(a, b);
        let fastest = rates.fastest();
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
    pub(super) fn margins(&self) -> Need {
        Need {
            obstacle: self.inp.margin,
            piece: self.inp.margin,
            arms: self.inp.arm_margin.unwrap_or(0.0),
        }
    }

    /// The floors of the unshortened plan `qs`: the margins, or as close as the plan itself
    /// comes in that step (less a hair) where it comes closer (measured at the harness's
    /// spacing, where the straight check at the margins does not pass).
    pub(super) fn settle(&mut self, qs: &[Vec<f64>]) {
        let margins = self.margins();
        // The floors are what the needs of the shortcuts asked from here on are made of.
        self.asked.lock().expect("no check panics").clear();
        // Each step on its own (in parallel; collected in order, so the same on every run).
        self.floors = (qs.par_windows(2))
            .map(|w| self.step_floor(&w[0], &w[1], margins))
            .collect();
    }

    /// What a shortcut from position `from` to `to` of the unshortened plan (step index and
    /// fraction) keeps: the least floor of the steps it replaces.
    pub(super) fn need(&self, from: f64, to: f64) -> Need {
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
            piece: n.piece.min(f.piece),
            arms: n.arms.min(f.arms),
        })
    }
}

/// The most any joint of `scene` turns from `a` to `b` (radians).
pub(in crate::plan) fn turn_most(scene: &Scene, a: &[f64], b: &[f64]) -> f64 {
    (scene.manipulators.iter())
        .flat_map(|m| {
            m.arms
                .iter()
                .map(|arm| joint_turn(m.kind, arm.qpos_adr, a, b))
        })
        .fold(0.0, f64::max)
}

/// Whether `arm`'s joint is inside its range in `q`.
fn in_range(kind: JointKind, arm: &crate::scene::Arm, q: &[f64]) -> bool {
    let Some([lo, hi]) = arm.range else {
        return true;
    };
    match kind {
        JointKind::Ball => quat_at(q, arm.qpos_adr).angle() <= hi + 1e-9,
        _ => (lo - 1e-9..=hi + 1e-9).contains(&q[arm.qpos_adr]),
    }
}
