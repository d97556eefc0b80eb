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

use super::joint::{JOINT_LEVELS, expand_joint};
use super::level::Level;
use super::members::{Owners, StepSets};
use crate::grid::{Grid, Point, cheb};

/// The cost of one step of the walk; a state's extra cost for being tight is at most this.
pub const STEP: usize = 8;

/// The test of an arm-apart following ([`Tower::follow_apart`](super::Tower::follow_apart)):
/// arm `k`, the joints below it, its end's grid point, the progress of the walk below;
/// `Ok(cost)` or `Err(arm in the way)`.
pub type ApartTest<'a> = dyn Fn(usize, &[Point], Point, f64) -> Result<usize, usize> + 'a;

/// The test of [`expand_apart2`]: arm `k - 1` (`true`) or arm `k`, the step, the joints
/// placed between the walk below and it, its end's grid point; as [`ApartTest`].
pub type PairTest<'a> = dyn Fn(bool, usize, u32, &[Point], Point) -> Result<usize, usize> + 'a;

/// The walk of the levels placed so far: per step, each level's node and joint's grid point
/// (in the order the following places them), and the step of the first walk it came from.
#[derive(Debug, Clone, Default)]
pub struct Placed {
    /// `nodes[t][i]`: the node of the `i`-th level placed, at step `t`.
    pub nodes: Vec<Vec<u32>>,
    /// `points[t][i]`: the grid point of that level's joint at step `t`.
    pub points: Vec<Vec<Point>>,
    /// `origin[t]`: the step of the walk the following started from that step `t` belongs to
    /// (the cooperative product walk's step, for a tip-rooted following).
    pub origin: Vec<usize>,
    /// `below[t]`: the step of the walk of one level fewer that step `t` came from (the
    /// following's backtracking names a step of a walk it keeps by it). Empty for the walk a
    /// following starts from.
    pub below: Vec<usize>,
}

impl Placed {
    /// The walk of the first `i` levels placed.
    fn first(&self, i: usize) -> Placed {
        Placed {
            nodes: self.nodes.iter().map(|n| n[..i].to_vec()).collect(),
            points: self.points.iter().map(|n| n[..i].to_vec()).collect(),
            origin: self.origin.clone(),
            below: self.below.clone(),
        }
    }
}

/// The test of [`follow_levels`]: the `i`-th level placed (1-based), the joints placed before
/// it, its joint's grid point, the walk below and the step of it; as [`ApartTest`].
pub type LevelTest<'a> =
    dyn Fn(usize, &[Point], Point, &Placed, usize) -> Result<usize, usize> + 'a;

/// Where [`follow_levels`] stopped: the `i`-th level placed (1-based) found no way, with the
/// joints placed before it at `joints` (the step where it got furthest).
#[derive(Debug, Clone, PartialEq)]
pub struct StuckLevel {
    /// The level (1-based, in the order placed).
    pub i: usize,
    /// The joints placed before it, at the step where it got furthest.
    pub joints: Vec<Point>,
    /// Why.
    pub stuck: Stuck,
    /// The step of the first walk (`Placed::origin`) that step `stuck.step` belongs to.
    pub origin: usize,
    /// Set when the joint search of every level at once ([`expand_joint`]) ran out of states
    /// within its budget: no walk of the levels over the walk the following started from
    /// keeps them apart (over a base-rooted tower's fixed base: no arm-apart path at all).
    pub exhaustive: bool,
}

impl StuckLevel {
    /// Level `i` stuck over the walk `placed` of the levels below it, at `stuck.step`.
    fn at(placed: &Placed, i: usize, stuck: Stuck) -> StuckLevel {
        StuckLevel {
            i,
            joints: placed.points[stuck.step].clone(),
            origin: placed.origin[stuck.step],
            stuck,
            exhaustive: false,
        }
    }
}

/// How many times [`follow_levels`] may go back to a level below the one that found no way.
pub const BACKTRACKS: usize = 24;

/// What an arm-apart following ([`Tower::follow_apart`](super::Tower::follow_apart)) may spend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budgets {
    /// States each level search may expand.
    pub states: usize,
    /// States of the search of every level at once where the levelwise following gives up
    /// (0: none).
    pub joint: usize,
    /// How many times the following may go back to a level below the one that found no way.
    pub backtracks: usize,
}

impl Budgets {
    /// `states` per level search, `joint` for the search of every level at once, and
    /// [`BACKTRACKS`] backtracks.
    pub fn new(states: usize, joint: usize) -> Budgets {
        Budgets {
            states,
            joint,
            backtracks: BACKTRACKS,
        }
    }
}

/// The code a state forbidden by the backtracking's no-goods gets from the test (never shown:
/// [`Stuck::blocked_by`] leaves it out).
const NOGOOD: usize = usize::MAX;

/// A no-good of [`follow_levels`]: the level must not be at node `node` while the walk below
/// it, followed down to the walk of the first `anchor + 1` levels ([`Placed::below`]), is at
/// a step in `lo..=hi`. It is made on the walk just below the level, [`NOGOOD_STEPS`] steps
/// either way; when a level under that walk walks again, it is carried down to the walk that
/// level walks over (which stays), so it still names the same stretch of the motion.
#[derive(Debug, Clone, Copy)]
struct NoGood {
    anchor: usize,
    lo: usize,
    hi: usize,
    node: u32,
}

/// How many steps of the walk below a no-good reaches either way.
const NOGOOD_STEPS: usize = 2;

/// An arm-apart following over the levels `levels` in the order they are placed
/// (`levels[0]` is the level of `placed`, the walk already fixed; `start[i]`, `goal[i]` are
/// level `levels[i]`'s start and goal nodes): level by level ([`levelwise`]), and where that
/// gives up and at most [`JOINT_LEVELS`] levels are to be placed, with a joint budget, every
/// level at once ([`expand_joint`], at most [`Budgets::joint`] states): it finds a walk whenever
/// one exists over `placed`, or sets [`StuckLevel::exhaustive`] when it ran out of states.
/// What is returned passes `apart` at every step, and the walk is the same on every run.
pub(crate) fn follow_levels(
    grid: &Grid,
    levels: &[&Level],
    (start, goal): (&[u32], &[u32]),
    placed: Placed,
    apart: &LevelTest,
    budgets: Budgets,
) -> Result<Placed, StuckLevel> {
    let n = levels.len();
    let joint_budget = budgets.joint;
    let fixed = (joint_budget > 0 && (2..=JOINT_LEVELS + 1).contains(&n)).then(|| placed.clone());
    let mut worst = match levelwise(grid, levels, (start, goal), placed, apart, budgets) {
        Err(worst) => worst,
        found => return found,
    };
    let Some(fixed) = fixed else {
        return Err(worst);
    };
    let buffer = std::cell::RefCell::new(Vec::new());
    let test = |j: usize, t: usize, extra: &[Point], p: Point| {
        apart(
            j + 1,
            &joined(&buffer, &fixed.points[t], extra),
            p,
            &fixed,
            t,
        )
    };
    let ends = (&start[1..], &goal[1..]);
    match expand_joint(grid, levels, &fixed, ends, &test, joint_budget) {
        Ok(p) => Ok(p),
        Err(s) => {
            worst.exhaustive = !s.budget;
            Err(worst)
        }
    }
}

/// The joints `below` followed by `extra`, in `buffer` (one buffer for the joints of a search's
/// tests, not an allocation per state).
fn joined<'b>(
    buffer: &'b std::cell::RefCell<Vec<Point>>,
    below: &[Point],
    extra: &[Point],
) -> std::cell::RefMut<'b, Vec<Point>> {
    let mut joints = buffer.borrow_mut();
    joints.clear();
    joints.extend_from_slice(below);
    joints.extend_from_slice(extra);
    joints
}

/// The level-by-level part of [`follow_levels`] over the levels `levels` in the order they are placed
/// (`levels[0]` is the level of `placed`, the walk already fixed; `start[i]`, `goal[i]` are
/// level `levels[i]`'s start and goal nodes): each level by [`expand_apart`] against the walk
/// below, and where it finds no way, the level below walks again together with it
/// ([`expand_apart2`], a budget of `budget / 8`). Where that finds none either, the following
/// backtracks: the level below walks again, kept off the node it had where the level above
/// got stuck (a no-good, for [`NOGOOD_STEPS`] steps of its own walk below either way; never
/// its start or goal), and the levels above follow it again. A level that then finds no way
/// sends the backtracking one level further down; the no-goods of the levels above stay,
/// carried down to the walk under the one walked again ([`carry_down`]). Where the two-level
/// search was exhaustive, no walk of the level below leaves the level a way, so the level two
/// below walks again instead ([`back_to`]), or, at the first two levels, the following gives
/// up. At most [`Budgets::backtracks`] times, then the following gives up with the furthest
/// level that got stuck. No-goods only remove walks, so what is returned passes `apart` at
/// every step, as without them, and the walk is the same on every run.
fn levelwise(
    grid: &Grid,
    levels: &[&Level],
    (start, goal): (&[u32], &[u32]),
    placed: Placed,
    apart: &LevelTest,
    budgets: Budgets,
) -> Result<Placed, StuckLevel> {
    let (n, budget) = (levels.len(), budgets.states);
    // walks[i]: the walk of the first i + 1 levels placed.
    let mut walks: Vec<Placed> = vec![placed];
    let mut nogoods: Vec<Vec<NoGood>> = vec![Vec::new(); n];
    let (mut backtracks, mut worst): (usize, Option<StuckLevel>) = (0, None);
    let mut i = 1;
    while i < n {
        let placed = &walks[i - 1];
        // Whether level i may not be at node u at step t of walks[from].
        let forbidden = |i: usize, from: usize, t: usize, u: u32| {
            let last = walks[from].nodes.len() - 1;
            forbids(&nogoods[i], (&walks, from), (start[i], goal[i], last), t, u)
        };
        let next = expand_apart(
            grid,
            levels[i - 1],
            levels[i],
            placed,
            (start[i], goal[i]),
            &|t, u, p| {
                if forbidden(i, i - 1, t, u) {
                    return Err(NOGOOD);
                }
                apart(i, &placed.points[t], p, placed, t)
            },
            budget,
        );
        // Set where the two-level search below proves that no walk of level i - 1 (over the
        // walk of the levels below it, under its no-goods) leaves level i a way: the step of
        // that walk below where the search got furthest.
        let mut futile = None;
        let next = match next {
            // Let level i - 1 walk again, together with level i (not when level i is walking
            // again under no-goods that name steps of the walk of level i - 1).
            Err(stuck) if i >= 2 && nogoods[i].iter().all(|g| g.anchor + 2 <= i) => {
                let below = &walks[i - 2];
                let buffer = std::cell::RefCell::new(Vec::new());
                let both = expand_apart2(
                    grid,
                    (levels[i - 2], levels[i - 1], levels[i]),
                    below,
                    ((start[i - 1], start[i]), (goal[i - 1], goal[i])),
                    &|lower, t, u, extra, p| {
                        if forbidden(if lower { i - 1 } else { i }, i - 2, t, u) {
                            return Err(NOGOOD);
                        }
                        let joints = joined(&buffer, &below.points[t], extra);
                        apart(if lower { i - 1 } else { i }, &joints, p, below, t)
                    },
                    budget / 8,
                );
                both.map(|p| {
                    // The new walk of level i - 1 is the lower part of it, step for step.
                    let lower = p.first(i);
                    let mut upper = p;
                    upper.below = (0..upper.nodes.len()).collect();
                    walks[i - 1] = lower;
                    upper
                })
                .map_err(|both| {
                    // Exhausted, not stopped by its budget: a proof for this walk below.
                    futile = (!both.budget).then_some(both.step);
                    stuck
                })
            }
            other => other,
        };
        match next {
            Ok(p) => {
                walks.truncate(i);
                walks.push(p);
                i += 1;
            }
            Err(stuck) => {
                let step = stuck.step;
                let here = StuckLevel::at(&walks[i - 1], i, stuck);
                worst = worst.filter(|w| w.i >= here.i).or(Some(here));
                // Level i - 1 walking again cannot help where the two-level search was
                // exhaustive; when the level below that is the fixed walk the following
                // started from, nothing can.
                if i < 2 || backtracks >= budgets.backtracks || (futile.is_some() && i < 3) {
                    return Err(worst.expect("set above"));
                }
                backtracks += 1;
                let (level, nogood) = back_to(&walks, i, step, futile);
                carry_down(&mut nogoods[level + 1..], &walks, level);
                nogoods[level].push(nogood);
                walks.truncate(level);
                i = level;
            }
        }
    }
    Ok(walks.pop().expect("at least the walk it started from"))
}

/// Whether `nogoods` forbid a level node `u` at step `t` of `walks[from]` (`last` its last
/// step). Never the level's own start or goal: every walk has them. A no-good carried below
/// `from` is followed down to its walk; one made on a walk above `from` does not apply.
fn forbids(
    nogoods: &[NoGood],
    (walks, from): (&[Placed], usize),
    (start, goal, last): (u32, u32, usize),
    t: usize,
    u: u32,
) -> bool {
    let ends = (t == 0 && u == start) || (t == last && u == goal);
    !ends
        && nogoods.iter().any(|g| {
            g.node == u
                && g.anchor <= from
                && (g.lo..=g.hi).contains(&down(walks, from, g.anchor, t))
        })
}

/// Step `t` of `walks[from]` followed down to `walks[to]` (`to <= from`) by each walk's
/// [`Placed::below`].
fn down(walks: &[Placed], from: usize, to: usize, mut t: usize) -> usize {
    for w in walks[to + 1..=from].iter().rev() {
        t = w.below[t];
    }
    t
}

/// The no-goods of the levels above `level` when it walks again: those made on a walk it
/// will replace are carried down to the walk it walks over, `walks[level - 1]` (a stretch of
/// steps there covers the stretch they named).
fn carry_down(above: &mut [Vec<NoGood>], walks: &[Placed], level: usize) {
    for g in above.iter_mut().flatten() {
        if g.anchor >= level {
            let last = walks[g.anchor].nodes.len() - 1;
            g.lo = down(walks, g.anchor, level - 1, g.lo.min(last));
            g.hi = down(walks, g.anchor, level - 1, g.hi.min(last));
            g.anchor = level - 1;
        }
    }
}

/// Where [`follow_levels`] goes back to when level `i` found no way at step `step` of the
/// walk below it (`walks[i - 1]`): the level that walks again and the no-good it walks under.
/// Level i - 1, off its node at that step; but where the two-level search was exhaustive
/// (`futile`: the step of the walk below both where it got furthest), level i - 2, off its
/// node there, since no walk of level i - 1 over the walk below it leaves level i a way.
fn back_to(walks: &[Placed], i: usize, step: usize, futile: Option<usize>) -> (usize, NoGood) {
    let (level, at) = match futile {
        Some(at) => (i - 2, at),
        None => (i - 1, step),
    };
    let walk = &walks[level];
    let step = walk.below[at];
    let nogood = NoGood {
        anchor: level - 1,
        lo: step.saturating_sub(NOGOOD_STEPS),
        hi: step + NOGOOD_STEPS,
        node: walk.nodes[at][level],
    };
    (level, nogood)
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
    apart: &dyn Fn(usize, u32, Point) -> Result<usize, usize>,
    budget: usize,
) -> Result<Placed, Stuck> {
    let last = placed.nodes.len() - 1;
    let node = |t: usize| *placed.nodes[t].last().expect("non-empty step");
    let point = |u: u32| grid.point(member_lvl.node_pos[u as usize] as usize);
    let goal_point = point(goal_member);
    let nodes: Vec<u32> = (0..=last).map(node).collect();
    let sets = StepSets::new(walk_lvl, &nodes, member_lvl.len());
    let is_member = |t: usize, u: u32| sets.has(t, u);
    if !is_member(0, start_member) {
        return Err(stuck(0, Blocked::default(), false));
    }
    let states = search(
        Search {
            last,
            start: start_member,
            goal: goal_member,
            budget,
        },
        |t, u| STEP * (last - t).max(cheb(point(u), goal_point) as usize),
        |t, u, out| {
            // Inside the component at step t, then with the walk into step t + 1.
            let inner = member_lvl.neighbours(u).iter().map(|&w| (t, w));
            let onward = (t < last)
                .then(|| std::iter::once(u).chain(member_lvl.neighbours(u).iter().copied()))
                .into_iter()
                .flatten()
                .map(|w| (t + 1, w));
            out.extend(inner.chain(onward).filter(|&(t2, w)| is_member(t2, w)));
        },
        |t, u| apart(t, u, point(u)).map(|c| c.min(STEP)),
    )?;
    Ok(extend(placed, &states, |u| vec![(u, point(u))]))
}

/// What [`search`] knows of a state it has met, packed (a search meets hundreds of thousands
/// of states, and the table's size is what its lookups cost): the best cost it was reached
/// with ([`UNREACHED`] while it was only priced, or refused), from where (`parent.0 ==
/// NO_PARENT` for the start), and its price once asked ([`Price`]).
#[derive(Debug, Clone, Copy)]
struct Mark<S> {
    best: u32,
    price: Price,
    parent: (u32, S),
}

/// The cost of a state not reached yet.
const UNREACHED: u32 = u32::MAX;

/// The step of the start's parent: none.
const NO_PARENT: u32 = u32::MAX;

/// A state's price as [`search`] keeps it: not asked yet, `Ok(cost)` or `Err(arm)`, in 32
/// bits (an arm code that does not fit comes back as [`NOGOOD`], `usize::MAX`, the code every
/// test uses for a refusal that names no arm).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Price(u32);

impl Price {
    const UNASKED: Price = Price(u32::MAX);
    /// The flag of a refusal.
    const ERR: u32 = 1 << 31;
    /// The code of [`NOGOOD`] (and of any arm code too large for 31 bits) below the flag,
    /// one under [`Price::UNASKED`]'s.
    const NOGOOD: u32 = Self::ERR - 2;

    fn new(price: Result<usize, usize>) -> Price {
        match price {
            Ok(c) => Price(u32::try_from(c).expect("a cost fits").min(Self::ERR - 1)),
            Err(arm) => {
                Price(Self::ERR | u32::try_from(arm).unwrap_or(Self::NOGOOD).min(Self::NOGOOD))
            }
        }
    }

    fn get(self) -> Result<usize, usize> {
        match self.0 {
            c if c < Self::ERR => Ok(c as usize),
            e if e & !Self::ERR == Self::NOGOOD => Err(NOGOOD),
            e => Err((e & !Self::ERR) as usize),
        }
    }
}

/// Every state [`search`] has met. (A fast hash: only looked up, never iterated, so its
/// order cannot reach the walk.)
type Seen<S> = crate::FastMap<(u32, S), Mark<S>>;

/// How often each fixed arm blocked a state, by the state's step.
type Blocked = crate::FastMap<(usize, usize), usize>;

/// What [`search`] looks for: the last step of the walk below, the first and last state of
/// the new levels, and how many states it may expand.
pub(crate) struct Search<S> {
    pub(crate) last: usize,
    pub(crate) start: S,
    pub(crate) goal: S,
    pub(crate) budget: usize,
}

/// A* over the states `(t, s)`: step `t` of the walk below and the new levels' nodes `s`,
/// from `(0, start)` to `(last, goal)`. `h` is a consistent bound of the cost left,
/// `successors` lists the states one move away (members of their steps' nodes), `cost` a
/// state's price on top of its [`STEP`] (at most `STEP`) or the arm in its way. States are
/// expanded in a fixed order (f, then the later step, then the lower state), so the walk is
/// the same on every run.
pub(crate) fn search<S: Copy + Eq + Ord + std::hash::Hash>(
    sp: Search<S>,
    h: impl Fn(usize, S) -> usize,
    successors: impl Fn(usize, S, &mut Vec<(usize, S)>),
    cost: impl Fn(usize, S) -> Result<usize, usize>,
) -> Result<Vec<(usize, S)>, Stuck> {
    // How often each fixed arm blocked a state, by the state's step (only summed: the hash
    // order cannot reach the result).
    let mut blocked: Blocked = Blocked::default();
    if let Err(arm) = cost(0, sp.start) {
        blocked.insert((0, arm), 1);
        return Err(stuck(0, blocked, false));
    }
    let mut seen: Seen<S> = Seen::default();
    let key = |t: usize, u: S| (t as u32, u);
    let start = Mark {
        best: 0,
        price: Price::new(Ok(0)),
        parent: (NO_PARENT, sp.start),
    };
    seen.insert(key(0, sp.start), start);
    let mut heap = BinaryHeap::from([(Reverse(h(0, sp.start)), 0usize, Reverse(sp.start), 0)]);
    let (mut expanded, mut furthest) = (0, 0);
    let mut next = Vec::new();
    while let Some((_, t, Reverse(u), g)) = heap.pop() {
        if (seen[&key(t, u)].best as usize) < g {
            continue;
        }
        if t == sp.last && u == sp.goal {
            let mut states = vec![(t, u)];
            loop {
                let &(t, u) = states.last().expect("non-empty");
                let (pt, pu) = seen[&key(t, u)].parent;
                if pt == NO_PARENT {
                    break;
                }
                states.push((pt as usize, pu));
            }
            states.reverse();
            return Ok(states);
        }
        expanded += 1;
        if expanded > sp.budget {
            return Err(stuck(furthest, blocked, true));
        }
        furthest = furthest.max(t);
        next.clear();
        successors(t, u, &mut next);
        for &(t2, w) in &next {
            if (t2, w) == (t, u) {
                continue;
            }
            let mark = seen.entry(key(t2, w)).or_insert(Mark {
                best: UNREACHED,
                price: Price::UNASKED,
                parent: (NO_PARENT, w),
            });
            if mark.best as usize <= g + STEP {
                continue;
            }
            // A state's price never changes within one search: asked once, kept (a state
            // is met from many of its neighbours).
            if mark.price == Price::UNASKED {
                mark.price = Price::new(cost(t2, w));
            }
            let g2 = match mark.price.get() {
                Ok(c) => g + STEP + c,
                Err(arm) => {
                    *blocked.entry((t2, arm)).or_default() += 1;
                    continue;
                }
            };
            if mark.best as usize <= g2 {
                continue;
            }
            (mark.best, mark.parent) = (u32::try_from(g2).expect("a cost fits"), (t as u32, u));
            heap.push((Reverse(g2 + h(t2, w)), t2, Reverse(w), g2));
        }
    }
    Err(stuck(furthest, blocked, false))
}

/// The walk `placed` with the new levels of `states` (each state's nodes and joint points,
/// lowest level first, from `levels`).
pub(super) fn extend<S: Copy>(
    placed: &Placed,
    states: &[(usize, S)],
    levels: impl Fn(S) -> Vec<(u32, Point)>,
) -> Placed {
    let mut out = Placed::default();
    for &(t, s) in states {
        let mut nodes = placed.nodes[t].clone();
        let mut points = placed.points[t].clone();
        for (n, p) in levels(s) {
            nodes.push(n);
            points.push(p);
        }
        out.nodes.push(nodes);
        out.points.push(points);
        out.origin.push(placed.origin[t]);
        out.below.push(t);
    }
    out
}

/// A [`Stuck`] at step `step`, the blockers of the states at and after it sorted by how often
/// they blocked (then by index).
fn stuck(step: usize, blocked: Blocked, budget: bool) -> Stuck {
    let mut count: HashMap<usize, usize> = HashMap::new();
    for ((t, arm), n) in blocked {
        if t >= step && arm != NOGOOD {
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
    let lower =
        std::cell::RefCell::new(crate::FastMap::<(usize, u32), Result<usize, usize>>::default());
    let nodes: Vec<u32> = (0..=last).map(node).collect();
    let sets = StepSets::new(walk_lvl, &nodes, a_lvl.len());
    let owners = Owners::among(a_lvl, &StepSets::reach(walk_lvl, &nodes), b_lvl.len());
    // Per node of `a_lvl` while a state's moves are listed: bit 0 where it may be arm k - 1's
    // end at this step, bit 1 at the next (cleared again after).
    let flags = std::cell::RefCell::new((vec![0u8; a_lvl.len()], Vec::<u32>::new()));
    let states = search(
        Search {
            last,
            start: (a0, b0),
            goal: (ga, gb),
            budget,
        },
        |t, (a, b)| {
            let c = cheb(pa(a), pa(ga)).max(cheb(pb(b), pb(gb))) as usize;
            STEP * (last - t).max(c)
        },
        |t, (a, b), out| {
            // a2 is a or joined with it, a member of the walk's node at this step or the next
            // (with the walk); b2 is b or joined with it, a member of a2. Found from b2's
            // side, through the owners: fewer tests than a2's member lists would take.
            let (flag, marked) = &mut *flags.borrow_mut();
            let (mut lo, mut hi) = (u32::MAX, 0);
            for a2 in std::iter::once(a).chain(a_lvl.neighbours(a).iter().copied()) {
                let f = sets.has(t, a2) as u8 | ((t < last && sets.has(t + 1, a2)) as u8) << 1;
                if f != 0 {
                    flag[a2 as usize] = f;
                    marked.push(a2);
                    (lo, hi) = (lo.min(a2), hi.max(a2));
                }
            }
            for b2 in std::iter::once(b).chain(b_lvl.neighbours(b).iter().copied()) {
                // The owners are sorted: only those from the lowest marked node to the
                // highest can be marked.
                let owners = owners.of(b2);
                let from = owners.partition_point(|&a2| a2 < lo);
                for &a2 in owners[from..].iter().take_while(|&&a2| a2 <= hi) {
                    let f = flag[a2 as usize];
                    if f & 1 != 0 {
                        out.push((t, (a2, b2)));
                    }
                    if f & 2 != 0 {
                        out.push((t + 1, (a2, b2)));
                    }
                }
            }
            for a2 in marked.drain(..) {
                flag[a2 as usize] = 0;
            }
        },
        |t, (a, b)| {
            // Arm k - 1's price depends on (t, a) alone, which many states share.
            let c1 = (*lower
                .borrow_mut()
                .entry((t, a))
                .or_insert_with(|| apart(true, t, a, &[], pa(a))))?;
            let c2 = apart(false, t, b, &[pa(a)], pb(b))?;
            Ok(c1.max(c2).min(STEP))
        },
    )?;
    Ok(extend(placed, &states, |(a, b)| {
        vec![(a, pa(a)), (b, pb(b))]
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_packed_price_gives_back_what_the_test_said() {
        let prices = (0..=2 * STEP)
            .map(Ok)
            .chain([0, 1, 17, 1 << 20, NOGOOD].map(Err));
        for price in prices {
            let packed = Price::new(price);
            assert_ne!(packed, Price::UNASKED, "{price:?}");
            assert_eq!(packed.get(), price);
        }
        // Arm codes beyond 31 bits are kept as the code that names no arm.
        assert_eq!(Price::new(Err(usize::MAX - 1)).get(), Err(NOGOOD));
    }

    /// A walk of `len` steps whose step `t` came from step `below[t]` of the walk under it.
    fn walk(below: &[usize]) -> Placed {
        Placed {
            nodes: vec![Vec::new(); below.len()],
            points: vec![Vec::new(); below.len()],
            origin: vec![0; below.len()],
            below: below.to_vec(),
        }
    }

    #[test]
    fn a_carried_no_good_names_the_same_stretch_of_the_walk_under_it() {
        let walks = [
            walk(&[]),
            walk(&[0, 0, 1, 1, 2]),
            walk(&[0, 1, 1, 2, 3, 4, 4]),
        ];
        // Made on walks[2] (steps 2..=4); walks[2] is walked again, so it is carried down
        // to walks[1], where those steps came from steps 1..=3.
        let made = NoGood {
            anchor: 2,
            lo: 2,
            hi: 4,
            node: 7,
        };
        let kept = NoGood { anchor: 0, ..made };
        let mut above = vec![vec![made, kept]];
        carry_down(&mut above, &walks, 2);
        let carried = above[0][0];
        assert_eq!((carried.anchor, carried.lo, carried.hi), (1, 1, 3));
        assert_eq!(
            (above[0][1].anchor, above[0][1].lo),
            (0, 2),
            "not above: kept"
        );
        // On a new walk of level 2 over walks[1], node 7 is off wherever its step came from
        // steps 1..=3 of walks[1]; other nodes, and the start and goal, are free.
        let new = [
            walks[0].clone(),
            walks[1].clone(),
            walk(&[0, 0, 1, 2, 3, 3, 4]),
        ];
        let off = |t: usize, u: u32| forbids(&[carried], (&new, 2), (5, 6, 6), t, u);
        let stretch: Vec<bool> = (0..7).map(|t| off(t, 7)).collect();
        assert_eq!(stretch, [false, false, true, true, true, true, false]);
        assert!(!off(3, 8), "another node");
        // A no-good made on a walk above the one searched does not apply to it.
        assert!(!forbids(&[made], (&new, 1), (5, 6, 4), 2, 7));
    }
}
