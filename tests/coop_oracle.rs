//! Cooperative oracle agreement (DESIGN §4): on random small cooperative instances (2-3
//! planar manipulators of 1-3 arms, holding one point or a work-piece with 1, 4 or 8
//! orientations), the verdict of [`bfa::coop::solve`] equals exhaustive breadth-first search
//! over the joint discrete configuration space, and every path it returns is a valid walk
//! there (checked by [`bfa::coop::check_walk`] and by an independent check written here).
//! Seeded, reproducible.
//!
//! The oracle knows nothing of towers: a state is (pose, configuration of every manipulator);
//! a move goes to an equal or adjacent clear pose, every joint of every manipulator to an
//! equal or adjacent grid point, bases fixed, every attitude in its shell (checked here from
//! the arm length, not through `Shell::find`) and clear, every tip on its grasp point.
//!
//! The same search with an arm-arm rule on every state (issue 16) measures the held group's
//! arm-apart following (`coop::Follower`): `held_arm_apart_following_agrees_with_exhaustive_search`.

use std::collections::{HashMap, VecDeque};
use std::time::Instant;

use bfa::clearance::{AttitudeTable, Obstacles, distance_field};
use bfa::coop::{
    CoopNoPath, CoopStep, CoopVerdict, FirstFollows, Followed, Follower, Member, Pose, PoseSpace,
    TOGETHER_BUDGET, TOGETHER_FREE_BUDGET, check_walk, solve, solve_following,
};
use bfa::grid::{Grid, Point, Shell, add, sub};
use bfa::scene::{Obstacle, Shape};
use bfa::tower::ArmSpace;
use bfa::tower::ranged::Bends;
use nalgebra::{Isometry3, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

const CELL: f64 = 1.0;
const TOL: f64 = 0.5;
const LENGTHS: [f64; 3] = [1.0, 1.4, 2.0];
/// Instances whose joint state space (sum over clear poses of the product of every
/// manipulator's configurations with the tip on its grasp point) exceeds this are skipped.
const STATE_CAP: usize = 150_000;
const BUDGET: u64 = 1 << 30;

struct Arm {
    length: f64,
    radius: f64,
    shell: Shell,
    table: AttitudeTable,
}

struct Manip {
    base: Point,
    arms: Vec<Arm>,
}

struct Instance {
    grid: Grid,
    manips: Vec<Manip>,
    orientations: usize,
    cyclic: bool,
    grasp: Vec<Vec<Point>>,
    /// Clearance of the work-piece, by pose key `grid.index(point) * K + orientation`.
    pose_clear: Vec<bool>,
    start_pose: Pose,
    goal_pose: Pose,
    start: Vec<Vec<Point>>,
    goal: Vec<Vec<Point>>,
}

impl Instance {
    fn pose_key(&self, w: Pose) -> usize {
        self.grid.index(w.point) * self.orientations + w.orientation
    }

    fn clear(&self, w: Pose) -> bool {
        self.grid.contains(w.point)
            && w.orientation < self.orientations
            && self.pose_clear[self.pose_key(w)]
    }

    fn grasp_point(&self, w: Pose, m: usize) -> Point {
        add(w.point, self.grasp[w.orientation][m])
    }

    fn members(&self, start: &[Vec<Point>], goal: &[Vec<Point>]) -> Vec<Member<'_>> {
        self.manips
            .iter()
            .enumerate()
            .map(|(m, man)| Member {
                arms: man
                    .arms
                    .iter()
                    .map(|a| ArmSpace {
                        shell: &a.shell,
                        table: &a.table,
                    })
                    .collect(),
                start: start[m].clone(),
                goal: goal[m].clone(),
                bends: None,
            })
            .collect()
    }

    /// Run BFA on the instance.
    fn solve(&self) -> CoopVerdict {
        self.with_poses(|poses| {
            let members = self.members(&self.start, &self.goal);
            solve(&self.grid, members, poses, BUDGET, || {})
                .expect("small instance fits the budget")
                .0
        })
    }

    /// `f` of the instance's pose space.
    fn with_poses<R>(&self, f: impl FnOnce(&PoseSpace) -> R) -> R {
        let clear = |w: Pose| self.clear(w);
        let poses = PoseSpace {
            orientations: self.orientations,
            cyclic: self.cyclic,
            grasp: self.grasp.clone(),
            clear: &clear,
            start: self.start_pose,
            goal: self.goal_pose,
        };
        f(&poses)
    }

    /// bfa's own walk check.
    fn bfa_check(&self, path: &[CoopStep]) -> Result<(), String> {
        let members = self.members(&self.start, &self.goal);
        self.with_poses(|poses| {
            check_walk(&self.grid, &members, poses, path).map_err(|e| e.to_string())
        })
    }

    /// Whether arm `arm` of a manipulator can lie from `x` to `y`: both on the grid, length
    /// within the tolerance (computed here), attitude clear in the arm's table.
    fn attitude_ok(&self, arm: &Arm, x: Point, y: Point) -> bool {
        let g = &self.grid;
        if !g.contains(x) || !g.contains(y) {
            return false;
        }
        let d = sub(y, x);
        let n = ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64).sqrt() * CELL;
        if (n - arm.length).abs() > TOL {
            return false;
        }
        let k = arm
            .shell
            .find(d)
            .unwrap_or_else(|| panic!("offset {d:?} of length {n} missing from the shell"));
        arm.table.clear(g.index(x), k)
    }

    fn config_ok(&self, m: usize, c: &[Point]) -> bool {
        let man = &self.manips[m];
        c.len() == man.arms.len() + 1
            && c[0] == man.base
            && man
                .arms
                .iter()
                .enumerate()
                .all(|(k, a)| self.attitude_ok(a, c[k], c[k + 1]))
    }

    fn poses_adjacent(&self, a: Pose, b: Pose) -> bool {
        let dp = sub(a.point, b.point);
        if dp.iter().any(|v| v.abs() > 1) {
            return false;
        }
        let k = self.orientations;
        let (x, y) = (a.orientation, b.orientation);
        x == y
            || x.abs_diff(y) == 1
            || (self.cyclic && k > 1 && ((x == 0 && y == k - 1) || (y == 0 && x == k - 1)))
    }

    /// Independent walk check: same rules as the oracle's moves.
    fn own_check(&self, path: &[CoopStep]) -> Result<(), String> {
        let (Some(first), Some(last)) = (path.first(), path.last()) else {
            return Err("empty path".into());
        };
        if first.pose != self.start_pose || first.joints != self.start {
            return Err("first step is not the start".into());
        }
        if last.pose != self.goal_pose || last.joints != self.goal {
            return Err("last step is not the goal".into());
        }
        for (t, s) in path.iter().enumerate() {
            if !self.clear(s.pose) {
                return Err(format!("step {t}: pose {:?} not clear", s.pose));
            }
            if s.joints.len() != self.manips.len() {
                return Err(format!("step {t}: wrong number of manipulators"));
            }
            for (m, c) in s.joints.iter().enumerate() {
                if !self.config_ok(m, c) {
                    return Err(format!("step {t}: manipulator {m} config {c:?} invalid"));
                }
                if *c.last().unwrap() != self.grasp_point(s.pose, m) {
                    return Err(format!("step {t}: manipulator {m} tip off its grasp point"));
                }
            }
            if t > 0 {
                let p = &path[t - 1];
                if !self.poses_adjacent(p.pose, s.pose) {
                    return Err(format!("step {t}: pose {:?} -> {:?}", p.pose, s.pose));
                }
                for (m, (a, b)) in p.joints.iter().zip(&s.joints).enumerate() {
                    for (j, (x, y)) in a.iter().zip(b).enumerate() {
                        if sub(*x, *y).iter().any(|v| v.abs() > 1) {
                            return Err(format!("step {t}: manipulator {m} joint {j} jumps"));
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// Every valid configuration of one manipulator, grouped by tip, with one-move adjacency.
struct Configs {
    all: Vec<Vec<Point>>,
    /// Configurations with the tip at grid index `i`.
    by_tip: Vec<Vec<u32>>,
    /// Position of every configuration in its `by_tip` list.
    pos_in_tip: Vec<u32>,
    /// Grid index of every configuration's tip.
    tip: Vec<u32>,
    /// Configurations one move away (itself included).
    adj: Vec<Vec<u32>>,
}

const MOVES: [Point; 9] = [
    [0, 0, 0],
    [-1, -1, 0],
    [0, -1, 0],
    [1, -1, 0],
    [-1, 0, 0],
    [1, 0, 0],
    [-1, 1, 0],
    [0, 1, 0],
    [1, 1, 0],
];

fn enumerate_configs(inst: &Instance, m: usize) -> Configs {
    let man = &inst.manips[m];
    let g = &inst.grid;
    // All chains from the base (planar, offsets up to 3 cells: lengths are at most 2.5).
    let mut all: Vec<Vec<Point>> = vec![vec![man.base]];
    for arm in &man.arms {
        let mut next = Vec::new();
        for c in &all {
            let x = *c.last().unwrap();
            for dy in -3..=3 {
                for dx in -3..=3 {
                    let y = add(x, [dx, dy, 0]);
                    if inst.attitude_ok(arm, x, y) {
                        let mut c2 = c.clone();
                        c2.push(y);
                        next.push(c2);
                    }
                }
            }
        }
        all = next;
    }
    let index: HashMap<Vec<Point>, u32> = all
        .iter()
        .enumerate()
        .map(|(i, c)| (c.clone(), i as u32))
        .collect();
    let mut by_tip = vec![Vec::new(); g.len()];
    let mut pos_in_tip = Vec::with_capacity(all.len());
    let mut tip = Vec::with_capacity(all.len());
    for (i, c) in all.iter().enumerate() {
        let t = g.index(*c.last().unwrap());
        pos_in_tip.push(by_tip[t].len() as u32);
        by_tip[t].push(i as u32);
        tip.push(t as u32);
    }
    // Adjacency: every joint moves to an equal or adjacent point, the chain stays valid.
    fn rec(
        inst: &Instance,
        man: &Manip,
        c: &[Point],
        next: &mut Vec<Point>,
        index: &HashMap<Vec<Point>, u32>,
        out: &mut Vec<u32>,
    ) {
        let k = next.len();
        if k == c.len() {
            out.push(*index.get(next).expect("valid chain enumerated"));
            return;
        }
        for e in MOVES {
            let q = add(c[k], e);
            if !inst.attitude_ok(&man.arms[k - 1], next[k - 1], q) {
                continue;
            }
            next.push(q);
            rec(inst, man, c, next, index, out);
            next.pop();
        }
    }
    let adj = all
        .iter()
        .map(|c| {
            let mut out = Vec::new();
            let mut next = vec![c[0]];
            rec(inst, man, c, &mut next, &index, &mut out);
            out.sort_unstable();
            out
        })
        .collect();
    Configs {
        all,
        by_tip,
        pos_in_tip,
        tip,
        adj,
    }
}

/// Exhaustive breadth-first search over (pose, configurations). `None` when the state space
/// exceeds [`STATE_CAP`].
fn exhaustive(inst: &Instance, cfgs: &[Configs]) -> Option<bool> {
    exhaustive_where(inst, cfgs, &|_| true)
}

/// [`exhaustive`] over the states whose configurations pass `ok` (every manipulator's joints,
/// base first).
fn exhaustive_where(
    inst: &Instance,
    cfgs: &[Configs],
    ok: &dyn Fn(&[&[Point]]) -> bool,
) -> Option<bool> {
    let g = &inst.grid;
    let k = inst.orientations;
    let mm = cfgs.len();
    let npose = g.len() * k;
    let pose_of = |key: usize| Pose {
        point: g.point(key / k),
        orientation: key % k,
    };
    // Per pose: the configuration list of every manipulator (empty if none / not clear).
    let mut lists: Vec<Option<Vec<&[u32]>>> = Vec::with_capacity(npose);
    let mut offset = vec![0usize; npose + 1];
    for key in 0..npose {
        let w = pose_of(key);
        let mut count = 0usize;
        let mut l = None;
        if inst.clear(w) {
            let ls: Option<Vec<&[u32]>> = (0..mm)
                .map(|m| {
                    let p = inst.grasp_point(w, m);
                    g.contains(p).then(|| cfgs[m].by_tip[g.index(p)].as_slice())
                })
                .collect();
            if let Some(ls) = ls {
                count = ls.iter().map(|v| v.len()).product();
                if count > 0 {
                    l = Some(ls);
                }
            }
        }
        offset[key + 1] = offset[key] + count;
        if offset[key + 1] > STATE_CAP {
            return None;
        }
        lists.push(l);
    }
    let total = offset[npose];
    let encode = |key: usize, pos: &[u32]| -> usize {
        let ls = lists[key].as_ref().expect("pose has states");
        let mut id = 0usize;
        for m in 0..mm {
            id = id * ls[m].len() + pos[m] as usize;
        }
        offset[key] + id
    };
    let state_of = |w: Pose, configs: &[Vec<Point>]| -> Option<usize> {
        if !inst.clear(w) {
            return None;
        }
        let key = inst.pose_key(w);
        lists[key].as_ref()?;
        let mut pos = Vec::with_capacity(mm);
        for (m, c) in configs.iter().enumerate() {
            let i = cfgs[m].all.iter().position(|x| x == c)?;
            if cfgs[m].tip[i] as usize != g.index(inst.grasp_point(w, m)) {
                return None;
            }
            pos.push(cfgs[m].pos_in_tip[i]);
        }
        Some(encode(key, &pos))
    };
    let (Some(s), Some(t)) = (
        state_of(inst.start_pose, &inst.start),
        state_of(inst.goal_pose, &inst.goal),
    ) else {
        return Some(false);
    };
    let starts_ok = |c: &[Vec<Point>]| ok(&c.iter().map(Vec::as_slice).collect::<Vec<_>>());
    if !starts_ok(&inst.start) || !starts_ok(&inst.goal) {
        return Some(false);
    }
    if s == t {
        return Some(true);
    }
    // Adjacent poses of every pose (itself included).
    let pose_nbrs = |w: Pose| -> Vec<usize> {
        let mut v = Vec::new();
        for o in 0..k {
            for e in MOVES {
                let w2 = Pose {
                    point: add(w.point, e),
                    orientation: o,
                };
                if g.contains(w2.point)
                    && inst.poses_adjacent(w, w2)
                    && lists[inst.pose_key(w2)].is_some()
                {
                    v.push(inst.pose_key(w2));
                }
            }
        }
        v
    };
    let mut seen = vec![false; total];
    seen[s] = true;
    let mut queue = VecDeque::from([(s, pose_of_state(&offset, s))]);
    let mut cur = vec![0u32; mm];
    let mut cands: Vec<Vec<u32>> = vec![Vec::new(); mm];
    while let Some((id, key)) = queue.pop_front() {
        let ls = lists[key].as_ref().unwrap();
        // Decode the configurations.
        let mut rest = id - offset[key];
        for m in (0..mm).rev() {
            let n = ls[m].len();
            cur[m] = ls[m][rest % n];
            rest /= n;
        }
        let w = pose_of(key);
        'pose: for key2 in pose_nbrs(w) {
            let w2 = pose_of(key2);
            for m in 0..mm {
                let tip2 = g.index(inst.grasp_point(w2, m)) as u32;
                cands[m].clear();
                cands[m].extend(
                    cfgs[m].adj[cur[m] as usize]
                        .iter()
                        .filter(|&&c| cfgs[m].tip[c as usize] == tip2)
                        .map(|&c| cfgs[m].pos_in_tip[c as usize]),
                );
                if cands[m].is_empty() {
                    continue 'pose;
                }
            }
            // Cartesian product of the candidates.
            let ls2 = lists[key2].as_ref().expect("adjacent pose has states");
            let mut idx = vec![0usize; mm];
            loop {
                let pos: Vec<u32> = (0..mm).map(|m| cands[m][idx[m]]).collect();
                let id2 = encode(key2, &pos);
                let configs: Vec<&[Point]> = (0..mm)
                    .map(|m| cfgs[m].all[ls2[m][pos[m] as usize] as usize].as_slice())
                    .collect();
                if !seen[id2] && ok(&configs) {
                    if id2 == t {
                        return Some(true);
                    }
                    seen[id2] = true;
                    queue.push_back((id2, key2));
                }
                let mut m = mm;
                loop {
                    if m == 0 {
                        continue 'pose;
                    }
                    m -= 1;
                    idx[m] += 1;
                    if idx[m] < cands[m].len() {
                        break;
                    }
                    idx[m] = 0;
                }
            }
        }
    }
    Some(false)
}

fn pose_of_state(offset: &[usize], id: usize) -> usize {
    offset.partition_point(|&o| o <= id) - 1
}

fn boxed(name: &str, cx: f64, cy: f64, hx: f64, hy: f64) -> Obstacle {
    Obstacle {
        name: name.into(),
        shape: Shape::Box {
            half: Vector3::new(hx, hy, 1.0),
        },
        pose: Isometry3::translation(cx, cy, 0.0),
    }
}

fn rotate_round(v: [f64; 2], angle: f64) -> Point {
    let (s, c) = angle.sin_cos();
    [
        (v[0] * c - v[1] * s).round() as i32,
        (v[0] * s + v[1] * c).round() as i32,
        0,
    ]
}

/// Grasp offsets of a work-piece: `(K, cyclic, grasp[o][m])`, every orientation step moving no
/// grasp point more than one cell (draws that fail that are retried).
fn random_workpiece(rng: &mut StdRng, mm: usize) -> (usize, bool, Vec<Vec<Point>>) {
    let k = [1, 4, 8][rng.random_range(0..3)];
    let cyclic = k == 1 || rng.random_bool(0.7);
    loop {
        // A quarter turn moves a grasp point farther than one cell unless it is close to the
        // reference point.
        let halves: &[f64] = if k == 4 { &[1.0] } else { &[1.0, 1.5, 2.0] };
        let pick = |rng: &mut StdRng| halves[rng.random_range(0..halves.len())];
        let h = pick(rng);
        let mut cont: Vec<[f64; 2]> = if rng.random_bool(0.3) {
            let a = [0.0, 1.0][rng.random_range(0..2)];
            vec![[-a, 0.0], [h, 0.0]]
        } else {
            vec![[-h, 0.0], [h, 0.0]]
        };
        if mm == 3 {
            cont.push([0.0, pick(rng)]);
        }
        let phi = if rng.random_bool(0.5) {
            0.0
        } else {
            rng.random_range(0.0..std::f64::consts::TAU)
        };
        let grasp: Vec<Vec<Point>> = (0..k)
            .map(|o| {
                let a = phi + std::f64::consts::TAU * o as f64 / k as f64;
                cont.iter().map(|v| rotate_round(*v, a)).collect()
            })
            .collect();
        let steps = if cyclic { k } else { k - 1 };
        let small = (0..steps).all(|o| {
            let o2 = (o + 1) % k;
            (0..mm).all(|m| sub(grasp[o][m], grasp[o2][m]).iter().all(|v| v.abs() <= 1))
        });
        if small {
            return (k, cyclic, grasp);
        }
    }
}

/// Cheap deterministic hash for the random forbidden sets.
fn hash(seed: u64, a: u64) -> u64 {
    let mut x = seed ^ a.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    x ^= x >> 33;
    x = x.wrapping_mul(0xff51_afd7_ed55_8ccd);
    x ^= x >> 33;
    x = x.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
    x ^ (x >> 33)
}

fn random_instance(rng: &mut StdRng, workpiece: bool) -> Option<(Instance, Vec<Configs>)> {
    let dims = [rng.random_range(6..=9), rng.random_range(6..=9), 1];
    let grid = Grid {
        origin: Vector3::zeros(),
        cell: CELL,
        dims,
    };
    let mut obstacles = Vec::new();
    let mut wall_x = None;
    if rng.random_bool(0.6) {
        // A wall across the grid with a window of random size (possibly none).
        let wx = rng.random_range(1.5..dims[0] as f64 - 1.5);
        wall_x = Some(wx);
        let thick = rng.random_range(0.1..1.2);
        let gap = if rng.random_bool(0.25) {
            0.0
        } else {
            rng.random_range(0.3..2.5)
        };
        let gy = rng.random_range(0.0..dims[1] as f64);
        let (ylo, yhi) = (-1.0, dims[1] as f64 + 1.0);
        for (name, a, b) in [
            ("wall_lo", ylo, gy - gap / 2.0),
            ("wall_hi", gy + gap / 2.0, yhi),
        ] {
            if b > a {
                obstacles.push(boxed(name, wx, (a + b) / 2.0, thick / 2.0, (b - a) / 2.0));
            }
        }
    }
    for i in 0..rng.random_range(0..=4) {
        obstacles.push(boxed(
            &format!("box{i}"),
            rng.random_range(0.0..dims[0] as f64),
            rng.random_range(0.0..dims[1] as f64),
            rng.random_range(0.15..0.8),
            rng.random_range(0.15..0.8),
        ));
    }
    let obs = Obstacles::new(&obstacles);
    let field = distance_field(&grid, &obs);
    let mm = if rng.random_bool(0.4) { 3 } else { 2 };
    let max_arms = if mm == 3 && rng.random_bool(0.7) {
        2
    } else {
        3
    };
    // Bases: free grid points near each other (so the manipulators share a workspace).
    let free = |p: Point| grid.contains(p) && obs.point_distance(&grid.world(p)) > 0.3;
    let first = [
        rng.random_range(0..dims[0]),
        rng.random_range(0..dims[1]),
        0,
    ];
    if !free(first) {
        return None;
    }
    let mut manips = Vec::new();
    for m in 0..mm {
        let base = if m == 0 {
            first
        } else {
            let spread = rng.random_range(1..=3);
            let p = add(
                first,
                [
                    rng.random_range(-spread..=spread),
                    rng.random_range(-spread..=spread),
                    0,
                ],
            );
            if !free(p) {
                return None;
            }
            p
        };
        let narms = rng.random_range(1..=max_arms);
        let mut arms = Vec::new();
        for _ in 0..narms {
            let length = LENGTHS[rng.random_range(0..LENGTHS.len())];
            let shell = Shell::new(length, CELL, TOL, 2);
            let radius = rng.random_range(0.05..0.25);
            let table = AttitudeTable::build(&grid, &shell, radius, &obs, &field);
            arms.push(Arm {
                length,
                radius,
                shell,
                table,
            });
        }
        manips.push(Manip { base, arms });
    }
    let (orientations, cyclic, grasp) = if workpiece {
        random_workpiece(rng, mm)
    } else {
        (1, true, vec![vec![[0, 0, 0]; mm]])
    };
    // Work-piece clearance: a plain function of the pose, tabulated.
    let seed: u64 = rng.random();
    let npose = grid.len() * orientations;
    let pose_clear: Vec<bool> = if workpiece {
        let radius = rng.random_range(0.05..0.2);
        let forbid = if rng.random_bool(0.5) {
            0.0
        } else {
            rng.random_range(0.02..0.15)
        };
        (0..npose)
            .map(|key| {
                let point = grid.point(key / orientations);
                let gs: Vec<Point> = grasp[key % orientations]
                    .iter()
                    .map(|d| add(point, *d))
                    .collect();
                // The work-piece is the polyline through its grasp points (and the reference
                // point): clear of every obstacle by `radius`, and not randomly forbidden.
                let mut pts = vec![point];
                pts.extend(gs);
                let hit = pts.windows(2).any(|s| {
                    obs.capsule_blocker(&grid.world(s[0]), &grid.world(s[1]), radius)
                        .is_some()
                });
                let r = (hash(seed, key as u64) % 10_000) as f64 / 10_000.0;
                !hit && r >= forbid
            })
            .collect()
    } else {
        match rng.random_range(0..3) {
            0 => vec![true; npose],
            1 => {
                let forbid = rng.random_range(0.05..0.3);
                (0..npose)
                    .map(|key| (hash(seed, key as u64) % 10_000) as f64 / 10_000.0 >= forbid)
                    .collect()
            }
            _ => {
                // A column of forbidden points with a window of 0-2 points.
                let cx = rng.random_range(1..dims[0] - 1);
                let wy = rng.random_range(0..dims[1]);
                let ww = rng.random_range(0..=2);
                (0..npose)
                    .map(|key| {
                        let p = grid.point(key);
                        p[0] != cx || (p[1] >= wy && p[1] < wy + ww)
                    })
                    .collect()
            }
        }
    };
    let mut inst = Instance {
        grid,
        manips,
        orientations,
        cyclic,
        grasp,
        pose_clear,
        start_pose: Pose {
            point: [0, 0, 0],
            orientation: 0,
        },
        goal_pose: Pose {
            point: [0, 0, 0],
            orientation: 0,
        },
        start: Vec::new(),
        goal: Vec::new(),
    };
    let cfgs: Vec<Configs> = (0..mm).map(|m| enumerate_configs(&inst, m)).collect();
    // Candidate poses: clear, every manipulator has a configuration with its tip there.
    let cands: Vec<Pose> = (0..npose)
        .map(|key| Pose {
            point: inst.grid.point(key / orientations),
            orientation: key % orientations,
        })
        .filter(|&w| {
            inst.clear(w)
                && (0..mm).all(|m| {
                    let p = inst.grasp_point(w, m);
                    inst.grid.contains(p) && !cfgs[m].by_tip[inst.grid.index(p)].is_empty()
                })
        })
        .collect();
    if cands.is_empty() {
        return None;
    }
    let side = |w: &Pose| wall_x.map(|x| (w.point[0] as f64) < x);
    inst.start_pose = cands[rng.random_range(0..cands.len())];
    // Mostly a goal pose elsewhere, often on the other side of the wall.
    let moved: Vec<Pose> = cands
        .iter()
        .copied()
        .filter(|w| *w != inst.start_pose)
        .collect();
    let other: Vec<Pose> = moved
        .iter()
        .copied()
        .filter(|w| side(w) != side(&inst.start_pose))
        .collect();
    inst.goal_pose = if !other.is_empty() && rng.random_bool(0.5) {
        other[rng.random_range(0..other.len())]
    } else if rng.random_bool(0.03) {
        // Now and then a goal pose where the work-piece is not clear (the oracle: no state).
        let blocked: Vec<Pose> = (0..npose)
            .map(|key| Pose {
                point: inst.grid.point(key / orientations),
                orientation: key % orientations,
            })
            .filter(|&w| {
                !inst.clear(w)
                    && (0..mm).all(|m| {
                        let p = inst.grasp_point(w, m);
                        inst.grid.contains(p) && !cfgs[m].by_tip[inst.grid.index(p)].is_empty()
                    })
            })
            .collect();
        if blocked.is_empty() {
            return None;
        }
        blocked[rng.random_range(0..blocked.len())]
    } else if !moved.is_empty() && rng.random_bool(0.9) {
        moved[rng.random_range(0..moved.len())]
    } else {
        cands[rng.random_range(0..cands.len())]
    };
    let pick = |rng: &mut StdRng, w: Pose| -> Vec<Vec<Point>> {
        (0..mm)
            .map(|m| {
                let list = &cfgs[m].by_tip[inst.grid.index(inst.grasp_point(w, m))];
                cfgs[m].all[list[rng.random_range(0..list.len())] as usize].clone()
            })
            .collect()
    };
    let start = pick(rng, inst.start_pose);
    let goal = pick(rng, inst.goal_pose);
    inst.start = start;
    inst.goal = goal;
    Some((inst, cfgs))
}

#[derive(Default, Debug)]
struct Counts {
    feasible: usize,
    infeasible: usize,
    skipped: usize,
    /// Feasible instances whose path turns the work-piece.
    turning: usize,
    /// Longest path (steps).
    max_len: usize,
    reasons: HashMap<&'static str, usize>,
}

fn reason_name(r: &CoopNoPath) -> &'static str {
    match r {
        CoopNoPath::StartInvalid { .. } => "start invalid",
        CoopNoPath::GoalInvalid { .. } => "goal invalid",
        CoopNoPath::WorkpieceStart => "work-piece start",
        CoopNoPath::WorkpieceGoal => "work-piece goal",
        CoopNoPath::Disconnected { .. } => "disconnected",
    }
}

/// Check instances of one kind until at least `want_total` were checked, with at least
/// `want_feasible` feasible and `want_infeasible` infeasible ones.
fn run(
    seed: u64,
    workpiece: bool,
    want_total: usize,
    want_feasible: usize,
    want_infeasible: usize,
) -> Counts {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut c = Counts::default();
    let mut attempts = 0;
    while c.feasible + c.infeasible < want_total
        || c.feasible < want_feasible
        || c.infeasible < want_infeasible
    {
        attempts += 1;
        assert!(
            attempts < 50_000,
            "generator too lopsided (seed {seed:#x}): {c:?}"
        );
        let Some((inst, cfgs)) = random_instance(&mut rng, workpiece) else {
            continue;
        };
        let Some(truth) = exhaustive(&inst, &cfgs) else {
            c.skipped += 1;
            continue;
        };
        let n = c.feasible + c.infeasible + c.skipped;
        match inst.solve() {
            CoopVerdict::Path(path) => {
                c.max_len = c.max_len.max(path.len());
                if path
                    .windows(2)
                    .any(|w| w[0].pose.orientation != w[1].pose.orientation)
                {
                    c.turning += 1;
                }
                assert!(
                    truth,
                    "seed {seed:#x}, attempt {attempts}, instance {n}: BFA found a path, \
                     exhaustive search none"
                );
                inst.bfa_check(&path).unwrap_or_else(|e| {
                    panic!("seed {seed:#x}, attempt {attempts}: check_walk rejects BFA's path: {e}")
                });
                inst.own_check(&path).unwrap_or_else(|e| {
                    panic!("seed {seed:#x}, attempt {attempts}: own check rejects BFA's path: {e}")
                });
                c.feasible += 1;
            }
            CoopVerdict::NoPath(reason) => {
                assert!(
                    !truth,
                    "seed {seed:#x}, attempt {attempts}, instance {n}: BFA says no path \
                     ({reason:?}), exhaustive search found one"
                );
                *c.reasons.entry(reason_name(&reason)).or_default() += 1;
                c.infeasible += 1;
            }
        }
    }
    c
}

fn report(kind: &str, c: &Counts, secs: f64) {
    let mut reasons: Vec<_> = c.reasons.iter().collect();
    reasons.sort();
    eprintln!(
        "coop oracle, {kind}: {} instances, {} feasible ({} turning the work-piece, longest \
         path {} steps), {} infeasible {reasons:?}, {} skipped (state space > {STATE_CAP}), \
         {secs:.1} s",
        c.feasible + c.infeasible,
        c.feasible,
        c.turning,
        c.max_len,
        c.infeasible,
        c.skipped,
    );
}

#[test]
fn coop_verdict_matches_exhaustive_search_holding_one_point() {
    let t = Instant::now();
    let c = run(0xc00b_0001_u64, false, 500, 200, 80);
    report("same point", &c, t.elapsed().as_secs_f64());
    assert!(c.feasible + c.infeasible >= 500 && c.skipped < c.feasible + c.infeasible);
}

#[test]
fn coop_verdict_matches_exhaustive_search_holding_a_work_piece() {
    let t = Instant::now();
    let c = run(0xc00b_0002_u64, true, 500, 200, 80);
    report("work-piece", &c, t.elapsed().as_secs_f64());
    assert!(c.feasible + c.infeasible >= 500 && c.skipped < c.feasible + c.infeasible);
    assert!(c.turning >= 20, "too few paths turn the work-piece: {c:?}");
}

/// Two 3-arm manipulators left of a wall carry one point through its window to the right
/// side; with the window closed the goal (arms through the window) is invalid.
fn window_case(open: bool) -> (Instance, Vec<Configs>) {
    let grid = Grid {
        origin: Vector3::zeros(),
        cell: CELL,
        dims: [8, 7, 1],
    };
    // Wall at x = 4 (3.7..4.3); window around y = 3 (2.4..3.6) when open.
    let mut obstacles = vec![];
    if open {
        obstacles.push(boxed("wall_lo", 4.0, 0.2, 0.3, 2.2));
        obstacles.push(boxed("wall_hi", 4.0, 5.8, 0.3, 2.2));
    } else {
        obstacles.push(boxed("wall", 4.0, 3.0, 0.3, 5.0));
    }
    let obs = Obstacles::new(&obstacles);
    let field = distance_field(&grid, &obs);
    let manip = |base: Point| Manip {
        base,
        arms: (0..3)
            .map(|_| {
                let shell = Shell::new(1.0, CELL, TOL, 2);
                let table = AttitudeTable::build(&grid, &shell, 0.1, &obs, &field);
                Arm {
                    length: 1.0,
                    radius: 0.1,
                    shell,
                    table,
                }
            })
            .collect(),
    };
    let manips = vec![manip([2, 2, 0]), manip([2, 4, 0])];
    let inst = Instance {
        grid: grid.clone(),
        manips,
        orientations: 1,
        cyclic: true,
        grasp: vec![vec![[0, 0, 0]; 2]],
        pose_clear: vec![true; grid.len()],
        start_pose: Pose {
            point: [1, 3, 0],
            orientation: 0,
        },
        goal_pose: Pose {
            point: [5, 3, 0],
            orientation: 0,
        },
        start: vec![
            vec![[2, 2, 0], [1, 1, 0], [0, 2, 0], [1, 3, 0]],
            vec![[2, 4, 0], [1, 5, 0], [0, 4, 0], [1, 3, 0]],
        ],
        goal: vec![
            vec![[2, 2, 0], [3, 3, 0], [4, 3, 0], [5, 3, 0]],
            vec![[2, 4, 0], [3, 3, 0], [4, 3, 0], [5, 3, 0]],
        ],
    };
    let cfgs = (0..2).map(|m| enumerate_configs(&inst, m)).collect();
    (inst, cfgs)
}

#[test]
fn two_manipulators_carry_a_point_through_a_window_and_not_through_a_wall() {
    let (open, cfgs) = window_case(true);
    for m in 0..2 {
        assert!(open.config_ok(m, &open.start[m]) && open.config_ok(m, &open.goal[m]));
    }
    assert_eq!(exhaustive(&open, &cfgs), Some(true));
    match open.solve() {
        CoopVerdict::Path(path) => {
            open.bfa_check(&path).unwrap();
            open.own_check(&path).unwrap();
        }
        CoopVerdict::NoPath(r) => panic!("window open: no path ({r:?})"),
    }

    let (closed, cfgs) = window_case(false);
    assert_eq!(exhaustive(&closed, &cfgs), Some(false));
    match closed.solve() {
        CoopVerdict::NoPath(CoopNoPath::Disconnected { .. } | CoopNoPath::GoalInvalid { .. }) => {}
        v => panic!("window closed: {v:?}"),
    }
}

// ---------------------------------------------------------------------------------------
// Arms kept apart (issue 16, "Must show 1" for groups that hold a work-piece).

/// The gap the arm-apart oracle asks between arm capsules, besides their radii (cells).
const GAPS: [f64; 3] = [0.0, 0.1, 0.25];

/// What the held arm-apart oracle asks of every state: two arms at least their radii and a gap
/// apart (axis distance, computed here), for every pair of non-adjacent arms of one
/// manipulator and every pair of arms of two manipulators but their two top arms (they hold
/// the work-piece, at one point or at grasp points a cell or two apart).
struct ApartRule {
    /// `(m1, k1, m2, k2, need)`: arm `k1` of manipulator `m1`, arm `k2` of `m2`, the axis
    /// distance they need.
    pairs: Vec<(usize, usize, usize, usize, f64)>,
}

impl ApartRule {
    fn new(inst: &Instance, gap: f64) -> ApartRule {
        let mut pairs = Vec::new();
        let arms: Vec<(usize, usize)> = (0..inst.manips.len())
            .flat_map(|m| (0..inst.manips[m].arms.len()).map(move |k| (m, k)))
            .collect();
        for (a, &(m1, k1)) in arms.iter().enumerate() {
            for &(m2, k2) in &arms[a + 1..] {
                let top = |m: usize, k: usize| k + 1 == inst.manips[m].arms.len();
                if (m1 == m2 && k2 <= k1 + 1) || (m1 != m2 && top(m1, k1) && top(m2, k2)) {
                    continue;
                }
                let r = inst.manips[m1].arms[k1].radius + inst.manips[m2].arms[k2].radius;
                pairs.push((m1, k1, m2, k2, r + gap));
            }
        }
        ApartRule { pairs }
    }

    /// The first pair closer than it needs in the configurations `c` (joints base first).
    fn too_close(&self, c: &[&[Point]]) -> Option<(usize, usize, usize, usize, f64)> {
        self.pairs
            .iter()
            .copied()
            .find_map(|(m1, k1, m2, k2, need)| {
                let d = segment_distance(c[m1][k1], c[m1][k1 + 1], c[m2][k2], c[m2][k2 + 1]);
                (d < need - 1e-9).then_some((m1, k1, m2, k2, d))
            })
    }

    /// The follower's test: member `m`'s `i`-th arm from the tip, lower end `p`, the joints
    /// above it (tip first), against its own arms above and every step, at this product
    /// step, of the other members' walks (their start and goal before they are followed).
    fn test(
        &self,
        inst: &Instance,
        (m, i): (usize, usize),
        joints: &[Point],
        p: Point,
        step: usize,
        done: &[Option<Followed>],
    ) -> Result<usize, usize> {
        let n = inst.manips[m].arms.len();
        let k = n - i;
        let (lo_end, hi_end) = (p, joints[i - 1]);
        for &(m1, k1, m2, k2, need) in &self.pairs {
            let (other, ko) = match (m1 == m, m2 == m) {
                (true, false) if k1 == k => (m2, k2),
                (false, true) if k2 == k => (m1, k1),
                (true, true) if k1 == k || k2 == k => {
                    // Own arm above (placed already), tip-first joints: arm `n - 1 - j` runs
                    // from joints[j + 1] to joints[j].
                    let kk = if k1 == k { k2 } else { k1 };
                    if kk < k {
                        continue;
                    }
                    let j = n - 1 - kk;
                    let d = segment_distance(lo_end, hi_end, joints[j + 1], joints[j]);
                    if d < need - 1e-9 {
                        return Err(m * 10 + kk);
                    }
                    continue;
                }
                _ => continue,
            };
            let Some(f) = &done[other] else { continue };
            let lo = f.origin.partition_point(|&o| o < step);
            let hi = f.origin.partition_point(|&o| o <= step);
            for q in &f.points[lo..hi] {
                if segment_distance(lo_end, hi_end, q[ko], q[ko + 1]) < need - 1e-9 {
                    return Err(other * 10 + ko);
                }
            }
        }
        Ok(0)
    }
}

/// Distance between planar segments `p0`-`p1` and `q0`-`q1` in cells: 0 where they cross,
/// else the least of the four end-to-segment distances (written here, apart from bfa's).
fn segment_distance(p0: Point, p1: Point, q0: Point, q1: Point) -> f64 {
    let v = |p: Point| [p[0] as f64, p[1] as f64, p[2] as f64];
    let (a, b, c, d) = (v(p0), v(p1), v(q0), v(q1));
    let point_seg = |x: [f64; 3], s: [f64; 3], e: [f64; 3]| {
        let w = [e[0] - s[0], e[1] - s[1], e[2] - s[2]];
        let ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2];
        let t = if ww > 0.0 {
            (((x[0] - s[0]) * w[0] + (x[1] - s[1]) * w[1] + (x[2] - s[2]) * w[2]) / ww)
                .clamp(0.0, 1.0)
        } else {
            0.0
        };
        let y = [s[0] + t * w[0], s[1] + t * w[1], s[2] + t * w[2]];
        ((x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2) + (x[2] - y[2]).powi(2)).sqrt()
    };
    // Segments that cross (planar here) are at distance 0.
    let cross = |o: [f64; 3], x: [f64; 3], y: [f64; 3]| {
        (x[0] - o[0]) * (y[1] - o[1]) - (x[1] - o[1]) * (y[0] - o[0])
    };
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    if d1 * d2 < 0.0 && d3 * d4 < 0.0 {
        return 0.0;
    }
    point_seg(a, c, d)
        .min(point_seg(b, c, d))
        .min(point_seg(c, a, b))
        .min(point_seg(d, a, b))
}

/// How the held arm-apart following did on one instance.
enum HeldOutcome {
    /// Obstacle-only "no path".
    NoPath,
    /// A walk.
    Walk(Vec<CoopStep>),
    /// No arm-apart walk found: where the first walk's first order got stuck, and whether the
    /// search of every member at once over the product graph ran out of states (a proof).
    Refused(String, bool),
}

impl Instance {
    /// The held group's arm-apart following as the plan stage runs it: every order of the
    /// members, up to 16 other product walks avoiding the poses where the last one got
    /// stuck (and beside them a roomy walk and its re-routes), then from the first walk up to
    /// 16 avoiding only the product states there; where
    /// all fail, every member at once over the first walk, then over the product graph.
    fn solve_apart(&self, rule: &ApartRule) -> HeldOutcome {
        let members = self.members(&self.start, &self.goal);
        let mm = self.manips.len();
        let mut orders = vec![(0..mm).collect::<Vec<_>>()];
        if mm == 2 {
            orders.push(vec![1, 0]);
        } else {
            orders.extend([[0, 2, 1], [1, 0, 2], [1, 2, 0], [2, 0, 1], [2, 1, 0]].map(Vec::from));
        }
        let test =
            |m: usize, i: usize, j: &[Point], p: Point, step: usize, done: &[Option<Followed>]| {
                rule.test(self, (m, i), j, p, step, done)
            };
        let follow = |f: &mut Follower| {
            f.rounds(16, 2_000_000, |f| {
                let mut stuck = None;
                // The orders share their first members' walks, as the plan stage's do: each
                // order's answer must be the one it gets alone.
                let firsts = FirstFollows::new(mm);
                for order in &orders {
                    let got = f.apart(&test, order, 4_000_000, &firsts);
                    let alone = f.apart(&test, order, 4_000_000, &FirstFollows::new(mm));
                    assert_eq!(got, alone, "order {order:?}");
                    match got {
                        Ok(steps) => return Ok(steps),
                        Err(s) => {
                            stuck.get_or_insert(s);
                        }
                    }
                }
                let stuck = stuck.expect("one order");
                let step = stuck.level.origin;
                Err((stuck, step))
            })
        };
        // Where every following fails: every member at once, over the first walk and then
        // over the whole product graph.
        let free = |m: usize, i: usize, j: &[Point], p: Point, _: Pose, d: &[Option<Followed>]| {
            rule.test(self, (m, i), j, p, 0, d)
        };
        let follow = |f: &mut Follower| {
            follow(f).or_else(|first| {
                f.restart();
                if let Some(Ok(steps)) = f.together(&test, TOGETHER_BUDGET) {
                    return Ok(steps);
                }
                match f.together_free(&free, TOGETHER_FREE_BUDGET) {
                    Some(Ok(steps)) => Ok(steps),
                    Some(Err(stuck)) => Err((first, !stuck.budget)),
                    None => Err((first, false)),
                }
            })
        };
        let (verdict, _) = self
            .with_poses(|poses| {
                solve_following(&self.grid, members, poses, BUDGET, || {}, None, follow)
            })
            .expect("small instance fits the budget");
        match verdict {
            Ok(CoopVerdict::Path(steps)) => HeldOutcome::Walk(steps),
            Ok(CoopVerdict::NoPath(_)) => HeldOutcome::NoPath,
            Err((first, exhausted)) => HeldOutcome::Refused(format!("{first:?}"), exhausted),
        }
    }
}

/// Every manipulator's joints, base first.
type Configuration = Vec<Vec<Point>>;

/// Start and goal configurations at the instance's poses that keep every pair apart (`None`
/// when 64 draws find none).
fn apart_ends(
    rng: &mut StdRng,
    inst: &Instance,
    cfgs: &[Configs],
    rule: &ApartRule,
) -> Option<[Configuration; 2]> {
    let mut pick = |w: Pose| -> Option<Vec<Vec<Point>>> {
        (0..64).find_map(|_| {
            let c: Vec<Vec<Point>> = (0..cfgs.len())
                .map(|m| {
                    let list = &cfgs[m].by_tip[inst.grid.index(inst.grasp_point(w, m))];
                    cfgs[m].all[list[rng.random_range(0..list.len())] as usize].clone()
                })
                .collect();
            let refs: Vec<&[Point]> = c.iter().map(Vec::as_slice).collect();
            rule.too_close(&refs).is_none().then_some(c)
        })
    };
    Some([pick(inst.start_pose)?, pick(inst.goal_pose)?])
}

/// At least 500 random small instances of 2-3 planar manipulators of 1-3 arms that hold one
/// point or a work-piece, arm-arm gaps of 0-0.25 cells besides the radii: the held group's
/// arm-apart following (`coop::Follower::apart` over `Follower::rounds`, then every member at
/// once, `Follower::together` and `Follower::together_free`, as `plan/held_apart` drives
/// them) never returns a walk with two arms too close or a walk the exhaustive search (the
/// same rule on every state, no towers) does not have, never an obstacle-only "no path" where
/// the search finds an arm-apart path, and never runs out of states in its search of every
/// member at once where the search finds one. The share of arm-apart paths found is printed
/// with the misses; the floor is the target of 99%.
#[test]
fn held_arm_apart_following_agrees_with_exhaustive_search() {
    let t = Instant::now();
    let mut rng = StdRng::seed_from_u64(0xc00b_0016);
    let (mut instances, mut feasible, mut found, mut refused_rightly) = (0, 0, 0, 0);
    let mut proofs = 0;
    let mut misses = Vec::new();
    let mut attempts = 0;
    while instances < 500 {
        attempts += 1;
        assert!(attempts < 50_000, "generator too lopsided");
        let workpiece = rng.random_bool(0.5);
        let Some((mut inst, cfgs)) = random_instance(&mut rng, workpiece) else {
            continue;
        };
        let rule = ApartRule::new(&inst, GAPS[rng.random_range(0..GAPS.len())]);
        let Some([start, goal]) = apart_ends(&mut rng, &inst, &cfgs, &rule) else {
            continue;
        };
        (inst.start, inst.goal) = (start, goal);
        let ok = |c: &[&[Point]]| rule.too_close(c).is_none();
        let Some(truth) = exhaustive_where(&inst, &cfgs, &ok) else {
            continue;
        };
        instances += 1;
        feasible += truth as usize;
        let tag = format!(
            "attempt {attempts} (workpiece {workpiece}, {} manipulators)",
            inst.manips.len()
        );
        match inst.solve_apart(&rule) {
            HeldOutcome::NoPath => {
                assert!(
                    !truth,
                    "{tag}: obstacle-only no path, the search finds an arm-apart path"
                );
            }
            HeldOutcome::Walk(steps) => {
                assert!(
                    truth,
                    "{tag}: a walk where the search finds no arm-apart path"
                );
                inst.own_check(&steps)
                    .unwrap_or_else(|e| panic!("{tag}: {e}"));
                for (s, st) in steps.iter().enumerate() {
                    let refs: Vec<&[Point]> = st.joints.iter().map(Vec::as_slice).collect();
                    if let Some(c) = rule.too_close(&refs) {
                        panic!("{tag}: step {s}: arms too close {c:?}");
                    }
                }
                found += 1;
            }
            HeldOutcome::Refused(why, exhausted) if truth => {
                assert!(
                    !exhausted,
                    "{tag}: the search of every member at once ran out of states, the \
                     exhaustive search finds an arm-apart path"
                );
                misses.push(format!("{tag}: {why}"));
            }
            HeldOutcome::Refused(_, exhausted) => {
                refused_rightly += 1;
                proofs += exhausted as usize;
            }
        }
    }
    let share = found as f64 / feasible.max(1) as f64;
    eprintln!(
        "held arm-apart oracle: {instances} instances, {feasible} with an arm-apart path, {found} \
         found ({:.1}%), {refused_rightly} refused rightly ({proofs} proved by the search of \
         every member at once), {} misses, {:.1} s",
        100.0 * share,
        misses.len(),
        t.elapsed().as_secs_f64()
    );
    for m in &misses {
        eprintln!("miss: {m}");
    }
    assert!(feasible >= 100, "feasible {feasible}");
    // Measured (seed 0xc00b_0016, 500 instances, 5-6 s): 360 with an arm-apart path, 360
    // found (100%), 54 refused rightly (53 proved; 54 with 20 tests a state), 0 misses. The followings alone found 337 (93.6%):
    // most of the 23 others were stuck at the first product steps, where a member followed
    // first stood where a later one had to pass. The search of every member at once over the
    // first walk found none of them; over the whole product graph, all 23.
    assert!(share >= 0.99, "found {:.1}%", 100.0 * share);
}

/// Per manipulator, per arm: a signed range `(lo, hi)` on the angle from the arm below (+x for
/// the first arm) to this arm, or `None` (unlimited).
type Limits = Vec<Vec<Option<(f64, f64)>>>;

/// Whether arm `k` along `d`, the arm below along `below`, keeps within `limits[k]`.
fn bend_in(limits: &[Option<(f64, f64)>], k: usize, below: Option<Point>, d: Point) -> bool {
    let Some((lo, hi)) = limits[k] else {
        return true;
    };
    let (a, b) = (below.unwrap_or([1, 0, 0]).map(f64::from), d.map(f64::from));
    let signed = (a[0] * b[1] - a[1] * b[0]).atan2(a[0] * b[0] + a[1] * b[1]);
    (lo - 1e-9..=hi + 1e-9).contains(&signed)
}

/// Whether every joint of chain `c` (base first) keeps within `limits`.
fn chain_in(limits: &[Option<(f64, f64)>], c: &[Point]) -> bool {
    (1..c.len()).all(|j| {
        let below = (j >= 2).then(|| sub(c[j - 1], c[j - 2]));
        bend_in(limits, j - 1, below, sub(c[j], c[j - 1]))
    })
}

impl Instance {
    /// BFA with every member's tower inside its ranges (`bends`, the held groups' exact form).
    fn solve_ranged(&self, limits: &Limits) -> CoopVerdict {
        self.with_poses(|poses| {
            let mut members = self.members(&self.start, &self.goal);
            for (mem, l) in members.iter_mut().zip(limits) {
                let test = |k: usize, b: Option<Point>, d: Point| bend_in(l, k, b, d);
                mem.bends = Some(Bends::new(&mem.arms, |k| l[k].is_some(), test));
            }
            solve(&self.grid, members, poses, BUDGET, || {})
                .expect("small instance fits the budget")
                .0
        })
    }
}

/// Issue 17 for held groups: with joint ranges (lopsided signed ranges of 30-150 and 0-150
/// degrees, or none, per joint), the product graph over the tip towers inside the ranges
/// agrees with exhaustive search that applies the same range test to every state, on 500
/// random instances and more (holding a point or a work-piece; on until 20 of them are
/// decided by the ranges alone); every path it returns is a valid walk inside the ranges at
/// every step.
#[test]
fn coop_verdict_matches_exhaustive_search_inside_joint_ranges() {
    let t = Instant::now();
    let mut rng = StdRng::seed_from_u64(0xc00b_0017);
    let (mut instances, mut feasible, mut ranges_decide, mut attempts) = (0, 0, 0, 0);
    // At least 500 instances, and on until 20 where only the ranges block (they are rare: the
    // short chains of these instances bend little).
    while instances < 500 || ranges_decide < 20 {
        attempts += 1;
        assert!(
            attempts < 100_000,
            "generator too lopsided: {instances} instances, {ranges_decide} decided by the ranges"
        );
        let workpiece = rng.random_bool(0.5);
        let Some((inst, cfgs)) = random_instance(&mut rng, workpiece) else {
            continue;
        };
        let limits: Limits = (inst.manips.iter())
            .map(|man| {
                (0..man.arms.len())
                    .map(|k| {
                        rng.random_bool(if k == 0 { 0.4 } else { 0.7 }).then(|| {
                            let hi = rng.random_range(30.0f64..150.0).to_radians();
                            (-rng.random_range(0.0f64..150.0).to_radians(), hi)
                        })
                    })
                    .collect()
            })
            .collect();
        let inside = |m: usize| chain_in(&limits[m], &inst.start[m]);
        if !(0..inst.manips.len()).all(|m| inside(m) && chain_in(&limits[m], &inst.goal[m])) {
            continue;
        }
        let ok = |c: &[&[Point]]| c.iter().zip(&limits).all(|(c, l)| chain_in(l, c));
        let Some(truth) = exhaustive_where(&inst, &cfgs, &ok) else {
            continue;
        };
        instances += 1;
        feasible += usize::from(truth);
        let tag = format!("attempt {attempts} (workpiece {workpiece}, limits {limits:?})");
        match inst.solve_ranged(&limits) {
            CoopVerdict::Path(path) => {
                assert!(truth, "{tag}: a path where the search finds none");
                inst.bfa_check(&path)
                    .unwrap_or_else(|e| panic!("{tag}: check_walk: {e}"));
                inst.own_check(&path)
                    .unwrap_or_else(|e| panic!("{tag}: own check: {e}"));
                for (s, st) in path.iter().enumerate() {
                    for (m, c) in st.joints.iter().enumerate() {
                        assert!(chain_in(&limits[m], c), "{tag}: step {s}, member {m} out");
                    }
                }
            }
            CoopVerdict::NoPath(reason) => {
                assert!(!truth, "{tag}: no path ({reason:?}), the search finds one");
                ranges_decide += usize::from(exhaustive(&inst, &cfgs) == Some(true));
            }
        }
    }
    let counts = format!(
        "{instances} instances, {feasible} with a path, {} without ({ranges_decide} where the obstacles alone allow one)",
        instances - feasible
    );
    eprintln!(
        "coop oracle inside joint ranges: {counts}, {:.1} s",
        t.elapsed().as_secs_f64()
    );
    assert!(
        feasible >= 100 && instances - feasible >= 50 && ranges_decide >= 20,
        "{counts}"
    );
}
