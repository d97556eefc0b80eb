//! Following (the real-time part, DESIGN §3): given a walk of one level, the walk of the
//! level of its members ([`expand`]), each component crossed by a breadth-first search
//! inside it ([`local_search`]). [`Tower::follow`](super::Tower::follow) and
//! [`TipTower::follow`](super::TipTower::follow) expand level after level.

use super::NONE;
use super::level::Level;

/// One level of the following. `steps` is a walk whose last entry per step is a node of
/// `walk_lvl` (consecutive nodes equal or joined); `origin[t]` tags step `t`. Returns the walk
/// extended by one entry per step, a node of `member_lvl` (the members of the walk's nodes),
/// from `start_member` to `goal_member`: where the walk steps `(X1,C1) -> (X2,C2)` the new
/// entry first moves inside `C1` to a witness `u` (everything else holding still), then steps
/// to its partner `v` in `C2`; at the end it moves inside the last component to the goal.
/// Inserted steps inherit the origin of the step they extend.
///
/// Preconditions: `start_member` is a member of the first walk node, `goal_member` of the
/// last, and every step of the walk has a witness pair (the off-line part guarantees all).
pub(crate) fn expand(
    walk_lvl: &Level,
    member_lvl: &Level,
    steps: &[Vec<u32>],
    origin: &[usize],
    start_member: u32,
    goal_member: u32,
) -> (Vec<Vec<u32>>, Vec<usize>) {
    let mut out: Vec<Vec<u32>> = Vec::with_capacity(steps.len() * 2);
    let mut out_origin = Vec::with_capacity(steps.len() * 2);
    let with = |s: &Vec<u32>, top: u32| {
        let mut v = s.clone();
        v.push(top);
        v
    };
    let node = |t: usize| *steps[t].last().expect("non-empty step");
    let mut cur = start_member;
    out.push(with(&steps[0], cur));
    out_origin.push(origin[0]);
    for t in 1..steps.len() {
        let (prev, next) = (node(t - 1), node(t));
        if prev == next {
            out.push(with(&steps[t], cur));
            out_origin.push(origin[t]);
            continue;
        }
        let next_members = walk_lvl.members(next);
        let (path, v) = local_search(member_lvl, walk_lvl.members(prev), cur, |u| {
            if next_members.binary_search(&u).is_ok() {
                return Some(u);
            }
            member_lvl
                .neighbours(u)
                .iter()
                .copied()
                .find(|w| next_members.binary_search(w).is_ok())
        })
        .expect("off-line part guarantees a witness pair");
        for &p in &path[1..] {
            out.push(with(&steps[t - 1], p));
            out_origin.push(origin[t - 1]);
        }
        out.push(with(&steps[t], v));
        out_origin.push(origin[t]);
        cur = v;
    }
    let last = steps.len() - 1;
    let (path, _) = local_search(member_lvl, walk_lvl.members(node(last)), cur, |u| {
        (u == goal_member).then_some(u)
    })
    .expect("goal is in the last component");
    for &p in &path[1..] {
        out.push(with(&steps[last], p));
        out_origin.push(origin[last]);
    }
    (out, out_origin)
}

/// Breadth-first search inside one component (`members`, sorted) of level `lvl`, from `from`,
/// until `target(u)` gives a partner. Returns the path from `from` to that `u` and the partner.
pub(super) fn local_search(
    lvl: &Level,
    members: &[u32],
    from: u32,
    target: impl Fn(u32) -> Option<u32>,
) -> Option<(Vec<u32>, u32)> {
    let idx = |u: u32| members.binary_search(&u).ok();
    let mut parent = vec![NONE; members.len()];
    let start = idx(from)?;
    parent[start] = start as u32;
    let mut queue = std::collections::VecDeque::from([from]);
    while let Some(u) = queue.pop_front() {
        if let Some(v) = target(u) {
            let mut path = vec![u];
            let mut i = idx(u).unwrap();
            while parent[i] as usize != i {
                i = parent[i] as usize;
                path.push(members[i]);
            }
            path.reverse();
            return Some((path, v));
        }
        let iu = idx(u).unwrap();
        for &w in lvl.neighbours(u) {
            if let Some(iw) = idx(w)
                && parent[iw] == NONE
            {
                parent[iw] = iu as u32;
                queue.push_back(w);
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tower::testkit::{Instance, level_walk};
    use crate::tower::{TipTower, Tower};
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// Random instances, some planar and some spatial.
    fn instances(seed: u64, rounds: usize) -> Vec<Instance> {
        let mut rng = StdRng::seed_from_u64(seed);
        (0..rounds)
            .map(|round| {
                let dims = if round % 3 == 2 { [4, 4, 3] } else { [7, 6, 1] };
                Instance::random(&mut rng, dims, 1..=3, 4)
            })
            .collect()
    }

    /// Every entry of a step at level `k` and the next are the same node or joined there.
    fn assert_moves(levels: &[Level], steps: &[Vec<u32>]) {
        for w in steps.windows(2) {
            for (k, lvl) in levels.iter().enumerate() {
                let (a, b) = (w[0][k], w[1][k]);
                assert!(
                    a == b || lvl.neighbours(a).contains(&b),
                    "level {k}: {a} -> {b}"
                );
            }
        }
    }

    /// The walk inside a component goes from `from` to the target by joined members, as short
    /// as a breadth-first search on the component finds; a start outside it finds nothing.
    #[test]
    fn local_search_walks_inside_the_component() {
        let mut rng = StdRng::seed_from_u64(41);
        for inst in instances(41, 12) {
            let tower = Tower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |_| {})
                .expect("the start is clear");
            for k in 1..tower.levels.len() {
                let (walk_lvl, lvl) = (&tower.levels[k - 1], &tower.levels[k]);
                for c in 0..walk_lvl.len() as u32 {
                    let members = walk_lvl.members(c);
                    let (a, b) = (
                        members[rng.random_range(0..members.len())],
                        members[rng.random_range(0..members.len())],
                    );
                    let (path, v) = local_search(lvl, members, a, |u| (u == b).then_some(u))
                        .expect("a component is connected");
                    assert_eq!((path[0], *path.last().unwrap(), v), (a, b, b));
                    for w in path.windows(2) {
                        assert!(lvl.neighbours(w[0]).contains(&w[1]));
                    }
                    assert!(path.iter().all(|u| members.binary_search(u).is_ok()));
                    // As short as a breadth-first search over the component finds.
                    let mut dist = std::collections::HashMap::from([(a, 0usize)]);
                    let mut queue = std::collections::VecDeque::from([a]);
                    while let Some(u) = queue.pop_front() {
                        for &w in lvl.neighbours(u) {
                            if members.binary_search(&w).is_ok() && !dist.contains_key(&w) {
                                dist.insert(w, dist[&u] + 1);
                                queue.push_back(w);
                            }
                        }
                    }
                    assert_eq!(path.len() - 1, dist[&b]);
                    let outside = (0..lvl.len() as u32).find(|u| members.binary_search(u).is_err());
                    if let Some(u) = outside {
                        assert!(local_search(lvl, members, u, Some).is_none());
                    }
                }
            }
        }
    }

    /// Following a feasible verdict in the base-rooted tower: a walk from the start's chain
    /// to the goal's, every step a chain (each level's node a member of the node below), every
    /// level moving by joined nodes.
    #[test]
    fn tower_follow_walks_from_start_to_goal_by_chains() {
        let mut rng = StdRng::seed_from_u64(42);
        let mut followed = 0;
        for inst in instances(43, 24) {
            let tower = Tower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |_| {})
                .expect("the start is clear");
            let start = tower.map_config(&inst.start).expect("the start maps");
            for _ in 0..6 {
                let Some(goal) = inst.random_config(&mut rng) else {
                    continue;
                };
                let Ok(goal) = tower.map_config(&goal) else {
                    continue;
                };
                let steps = tower.follow(&start, &goal);
                assert_eq!(steps.first(), Some(&start));
                assert_eq!(steps.last(), Some(&goal));
                for s in &steps {
                    assert_eq!(s[0], start[0]);
                    for k in 1..s.len() {
                        assert!(
                            tower.levels[k - 1]
                                .members(s[k - 1])
                                .binary_search(&s[k])
                                .is_ok()
                        );
                    }
                }
                assert_moves(&tower.levels, &steps);
                followed += 1;
            }
        }
        assert!(followed > 20, "followed {followed}");
    }

    /// Following a walk of tip nodes in the tip-rooted tower: a walk from the start's chain
    /// to the goal's whose tip keeps to the given walk in order (the origin of each step), every
    /// step a chain, every level moving by joined nodes.
    #[test]
    fn tip_follow_keeps_to_the_tip_walk() {
        let mut rng = StdRng::seed_from_u64(44);
        let mut followed = 0;
        for inst in instances(45, 24) {
            let tower = TipTower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |_| {})
                .expect("the start is clear");
            let n = tower.arms();
            let start = tower.map_config(&inst.start).expect("the start maps");
            for _ in 0..6 {
                let Some(goal) = inst.random_config(&mut rng) else {
                    continue;
                };
                let Ok(goal) = tower.map_config(&goal) else {
                    continue;
                };
                let walk = level_walk(tower.top(), start[n], goal[n]).expect("reachable");
                let (steps, origin) = tower.follow(&walk, &start, &goal);
                assert_eq!(steps.first(), Some(&start));
                assert_eq!(steps.last(), Some(&goal));
                assert_eq!(steps.len(), origin.len());
                assert_eq!((origin[0], *origin.last().unwrap()), (0, walk.len() - 1));
                assert!(origin.windows(2).all(|o| o[0] <= o[1] && o[1] <= o[0] + 1));
                for (s, &o) in steps.iter().zip(&origin) {
                    assert_eq!((s[0], s[n]), (0, walk[o]));
                    for k in 1..=n {
                        assert!(
                            tower.levels[k]
                                .members(s[k])
                                .binary_search(&s[k - 1])
                                .is_ok()
                        );
                    }
                }
                assert_moves(&tower.levels, &steps);
                followed += 1;
            }
        }
        assert!(followed > 20, "followed {followed}");
    }
}
