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
