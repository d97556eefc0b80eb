//! Cooperating manipulators holding one work-piece (DESIGN §4, the paper's section III).
//!
//! Every manipulator gets a tip-rooted tower ([`TipTower`]): its top level is a graph over tip
//! positions whose nodes are connected families of configurations. The work-piece *pose* `w`
//! is a reference grid point plus one of `K` discrete orientations; it fixes every grasp
//! point `g_m(w) = point + grasp[orientation][m]` (rounded to the grid). The *product graph*
//! has one node `(w, C^1..C^M)` per pose and choice of tip node `C^m` of every manipulator at
//! `g_m(w)`, the work-piece clear at `w`. Adjacent poses (reference point equal or adjacent,
//! orientation equal or one step apart) are joined when every manipulator's tip node stays
//! (its grasp point did not move) or steps along a top-level edge. All manipulators holding
//! one point (paper III.A, Fig. 8) is the special case of one orientation and zero offsets;
//! several grasp points are the paper's virtual arm (III.B, Figs. 10 and 11).
//!
//! **Exactness.** Inside a product node every manipulator can move freely with its tip held
//! (that is what its tip node is), independently of the others (BFA ignores collisions
//! between arms). A joint move of all manipulators and the pose exists between two product
//! nodes iff every manipulator has a one-move transition between its two tip nodes, which is
//! the top-level edge. So a path exists in the joint discrete configuration space (every
//! manipulator plus the pose, tips on the grasp points, each joint moving at most one cell,
//! the pose moving as above) iff the product search from the start reaches the goal.
//!
//! **Following.** The product walk gives each manipulator a walk of top-level nodes; each
//! follows it down to its base ([`TipTower::follow`]). At every product step the
//! manipulators' inner moves (tips held) run side by side, the shorter ones holding still,
//! then all step to the next pose together.
//!
//! Entry point: [`solve`]. Works on the discrete model only.

use std::time::Instant;

use rayon::prelude::*;

use crate::grid::{Grid, Point, add, cheb};
use crate::planner::TooLarge;
use crate::tower::{ArmSpace, BuildError, MapError, TipTower};

/// One manipulator of a cooperative problem: its arms and its start and goal configurations
/// (grid points of joints 0..=N, base first, tip last). Precondition: the tips sit on the
/// grasp points of the start and goal poses.
pub struct Member<'a> {
    /// The arms (shell and clearance table each).
    pub arms: Vec<ArmSpace<'a>>,
    /// Start configuration.
    pub start: Vec<Point>,
    /// Goal configuration.
    pub goal: Vec<Point>,
}

/// A discrete work-piece pose: reference grid point and orientation index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Pose {
    /// Reference point of the work-piece.
    pub point: Point,
    /// Orientation index, `0..orientations`.
    pub orientation: usize,
}

/// The work-piece's discrete poses and what they imply.
pub struct PoseSpace<'a> {
    /// Number of orientations `K` (1 for a fixed orientation).
    pub orientations: usize,
    /// Whether orientation `K-1` is next to orientation 0 (a full turn).
    pub cyclic: bool,
    /// `grasp[o][m]`: grid offset from the reference point to manipulator `m`'s grasp point
    /// at orientation `o`.
    pub grasp: Vec<Vec<Point>>,
    /// Whether the work-piece is clear of obstacles (and allowed by its constraints) at a pose.
    pub clear: &'a (dyn Fn(Pose) -> bool + Sync),
    /// The start pose.
    pub start: Pose,
    /// The goal pose.
    pub goal: Pose,
}

impl PoseSpace<'_> {
    /// Grasp point of manipulator `m` at pose `w`.
    pub fn grasp_point(&self, w: Pose, m: usize) -> Point {
        add(w.point, self.grasp[w.orientation][m])
    }

    /// Orientations next to `o` (itself first), deduplicated.
    fn orientation_moves(&self, o: usize) -> Vec<usize> {
        let k = self.orientations;
        let mut v = vec![o];
        if k > 1 {
            if o + 1 < k {
                v.push(o + 1);
            } else if self.cyclic {
                v.push(0);
            }
            if o > 0 {
                v.push(o - 1);
            } else if self.cyclic {
                v.push(k - 1);
            }
        }
        v.dedup();
        if v.len() == 3 && v[1] == v[2] {
            v.pop();
        }
        v
    }

    /// Whether `a` and `b` are the same pose or one move apart (reference point equal or
    /// adjacent, orientation equal or one step apart).
    pub fn adjacent(&self, a: Pose, b: Pose) -> bool {
        cheb(a.point, b.point) <= 1
            && self
                .orientation_moves(a.orientation)
                .contains(&b.orientation)
    }
}

/// What blocks a cooperative motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Blocker {
    /// Manipulator `m` (index): without it, the others could carry the work-piece.
    Manipulator(usize),
    /// The work-piece itself: with it allowed anywhere, the manipulators could carry it.
    Workpiece,
}

/// Why there is no cooperative path.
#[derive(Debug, Clone, PartialEq)]
pub enum CoopNoPath {
    /// The start configuration of manipulator `manipulator` has no node.
    StartInvalid { manipulator: usize, error: MapError },
    /// The goal configuration of manipulator `manipulator` has no node in its tower built from
    /// the start (its attitudes are infeasible, or the manipulator alone cannot reach it).
    GoalInvalid { manipulator: usize, error: MapError },
    /// The work-piece is not clear at the start pose.
    WorkpieceStart,
    /// The work-piece is not clear at the goal pose.
    WorkpieceGoal,
    /// Every part is feasible on its own, but the product search from the start does not reach
    /// the goal. `blockers` lists the parts whose removal alone would make the goal reachable
    /// (empty when no single part is to blame).
    Disconnected {
        /// Product nodes reached from the start.
        reached: usize,
        /// Parts to blame.
        blockers: Vec<Blocker>,
        /// Reference points of the poses reached (sorted, deduplicated), for review.
        reached_points: Vec<Point>,
    },
}

/// One step of a cooperative path.
#[derive(Debug, Clone, PartialEq)]
pub struct CoopStep {
    /// The work-piece pose.
    pub pose: Pose,
    /// Every manipulator's joints, base first.
    pub joints: Vec<Vec<Point>>,
}

/// The cooperative planner's answer.
#[derive(Debug, Clone, PartialEq)]
pub enum CoopVerdict {
    /// A path, one entry per step.
    Path(Vec<CoopStep>),
    /// No path at this resolution.
    NoPath(CoopNoPath),
}

/// Measured figures of a cooperative run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CoopFigures {
    /// Seconds spent building the towers (in parallel).
    pub tower_seconds: f64,
    /// Seconds spent in the product search.
    pub product_seconds: f64,
    /// Seconds spent following.
    pub follow_seconds: f64,
    /// Nodes per level of every manipulator's tower (base level first).
    pub nodes_per_level: Vec<Vec<usize>>,
    /// Edges per level of every manipulator's tower.
    pub edges_per_level: Vec<Vec<usize>>,
    /// Bytes held by the towers.
    pub tower_bytes: usize,
    /// Product nodes reached by the search.
    pub product_nodes: usize,
}

/// A product node packed into 128 bits: the pose key, then every manipulator's tip node.
type State = u128;

/// Packs product nodes: `bits[0]` for the pose key, `bits[m + 1]` for manipulator `m`.
struct Codec {
    shift: Vec<u32>,
    mask: Vec<u128>,
}

impl Codec {
    /// `None` when the fields do not fit in 128 bits.
    fn new(sizes: &[usize]) -> Option<Codec> {
        let mut shift = Vec::new();
        let mut mask = Vec::new();
        let mut at = 0u32;
        for &n in sizes {
            let b = usize::BITS - n.max(1).leading_zeros();
            shift.push(at);
            mask.push((1u128 << b) - 1);
            at += b;
        }
        (at <= 128).then_some(Codec { shift, mask })
    }
    #[inline]
    fn get(&self, s: State, i: usize) -> u32 {
        ((s >> self.shift[i]) & self.mask[i]) as u32
    }
    #[inline]
    fn set(&self, s: State, i: usize, v: u32) -> State {
        (s & !(self.mask[i] << self.shift[i])) | ((v as u128 & self.mask[i]) << self.shift[i])
    }
}

struct Product<'p, 'a> {
    grid: &'p Grid,
    towers: &'p [TipTower<'a>],
    poses: &'p PoseSpace<'p>,
    codec: Codec,
    moves: Vec<Point>,
}

/// Which part a search ignores (to find out who blocks).
#[derive(Clone, Copy, PartialEq)]
enum Relax {
    None,
    Manipulator(usize),
    Workpiece,
}

/// Marks a relaxed manipulator's field.
const RELAXED: u32 = 0;

impl Product<'_, '_> {
    fn key(&self, w: Pose) -> u32 {
        (self.grid.index(w.point) * self.poses.orientations + w.orientation) as u32
    }
    fn pose(&self, key: u32) -> Pose {
        let k = self.poses.orientations;
        Pose {
            point: self.grid.point(key as usize / k),
            orientation: key as usize % k,
        }
    }
    fn state(&self, w: Pose, nodes: &[u32]) -> State {
        let mut s = self.codec.set(0, 0, self.key(w));
        for (m, &n) in nodes.iter().enumerate() {
            s = self.codec.set(s, m + 1, n);
        }
        s
    }

    /// Successors of `s`, in a fixed order.
    fn successors(&self, s: State, relax: Relax, out: &mut Vec<State>, opts: &mut [Vec<u32>]) {
        let w = self.pose(self.codec.get(s, 0));
        let m_count = self.towers.len();
        for o2 in self.poses.orientation_moves(w.orientation) {
            'pose: for d in &self.moves {
                if o2 == w.orientation && *d == [0, 0, 0] {
                    continue;
                }
                let w2 = Pose {
                    point: add(w.point, *d),
                    orientation: o2,
                };
                if !self.grid.contains(w2.point) {
                    continue;
                }
                for (m, tower) in self.towers.iter().enumerate() {
                    let o = &mut opts[m];
                    o.clear();
                    if relax == Relax::Manipulator(m) {
                        o.push(RELAXED);
                        continue;
                    }
                    let g1 = self.poses.grasp_point(w, m);
                    let g2 = self.poses.grasp_point(w2, m);
                    if !self.grid.contains(g2) || cheb(g1, g2) > 1 {
                        continue 'pose;
                    }
                    let here = self.codec.get(s, m + 1);
                    if g1 == g2 {
                        o.push(here);
                        continue;
                    }
                    let top = tower.top();
                    let x2 = self.grid.index(g2) as u32;
                    o.extend(
                        top.neighbours(here)
                            .iter()
                            .copied()
                            .filter(|&v| top.node_pos[v as usize] == x2),
                    );
                    if o.is_empty() {
                        continue 'pose;
                    }
                }
                if relax != Relax::Workpiece && !(self.poses.clear)(w2) {
                    continue;
                }
                // Cartesian product, in order.
                let base = self.codec.set(0, 0, self.key(w2));
                let from = out.len();
                out.push(base);
                for (m, o) in opts.iter().enumerate().take(m_count) {
                    let end = out.len();
                    for i in from..end {
                        let p = out[i];
                        for (j, &v) in o.iter().enumerate() {
                            let q = self.codec.set(p, m + 1, v);
                            if j == 0 {
                                out[i] = q;
                            } else {
                                out.push(q);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Lower bound on the moves from pose `w` to the goal pose.
    fn h(&self, w: Pose) -> u32 {
        let g = self.poses.goal;
        let k = self.poses.orientations as i64;
        let d = (w.orientation as i64 - g.orientation as i64).abs();
        let od = if self.poses.cyclic { d.min(k - d) } else { d };
        cheb(w.point, g.point).max(od as i32) as u32
    }

    /// Weighted A* (f = g + 2h; ties by insertion order, so deterministic) from `start` to
    /// `goal`, expanding at most `cap` nodes. Returns the parent map, whether the goal was
    /// reached, and whether the cap cut the search short. Which nodes are reachable does not
    /// depend on the order, so a search that ends without the goal proves there is no path.
    fn search(
        &self,
        start: State,
        goal: State,
        relax: Relax,
        cap: usize,
    ) -> (ahash::AHashMap<State, State>, bool, bool) {
        use std::cmp::Reverse;
        let norm = |s: State| match relax {
            Relax::Manipulator(m) => self.codec.set(s, m + 1, RELAXED),
            _ => s,
        };
        let (start, goal) = (norm(start), norm(goal));
        let mut parent: ahash::AHashMap<State, State> = ahash::AHashMap::new();
        let mut cost: ahash::AHashMap<State, u32> = ahash::AHashMap::new();
        parent.insert(start, start);
        cost.insert(start, 0);
        if start == goal {
            return (parent, true, false);
        }
        let mut heap = std::collections::BinaryHeap::new();
        let mut seq = 0u64;
        heap.push((
            Reverse(2 * self.h(self.pose(self.codec.get(start, 0)))),
            Reverse(seq),
            start,
        ));
        let mut buf = Vec::new();
        let mut opts: Vec<Vec<u32>> = vec![Vec::new(); self.towers.len()];
        let mut expanded = 0usize;
        while let Some((_, _, s)) = heap.pop() {
            let gs = cost[&s];
            expanded += 1;
            if expanded > cap {
                return (parent, false, true);
            }
            buf.clear();
            self.successors(s, relax, &mut buf, &mut opts);
            for &t in &buf {
                let gt = gs + 1;
                if cost.get(&t).is_some_and(|&c| c <= gt) {
                    continue;
                }
                cost.insert(t, gt);
                parent.insert(t, s);
                if t == goal {
                    return (parent, true, false);
                }
                seq += 1;
                let f = gt + 2 * self.h(self.pose(self.codec.get(t, 0)));
                heap.push((Reverse(f), Reverse(seq), t));
            }
        }
        (parent, false, false)
    }
}

/// Run cooperative BFA: build every manipulator's tip-rooted tower (in parallel), search the
/// product graph from the start pose to the goal pose, and follow. `budget_bytes` bounds the
/// towers' memory (shared evenly). `progress` is called once the towers are built.
pub fn solve(
    grid: &Grid,
    members: Vec<Member<'_>>,
    poses: &PoseSpace<'_>,
    budget_bytes: u64,
    progress: impl FnOnce(),
) -> Result<(CoopVerdict, CoopFigures), TooLarge> {
    let m_count = members.len();
    assert!(m_count >= 1, "at least one manipulator");
    for (m, mem) in members.iter().enumerate() {
        assert_eq!(
            mem.start.last().copied(),
            Some(poses.grasp_point(poses.start, m)),
            "start tip of manipulator {m} on its grasp point"
        );
        assert_eq!(
            mem.goal.last().copied(),
            Some(poses.grasp_point(poses.goal, m)),
            "goal tip of manipulator {m} on its grasp point"
        );
    }
    let mut figures = CoopFigures::default();
    let t0 = Instant::now();
    let share = budget_bytes / m_count as u64;
    let goals: Vec<Vec<Point>> = members.iter().map(|m| m.goal.clone()).collect();
    let built: Vec<Result<TipTower, BuildError>> = members
        .into_par_iter()
        .map(|mem| TipTower::build(grid, mem.arms, &mem.start, share, |_| {}))
        .collect();
    figures.tower_seconds = t0.elapsed().as_secs_f64();
    progress();
    let mut towers = Vec::with_capacity(m_count);
    for (m, b) in built.into_iter().enumerate() {
        match b {
            Ok(t) => towers.push(t),
            Err(BuildError::TooLarge {
                level,
                nodes,
                bytes,
            }) => {
                return Err(TooLarge {
                    level,
                    nodes,
                    bytes,
                });
            }
            Err(BuildError::Start(error)) => {
                return Ok((
                    CoopVerdict::NoPath(CoopNoPath::StartInvalid {
                        manipulator: m,
                        error,
                    }),
                    figures,
                ));
            }
        }
    }
    figures.nodes_per_level = towers
        .iter()
        .map(|t| t.levels.iter().map(|l| l.len()).collect())
        .collect();
    figures.edges_per_level = towers
        .iter()
        .map(|t| t.levels.iter().map(|l| l.edges()).collect())
        .collect();
    figures.tower_bytes = towers.iter().map(TipTower::bytes).sum();
    let no_path = |r: CoopNoPath, f: CoopFigures| Ok((CoopVerdict::NoPath(r), f));

    let mut goal_chains = Vec::with_capacity(m_count);
    for (m, t) in towers.iter().enumerate() {
        match t.map_config(&goals[m]) {
            Ok(c) => goal_chains.push(c),
            Err(error) => {
                return no_path(
                    CoopNoPath::GoalInvalid {
                        manipulator: m,
                        error,
                    },
                    figures,
                );
            }
        }
    }
    if !(poses.clear)(poses.start) {
        return no_path(CoopNoPath::WorkpieceStart, figures);
    }
    if !(poses.clear)(poses.goal) {
        return no_path(CoopNoPath::WorkpieceGoal, figures);
    }

    let t1 = Instant::now();
    let mut sizes = vec![grid.len() * poses.orientations];
    sizes.extend(towers.iter().map(|t| t.top().len()));
    let Some(codec) = Codec::new(&sizes) else {
        return Err(TooLarge {
            level: usize::MAX,
            nodes: sizes.iter().sum(),
            bytes: 0,
        });
    };
    let mut moves: Vec<Point> = vec![[0, 0, 0]];
    moves.extend(grid.neighbour_offsets());
    let product = Product {
        grid,
        towers: &towers,
        poses,
        codec,
        moves,
    };
    let start_nodes: Vec<u32> = towers
        .iter()
        .map(|t| *t.start_nodes.last().expect("top"))
        .collect();
    let goal_nodes: Vec<u32> = goal_chains
        .iter()
        .map(|c| *c.last().expect("top"))
        .collect();
    let start = product.state(poses.start, &start_nodes);
    let goal = product.state(poses.goal, &goal_nodes);
    let (parent, found, _) = product.search(start, goal, Relax::None, usize::MAX);
    figures.product_nodes = parent.len();
    if !found {
        // Who blocks: search again without each part (bounded, so blame costs at most a few
        // times the search that proved there is no path).
        let cap = 4 * parent.len() + 1000;
        let mut blockers = Vec::new();
        for m in 0..m_count {
            if product.search(start, goal, Relax::Manipulator(m), cap).1 {
                blockers.push(Blocker::Manipulator(m));
            }
        }
        if product.search(start, goal, Relax::Workpiece, cap).1 {
            blockers.push(Blocker::Workpiece);
        }
        let mut reached_points: Vec<Point> = parent
            .keys()
            .map(|&s| product.pose(product.codec.get(s, 0)).point)
            .collect();
        reached_points.sort_unstable();
        reached_points.dedup();
        figures.product_seconds = t1.elapsed().as_secs_f64();
        return no_path(
            CoopNoPath::Disconnected {
                reached: parent.len(),
                blockers,
                reached_points,
            },
            figures,
        );
    }
    let mut chain = vec![goal];
    while chain.last() != Some(&start) {
        let p = parent[chain.last().expect("non-empty")];
        chain.push(p);
    }
    chain.reverse();
    let walk: Vec<Vec<u32>> = chain
        .iter()
        .map(|&s| (0..=m_count).map(|i| product.codec.get(s, i)).collect())
        .collect();
    figures.product_seconds = t1.elapsed().as_secs_f64();

    // Follow, every manipulator in parallel, then merge step by step.
    let t2 = Instant::now();
    let followed: Vec<(Vec<Vec<u32>>, Vec<usize>)> = towers
        .par_iter()
        .enumerate()
        .map(|(m, t)| {
            let top: Vec<u32> = walk.iter().map(|s| s[m + 1]).collect();
            t.follow(&top, &t.start_nodes, &goal_chains[m])
        })
        .collect();
    let mut steps = Vec::new();
    let mut at = vec![0usize; m_count];
    for (i, s) in walk.iter().enumerate() {
        let pose = product.pose(s[0]);
        let runs: Vec<std::ops::Range<usize>> = followed
            .iter()
            .zip(&at)
            .map(|((_, origin), &from)| {
                let mut to = from;
                while to < origin.len() && origin[to] == i {
                    to += 1;
                }
                from..to
            })
            .collect();
        let len = runs.iter().map(|r| r.len()).max().unwrap_or(0);
        for j in 0..len {
            let joints = runs
                .iter()
                .zip(&followed)
                .zip(&towers)
                .map(|((r, (st, _)), t)| {
                    let idx = (r.start + j).min(r.end - 1);
                    st[idx]
                        .iter()
                        .enumerate()
                        .map(|(k, &n)| t.point_of(k, n))
                        .collect()
                })
                .collect();
            steps.push(CoopStep { pose, joints });
        }
        for (a, r) in at.iter_mut().zip(&runs) {
            *a = r.end;
        }
    }
    figures.follow_seconds = t2.elapsed().as_secs_f64();
    Ok((CoopVerdict::Path(steps), figures))
}

/// Check that `path` is a valid walk in the joint discrete configuration space of a
/// cooperative problem: first and last steps equal the start and goal (poses and joints),
/// consecutive poses adjacent, every joint moves at most one cell per step, bases fixed,
/// every attitude in its shell and clear, every tip on its grasp point, the work-piece clear.
/// Returns a description of the first violation.
pub fn check_walk(
    grid: &Grid,
    members: &[Member<'_>],
    poses: &PoseSpace<'_>,
    path: &[CoopStep],
) -> Result<(), String> {
    let (Some(first), Some(last)) = (path.first(), path.last()) else {
        return Err("empty path".into());
    };
    if first.pose != poses.start || last.pose != poses.goal {
        return Err("path does not run from the start pose to the goal pose".into());
    }
    for (m, mem) in members.iter().enumerate() {
        if first.joints[m] != mem.start {
            return Err(format!("first step of manipulator {m} is not its start"));
        }
        if last.joints[m] != mem.goal {
            return Err(format!("last step of manipulator {m} is not its goal"));
        }
    }
    for (t, step) in path.iter().enumerate() {
        if !(poses.clear)(step.pose) {
            return Err(format!("step {t}: work-piece not clear"));
        }
        if t > 0 && !poses.adjacent(path[t - 1].pose, step.pose) {
            return Err(format!("step {t}: the work-piece pose jumps"));
        }
        for (m, mem) in members.iter().enumerate() {
            let c = &step.joints[m];
            if c[0] != mem.start[0] {
                return Err(format!("step {t}: base of manipulator {m} moved"));
            }
            if c.last().copied() != Some(poses.grasp_point(step.pose, m)) {
                return Err(format!(
                    "step {t}: tip of manipulator {m} off its grasp point"
                ));
            }
            for (k, arm) in mem.arms.iter().enumerate() {
                if !grid.contains(c[k + 1]) {
                    return Err(format!(
                        "step {t}: manipulator {m} joint {} off grid",
                        k + 1
                    ));
                }
                let Some(di) = arm.shell.find(crate::grid::sub(c[k + 1], c[k])) else {
                    return Err(format!(
                        "step {t}: manipulator {m} arm {} not in its shell",
                        k + 1
                    ));
                };
                if !arm.table.clear(grid.index(c[k]), di) {
                    return Err(format!("step {t}: manipulator {m} arm {} not clear", k + 1));
                }
            }
            if t > 0 {
                for (j, (a, b)) in path[t - 1].joints[m].iter().zip(c).enumerate() {
                    if cheb(*a, *b) > 1 {
                        return Err(format!("step {t}: manipulator {m} joint {j} jumps"));
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clearance::{AttitudeTable, Obstacles, distance_field};
    use crate::grid::Shell;
    use nalgebra::Vector3;

    /// Two one-arm manipulators (length 2 cells) with bases 4 cells apart hold one point: the
    /// tips meet only near the middle column, and the point must pass (4, 2) to get from
    /// (4, 1) to (4, 3).
    fn two_rings(forbid_middle: bool) -> CoopVerdict {
        let grid = Grid {
            origin: Vector3::zeros(),
            cell: 1.0,
            dims: [9, 5, 1],
        };
        let shell = Shell::new(2.0, 1.0, 0.5, 2);
        let obstacles = Obstacles::new(&[]);
        let field = distance_field(&grid, &obstacles);
        let table = AttitudeTable::build(&grid, &shell, 0.1, &obstacles, &field);
        let member = |base: Point, start: Point, goal: Point| Member {
            arms: vec![ArmSpace {
                shell: &shell,
                table: &table,
            }],
            start: vec![base, start],
            goal: vec![base, goal],
        };
        let members = vec![
            member([2, 2, 0], [4, 1, 0], [4, 3, 0]),
            member([6, 2, 0], [4, 1, 0], [4, 3, 0]),
        ];
        let clear = move |w: Pose| !(forbid_middle && w.point == [4, 2, 0]);
        let poses = PoseSpace {
            orientations: 1,
            cyclic: false,
            grasp: vec![vec![[0, 0, 0]; 2]],
            clear: &clear,
            start: Pose {
                point: [4, 1, 0],
                orientation: 0,
            },
            goal: Pose {
                point: [4, 3, 0],
                orientation: 0,
            },
        };
        solve(&grid, members, &poses, u64::MAX, || {}).unwrap().0
    }

    #[test]
    fn the_held_point_passes_the_middle() {
        let CoopVerdict::Path(steps) = two_rings(false) else {
            panic!("expected a path");
        };
        assert!(steps.iter().any(|s| s.pose.point == [4, 2, 0]));
        for s in &steps {
            assert_eq!(s.joints[0][1], s.joints[1][1], "both tips on the point");
        }
    }

    /// With the middle forbidden to the work-piece, each part alone is to blame: without the
    /// work-piece's restriction the point passes the middle, and without either manipulator
    /// the point could go round the other's ring.
    #[test]
    fn a_blocked_middle_is_blamed_on_every_part_that_alone_would_free_it() {
        match two_rings(true) {
            CoopVerdict::NoPath(CoopNoPath::Disconnected { blockers, .. }) => {
                assert_eq!(
                    blockers,
                    vec![
                        Blocker::Manipulator(0),
                        Blocker::Manipulator(1),
                        Blocker::Workpiece
                    ]
                );
            }
            other => panic!("expected a disconnection, got {other:?}"),
        }
    }
}
