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
            return Ok(extend(placed, &seen, key(t, u), |u| point(u)));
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
