//! The arms of the group that holds the work-piece apart (DESIGN §9): the cooperative
//! arm-apart following and the check of its continuous motion.
//!
//! The manipulators follow the product walk one after another, each from its tip down
//! ([`crate::coop::Follower::apart`]). The arm being placed keeps, on the grid, a gap from
//! - the arms of its own manipulator already placed (those nearer the tip; [`SelfApart`] over
//!   the chain read from the tip),
//! - the arms of the manipulators followed before it, at every one of their steps in the same
//!   product step (the merge runs the inner moves of one product step side by side, so any
//!   pairing of them may occur),
//! - the work-piece at that product step's pose (every arm but the holding top arm),
//!
//! each pair only where MuJoCo lets it collide (`scene::ArmContacts`). Each walk is then checked
//! as the harness replays it: the continuous stage's configurations, the harness's substeps,
//! every such pair at least the arm-arm margin apart and every arm clear of the obstacles. As
//! for one manipulator ([`super::apart`]), grid gaps are tried wide first and a pair that
//! comes too close gets its grid gap widened; when nothing passes the outcome is "no
//! arm-clear path found" (exit 4), never a colliding plan.

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::query;
use parry3d_f64::shape::{Segment, SharedShape};
use rayon::prelude::*;

pub(super) use super::apart::debug;
use super::apart::{GRID_GAPS, ROOM, STATE_BUDGET, WIDENINGS};
use super::held_together::{Refusal, all_at_once};
use crate::apart::{SelfApart, axis_distance};
use crate::clearance::{Obstacles, to_parry};
use crate::continuous::{HingeRanges, forward};
use crate::coop::{CoopStep, CoopStuck, Followed, Follower, Pose};
use crate::grid::{Grid, Point};
use crate::planfile::Step;
use crate::scene::Scene;
use crate::tower::STEP;
use crate::workpiece::PoseSet;

mod contact;
use contact::{first_contact, range_excess};

/// What the held group's arm-apart following reads.
pub(super) struct GroupInputs<'a> {
    pub(super) scene: &'a Scene,
    pub(super) grid: &'a Grid,
    /// The clearance margin of the obstacle test (metres).
    pub(super) margin: f64,
    /// The gap the continuous plan keeps between arm capsules (metres).
    pub(super) arm_margin: f64,
    pub(super) obstacles: &'a Obstacles,
    /// The holding manipulators, in grasp order.
    pub(super) held: &'a [usize],
    pub(super) ps: &'a PoseSet<'a>,
    /// Every member's start and goal grid chains (base first), in grasp order.
    pub(super) ends: Vec<[Vec<Point>; 2]>,
}

/// An arm of the group: member (grasp order) and arm (0-based).
pub(super) type Arm = (usize, usize);

/// What a walk's continuous form brings too close.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Near {
    /// Two arms (the later member's first).
    Arms(Arm, Arm),
    /// An arm and the work-piece.
    Workpiece(Arm),
    /// An arm and an obstacle (by name).
    Obstacle(Arm, String),
    /// The hinge at an arm's lower end past its range (the gap: minus how far, radians).
    Range(Arm),
}

/// Where the continuous form of a walk falls short.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct GroupContact {
    pub(super) step: usize,
    pub(super) near: Near,
    /// The gap (metres; negative: overlap).
    pub(super) gap: f64,
}

/// Why the group got no arm-apart walk.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum GroupRefused {
    /// The following found no walk on the grid (at the narrowest gap); blockers are codes:
    /// an arm's scene-wide index, [`Scene::total_arms`] for the work-piece and one more for a
    /// joint's range.
    Stuck(CoopStuck),
    /// Every walk found fell short in the continuous plan (the last one's closest approach).
    Continuous(GroupContact),
    /// The search of every member at once found no walk; `exhausted` where it ran out of
    /// states (not at a limit): no walk passes the rung's test.
    AllAtOnce { exhausted: bool },
}

/// The group's geometry: arms, pairs that may collide, the work-piece's shapes.
pub(super) struct Group<'a> {
    pub(super) inp: &'a GroupInputs<'a>,
    /// Per member: arm radii.
    radii: Vec<Vec<f64>>,
    /// Work-piece geoms as parry shapes in the body's frame, with their index.
    shapes: Vec<(usize, SharedShape, Isometry3<f64>)>,
    /// Per work-piece geom, its bounding sphere: centre in the body's frame, radius.
    spheres: Vec<(Point3<f64>, f64)>,
    /// Per member: its limited hinges, if any.
    ranges: Vec<Option<HingeRanges>>,
}

/// The bounding sphere of the parry shape `s` at pose `iso`: centre, radius (infinite for a
/// half-space).
fn bounding_sphere(s: &SharedShape, iso: &Isometry3<f64>) -> (Point3<f64>, f64) {
    let b = s.compute_local_bounding_sphere();
    (iso * b.center, b.radius)
}

/// Whether a geom inside the sphere of centre `c` and radius `r` may come nearer than
/// `below` to the axis `a`-`b`: the distance to the centre less the radius bounds the geom's
/// distance from below.
fn may_be_below(
    c: &Vector3<f64>,
    r: f64,
    (a, b): (&Vector3<f64>, &Vector3<f64>),
    below: f64,
) -> bool {
    axis_distance(c, c, a, b) - r < below + contact::SLACK
}

/// The grid gaps asked of one rung: per member its own pairs, per arm the earlier members'
/// arms and the work-piece.
pub(super) struct Needs {
    /// The rung's scale of the clearance margin (the room asked of joint ranges).
    scale: f64,
    own: Vec<SelfApart>,
    /// `cross[m][k]`: `(member, arm, axis distance needed)` of the other members.
    cross: Vec<Vec<Vec<(usize, usize, f64)>>>,
    /// `wp[m][k]`: the work-piece geoms arm `k` of member `m` keeps from, and how far.
    wp: Vec<Vec<Option<WpNeed>>>,
    /// `range_room[m][k]`: radians more asked of the range of the hinge at the lower end of
    /// arm `k` of member `m`, where the continuous plan took it past (see [`rungs`]).
    range_room: Vec<Vec<f64>>,
}

/// The work-piece geoms an arm keeps from, and the distance from their surface its axis needs.
type WpNeed = (Vec<usize>, f64);

impl<'a> Group<'a> {
    fn new(inp: &'a GroupInputs<'a>) -> Group<'a> {
        let radii = (inp.held.iter())
            .map(|&mi| {
                inp.scene.manipulators[mi]
                    .arms
                    .iter()
                    .map(|a| a.radius)
                    .collect()
            })
            .collect();
        let shapes: Vec<(usize, SharedShape, Isometry3<f64>)> =
            (inp.ps.workpiece.geoms.iter().enumerate())
                .map(|(g, geom)| {
                    let (s, iso) = to_parry(&geom.shape, &geom.local);
                    (g, s, iso)
                })
                .collect();
        let ranges = (inp.held.iter())
            .map(|&mi| HingeRanges::new(&inp.scene.manipulators[mi]))
            .collect();
        let spheres = (shapes.iter())
            .map(|(_, s, iso)| bounding_sphere(s, iso))
            .collect();
        Group {
            inp,
            radii,
            shapes,
            spheres,
            ranges,
        }
    }

    /// The scene-wide index of an arm.
    fn global(&self, (m, k): Arm) -> usize {
        self.inp.scene.arm_index(self.inp.held[m], k)
    }

    /// Every member's joint positions (base first) in qpos `q`.
    fn joints_at(&self, q: &[f64]) -> Vec<Vec<Vector3<f64>>> {
        (self.inp.held.iter())
            .map(|&mi| forward(&self.inp.scene.manipulators[mi], q).0)
            .collect()
    }

    fn touch(&self, a: Arm, b: Arm) -> bool {
        self.inp
            .scene
            .arm_contacts
            .may_touch(self.global(a), self.global(b))
    }

    /// The work-piece geoms arm `a` may collide with (never for a holding top arm).
    fn wp_geoms(&self, (m, k): Arm) -> Vec<usize> {
        if k + 1 == self.radii[m].len() {
            return Vec::new();
        }
        let contacts = &self.inp.scene.arm_contacts;
        (self.shapes.iter())
            .map(|s| s.0)
            .filter(|&g| contacts.may_touch_workpiece(self.global((m, k)), g))
            .collect()
    }

    /// Distance from the axis `a`-`b` to the work-piece geoms `geoms` at pose `iso`, exact
    /// where it is below `below`: a geom whose bounding sphere is farther than that is not
    /// measured (infinity where none is nearer).
    fn wp_distance(
        &self,
        iso: &Isometry3<f64>,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
        geoms: &[usize],
        below: f64,
    ) -> f64 {
        let seg = Segment::new(Point3::from(*a), Point3::from(*b));
        geoms
            .iter()
            .filter(|&&g| {
                let (c, r) = &self.spheres[g];
                may_be_below(&(iso * c).coords, *r, (a, b), below)
            })
            .map(|&g| {
                let (_, shape, local) = &self.shapes[g];
                query::distance(&Isometry3::identity(), &seg, &(iso * local), &**shape)
                    .unwrap_or(0.0)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Distance from point `p` to the work-piece geoms `geoms` at pose `iso`, of the geoms
    /// whose bounding sphere may come nearer than `below` (infinity where none does).
    fn wp_point_distance(
        &self,
        iso: &Isometry3<f64>,
        p: &Vector3<f64>,
        geoms: &[usize],
        below: f64,
    ) -> f64 {
        geoms
            .iter()
            .filter(|&&g| {
                let (c, r) = &self.spheres[g];
                ((iso * c).coords - p).norm() - r < below + contact::SLACK
            })
            .map(|&g| {
                let (_, shape, local) = &self.shapes[g];
                shape.distance_to_point(&(iso * local), &Point3::from(*p), true)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// The grid gaps of a rung with gap `gap`, each pair asking no more than it has at the
    /// start and goal grid configurations.
    pub(super) fn needs(&self, scale: f64) -> Needs {
        let gap = self.inp.arm_margin + scale * self.inp.margin;
        let (inp, grid) = (self.inp, self.inp.grid);
        let w = |c: &[Point], i: usize| grid.world(c[i]);
        let own = (0..inp.held.len())
            .map(|m| {
                let n = self.radii[m].len();
                let rev: Vec<f64> = self.radii[m].iter().rev().copied().collect();
                let ends: Vec<Vec<Point>> = (inp.ends[m].iter())
                    .map(|c| c.iter().rev().copied().collect())
                    .collect();
                SelfApart::new(&rev, |j, k| self.touch((m, n - 1 - j), (m, n - 1 - k)), gap)
                    .within(grid, &ends)
                    .with_room(ROOM * inp.margin)
                    .with_bends(grid, &ends[0], &ends[1])
            })
            .collect();
        let cross = (0..inp.held.len())
            .map(|m| {
                (0..self.radii[m].len())
                    .map(|k| {
                        let mut v = Vec::new();
                        for j in (0..inp.held.len()).filter(|&j| j != m) {
                            for kj in 0..self.radii[j].len() {
                                if !self.touch((m, k), (j, kj)) {
                                    continue;
                                }
                                let mut need = self.radii[m][k] + self.radii[j][kj] + gap;
                                for e in 0..2 {
                                    let (a, b) = (&inp.ends[m][e], &inp.ends[j][e]);
                                    let d = axis_distance(
                                        &w(a, k),
                                        &w(a, k + 1),
                                        &w(b, kj),
                                        &w(b, kj + 1),
                                    );
                                    need = need.min(d);
                                }
                                v.push((j, kj, need));
                            }
                        }
                        v
                    })
                    .collect()
            })
            .collect();
        let poses = [inp.ps.iso(inp.ps.start), inp.ps.iso(inp.ps.goal)];
        let wp = (0..inp.held.len())
            .map(|m| {
                (0..self.radii[m].len())
                    .map(|k| {
                        let geoms = self.wp_geoms((m, k));
                        if geoms.is_empty() {
                            return None;
                        }
                        let mut need = self.radii[m][k] + gap;
                        for (e, iso) in poses.iter().enumerate() {
                            let c = &inp.ends[m][e];
                            let (a, b) = (w(c, k), w(c, k + 1));
                            need = need.min(self.wp_distance(iso, &a, &b, &geoms, need));
                        }
                        Some((geoms, need))
                    })
                    .collect()
            })
            .collect();
        Needs {
            scale,
            own,
            cross,
            wp,
            range_room: self.radii.iter().map(|r| vec![0.0; r.len()]).collect(),
        }
    }

    /// Whether arm `k` of member `m`, along `d` (joint `k` to joint `k + 1`), leaves the hinges
    /// it settles inside their ranges: joint `k + 2`'s against the arm above (grid points of
    /// the joints above in `joints`, tip first), and joint 1's when it is the first arm. The
    /// ranges are shrunk by `scale` times two clearance margins over the arm's length (the
    /// projection to exact lengths turns an arm by about that much).
    fn in_ranges(
        &self,
        needs: &Needs,
        m: usize,
        k: usize,
        joints: &[Point],
        d: &Vector3<f64>,
    ) -> bool {
        let Some(r) = &self.ranges[m] else {
            return true;
        };
        let grid = self.inp.grid;
        let man = &self.inp.scene.manipulators[self.inp.held[m]];
        let shrink = |k: usize| {
            needs.scale * 2.0 * self.inp.margin / man.arms[k].length + needs.range_room[m][k]
        };
        let i = joints.len();
        if i >= 2 && r.limited(k + 1) {
            let up = grid.world(joints[i - 2]) - grid.world(joints[i - 1]);
            if !r.allows(k + 1, Some(d), &up, shrink(k + 1)) {
                return false;
            }
        }
        k > 0 || r.allows(0, None, d, shrink(0))
    }

    /// The grid test of member `m`'s `i`-th arm placed from the tip, lower end at `p`, the
    /// joints above at `joints` (tip first), at product step `step` (the walks of `done` at
    /// that step), the work-piece at `iso` and `progress` (0 to 1) of the way.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn test(
        &self,
        needs: &Needs,
        (iso, progress): (&Isometry3<f64>, f64),
        (m, i): (usize, usize),
        joints: &[Point],
        p: Point,
        step: usize,
        done: &[Option<Followed>],
    ) -> Result<usize, usize> {
        let grid = self.inp.grid;
        let n = self.radii[m].len();
        let k = n - i;
        let cost = needs.own[m]
            .below(grid, i, joints, p, progress, STEP)
            .map_err(|j| self.global((m, n - j)))?;
        let (a, b) = (grid.world(joints[i - 1]), grid.world(p));
        if !self.in_ranges(needs, m, k, joints, &(a - b)) {
            return Err(self.inp.scene.total_arms() + 1);
        }
        if let Some((geoms, need)) = &needs.wp[m][k]
            && self.wp_distance(iso, &a, &b, geoms, *need) < *need
        {
            return Err(self.inp.scene.total_arms());
        }
        // The next arm placed starts at `b` and must keep apart too: a necessary condition,
        // checked now so that this arm does not end where the next one has no way.
        let next = k.checked_sub(1);
        if let Some((geoms, need)) = next.and_then(|k1| needs.wp[m][k1].as_ref())
            && self.wp_point_distance(iso, &b, geoms, *need) < *need
        {
            return Err(self.inp.scene.total_arms());
        }
        let ahead = next.map_or(&[][..], |k1| &needs.cross[m][k1][..]);
        // This arm, and its far end (the next arm's start), with midpoint and half length.
        let (arm, end) = (((a + b) * 0.5, (b - a).norm() * 0.5), (b, 0.0));
        let pairs = (needs.cross[m][k].iter().map(|&e| (e, a, arm)))
            .chain(ahead.iter().map(|&e| (e, b, end)));
        // The steps of walk j at this product step (the last walk's, found once for its
        // pairs in a row).
        let mut steps = (usize::MAX, 0..0);
        for ((j, kj, need), from, (mid, half)) in pairs {
            let Some(f) = &done[j] else { continue };
            if steps.0 != j {
                let lo = f.origin.partition_point(|&o| o < step);
                steps = (j, lo..f.origin.partition_point(|&o| o <= step));
            }
            for q in &f.points[steps.1.clone()] {
                let (q0, q1) = (grid.world(q[kj]), grid.world(q[kj + 1]));
                // The midpoints' distance less the half lengths bounds the axes' distance
                // from below (with a nanometre for the rounding of either).
                let far = (mid - (q0 + q1) * 0.5).norm() - half - (q1 - q0).norm() * 0.5;
                if far > need + 1e-9 {
                    continue;
                }
                if axis_distance(&from, &b, &q0, &q1) < need {
                    return Err(self.global((j, kj)));
                }
            }
        }
        Ok(cost)
    }
}

impl Needs {
    /// Ask `extra` metres more of the pair the continuous plan brought too close (for a
    /// hinge past its range, `gap` radians: what it went past, negative).
    fn widen(&mut self, near: &Near, radii: &[Vec<f64>], extra: f64, gap: f64) {
        match *near {
            Near::Arms((m, k), (j, kj)) if m == j => {
                let n = radii[m].len();
                let (lo, hi) = (n - 1 - k.max(kj), n - 1 - k.min(kj));
                self.own[m].widen(lo, hi, extra);
            }
            Near::Arms((m, k), (j, kj)) => {
                for (m, k, j, kj) in [(m, k, j, kj), (j, kj, m, k)] {
                    if let Some(e) = self.cross[m][k].iter_mut().find(|e| (e.0, e.1) == (j, kj)) {
                        e.2 += extra;
                    }
                }
            }
            Near::Workpiece((m, k)) => {
                if let Some((_, need)) = &mut self.wp[m][k] {
                    *need += extra;
                }
            }
            Near::Obstacle(..) => {}
            // Radians, not metres: how far past its range the hinge went, and a little more.
            Near::Range((m, k)) => self.range_room[m][k] -= gap - RANGE_ROOM,
        }
    }
}

/// The continuous plan of a candidate walk's steps (shared by the walks tried side by side).
pub(super) type Continuous<'a> = dyn Fn(&[CoopStep]) -> Vec<Step> + Sync + 'a;

/// Radians asked of a hinge's range beyond how far the continuous plan took it past.
const RANGE_ROOM: f64 = 0.01;

/// How many times the following asks the product graph for another walk.
const REROUTES: usize = 16;

/// How many product nodes a search for another walk may expand.
pub(super) const REROUTE_CAP: usize = 2_000_000;

/// The orders in which the members follow: every order of up to three, else the grasp order
/// and its reverse.
fn orders(members: usize) -> Vec<Vec<usize>> {
    let id: Vec<usize> = (0..members).collect();
    if members > 3 {
        let rev = id.iter().rev().copied().collect();
        return vec![id, rev];
    }
    let mut all = vec![id];
    while let Some(next) = next_order(all.last().expect("one")) {
        all.push(next);
    }
    all
}

/// The next permutation in lexicographic order.
fn next_order(v: &[usize]) -> Option<Vec<usize>> {
    let mut v = v.to_vec();
    let i = (1..v.len()).rev().find(|&i| v[i - 1] < v[i])?;
    let j = (i..v.len()).rev().find(|&j| v[j] > v[i - 1])?;
    v.swap(i - 1, j);
    v[i..].reverse();
    Some(v)
}

/// Follow the product walk keeping the group's arms apart: the grid gaps of [`GRID_GAPS`] in
/// turn, each walk checked in its continuous form by `continuous` (the plan's steps of a
/// candidate walk). Where no grid gap gives a walk, the product graph is asked for other
/// walks ([`Follower::rounds`]: re-routes that avoid the poses where a walk got stuck, and
/// beside them a walk through roomy top nodes and its re-routes, then re-routes of the first
/// walk that avoid the product states there), up to [`REROUTES`] times a lane or round. The
/// first refusal is the one reported.
///
/// Where every round fails, the members are searched all at once ([`all_at_once`]).
pub(super) fn follow(
    inp: &GroupInputs,
    follower: &mut Follower,
    continuous: &Continuous,
) -> Result<Vec<CoopStep>, Refusal> {
    let group = Group::new(inp);
    let orders = orders(inp.held.len());
    let walk = std::sync::atomic::AtomicUsize::new(0);
    let first = match follower.rounds(REROUTES, REROUTE_CAP, |f| {
        let tried = ladder(&group, f, &orders, continuous);
        if let Err((_, step)) = &tried {
            let n = walk.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            debug(|| format!("held group, walk {n}: stuck at product step {step}"));
        }
        tried
    }) {
        Ok(steps) => return Ok(steps),
        Err(first) => first,
    };
    follower.restart();
    all_at_once(&group, follower, continuous).map_err(|exhausted| Refusal { first, exhausted })
}

/// The work-piece's pose at product step `step` of `isos`, and how far along it is (0 to 1).
pub(super) fn along(isos: &[Isometry3<f64>], step: usize) -> (&Isometry3<f64>, f64) {
    (&isos[step], step as f64 / (isos.len() - 1).max(1) as f64)
}

/// The product step of plan step `t` of `steps` (every product step moves the pose).
fn product_step(steps: &[CoopStep], t: usize) -> usize {
    steps[..=t]
        .windows(2)
        .filter(|w| w[0].pose != w[1].pose)
        .count()
}

/// The rungs of grid gaps for the follower's current walk, the narrowest first on the grid
/// alone (when even it leaves no way, no wider gap does, and the walk is given up at once).
/// The refusal comes with the product step where it happened.
fn ladder(
    group: &Group,
    follower: &Follower,
    orders: &[Vec<usize>],
    continuous: &Continuous,
) -> Result<Vec<CoopStep>, (GroupRefused, usize)> {
    let isos: Vec<Isometry3<f64>> = (follower.poses().iter())
        .map(|&w: &Pose| group.inp.ps.iso(w))
        .collect();
    let grid_walk = |needs: &Needs| -> Result<Vec<CoopStep>, (GroupRefused, usize)> {
        let test = |m: usize,
                    i: usize,
                    joints: &[Point],
                    p: Point,
                    step: usize,
                    done: &[Option<Followed>]| {
            group.test(needs, along(&isos, step), (m, i), joints, p, step, done)
        };
        // The orders on the pool, the first that passes (in order) taken: where a thread is
        // idle (the other lane has no walks left) it follows the next orders meanwhile. The
        // first order's refusal is the one reported, as in turn.
        let first = std::sync::Mutex::new(None);
        let firsts = crate::coop::FirstFollows::new(orders[0].len());
        let passed = orders.par_iter().enumerate().find_map_first(|(k, order)| {
            match follower.apart(&test, order, STATE_BUDGET, &firsts) {
                Ok(steps) => Some(steps),
                Err(stuck) => {
                    if k == 0 {
                        *first.lock().expect("not poisoned") = Some(stuck);
                    }
                    None
                }
            }
        });
        if let Some(steps) = passed {
            return Ok(steps);
        }
        let stuck = (first.into_inner().expect("not poisoned")).expect("the first order refused");
        let step = stuck.level.origin;
        Err((GroupRefused::Stuck(stuck), step))
    };
    rungs(group, continuous, &grid_walk).map_err(|(why, step, _)| (why, step))
}

/// A search for a walk that keeps a rung's grid gaps (see [`rungs`]): the steps, or the
/// refusal with the product step where it happened.
pub(super) type GridWalk<'a> = dyn Fn(&Needs) -> Result<Vec<CoopStep>, (GroupRefused, usize)> + 'a;

/// The rungs of grid gaps with `grid_walk` the search for a walk that keeps a rung's gaps:
/// the narrowest first on the grid alone (when even it leaves no way, no wider gap does, and
/// the walk is given up at once), then from the widest, each walk checked in its continuous
/// form and a pair that comes too close given a wider gap. The refusal comes with the
/// product step where it happened, and whether it was the narrowest rung's (then no walk
/// keeps even its gaps, as far as `grid_walk` knows).
pub(super) fn rungs(
    group: &Group,
    continuous: &Continuous,
    grid_walk: &GridWalk,
) -> Result<Vec<CoopStep>, (GroupRefused, usize, bool)> {
    let inp = group.inp;
    let narrowest = GRID_GAPS[GRID_GAPS.len() - 1];
    if let Err((why, step)) = grid_walk(&group.needs(narrowest)) {
        debug(|| format!("held group, narrowest rung: {why:?}"));
        return Err((why, step, true));
    }
    let mut last = None;
    for scale in GRID_GAPS {
        let mut needs = group.needs(scale);
        for _ in 0..=WIDENINGS {
            let steps = match grid_walk(&needs) {
                Ok(s) => s,
                Err(refused) => {
                    debug(|| format!("held group, rung {scale}: {refused:?}"));
                    last = Some(refused);
                    break;
                }
            };
            let plan = continuous(&steps);
            let Some(c) = first_contact(group, &plan).or_else(|| range_excess(group, &plan)) else {
                return Ok(steps);
            };
            debug(|| format!("held group, rung {scale}: {} steps, {c:?}", steps.len()));
            let step = product_step(&steps, c.step);
            let obstacle = matches!(c.near, Near::Obstacle(..));
            if !obstacle {
                needs.widen(
                    &c.near,
                    &group.radii,
                    inp.arm_margin - c.gap + 0.5 * inp.margin,
                    c.gap,
                );
            }
            last = Some((GroupRefused::Continuous(c), step));
            if obstacle {
                break;
            }
        }
    }
    let (why, step) = last.expect("at least one rung");
    Err((why, step, false))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::Shape;
    use rand::{Rng, SeedableRng};

    /// A work-piece geom skipped by the bounding-sphere test is never nearer than asked:
    /// every shape kind, random poses and axes, against parry's exact distance.
    #[test]
    fn a_geom_skipped_by_its_bounding_sphere_is_never_nearer_than_asked() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let shapes = [
            Shape::Box {
                half: Vector3::new(0.3, 0.1, 0.05),
            },
            Shape::Sphere { radius: 0.2 },
            Shape::Capsule {
                radius: 0.05,
                half_length: 0.3,
            },
            Shape::Cylinder {
                radius: 0.1,
                half_length: 0.2,
            },
            Shape::HalfSpace,
        ];
        let mut v = |s: f64| {
            Vector3::new(
                rng.random_range(-s..s),
                rng.random_range(-s..s),
                rng.random_range(-s..s),
            )
        };
        let (mut skipped, mut kept) = (0, 0);
        for shape in &shapes {
            for _ in 0..400 {
                let local = Isometry3::new(v(0.4), v(3.0));
                let (s, iso) = to_parry(shape, &local);
                let (c, r) = bounding_sphere(&s, &iso);
                let pose = Isometry3::new(v(0.5), v(3.0));
                let (a, b) = (v(1.0), v(1.0));
                let below = v(0.5).x.abs();
                let seg = Segment::new(Point3::from(a), Point3::from(b));
                let exact = query::distance(&Isometry3::identity(), &seg, &(pose * iso), &*s)
                    .expect("convex shapes");
                if may_be_below(&(pose * c).coords, r, (&a, &b), below) {
                    kept += 1;
                } else {
                    skipped += 1;
                    assert!(exact >= below, "{shape:?}: {exact} < {below}");
                }
            }
        }
        assert!(
            skipped > 200 && kept > 200,
            "both sides tried: {skipped} skipped, {kept} kept"
        );
    }

    /// Up to three members every order is tried once; more get the grasp order and its
    /// reverse.
    #[test]
    fn member_orders_are_every_permutation_up_to_three() {
        assert_eq!(orders(1), [vec![0]]);
        assert_eq!(orders(2), [vec![0, 1], vec![1, 0]]);
        let three = orders(3);
        assert_eq!(three.len(), 6);
        let mut sorted = three.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted, three, "distinct, in lexicographic order");
        assert_eq!(orders(4), [vec![0, 1, 2, 3], vec![3, 2, 1, 0]]);
    }
}
