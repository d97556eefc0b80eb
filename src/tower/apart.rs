//! Following that keeps the arms apart (DESIGN §9): the walk of one level from the walk of
//! the level below, chosen so that the arm it adds keeps clear of the arms already placed.
//!
//! [`expand`](super::follow::expand) takes the first witness a breadth-first search finds.
//! Here every choice the following has is searched at once: a state is `(t, u)`, step `t` of
//! the walk below and a member `u` of its node; from it the new arm moves inside the
//! component (`(t, u')`, everything below holding still) or steps with the walk
//! (`(t + 1, v)`, `v` equal to or joined with `u`, a member of the next node: the witness
//! pairs). A state is allowed only when the caller's test says the new arm keeps apart from
//! the fixed ones at that step. A* over these states (each state costs one plan step, plus up
//! to one more where the new arm passes the fixed ones tightly, so the walk keeps room for
//! the arms above; the remaining steps and the grid distance to the goal member bound what is
//! left, so the bound is consistent) finds the cheapest such walk, or proves that the walk
//! below leaves none.
//! States are visited in a fixed order (f, then the later step, then the lower node id), so
//! the walk is the same on every run.

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashMap};

use super::level::Level;
use crate::grid::{Grid, Point, cheb};

/// The cost of one step of the walk; a state's extra cost for being tight is at most this.
pub const STEP: usize = 8;

/// The test of an arm-apart following ([`Tower::follow_apart`](super::Tower::follow_apart)):
/// arm `k`, the joints below it, its end's grid point, the progress of the walk below;
/// `Ok(cost)` or `Err(arm in the way)`.
pub type ApartTest<'a> = dyn Fn(usize, &[Point], Point, f64) -> Result<usize, usize> + 'a;

/// The test of [`expand_apart2`]: arm `k - 1` (`true`) or arm `k`, the step, the joints
/// placed between the walk below and it, its end's grid point; as [`ApartTest`].
pub type PairTest<'a> = dyn Fn(bool, usize, &[Point], Point) -> Result<usize, usize> + 'a;

/// The walk of the levels placed so far: per step, each level's node and joint's grid point.
#[derive(Debug, Clone, Default)]
pub struct Placed {
    /// `nodes[t][k]`: the node of level `k` at step `t`.
    pub nodes: Vec<Vec<u32>>,
    /// `points[t][k]`: the grid point of joint `k` at step `t`.
    pub points: Vec<Vec<Point>>,
}

/// Why the following could not keep the new arm apart.
#[derive(Debug, Clone, PartialEq)]
pub struct Stuck {
    /// The furthest step of the walk below that the new arm reached.
    pub step: usize,
    /// The fixed arms that blocked the states tried there, most often first (indices as the
    /// caller's test gave them).
    pub blocked_by: Vec<usize>,
    /// Whether the search stopped at its state budget rather than running out of states.
    pub budget: bool,
}

/// One level of an arm-apart following: `placed` is the walk of the levels below
/// (`walk_lvl` holds the nodes of its last level), and the result is that walk with one more
/// level, a node of `member_lvl` per step, from `start_member` to `goal_member`. `apart(t,
/// p)` is `Ok(cost)` when the new joint at grid point `p` keeps the new arm apart from the
/// fixed arms at step `t` of `placed` (`cost`, at most [`STEP`], is what a tight state costs
/// on top of its step: the search prefers room), else `Err(arm)`, the arm in its way. At most
/// `budget` states are expanded.
pub(crate) fn expand_apart(
    grid: &Grid,
    walk_lvl: &Level,
    member_lvl: &Level,
    placed: &Placed,
    (start_member, goal_member): (u32, u32),
    apart: &dyn Fn(usize, Point) -> Result<usize, usize>,
    budget: usize,
) -> Result<Placed, Stuck> {
    let steps = placed.nodes.len();
    let last = steps - 1;
    let node = |t: usize| *placed.nodes[t].last().expect("non-empty step");
    let point = |u: u32| grid.point(member_lvl.node_pos[u as usize] as usize);
    let goal_point = point(goal_member);
    let h = |t: usize, u: u32| STEP * (last - t).max(cheb(point(u), goal_point) as usize);
    let key = |t: usize, u: u32| ((t as u64) << 32) | u as u64;
    // How often each fixed arm blocked a state, by the state's step.
    let mut blocked: HashMap<(usize, usize), usize> = HashMap::new();
    let mut furthest = 0;
    // Best cost so far and parent key of every state seen.
    let mut seen: HashMap<u64, (usize, u64)> = HashMap::new();
    let mut heap = BinaryHeap::new();
    let is_member = |t: usize, u: u32| walk_lvl.members(node(t)).binary_search(&u).is_ok();
    if !is_member(0, start_member) || apart(0, point(start_member)).is_err() {
        return Err(Stuck {
            step: 0,
            blocked_by: apart(0, point(start_member)).err().into_iter().collect(),
            budget: false,
        });
    }
    seen.insert(key(0, start_member), (0, u64::MAX));
    heap.push((
        Reverse(h(0, start_member)),
        0usize,
        Reverse(start_member),
        0usize,
    ));
    let mut expanded = 0;
    while let Some((_, t, Reverse(u), g)) = heap.pop() {
        if seen[&key(t, u)].0 < g {
            continue;
        }
        if t == last && u == goal_member {
            return Ok(extend(placed, &seen, key(t, u), point));
        }
        expanded += 1;
        if expanded > budget {
            return Err(stuck(furthest, blocked, true));
        }
        furthest = furthest.max(t);
        // Inside the component at step t, then with the walk into step t + 1.
        let inner = member_lvl.neighbours(u).iter().map(|&w| (t, w));
        let onward = (t < last)
            .then(|| std::iter::once(u).chain(member_lvl.neighbours(u).iter().copied()))
            .into_iter()
            .flatten()
            .map(|w| (t + 1, w));
        for (t2, w) in inner.chain(onward) {
            if !is_member(t2, w) {
                continue;
            }
            if seen
                .get(&key(t2, w))
                .is_some_and(|&(best, _)| best <= g + STEP)
            {
                continue;
            }
            let g2 = match apart(t2, point(w)) {
                Ok(cost) => g + STEP + cost.min(STEP),
                Err(arm) => {
                    *blocked.entry((t2, arm)).or_default() += 1;
                    continue;
                }
            };
            if seen.get(&key(t2, w)).is_some_and(|&(best, _)| best <= g2) {
                continue;
            }
            seen.insert(key(t2, w), (g2, key(t, u)));
            heap.push((Reverse(g2 + h(t2, w)), t2, Reverse(w), g2));
        }
    }
    Err(stuck(furthest, blocked, false))
}

/// The walk `placed` with the new level's states on the way to `goal` (parents in `seen`).
fn extend(
    placed: &Placed,
    seen: &HashMap<u64, (usize, u64)>,
    goal: u64,
    point: impl Fn(u32) -> Point,
) -> Placed {
    let mut states = vec![goal];
    while let Some(&(_, parent)) = seen.get(states.last().expect("non-empty")) {
        if parent == u64::MAX {
            break;
        }
        states.push(parent);
    }
    states.reverse();
    let mut out = Placed::default();
    for s in states {
        let (t, u) = ((s >> 32) as usize, s as u32);
        let mut nodes = placed.nodes[t].clone();
        nodes.push(u);
        let mut points = placed.points[t].clone();
        points.push(point(u));
        out.nodes.push(nodes);
        out.points.push(points);
    }
    out
}

/// A [`Stuck`] at step `step`, the blockers of the states at and after it sorted by how often
/// they blocked (then by index).
fn stuck(step: usize, blocked: HashMap<(usize, usize), usize>, budget: bool) -> Stuck {
    let mut count: HashMap<usize, usize> = HashMap::new();
    for ((t, arm), n) in blocked {
        if t >= step {
            *count.entry(arm).or_default() += n;
        }
    }
    let mut by: Vec<(usize, usize)> = count.into_iter().collect();
    by.sort_by_key(|&(arm, n)| (Reverse(n), arm));
    Stuck {
        step,
        blocked_by: by.into_iter().map(|(arm, _)| arm).collect(),
        budget,
    }
}

/// Two levels of an arm-apart following at once, when the walk of the lower one left the upper
/// one no way ([`expand_apart`] failed for it): `placed` is the walk below both, and a state
/// is `(t, a, b)`, `a` a member of the node of step `t` (arm `k - 1`'s end, a node of
/// `a_lvl`) and `b` a member of `a` (arm `k`'s end, a node of `b_lvl`); both move at once,
/// each by an equal or joined node, inside the step or with the walk. `apart` is the test of
/// [`expand_apart`] for arm `k - 1` (`lower = true`) and arm `k`. The search is exhaustive for
/// the walk below both, so it finds the walks of arm `k - 1` that leave arm `k` a way.
pub(crate) fn expand_apart2(
    grid: &Grid,
    levels: (&Level, &Level, &Level),
    placed: &Placed,
    goals: ((u32, u32), (u32, u32)),
    apart: &PairTest,
    budget: usize,
) -> Result<Placed, Stuck> {
    let (walk_lvl, a_lvl, b_lvl) = levels;
    let ((a0, b0), (ga, gb)) = goals;
    let last = placed.nodes.len() - 1;
    let node = |t: usize| *placed.nodes[t].last().expect("non-empty step");
    let pa = |u: u32| grid.point(a_lvl.node_pos[u as usize] as usize);
    let pb = |u: u32| grid.point(b_lvl.node_pos[u as usize] as usize);
    let h = |t: usize, a: u32, b: u32| {
        let c = cheb(pa(a), pa(ga)).max(cheb(pb(b), pb(gb))) as usize;
        STEP * (last - t).max(c)
    };
    type Key = (u32, u32, u32);
    let mut seen: HashMap<Key, (usize, Key)> = HashMap::new();
    let root: Key = (u32::MAX, 0, 0);
    let mut heap = BinaryHeap::new();
    let mut blocked: HashMap<(usize, usize), usize> = HashMap::new();
    let mut furthest = 0;
    // The cost of a state, or the arm in its way.
    let cost = |t: usize, a: u32, b: u32| -> Result<usize, usize> {
        let c1 = apart(true, t, &[], pa(a))?;
        let c2 = apart(false, t, &[pa(a)], pb(b))?;
        Ok(c1.max(c2).min(STEP))
    };
    if cost(0, a0, b0).is_err() {
        return Err(stuck(0, blocked, false));
    }
    seen.insert((0, a0, b0), (0, root));
    heap.push((Reverse(h(0, a0, b0)), 0usize, Reverse((a0, b0)), 0usize));
    let mut expanded = 0;
    while let Some((_, t, Reverse((a, b)), g)) = heap.pop() {
        let here: Key = (t as u32, a, b);
        if seen[&here].0 < g {
            continue;
        }
        if t == last && a == ga && b == gb {
            return Ok(extend2(placed, &seen, here, root, (pa, pb)));
        }
        expanded += 1;
        if expanded > budget {
            return Err(stuck(furthest, blocked, true));
        }
        furthest = furthest.max(t);
        let steps = [t, t + 1];
        for &t2 in &steps[..if t < last { 2 } else { 1 }] {
            let a_members = walk_lvl.members(node(t2));
            let a_next = std::iter::once(a).chain(a_lvl.neighbours(a).iter().copied());
            for a2 in a_next.filter(|x| a_members.binary_search(x).is_ok()) {
                let b_members = a_lvl.members(a2);
                let b_next = std::iter::once(b).chain(b_lvl.neighbours(b).iter().copied());
                for b2 in b_next.filter(|x| b_members.binary_search(x).is_ok()) {
                    let key: Key = (t2 as u32, a2, b2);
                    if key == here || seen.get(&key).is_some_and(|&(best, _)| best <= g + STEP) {
                        continue;
                    }
                    let g2 = match cost(t2, a2, b2) {
                        Ok(c) => g + STEP + c,
                        Err(arm) => {
                            *blocked.entry((t2, arm)).or_default() += 1;
                            continue;
                        }
                    };
                    if seen.get(&key).is_some_and(|&(best, _)| best <= g2) {
                        continue;
                    }
                    seen.insert(key, (g2, here));
                    heap.push((Reverse(g2 + h(t2, a2, b2)), t2, Reverse((a2, b2)), g2));
                }
            }
        }
    }
    Err(stuck(furthest, blocked, false))
}

/// The walk `placed` with the two new levels' states on the way to `goal`.
fn extend2<K: Copy + Eq + std::hash::Hash + Into<(u32, u32, u32)>>(
    placed: &Placed,
    seen: &HashMap<K, (usize, K)>,
    goal: K,
    root: K,
    (pa, pb): (impl Fn(u32) -> Point, impl Fn(u32) -> Point),
) -> Placed {
    let mut states = vec![goal];
    while let Some(&(_, parent)) = seen.get(states.last().expect("non-empty")) {
        if parent == root {
            break;
        }
        states.push(parent);
    }
    states.reverse();
    let mut out = Placed::default();
    for s in states {
        let (t, a, b) = s.into();
        let mut nodes = placed.nodes[t as usize].clone();
        nodes.extend([a, b]);
        let mut points = placed.points[t as usize].clone();
        points.extend([pa(a), pb(b)]);
        out.nodes.push(nodes);
        out.points.push(points);
    }
    out
}
