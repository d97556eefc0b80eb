//! The product graph of a cooperative problem (see the [parent module](super)): one node per
//! work-piece pose and choice of every manipulator's tip node there, packed into 128 bits;
//! its successors, the weighted A* search over it, the who-blocks analysis when the search
//! fails, and the following and merging of the manipulators' walks when it succeeds.
//!
//! Entry points (for [`super::solve`]): [`Product::new`], [`Product::state`],
//! [`Product::search`], [`Product::who_blocks`], [`Product::walk`], [`Product::follow`].

use rayon::prelude::*;

use super::{Blocker, CoopNoPath, CoopStep, CoopStuck, CoopTest, Followed};
use crate::grid::{Grid, Point, add, cheb};
use crate::tower::{BuildError, Placed, TipTower};
use crate::workpiece::{Pose, PoseSpace};

/// The walks of the members followed first ([`Product::follow_apart`]), per member, kept
/// for the other orders with the same test: one per test (a grid gap's rung of one walk).
pub struct FirstFollows(Vec<std::sync::OnceLock<FirstFollow>>);

/// A first member's walk (steps and their origins), or where it stopped.
type FirstFollow = Result<(Vec<Vec<u32>>, Vec<usize>), crate::tower::StuckLevel>;

impl FirstFollows {
    /// None kept yet, for `members` members.
    pub fn new(members: usize) -> FirstFollows {
        FirstFollows((0..members).map(|_| std::sync::OnceLock::new()).collect())
    }
}

/// A product node packed into 128 bits: the pose key, then every manipulator's tip node.
pub(super) type State = u128;

/// What [`Product::search`] knows of a state it reached: its best cost, the state it was
/// reached from with that cost, and whether it was expanded at that cost.
#[derive(Debug, Clone, Copy)]
pub(super) struct Mark {
    cost: u32,
    parent: Key,
    expanded: bool,
}

impl Mark {
    fn new(cost: u32, parent: State) -> Mark {
        Mark {
            cost,
            parent: Key::of(parent),
            expanded: false,
        }
    }

    /// The state it was reached from.
    pub(super) fn parent(&self) -> State {
        self.parent.state()
    }
}

/// A state as [`Reached`] keeps it: two 64-bit halves, so that an entry is aligned to 8
/// bytes (40 with its mark, where a `u128` made it 64: the search's lookups are most of its
/// time, and fewer bytes per entry miss the cache less).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub(super) struct Key([u64; 2]);

impl Key {
    fn of(s: State) -> Key {
        Key([s as u64, (s >> 64) as u64])
    }

    pub(super) fn state(self) -> State {
        self.0[0] as u128 | (self.0[1] as u128) << 64
    }
}

/// What a [`Product::search`] returns: what it reached, whether it reached the goal, and
/// whether a cap cut it short.
pub(super) type SearchResult = (Reached, bool, bool);

/// Every state a [`Product::search`] reached. (A fast hash: read by key, or its keys sorted,
/// so its order cannot reach a result.)
pub(super) type Reached = crate::FastMap<Key, Mark>;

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

pub(super) struct Product<'p, 'a> {
    grid: &'p Grid,
    pub(super) towers: &'p [TipTower<'a>],
    poses: &'p PoseSpace<'p>,
    codec: Codec,
    moves: Vec<Point>,
    /// The most product nodes a search may see (the memory the towers leave).
    pub(super) max_seen: usize,
    /// The successor lists of the states expanded so far by searches that relax nothing,
    /// before any avoided pose is taken out ([`Product::successors_of`]): the re-routed
    /// searches expand the same states again (fig. 11: 6,959 expansions of 2,608 states).
    known: std::sync::Mutex<crate::FastMap<State, std::sync::Arc<[State]>>>,
    /// How many states `known`'s lists hold (at most [`Product::max_seen`] /
    /// [`KNOWN_SHARE`]).
    known_states: std::sync::atomic::AtomicUsize,
}

/// Which part a search ignores (to find out who blocks).
#[derive(Clone, Copy, PartialEq)]
pub(super) enum Relax {
    None,
    Manipulator(usize),
    Workpiece,
}

/// What a search must not enter (a re-routed walk's, [`super::Follower::reroute`]): pose
/// keys, and single product states (a pose with those top nodes).
#[derive(Debug, Clone, Default)]
pub(super) struct Avoid {
    pub(super) poses: crate::FastSet<u32>,
    pub(super) states: crate::FastSet<State>,
    /// Price a state by the room its top nodes leave the following ([`Product::tightness`]),
    /// not by its step alone.
    pub(super) roomy: bool,
}

impl Avoid {
    pub(super) fn new() -> Avoid {
        Avoid::default()
    }

    /// Nothing avoided, states priced by their room ([`Avoid::roomy`]).
    pub(super) fn roomy() -> Avoid {
        Avoid {
            roomy: true,
            ..Avoid::default()
        }
    }
}

/// The cost of a step in a roomy search ([`Avoid::roomy`]).
const ROOMY_STEP: u32 = 4;

/// Top nodes with fewer members than this cost a roomy search more ([`Product::tightness`]).
/// (Fig. 11 plans arm-clear with 8 and a weight of 1 to 4 steps for a node with one member;
/// with 12 or 16 and a weight of 2 it does not.)
const ROOMY_MEMBERS: u32 = 8;

/// How many expansions a watched search ([`Product::search_watched`]) makes between two
/// looks of its watcher.
const WATCH_EVERY: usize = 256;

/// Marks a relaxed manipulator's field.
const RELAXED: u32 = 0;

/// The successor lists a [`Product`] keeps hold at most one state (16 bytes) per this many
/// nodes a search may see ([`super::PRODUCT_NODE_BYTES`], 112 bytes, each): 2 bytes more per
/// 112, under 2 % over the memory the search tables may take.
const KNOWN_SHARE: usize = 8;

impl<'p, 'a> Product<'p, 'a> {
    /// The product graph over `towers`' top levels and the poses. Fails when its nodes do not
    /// fit in 128 bits (see [`super::solve`]).
    pub(super) fn new(
        grid: &'p Grid,
        towers: &'p [TipTower<'a>],
        poses: &'p PoseSpace<'p>,
    ) -> Result<Self, BuildError> {
        let mut sizes = vec![grid.len() * poses.orientations];
        sizes.extend(towers.iter().map(|t| t.top().len()));
        let Some(codec) = Codec::new(&sizes) else {
            return Err(BuildError::TooLarge {
                level: usize::MAX,
                nodes: sizes.iter().sum(),
                bytes: 0,
            });
        };
        let mut moves: Vec<Point> = vec![[0, 0, 0]];
        moves.extend(grid.neighbour_offsets());
        Ok(Product {
            grid,
            towers,
            poses,
            codec,
            moves,
            max_seen: usize::MAX,
            known: Default::default(),
            known_states: Default::default(),
        })
    }
}

impl Product<'_, '_> {
    fn key(&self, w: Pose) -> u32 {
        (self.grid.index(w.point) * self.poses.orientations + w.orientation) as u32
    }
    pub(super) fn pose(&self, key: u32) -> Pose {
        let k = self.poses.orientations;
        Pose {
            point: self.grid.point(key as usize / k),
            orientation: key as usize % k,
        }
    }
    /// The product state of pose key `key` with these top nodes.
    pub(super) fn state_of_key(&self, key: u32, nodes: &[u32]) -> State {
        self.state(self.pose(key), nodes)
    }

    pub(super) fn state(&self, w: Pose, nodes: &[u32]) -> State {
        let mut s = self.codec.set(0, 0, self.key(w));
        for (m, &n) in nodes.iter().enumerate() {
            s = self.codec.set(s, m + 1, n);
        }
        s
    }

    /// Successors of `s`, in a fixed order.
    pub(super) fn successors(
        &self,
        s: State,
        (relax, avoid): (Relax, &Avoid),
        out: &mut Vec<State>,
        opts: &mut [Vec<u32>],
    ) {
        let w = self.pose(self.codec.get(s, 0));
        let m_count = self.towers.len();
        // Per manipulator, what every pose move reads: its grasp point now, its top node and
        // that node's neighbours (sorted).
        let at: Vec<(Point, u32, &[u32])> = (self.towers.iter().enumerate())
            .map(|(m, tower)| {
                let here = self.codec.get(s, m + 1);
                let nb = if relax == Relax::Manipulator(m) {
                    &[][..]
                } else {
                    tower.top().neighbours(here)
                };
                (self.poses.grasp_point(w, m), here, nb)
            })
            .collect();
        for o2 in self.poses.orientation_moves(w.orientation) {
            'pose: for d in &self.moves {
                if o2 == w.orientation && *d == [0, 0, 0] {
                    continue;
                }
                let w2 = Pose {
                    point: add(w.point, *d),
                    orientation: o2,
                };
                if !self.grid.contains(w2.point) || avoid.poses.contains(&self.key(w2)) {
                    continue;
                }
                for (m, (tower, &(g1, here, nb))) in self.towers.iter().zip(&at).enumerate() {
                    let o = &mut opts[m];
                    o.clear();
                    if relax == Relax::Manipulator(m) {
                        o.push(RELAXED);
                        continue;
                    }
                    let g2 = self.poses.grasp_point(w2, m);
                    if !self.grid.contains(g2) || cheb(g1, g2) > 1 {
                        continue 'pose;
                    }
                    if g1 == g2 {
                        o.push(here);
                        continue;
                    }
                    // The neighbours at g2: sorted, and a point's nodes are a run of ids.
                    let at = tower.top().nodes_at(self.grid.index(g2));
                    let lo = nb.partition_point(|&v| v < at.start);
                    let hi = lo + nb[lo..].partition_point(|&v| v < at.end);
                    o.extend_from_slice(&nb[lo..hi]);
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

    /// [`Product::successors`] of `s`, relaxing nothing, avoiding `avoid`'s poses: from the
    /// list of a search that expanded `s` before, where one is kept ([`Product::known`]).
    /// The same states in the same order: a pose's successors are those whose pose key
    /// (field 0) is its key, and avoiding it leaves them out.
    pub(super) fn successors_of(
        &self,
        s: State,
        avoid: &Avoid,
        out: &mut Vec<State>,
        opts: &mut [Vec<u32>],
    ) {
        use std::sync::atomic::Ordering::Relaxed;
        let kept = self
            .known
            .lock()
            .expect("no search panics")
            .get(&s)
            .cloned();
        let list = kept.unwrap_or_else(|| {
            let mut all = Vec::new();
            self.successors(s, (Relax::None, &Avoid::new()), &mut all, opts);
            let list: std::sync::Arc<[State]> = all.into();
            // Room for the list taken in one step, so searches side by side stay within it.
            let room = self.known_states.fetch_update(Relaxed, Relaxed, |held| {
                (held + list.len() <= self.max_seen / KNOWN_SHARE).then_some(held + list.len())
            });
            if room.is_ok() {
                let mut known = self.known.lock().expect("no search panics");
                known.insert(s, list.clone());
            }
            list
        });
        if avoid.poses.is_empty() {
            out.extend_from_slice(&list);
        } else {
            let kept = |t: &&State| !avoid.poses.contains(&self.codec.get(**t, 0));
            out.extend(list.iter().filter(kept));
        }
    }

    /// How many states the kept successor lists hold ([`Product::known`]).
    #[cfg(test)]
    pub(super) fn kept_states(&self) -> usize {
        self.known_states.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Field `i` of state `s`: its pose key (0), or manipulator `i - 1`'s top node.
    pub(super) fn field(&self, s: State, i: usize) -> u32 {
        self.codec.get(s, i)
    }

    /// Lower bound on the moves from pose `w` to the goal pose.
    pub(super) fn h(&self, w: Pose) -> u32 {
        let g = self.poses.goal;
        let k = self.poses.orientations as i64;
        let d = (w.orientation as i64 - g.orientation as i64).abs();
        let od = if self.poses.cyclic { d.min(k - d) } else { d };
        cheb(w.point, g.point).max(od as i32) as u32
    }

    /// How little room state `s` leaves the arm-apart following: for every manipulator whose
    /// top node has fewer than [`ROOMY_MEMBERS`] members (level nodes the arm below the tip
    /// may take), 2 [`ROOMY_STEP`] times the share of them it lacks (up to two steps more
    /// for a node with one member). A walk through such nodes pins the arms near the tips
    /// to a few places, where the arms of the others may stand: on Fig. 11 the first walk
    /// passes top nodes of 1 to 4 members near the goal (against 12 to 90 elsewhere), which
    /// leave the top arm of 'm1' only a way through the goal pose of the top arm of 'm2'.
    fn tightness(&self, s: State) -> u32 {
        let mut cost = 0;
        for (m, tower) in self.towers.iter().enumerate() {
            let n = tower.top().members(self.codec.get(s, m + 1)).len() as u32;
            cost += ROOMY_MEMBERS.saturating_sub(n) * ROOMY_STEP * 2 / ROOMY_MEMBERS;
        }
        cost
    }

    /// Weighted A* (f = g + 2h; ties by insertion order, so deterministic) from `start` to
    /// `goal`, expanding at most `cap` nodes, seeing at most [`Product::max_seen`] and never
    /// entering a pose of `avoid`. Returns what it reached, whether the goal was reached, and
    /// whether a cap cut the search short.
    /// Which nodes are reachable does not depend on the order, so a search that ends without
    /// the goal (and avoids nothing) proves there is no path.
    pub(super) fn search(
        &self,
        start: State,
        goal: State,
        (relax, avoid): (Relax, &Avoid),
        cap: usize,
    ) -> (Reached, bool, bool) {
        self.search_within(start, goal, (relax, avoid), (cap, self.max_seen))
    }

    /// [`Product::search`] seeing at most `max_seen` states (at most [`Product::max_seen`]):
    /// for searches that run side by side and share the memory.
    pub(super) fn search_within(
        &self,
        start: State,
        goal: State,
        (relax, avoid): (Relax, &Avoid),
        (cap, max_seen): (usize, usize),
    ) -> (Reached, bool, bool) {
        let (seen, found, capped, _) =
            self.search_watched(start, goal, (relax, avoid), (cap, max_seen), &|_| false);
        (seen, found, capped)
    }

    /// [`Product::search_within`] that tells `watch` how many states it has seen every
    /// [`WATCH_EVERY`] expansions, and stops (the last flag set, nothing else) where `watch`
    /// says so: for a search run beside another, whose answer is used only where it ran to
    /// its end (then it is the one it would give alone).
    pub(super) fn search_watched(
        &self,
        start: State,
        goal: State,
        (relax, avoid): (Relax, &Avoid),
        (cap, max_seen): (usize, usize),
        watch: &(dyn Fn(usize) -> bool + Sync),
    ) -> (Reached, bool, bool, bool) {
        use std::cmp::Reverse;
        let max_seen = max_seen.min(self.max_seen);
        let norm = |s: State| match relax {
            Relax::Manipulator(m) => self.codec.set(s, m + 1, RELAXED),
            _ => s,
        };
        let (start, goal) = (norm(start), norm(goal));
        let mut seen = Reached::default();
        seen.insert(Key::of(start), Mark::new(0, start));
        if start == goal {
            return (seen, true, false, false);
        }
        // A step's cost: 1, or ROOMY_STEP and the state's tightness (the heuristic scaled
        // alike, so it still never overestimates).
        let unit = if avoid.roomy { ROOMY_STEP } else { 1 };
        let mut heap = std::collections::BinaryHeap::new();
        let mut seq = 0u64;
        heap.push((
            Reverse(2 * unit * self.h(self.pose(self.codec.get(start, 0)))),
            Reverse(seq),
            start,
        ));
        let mut buf = Vec::new();
        let mut opts: Vec<Vec<u32>> = vec![Vec::new(); self.towers.len()];
        let mut expanded = 0usize;
        while let Some((_, _, s)) = heap.pop() {
            let mark = seen.get_mut(&Key::of(s)).expect("pushed states are seen");
            let (gs, again) = (mark.cost, mark.expanded);
            mark.expanded = true;
            expanded += 1;
            if expanded.is_multiple_of(WATCH_EVERY) && watch(seen.len()) {
                return (seen, false, false, true);
            }
            if expanded > cap {
                return (seen, false, true, false);
            }
            if seen.len() > max_seen {
                return (seen, false, true, false);
            }
            // Expanded before at this cost: every successor already has a cost at most what
            // this expansion would give it, so it would change nothing (it still counts).
            if again {
                continue;
            }
            buf.clear();
            if relax == Relax::None {
                self.successors_of(s, avoid, &mut buf, &mut opts);
            } else {
                self.successors(s, (relax, avoid), &mut buf, &mut opts);
            }
            for &t in &buf {
                if avoid.states.contains(&t) {
                    continue;
                }
                let gt = gs + unit + if avoid.roomy { self.tightness(t) } else { 0 };
                // A state met for the first time costs more than any path (u32::MAX).
                let mark = seen.entry(Key::of(t)).or_insert(Mark::new(u32::MAX, s));
                if mark.cost <= gt {
                    continue;
                }
                *mark = Mark::new(gt, s);
                if t == goal {
                    return (seen, true, false, false);
                }
                seq += 1;
                let f = gt + 2 * unit * self.h(self.pose(self.codec.get(t, 0)));
                heap.push((Reverse(f), Reverse(seq), t));
            }
        }
        (seen, false, false, false)
    }

    /// Why the search from `start` (`parent`: what it reached) does not reach `goal`: search
    /// again without each part (bounded, so blame costs at most a few times the search that
    /// proved there is no path).
    pub(super) fn who_blocks(&self, start: State, goal: State, parent: &Reached) -> CoopNoPath {
        let cap = 4 * parent.len() + 1000;
        let mut blockers = Vec::new();
        for m in 0..self.towers.len() {
            if self
                .search(start, goal, (Relax::Manipulator(m), &Avoid::new()), cap)
                .1
            {
                blockers.push(Blocker::Manipulator(m));
            }
        }
        if self
            .search(start, goal, (Relax::Workpiece, &Avoid::new()), cap)
            .1
        {
            blockers.push(Blocker::Workpiece);
        }
        let mut reached_points: Vec<Point> = parent
            .keys()
            .map(|&s| self.pose(self.codec.get(s.state(), 0)).point)
            .collect();
        reached_points.sort_unstable();
        reached_points.dedup();
        CoopNoPath::Disconnected {
            reached: parent.len(),
            blockers,
            reached_points,
        }
    }

    /// The product walk from `start` to `goal` read back from a search's `parent` map: per
    /// step the pose key, then every manipulator's tip node.
    pub(super) fn walk(&self, parent: &Reached, start: State, goal: State) -> Vec<Vec<u32>> {
        let mut chain = vec![goal];
        while chain.last() != Some(&start) {
            let p = parent[&Key::of(*chain.last().expect("non-empty"))].parent();
            chain.push(p);
        }
        chain.reverse();
        chain
            .iter()
            .map(|&s| {
                (0..=self.towers.len())
                    .map(|i| self.codec.get(s, i))
                    .collect()
            })
            .collect()
    }

    /// Follow the product `walk`: every manipulator follows its walk of top-level nodes down
    /// to its base (in parallel, ending at its `goal_chains` entry), then [`Product::merge`].
    pub(super) fn follow(&self, walk: &[Vec<u32>], goal_chains: &[Vec<u32>]) -> Vec<CoopStep> {
        let followed: Vec<(Vec<Vec<u32>>, Vec<usize>)> = self
            .towers
            .par_iter()
            .enumerate()
            .map(|(m, t)| {
                let top: Vec<u32> = walk.iter().map(|s| s[m + 1]).collect();
                t.follow(&top, &t.start_nodes, &goal_chains[m])
            })
            .collect();
        self.merge(walk, &followed)
    }

    /// [`Product::follow`] keeping the arms apart (DESIGN §9): the manipulators follow one
    /// after another in `order`, each from its tip down ([`TipTower::follow_apart`]); `test`
    /// is asked for manipulator `m`'s `i`-th arm placed with the walks of the manipulators
    /// already followed (see [`CoopTest`]).
    ///
    /// The first manipulator in `order` follows with only every member's start and goal
    /// fixed, the same whatever comes after it: its walk (or where it stopped) is taken from
    /// `firsts[m]` when an order before this one, with the same `test`, left it there, and
    /// left there otherwise.
    pub(super) fn follow_apart(
        &self,
        (walk, goal_chains): (&[Vec<u32>], &[Vec<u32>]),
        test: &CoopTest,
        order: &[usize],
        budgets: (usize, usize),
        firsts: &FirstFollows,
    ) -> Result<Vec<CoopStep>, CoopStuck> {
        let mut followed = vec![(Vec::new(), Vec::new()); self.towers.len()];
        // Before a manipulator follows, what is fixed of it: its start at the first product
        // step and its goal at the last.
        let last = walk.len() - 1;
        let mut done: Vec<Option<Followed>> = (self.towers.iter().zip(goal_chains))
            .map(|(t, goal)| {
                let chain = |c: &[u32]| -> Vec<Point> {
                    c.iter()
                        .enumerate()
                        .map(|(k, &n)| t.point_of(k, n))
                        .collect()
                };
                Some(Followed {
                    points: vec![chain(&t.start_nodes), chain(goal)],
                    origin: vec![0, last],
                })
            })
            .collect();
        for (j, &m) in order.iter().enumerate() {
            let t = &self.towers[m];
            let top: Vec<u32> = walk.iter().map(|s| s[m + 1]).collect();
            let level_test = |i: usize, joints: &[Point], p: Point, below: &Placed, at: usize| {
                test(m, i, joints, p, below.origin[at], &done)
            };
            let follow = || {
                t.follow_apart(
                    &top,
                    (&t.start_nodes, &goal_chains[m]),
                    &level_test,
                    budgets,
                )
            };
            let got = if j == 0 {
                firsts.0[m].get_or_init(follow).clone()
            } else {
                follow()
            };
            let (steps, origin) = got.map_err(|level| CoopStuck { member: m, level })?;
            done[m] = Some(Followed {
                points: steps
                    .iter()
                    .map(|st| {
                        st.iter()
                            .enumerate()
                            .map(|(k, &n)| t.point_of(k, n))
                            .collect()
                    })
                    .collect(),
                origin: origin.clone(),
            });
            followed[m] = (steps, origin);
        }
        Ok(self.merge(walk, &followed))
    }

    /// The pose of every step of a product walk.
    pub(super) fn poses_of(&self, walk: &[Vec<u32>]) -> Vec<Pose> {
        walk.iter().map(|s| self.pose(s[0])).collect()
    }

    /// The keys of the poses with the orientation of pose key `key` and a reference point
    /// within one cell of its (inside the grid).
    pub(super) fn around(&self, key: u32) -> Vec<u32> {
        let w = self.pose(key);
        self.moves
            .iter()
            .map(|&d| add(w.point, d))
            .filter(|&p| self.grid.contains(p))
            .map(|point| {
                self.key(Pose {
                    point,
                    orientation: w.orientation,
                })
            })
            .collect()
    }

    /// Merge the manipulators' followed walks step by step: at every product step their inner
    /// moves (the steps whose origin is that product step) run side by side, the shorter ones
    /// holding still at their last configuration.
    fn merge(&self, walk: &[Vec<u32>], followed: &[(Vec<Vec<u32>>, Vec<usize>)]) -> Vec<CoopStep> {
        let mut steps = Vec::new();
        let mut at = vec![0usize; self.towers.len()];
        for (i, s) in walk.iter().enumerate() {
            let pose = self.pose(s[0]);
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
                    .zip(followed)
                    .zip(self.towers)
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
        steps
    }
}
