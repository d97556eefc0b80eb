//! The following's side of a cooperative problem ([`Follower`]): the product walk the search
//! found, the followings it allows, and the searches for another walk.

use super::product::{self, Avoid, FirstFollows, Product, Relax};
use super::together::{self, FreeTest};
use super::{CoopStep, CoopStuck, CoopTest, Pose};
use crate::tower::Stuck;

/// The two lanes of walks that [`Follower::rounds`] tries side by side.
#[derive(Clone, Copy)]
enum Lane {
    /// The first search's walk, then its re-routes.
    First,
    /// A walk through roomy top nodes, then its re-routes.
    Roomy,
}

/// What the following of a cooperative walk may do (given to the caller of
/// [`solve_following`]): the plain following, or arm-apart followings as often as it likes.
pub struct Follower<'f, 'p, 'a> {
    product: &'f Product<'p, 'a>,
    walk: Vec<Vec<u32>>,
    /// The walk of the first search (what [`Follower::restart`] returns to).
    first: Vec<Vec<u32>>,
    goal_chains: Vec<Vec<u32>>,
    /// The product walk's ends.
    ends: (product::State, product::State),
    /// Poses the walk now avoids ([`Follower::reroute`]).
    avoid: Avoid,
    /// The state budget of the joint search of [`Follower::apart`]'s followings (0: none;
    /// [`Follower::rounds`] sets it for its last round).
    joint: usize,
    /// The most states a search for another walk may see: the product's
    /// [`max_seen`](Product::max_seen), half of it in each of [`Follower::lanes`]' two lanes
    /// (their searches run at once).
    max_seen: usize,
    /// The roomy walk's search, made beside the first search ([`super::solve_following`]).
    speculated: Option<Speculated>,
}

/// The answer of [`Follower::roomy`]'s search, made ahead with the cap `cap` and at most
/// `max_seen` states: taken by it only where it asks the same.
pub(super) struct Speculated {
    pub(super) cap: usize,
    pub(super) max_seen: usize,
    /// The walk found, or `None` where there is none within the caps.
    pub(super) walk: Option<Vec<Vec<u32>>>,
}

impl<'f, 'p, 'a> Follower<'f, 'p, 'a> {
    /// The following of `walk` (from state `ends.0` to `ends.1` of `product`), avoiding
    /// nothing yet.
    pub(super) fn new(
        product: &'f Product<'p, 'a>,
        walk: Vec<Vec<u32>>,
        goal_chains: Vec<Vec<u32>>,
        ends: (product::State, product::State),
    ) -> Self {
        Follower {
            product,
            first: walk.clone(),
            walk,
            goal_chains,
            ends,
            avoid: Avoid::new(),
            joint: 0,
            max_seen: product.max_seen,
            speculated: None,
        }
    }

    /// Where the roomy walk's search was made ahead: what it found.
    pub(super) fn with_speculated(mut self, s: Option<Speculated>) -> Self {
        self.speculated = s;
        self
    }

    /// Search the product graph again for a walk that avoids, besides the poses avoided
    /// already, the poses near step `step` of the current walk (same orientation, reference
    /// point within one cell; never the start or goal pose), expanding at most `cap` nodes.
    /// `false` (and the walk unchanged) when there is none, or when every such pose is
    /// avoided already (the search would find the same walk again: on Fig. 11, stuck at the
    /// goal pose, 15 times). The exact verdict does not change: this only picks another of
    /// the walks the first search proved exist.
    pub fn reroute(&mut self, step: usize, cap: usize) -> bool {
        let ends = [self.walk[0][0], self.walk[self.walk.len() - 1][0]];
        let new: Vec<u32> = (self.product.around(self.walk[step][0]).into_iter())
            .filter(|k| !ends.contains(k) && !self.avoid.poses.contains(k))
            .collect();
        if new.is_empty() {
            return false;
        }
        let mut avoid = self.avoid.clone();
        avoid.poses.extend(new);
        self.search_avoiding(avoid, cap)
    }

    /// The finer [`Follower::reroute`]: a walk that avoids, besides what is avoided already,
    /// the product state at step `step` of the current walk (its pose with these top nodes;
    /// the pose itself stays open with other nodes), or the state after it where `step` is
    /// the start. `false` (and the walk unchanged) when there is none, or when that state is
    /// avoided already.
    pub fn reroute_state(&mut self, step: usize, cap: usize) -> bool {
        let last = self.walk.len() - 1;
        if last < 2 {
            return false;
        }
        let s = &self.walk[step.clamp(1, last - 1)];
        let state = self.product.state_of_key(s[0], &s[1..]);
        let mut avoid = self.avoid.clone();
        // Avoided already: the same walk again.
        if !avoid.states.insert(state) {
            return false;
        }
        self.search_avoiding(avoid, cap)
    }

    /// A walk that prefers top nodes with room for the arm-apart following (the product
    /// search priced by [`Avoid::roomy`]), avoiding nothing else; later re-routes keep the
    /// preference. `false` (and the walk unchanged) when the search hit `cap`.
    pub fn roomy(&mut self, cap: usize) -> bool {
        let avoid = Avoid::roomy();
        if let Some(s) = self.speculated.take()
            && (s.cap, s.max_seen) == (cap, self.max_seen)
        {
            let Some(walk) = s.walk else { return false };
            self.walk = walk;
            self.avoid = avoid;
            return true;
        }
        self.search_avoiding(avoid, cap)
    }

    /// Try walks until `attempt` takes one, in three rounds of at most `reroutes + 1` walks
    /// each (a search for another walk expands at most `cap` product nodes):
    /// 1. side by side, two lanes of walks ([`Lane`]): the first walk, then walks that also
    ///    avoid the poses where the last one got stuck ([`Follower::reroute`]); and a walk
    ///    that prefers roomy top nodes ([`Follower::roomy`]; its search made ahead where
    ///    [`super::solve_following`] was given its cap), then its re-routes alike. Walk
    ///    `i` of both lanes is tried at once (on two threads where there are two), and the
    ///    first lane's is taken before the second's, so the walk taken is the first to pass
    ///    in the order first-lane 0, roomy 0, first-lane 1, roomy 1, ... whatever the thread
    ///    count;
    /// 2. from the first walk again, walks that avoid only the product states where the last
    ///    one got stuck ([`Follower::reroute_state`]: the pose stays open with other top
    ///    nodes);
    /// 3. the first walk once more, each manipulator's following searching all its arms at
    ///    once where its levelwise following gives up (on at most
    ///    [`JOINT_LEVELS`](crate::tower::JOINT_LEVELS) arms, within
    ///    [`JOINT_BUDGET`](crate::tower::JOINT_BUDGET) states: slow, so only here).
    ///
    /// `attempt` gets the follower at its current walk and returns the walk's steps, or its
    /// refusal and the product step where it got stuck. The first walk's refusal is the one
    /// returned. The exact verdict is the first search's: every walk tried is one of the
    /// walks it proved exist.
    pub fn rounds<T: Send, E: Send>(
        &mut self,
        reroutes: usize,
        cap: usize,
        attempt: impl Fn(&Follower) -> Result<T, (E, usize)> + Sync,
    ) -> Result<T, E> {
        self.joint = 0;
        let mut first = None;
        if let Some(t) = self.lanes(reroutes, cap, &attempt, &mut first) {
            return Ok(t);
        }
        for round in 0..2 {
            self.restart();
            if round == 1 {
                self.joint = crate::tower::JOINT_BUDGET;
            }
            let tries = if round == 1 { 0 } else { reroutes };
            for tried in 0..=tries {
                match attempt(self) {
                    Ok(t) => return Ok(t),
                    Err((why, step)) => {
                        first.get_or_insert(why);
                        if tried == tries || !self.reroute_state(step, cap) {
                            break;
                        }
                    }
                }
            }
        }
        Err(first.expect("the first walk is always tried"))
    }

    /// Round 1 of [`Follower::rounds`]: the two lanes side by side. `Some` with the first
    /// walk taken; every refusal's reason goes to `first` unless it holds one.
    fn lanes<T: Send, E: Send>(
        &mut self,
        reroutes: usize,
        cap: usize,
        attempt: &(impl Fn(&Follower) -> Result<T, (E, usize)> + Sync),
        first: &mut Option<E>,
    ) -> Option<T> {
        let mut roomy = Follower::new(
            self.product,
            self.first.clone(),
            self.goal_chains.clone(),
            self.ends,
        );
        roomy.max_seen = self.max_seen / 2;
        roomy.speculated = self.speculated.take();
        let whole = std::mem::replace(&mut self.max_seen, roomy.max_seen);
        let taken = self.lanes_of(&mut roomy, reroutes, cap, attempt, first);
        self.max_seen = whole;
        taken
    }

    /// [`Follower::lanes`] with the roomy lane's follower `roomy`.
    fn lanes_of<T: Send, E: Send>(
        &mut self,
        roomy: &mut Follower<'f, 'p, 'a>,
        reroutes: usize,
        cap: usize,
        attempt: &(impl Fn(&Follower) -> Result<T, (E, usize)> + Sync),
        first: &mut Option<E>,
    ) -> Option<T> {
        // Per lane: where its last walk got stuck, and whether it has walks left.
        let mut last = [None, None];
        let mut alive = [true, true];
        for i in 0..=reroutes {
            if alive == [false, false] {
                break;
            }
            let mut a = || alive[0].then(|| self.lane_walk(Lane::First, i, last[0], cap, attempt));
            let mut b = || alive[1].then(|| roomy.lane_walk(Lane::Roomy, i, last[1], cap, attempt));
            // On one thread, the roomy walk only where the first lane's did not pass: it is
            // read only then, so the walk taken is the same.
            let (a, b) = if rayon::current_num_threads() > 1 {
                rayon::join(a, b)
            } else {
                let a = a();
                let passed = matches!(a, Some(Some(Ok(_))));
                (a, if passed { None } else { b() })
            };
            for (lane, tried) in [a, b].into_iter().enumerate() {
                match tried.flatten() {
                    None => alive[lane] = false,
                    Some(Ok(t)) => {
                        if lane == 1 {
                            std::mem::swap(self, roomy);
                        }
                        return Some(t);
                    }
                    Some(Err((why, step))) => {
                        first.get_or_insert(why);
                        last[lane] = Some(step);
                    }
                }
            }
        }
        None
    }

    /// Walk `i` of `lane` (the first, or a re-route of the one stuck at product step `last`)
    /// tried by `attempt`; `None` where the lane has no walk left.
    fn lane_walk<T, E>(
        &mut self,
        lane: Lane,
        i: usize,
        last: Option<usize>,
        cap: usize,
        attempt: &impl Fn(&Follower) -> Result<T, (E, usize)>,
    ) -> Option<Result<T, (E, usize)>> {
        let ready = match (lane, last) {
            (Lane::First, None) => i == 0,
            (Lane::Roomy, None) => i == 0 && self.roomy(cap),
            (_, Some(step)) => self.reroute(step, cap),
        };
        ready.then(|| attempt(self))
    }

    /// Back to the first search's walk, avoiding nothing (another round of re-routes then
    /// starts from it).
    pub fn restart(&mut self) {
        self.walk = self.first.clone();
        self.avoid = Avoid::new();
    }

    /// Search the product graph again with `avoid`; on success the new walk and `avoid` are
    /// kept.
    fn search_avoiding(&mut self, avoid: Avoid, cap: usize) -> bool {
        let (start, goal) = self.ends;
        let (parent, found, _) =
            (self.product).search_within(start, goal, (Relax::None, &avoid), (cap, self.max_seen));
        if !found {
            return false;
        }
        self.walk = self.product.walk(&parent, start, goal);
        self.avoid = avoid;
        true
    }

    /// The plain following ([`TipTower::follow`] for every manipulator, merged).
    pub fn plain(&self) -> Vec<CoopStep> {
        self.product.follow(&self.walk, &self.goal_chains)
    }

    /// The arm-apart following with `test`, the manipulators in `order` (at most `budget`
    /// states per level search). `firsts` keeps the first member's walk for the other
    /// orders with the same `test` over the same walk ([`FirstFollows`]).
    pub fn apart(
        &self,
        test: &CoopTest,
        order: &[usize],
        budget: usize,
        firsts: &FirstFollows,
    ) -> Result<Vec<CoopStep>, CoopStuck> {
        let budgets = (budget, self.joint);
        self.product.follow_apart(
            (&self.walk, &self.goal_chains),
            test,
            order,
            budgets,
            firsts,
        )
    }

    /// Every member at once over the current walk (`coop/together`): where following
    /// them one after another found no way, they may make room for each other. At most
    /// `budget` states; `None` where the members' levels are too many for its states.
    pub fn together(&self, test: &CoopTest, budget: usize) -> Option<Result<Vec<CoopStep>, Stuck>> {
        together::together(self.product, &self.walk, &self.goal_chains, test, budget)
    }

    /// Every member at once over the whole product graph (`coop/together`'s free search), from
    /// the start to the goal: where no walk of the product graph let the members follow. At
    /// most `budget` states; `None` as for [`Follower::together`].
    pub fn together_free(
        &self,
        test: &FreeTest,
        budget: usize,
    ) -> Option<Result<Vec<CoopStep>, Stuck>> {
        together::together_free(self.product, self.ends, &self.goal_chains, test, budget)
    }

    /// The work-piece's pose at every product step.
    pub fn poses(&self) -> Vec<Pose> {
        self.product.poses_of(&self.walk)
    }
}

/// The first search of the product graph, from `start` to `goal`, avoiding nothing. Where
/// `roomy_cap` is set and there are two threads, the search [`Follower::roomy`] makes with
/// that cap runs beside it (the arm-apart following asks for that walk whenever the first
/// walk does not pass, and it does not depend on the first search). Its answer is kept only
/// where it ran to its end: it stops where the first search finds no path, or where the two
/// together would see more states than [`Product::max_seen`]. So the walks, and what the
/// memory limit allows, are those of the searches one after another.
pub(super) fn first_search(
    product: &Product<'_, '_>,
    (start, goal): (product::State, product::State),
    roomy_cap: Option<usize>,
) -> (product::SearchResult, Option<Speculated>) {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let first = || product.search(start, goal, (Relax::None, &Avoid::new()), usize::MAX);
    let Some(cap) = roomy_cap.filter(|_| rayon::current_num_threads() > 1) else {
        return (first(), None);
    };
    // The first search's states so far; usize::MAX once it found no path.
    let shared = AtomicUsize::new(0);
    let max_seen = product.max_seen / 2;
    let (done, roomy) = rayon::join(
        || {
            let publish = |n: usize| {
                shared.store(n, Ordering::Relaxed);
                false
            };
            let (seen, found, capped, _) = product.search_watched(
                start,
                goal,
                (Relax::None, &Avoid::new()),
                (usize::MAX, product.max_seen),
                &publish,
            );
            if !found {
                shared.store(usize::MAX, Ordering::Relaxed);
            }
            (seen, found, capped)
        },
        || {
            let stop =
                |n: usize| shared.load(Ordering::Relaxed).saturating_add(n) > product.max_seen;
            let avoid = Avoid::roomy();
            let (seen, found, _, stopped) =
                product.search_watched(start, goal, (Relax::None, &avoid), (cap, max_seen), &stop);
            (!stopped).then(|| Speculated {
                cap,
                max_seen,
                walk: found.then(|| product.walk(&seen, start, goal)),
            })
        },
    );
    let found = done.1;
    (done, roomy.filter(|_| found))
}
