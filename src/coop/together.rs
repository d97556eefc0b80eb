//! The search of every member at once (DESIGN §9), for an arm-apart following that found no
//! way member by member: over one product walk ([`together`], [`super::Follower::together`])
//! or over the whole product graph ([`together_free`], [`super::Follower::together_free`]).
//!
//! A state is `(t, nodes)`: step `t` of the product walk and, member by member, one node of
//! each of its levels below the top, from the tip down (the top node is the walk's). Every
//! node is a member of the node above it (of the walk's top node at `t` for the first), so a
//! state is one configuration of every member with its tip on its grasp point at step `t`.
//! A move changes `t` by at most one and every node to itself or a joined node: one move of
//! every member's discrete configuration graph (DESIGN §2) at once, the work-piece held to
//! the product walk. A state is allowed when the caller's test passes for every arm of every
//! member, each against the arms above it of its own member and every arm of the members
//! before it in the state. The search is the A* of the level followings
//! ([`crate::tower::search`]), so over the product walk it finds an arm-apart walk of the
//! whole group whenever one exists within its budget: the members may make room for each
//! other, which following them one after another cannot. Over the whole product graph the
//! work-piece's poses are searched too (a state is a product state with the members' nodes
//! below their tops): that is the exhaustive search of the group's configuration graph under
//! the test, so where it runs out of states (not at a limit) no walk passes the test at all.
//! Its states grow as the product of
//! every member's levels, so it is asked only where the followings gave up, with a bounded
//! number of states ([`TOGETHER_BUDGET`]) and of tests ([`TOGETHER_TESTS_PER_STATE`] times
//! that).

use std::cell::Cell;

use super::product::{Avoid, Product, Relax, State};
use super::{CoopStep, CoopTest, Followed, Pose};
use crate::grid::{Point, cheb};
use crate::tower::{STEP, Search, Stuck, search};

/// The most level nodes (all members, the top levels left out) a state of the search holds.
pub const TOGETHER_NODES: usize = 12;

/// The most states the search over one product walk expands.
pub const TOGETHER_BUDGET: usize = 10_000;

/// The most states the search over the whole product graph expands.
pub const TOGETHER_FREE_BUDGET: usize = 50_000;

/// The most tests the search asks, over all its moves, per state of its budget: a state's
/// moves grow as the product of every member's levels' neighbours, so the state budget alone
/// does not bound its time. Past it the search stops as at its budget.
pub const TOGETHER_TESTS_PER_STATE: usize = 5;

/// A state's nodes: member by member, its levels from the one below the top down to the base.
type Nodes = [u32; TOGETHER_NODES];

/// The test the searches ask: [`CoopTest`]'s arguments with the work-piece's pose after the
/// product step.
type Inner<'t> = dyn Fn(usize, usize, &[Point], Point, usize, Pose, &[Option<Followed>]) -> Result<usize, usize>
    + 't;

/// The test of [`Follower::together_free`](super::Follower::together_free): [`CoopTest`] with the work-piece's pose in place of the
/// product step (the walks in its last argument are at step 0).
pub type FreeTest<'a> =
    dyn Fn(usize, usize, &[Point], Point, Pose, &[Option<Followed>]) -> Result<usize, usize> + 'a;

/// Where a state stands: the members' top nodes, the product step the test is asked at and
/// the work-piece's pose.
#[derive(Clone, Copy)]
struct At<'s> {
    tops: &'s [u32],
    step: usize,
    pose: Pose,
}

/// What the moves and prices read.
struct Together<'t, 'p, 'a> {
    product: &'t Product<'p, 'a>,
    test: &'t Inner<'t>,
    /// `offset[m]`: where member `m`'s nodes start in a state (one more entry: the end).
    offset: Vec<usize>,
    tests: Cell<usize>,
    max_tests: usize,
}

/// The search's place in a state being built: member `m`, its `i`-th arm from the tip, the
/// nodes so far, member `m`'s joints so far (tip first) and the members placed before it.
struct Building<'b> {
    m: usize,
    i: usize,
    cur: &'b mut Nodes,
    joints: &'b mut Vec<Point>,
    done: &'b mut Vec<Option<Followed>>,
}

impl<'t, 'p, 'a> Together<'t, 'p, 'a> {
    fn new(product: &'t Product<'p, 'a>, test: &'t Inner<'t>, budget: usize) -> Option<Self> {
        let mut offset = vec![0];
        for t in product.towers {
            offset.push(offset.last().expect("non-empty") + t.arms());
        }
        (*offset.last().expect("non-empty") <= TOGETHER_NODES).then(|| Together {
            product,
            test,
            offset,
            tests: Cell::new(0),
            max_tests: budget.saturating_mul(TOGETHER_TESTS_PER_STATE),
        })
    }

    fn members(&self) -> usize {
        self.offset.len() - 1
    }

    fn arms(&self, m: usize) -> usize {
        self.offset[m + 1] - self.offset[m]
    }

    /// Member `m`'s tip point.
    fn tip(&self, m: usize, at: At) -> Point {
        let tower = &self.product.towers[m];
        tower.point_of(tower.arms(), at.tops[m])
    }

    /// The node above member `m`'s `i`-th node from the tip in `cur`.
    fn owner(&self, at: At, m: usize, i: usize, cur: &Nodes) -> u32 {
        match i {
            1 => at.tops[m],
            i => cur[self.offset[m] + i - 2],
        }
    }

    /// Member `m`'s joints in `s`, base first.
    fn chain(&self, at: At, m: usize, s: &Nodes) -> Vec<Point> {
        let tower = &self.product.towers[m];
        let n = self.arms(m);
        let mut c: Vec<Point> = (1..=n)
            .rev()
            .map(|i| tower.point_of(n - i, s[self.offset[m] + i - 1]))
            .collect();
        c.push(self.tip(m, at));
        c
    }

    /// Every member's nodes of chains `chains(m)` (every level, base first) as a state.
    fn fill(&self, chains: &dyn Fn(usize) -> Vec<u32>) -> Nodes {
        let mut s = [0; TOGETHER_NODES];
        for m in 0..self.members() {
            let c = chains(m);
            let n = c.len() - 1;
            for i in 1..=n {
                s[self.offset[m] + i - 1] = c[n - i];
            }
        }
        s
    }

    /// How far the nodes of `s` are from those of `goal` (the most of any joint, in cells).
    fn apart_from(&self, at: At, s: &Nodes, goal: &[Point]) -> usize {
        (0..self.members())
            .flat_map(|m| self.chain(at, m, s))
            .zip(goal)
            .map(|(p, &g)| cheb(p, g))
            .max()
            .unwrap_or(0) as usize
    }

    /// A finished walk's steps.
    fn steps<'s>(&self, states: impl Iterator<Item = (At<'s>, Nodes)>) -> Vec<CoopStep> {
        states
            .map(|(at, s)| CoopStep {
                pose: at.pose,
                joints: (0..self.members()).map(|m| self.chain(at, m, &s)).collect(),
            })
            .collect()
    }

    /// Every state at `at` one move from `from`, each arm tested as it is placed.
    fn moves<S>(
        &self,
        at: At,
        from: &Nodes,
        b: Building,
        out: &mut Vec<S>,
        wrap: &dyn Fn(Nodes) -> S,
    ) {
        let Building {
            m,
            i,
            cur,
            joints,
            done,
        } = b;
        if m == self.members() {
            out.push(wrap(*cur));
            return;
        }
        let n = self.arms(m);
        if i > n {
            done[m] = Some(Followed {
                points: vec![self.chain(at, m, cur)],
                origin: vec![at.step],
            });
            let mut next: Vec<Point> = (m + 1 < self.members())
                .then(|| self.tip(m + 1, at))
                .into_iter()
                .collect();
            let b = Building {
                m: m + 1,
                i: 1,
                cur,
                joints: &mut next,
                done,
            };
            self.moves(at, from, b, out, wrap);
            done[m] = None;
            return;
        }
        let tower = &self.product.towers[m];
        let (k, idx) = (n - i, self.offset[m] + i - 1);
        let lvl = &tower.levels[k];
        let owners = tower.levels[k + 1].members(self.owner(at, m, i, cur));
        for w in std::iter::once(from[idx]).chain(lvl.neighbours(from[idx]).iter().copied()) {
            if owners.binary_search(&w).is_err() {
                continue;
            }
            if self.tests.get() >= self.max_tests {
                return;
            }
            self.tests.set(self.tests.get() + 1);
            let p = tower.point_of(k, w);
            if (self.test)(m, i, joints, p, at.step, at.pose, done).is_err() {
                continue;
            }
            cur[idx] = w;
            joints.push(p);
            let b = Building {
                m,
                i: i + 1,
                cur,
                joints,
                done,
            };
            self.moves(at, from, b, out, wrap);
            joints.pop();
        }
    }

    /// Every state at `at` one move from `from`.
    fn moves_from<S>(&self, at: At, from: &Nodes, out: &mut Vec<S>, wrap: &dyn Fn(Nodes) -> S) {
        let mut cur = [0; TOGETHER_NODES];
        let mut joints = vec![self.tip(0, at)];
        let mut done = vec![None; self.members()];
        let b = Building {
            m: 0,
            i: 1,
            cur: &mut cur,
            joints: &mut joints,
            done: &mut done,
        };
        self.moves(at, from, b, out, wrap);
    }

    /// The price of state `s` at `at`: the largest of its arms' costs, or the first code in
    /// the way (`usize::MAX`: `s` is not a chain of members).
    fn price(&self, at: At, s: &Nodes) -> Result<usize, usize> {
        let mut done: Vec<Option<Followed>> = vec![None; self.members()];
        let mut worst = 0;
        for m in 0..self.members() {
            let tower = &self.product.towers[m];
            let n = self.arms(m);
            let mut joints = vec![self.tip(m, at)];
            for i in 1..=n {
                let (k, u) = (n - i, s[self.offset[m] + i - 1]);
                let owner = self.owner(at, m, i, s);
                if tower.levels[k + 1]
                    .members(owner)
                    .binary_search(&u)
                    .is_err()
                {
                    return Err(usize::MAX);
                }
                let p = tower.point_of(k, u);
                worst = worst.max((self.test)(m, i, &joints, p, at.step, at.pose, &done)?);
                joints.push(p);
            }
            done[m] = Some(Followed {
                points: vec![self.chain(at, m, s)],
                origin: vec![at.step],
            });
        }
        Ok(worst.min(STEP))
    }

    /// A stuck search, `budget` set also where it ran out of tests.
    fn stuck(&self, mut stuck: Stuck) -> Stuck {
        stuck.budget |= self.tests.get() >= self.max_tests;
        stuck
    }
}

/// Search every member at once over the product walk `walk` of `product` (see the module),
/// from the towers' start nodes to `goal_chains` (every member's goal node per level, base
/// first), keeping `test` at every state: at most `budget` states expanded. `None` where the
/// members' levels do not fit a state ([`TOGETHER_NODES`]); else the group's steps, or where
/// the search got furthest (`budget` set when it stopped at a limit: not exhausted).
pub(super) fn together(
    product: &Product,
    walk: &[Vec<u32>],
    goal_chains: &[Vec<u32>],
    test: &CoopTest,
    budget: usize,
) -> Option<Result<Vec<CoopStep>, Stuck>> {
    let inner = |m, i, j: &[Point], p, step, _: Pose, done: &[Option<Followed>]| {
        test(m, i, j, p, step, done)
    };
    let tg = Together::new(product, &inner, budget)?;
    let at = |t: usize| At {
        tops: &walk[t][1..],
        step: t,
        pose: product.pose(walk[t][0]),
    };
    let start = tg.fill(&|m| product.towers[m].start_nodes.clone());
    let goal = tg.fill(&|m| goal_chains[m].clone());
    let last = walk.len() - 1;
    let goal_points: Vec<Point> = (0..tg.members())
        .flat_map(|m| tg.chain(at(last), m, &goal))
        .collect();
    let h = |t: usize, s: Nodes| STEP * (last - t).max(tg.apart_from(at(t), &s, &goal_points));
    let successors = |t: usize, s: Nodes, out: &mut Vec<(usize, Nodes)>| {
        for t2 in [t, t + 1].into_iter().filter(|&t2| t2 <= last) {
            tg.moves_from(at(t2), &s, out, &|n| (t2, n));
        }
    };
    let sp = Search {
        last,
        start,
        goal,
        budget,
    };
    let found = search(sp, h, successors, |t, s| tg.price(at(t), &s));
    Some(
        found
            .map(|states| tg.steps(states.into_iter().map(|(t, s)| (at(t), s))))
            .map_err(|e| tg.stuck(e)),
    )
}

/// [`together`] over the whole product graph rather than one walk of it: a state is a
/// product state (pose and top nodes) with every member's nodes below the top, and a move is
/// a product move or none, with every member's move. From the product state `ends.0` with
/// the towers' start nodes to `ends.1` with `goal_chains`. On a small problem this is the
/// exhaustive search of the group's configuration graph.
pub(super) fn together_free(
    product: &Product,
    ends: (State, State),
    goal_chains: &[Vec<u32>],
    test: &FreeTest,
    budget: usize,
) -> Option<Result<Vec<CoopStep>, Stuck>> {
    let inner = |m, i, j: &[Point], p, _: usize, pose: Pose, done: &[Option<Followed>]| {
        test(m, i, j, p, pose, done)
    };
    let tg = Together::new(product, &inner, budget)?;
    let members = tg.members();
    let start = (ends.0, tg.fill(&|m| product.towers[m].start_nodes.clone()));
    let goal = (ends.1, tg.fill(&|m| goal_chains[m].clone()));
    let goal_points: Vec<Point> = at_state(product, members, ends.1, |at| {
        (0..members)
            .flat_map(|m| tg.chain(at, m, &goal.1))
            .collect()
    });
    let h = |_: usize, (s, n): (State, Nodes)| {
        at_state(product, members, s, |at| {
            STEP * (product.h(at.pose) as usize).max(tg.apart_from(at, &n, &goal_points))
        })
    };
    let avoid = Avoid::new();
    let successors = |_: usize, (s, n): (State, Nodes), out: &mut Vec<(usize, (State, Nodes))>| {
        let mut next = vec![s];
        let mut opts = vec![Vec::new(); members];
        product.successors(s, (Relax::None, &avoid), &mut next, &mut opts);
        for s2 in next {
            at_state(product, members, s2, |at| {
                tg.moves_from(at, &n, out, &|n2| (0, (s2, n2)));
            });
        }
    };
    let sp = Search {
        last: 0,
        start,
        goal,
        budget,
    };
    let price =
        |_: usize, (s, n): (State, Nodes)| at_state(product, members, s, |at| tg.price(at, &n));
    let found = search(sp, h, successors, price);
    Some(
        found
            .map(|states| {
                (states.into_iter())
                    .map(|(_, (s, n))| {
                        at_state(product, members, s, |at| {
                            tg.steps(std::iter::once((at, n))).remove(0)
                        })
                    })
                    .collect()
            })
            .map_err(|e| tg.stuck(e)),
    )
}

/// `f` at product state `s` of `product` (with `members` members; the test's step 0).
fn at_state<R>(product: &Product, members: usize, s: State, f: impl FnOnce(At) -> R) -> R {
    let tops: Vec<u32> = (0..members).map(|m| product.field(s, m + 1)).collect();
    f(At {
        tops: &tops,
        step: 0,
        pose: product.pose(product.field(s, 0)),
    })
}

#[cfg(test)]
mod tests {
    use super::super::tests::two_rings_with;
    use super::super::{check_walk, solve_following};
    use super::*;

    /// On the two rings (two one-arm manipulators holding one point that must pass the middle
    /// cell): with a test that lets every state pass, both searches of every member at once
    /// carry the point from the start to the goal through walks `check_walk` accepts; with a
    /// test that refuses the tips on the middle cell, both run out of states (a proof: not at
    /// their budget).
    #[test]
    fn the_searches_at_once_find_what_passes_and_prove_what_does_not() {
        for forbid in [false, true] {
            two_rings_with(false, |grid, members, poses| {
                let again = members.clone();
                let refuse = |tip: Point| forbid && tip == [4, 2, 0];
                let test = |_: usize, _: usize, j: &[Point], _: Point, _: usize, _: &[_]| {
                    if refuse(j[0]) { Err(7) } else { Ok(0) }
                };
                let free = |_: usize, _: usize, j: &[Point], _: Point, _: Pose, _: &[_]| {
                    if refuse(j[0]) { Err(7) } else { Ok(0) }
                };
                let mut got = None;
                let (verdict, _) = solve_following(
                    grid,
                    members,
                    poses,
                    u64::MAX,
                    || {},
                    None,
                    |f| {
                        let over_walk = f.together(&test, 1_000).expect("two levels fit");
                        let free = f.together_free(&free, 1_000).expect("two levels fit");
                        got = Some([over_walk, free]);
                        Err(())
                    },
                )
                .expect("small");
                assert_eq!(verdict, Err(()), "the follow closure ran");
                for found in got.expect("searched") {
                    match found {
                        Ok(steps) => {
                            assert!(!forbid, "a walk through a refused state");
                            assert_eq!(check_walk(grid, &again, poses, &steps), Ok(()));
                            assert_eq!(steps[0].pose, poses.start);
                            assert_eq!(steps[steps.len() - 1].pose, poses.goal);
                        }
                        Err(stuck) => {
                            assert!(forbid, "no walk where every state passes: {stuck:?}");
                            assert!(!stuck.budget, "ran out of states, not of budget");
                        }
                    }
                }
            });
        }
    }
}
