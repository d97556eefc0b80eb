//! Local components (steps 1-3 of a level, DESIGN §3): the members of one grid point and the
//! connected components of the local graph on them ([`local_components`]), with the
//! union-find ([`unite`]) and the grouping ([`group`]) they are found with, the shell's own
//! adjacency ([`ShellUp`]) and the components of shell patterns ([`MaskLabels`]).

use super::NONE;
use super::level::{ArmSpace, Level};
use super::pairs::Blocks;
use crate::grid::{Grid, Point, Shell, add};

/// The local components at one point, flattened: the members of component `c` are
/// `mem[first[c]..first[c + 1]]`, sorted; components in order of their smallest member (long
/// narrow passages can hold thousands at one point).
#[derive(Default)]
pub(super) struct PointComps {
    pub(super) first: Vec<u32>,
    pub(super) mem: Vec<u32>,
}

impl PointComps {
    /// Number of components.
    #[inline]
    pub(super) fn len(&self) -> usize {
        self.first.len().saturating_sub(1)
    }
    /// Members of component `c`.
    #[inline]
    pub(super) fn comp(&self, c: usize) -> &[u32] {
        &self.mem[self.first[c] as usize..self.first[c + 1] as usize]
    }
    /// Members of every component, component after component.
    #[inline]
    pub(super) fn iter(&self) -> impl Iterator<Item = &[u32]> {
        (0..self.len()).map(|c| self.comp(c))
    }
    /// All members grouped by component, with a label per member: `(c, member)`.
    #[inline]
    pub(super) fn labelled(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (0..self.len()).flat_map(move |c| self.comp(c).iter().map(move |&u| (c as u32, u)))
    }
}

/// For every shell offset `k`, the offsets adjacent to it (Chebyshev distance 1) with a higher
/// index, flattened: `to[first[k]..first[k + 1]]`, each with the forward direction that leads
/// there (`dir`, see [`Blocks`]).
pub(super) struct ShellUp {
    first: Vec<u32>,
    to: Vec<u32>,
    dir: Vec<u8>,
}

impl ShellUp {
    pub(super) fn new(shell: &Shell, nbr: &[Point]) -> ShellUp {
        let mut first = vec![0u32];
        let mut to = Vec::new();
        let mut dir = Vec::new();
        for (k, d) in shell.offsets.iter().enumerate() {
            let mut row: Vec<(u32, u8)> = nbr
                .iter()
                .enumerate()
                .filter_map(|(f, e)| shell.find(add(*d, *e)).map(|j| (j, f)))
                .filter(|&(j, _)| j > k)
                .map(|(j, f)| (j as u32, (f - nbr.len() / 2) as u8))
                .collect();
            row.sort_unstable();
            to.extend(row.iter().map(|r| r.0));
            dir.extend(row.iter().map(|r| r.1));
            first.push(to.len() as u32);
        }
        ShellUp { first, to, dir }
    }

    /// The offsets adjacent to offset `k` with a higher index.
    #[inline]
    pub(super) fn of(&self, k: usize) -> &[u32] {
        &self.to[self.first[k] as usize..self.first[k + 1] as usize]
    }

    /// [`ShellUp::of`] with the direction of each.
    #[inline]
    pub(super) fn of_dir(&self, k: usize) -> impl Iterator<Item = (u32, usize)> + '_ {
        let r = self.first[k] as usize..self.first[k + 1] as usize;
        self.to[r.clone()]
            .iter()
            .zip(&self.dir[r])
            .map(|(&k2, &f)| (k2, f as usize))
    }
}

/// Components of the shell's adjacency graph restricted to a set of positions (a bitset),
/// remembered across the points of one level: label per shell offset (`NONE` outside the
/// set), labels in order of their first offset.
#[derive(Default)]
pub(super) struct MaskLabels {
    seen: std::sync::Mutex<crate::FastMap<Vec<u64>, std::sync::Arc<Labels>>>,
}

/// The labels of one shell pattern (read as the slice of labels, one per shell offset) and
/// how many components they number.
#[derive(Debug, PartialEq)]
pub(super) struct Labels {
    label: Vec<u32>,
    pub(super) count: u32,
}

impl std::ops::Deref for Labels {
    type Target = [u32];
    fn deref(&self) -> &[u32] {
        &self.label
    }
}

impl MaskLabels {
    /// At most this many patterns are remembered (about 1.3 kB each for a 3D shell of 300).
    const CAPACITY: usize = 4096;

    pub(super) fn labels(&self, mask: &[u64], up: &ShellUp) -> std::sync::Arc<Labels> {
        if let Some(l) = self.seen.lock().expect("not poisoned").get(mask) {
            return l.clone();
        }
        let n = up.first.len() - 1;
        let on = |k: usize| mask[k / 64] >> (k % 64) & 1 == 1;
        let mut parent: Vec<u32> = (0..n as u32).collect();
        for k in (0..n).filter(|&k| on(k)) {
            for &k2 in up.of(k) {
                if on(k2 as usize) {
                    unite(&mut parent, k as u32, k2);
                }
            }
        }
        // Every parent is at most its child, and in the set: one pass in offset order.
        let mut label = vec![NONE; n];
        let mut next = 0;
        for k in (0..n).filter(|&k| on(k)) {
            let p = parent[k] as usize;
            label[k] = if p == k {
                next += 1;
                next - 1
            } else {
                label[p]
            };
        }
        let label = std::sync::Arc::new(Labels { label, count: next });
        let mut seen = self.seen.lock().expect("not poisoned");
        if seen.len() < Self::CAPACITY {
            seen.insert(mask.to_vec(), label.clone());
        }
        label
    }
}

/// What [`local_components`] reads, the same at every point of one level: the grid and its
/// point table, the arm, the shell's adjacency and the shell patterns seen so far, and the
/// level above with its [`Blocks`] and [`lone_nodes`].
#[derive(Clone, Copy)]
pub(super) struct Local<'s> {
    pub(super) grid: &'s Grid,
    pub(super) arm: &'s ArmSpace<'s>,
    pub(super) up: &'s ShellUp,
    pub(super) masks: &'s MaskLabels,
    pub(super) above: &'s Level,
    pub(super) blocks: &'s Blocks,
    pub(super) lone: &'s [u32],
    /// The linear index step of every shell offset ([`Grid::step`]).
    pub(super) steps: &'s [isize],
}

/// A point of [`lone_nodes`] that holds no node.
const EMPTY: u32 = NONE;
/// A point of [`lone_nodes`] that holds several nodes, or one that is not complete.
const MANY: u32 = NONE - 1;

/// Per grid point of `lvl` (`v` of them): its node where the point is simple (one node, and
/// complete), else [`EMPTY`] or [`MANY`]. One look-up in place of three for every shell
/// position [`local_components`] visits (millions on a spatial level).
pub(super) fn lone_nodes(lvl: &Level, v: usize) -> Vec<u32> {
    (0..v)
        .map(|p| {
            let r = lvl.nodes_at(p);
            match r.len() {
                0 => EMPTY,
                1 if lvl.complete[r.start as usize] => r.start,
                _ => MANY,
            }
        })
        .collect()
}

/// The members at one point, by shell position, and what decides how their components
/// are found.
struct Members {
    /// Sorted (shell offsets are in (z, y, x) order and nodes numbered by grid index).
    members: Vec<u32>,
    /// The members at x + d_k have local indices at[k]..at[k + 1] (none where not clear).
    at: Vec<u32>,
    /// The shell positions that hold members, as bits,
    mask: Vec<u64>,
    /// and as offset indices, in order.
    held: Vec<u32>,
    /// Grid index of x + d_k, where clear.
    pix: Vec<u32>,
    /// Every position with members holds one complete node (then the local graph is the
    /// shell's adjacency graph on those positions).
    singles: bool,
    /// Every shell position is clear and holds one complete node.
    all_complete: bool,
}

/// Step 1 at one point `x`: the level above's nodes at the ends of its clear attitudes.
fn gather(cx: &Local, x: usize) -> Members {
    let Local {
        arm,
        above,
        lone,
        steps,
        ..
    } = *cx;
    let shell = arm.shell;
    let n = shell.len();
    let mut members: Vec<u32> = Vec::with_capacity(n);
    let mut at = vec![0u32; n + 1];
    let mut singles = true;
    let mut mask = vec![0u64; n.div_ceil(64)];
    let mut held = Vec::with_capacity(n);
    let mut pix = vec![0u32; n];
    let clear = arm.table.words(x);
    let mut all_complete = shell.connected;
    // The next offset whose `at` is not written yet: the offsets before a clear one that are
    // not clear hold no members.
    let mut next = 0;
    for (w, &word) in clear.iter().enumerate() {
        let mut b = word;
        while b != 0 {
            let k = w * 64 + b.trailing_zeros() as usize;
            b &= b - 1;
            at[next..=k].fill(members.len() as u32);
            next = k + 1;
            // A clear attitude ends inside the grid, where the offset's step is exact.
            let p = x.wrapping_add_signed(steps[k]);
            pix[k] = p as u32;
            match lone[p] {
                EMPTY => all_complete = false,
                MANY => {
                    all_complete = false;
                    singles = false;
                    mask[w] |= 1 << (k % 64);
                    held.push(k as u32);
                    members.extend(above.nodes_at(p));
                }
                node => {
                    mask[w] |= 1 << (k % 64);
                    held.push(k as u32);
                    members.push(node);
                }
            }
        }
    }
    at[next..].fill(members.len() as u32);
    // A position that is not clear leaves the shell incomplete.
    all_complete &= clear.iter().map(|w| w.count_ones() as usize).sum::<usize>() == n;
    Members {
        members,
        at,
        mask,
        held,
        pix,
        singles,
        all_complete,
    }
}

/// Steps 1-3 at one point `x`: members and their local components.
///
/// Members come out sorted without sorting: shell offsets are in (z, y, x) order, so the grid
/// indices of `x + d` increase along the shell, and nodes are numbered by grid index.
///
/// Local edges join members at adjacent shell positions; each is found from the position with
/// the lower index ([`ShellUp`]). A complete member (alone at its point, joined to the node at
/// every adjacent point, each holding at most one) is joined to the member at every adjacent
/// clear shell position; the members at any other point take their edges from its
/// [`Blocks`].
pub(super) fn local_components(cx: &Local, x: usize) -> PointComps {
    let Local {
        up, masks, blocks, ..
    } = *cx;
    let g = gather(cx, x);
    let (members, at) = (g.members, &g.at);
    debug_assert!(members.windows(2).all(|w| w[0] < w[1]), "members sorted");
    if members.is_empty() {
        return PointComps::default();
    }
    if g.all_complete {
        // Every shell position is clear and holds one complete node: the local graph is the
        // shell's own adjacency graph, which is connected (`Shell::connected`).
        return PointComps {
            first: vec![0, members.len() as u32],
            mem: members,
        };
    }
    if g.singles {
        // The components depend only on which positions hold a node: many points share that
        // pattern (in free space it depends on the height and the grid's walls only).
        let labels = masks.labels(&g.mask, up);
        if labels.count == 1 {
            // One component (the usual case in free space): nothing to group.
            return PointComps {
                first: vec![0, members.len() as u32],
                mem: members,
            };
        }
        // (One member at every position in the mask, in offset order.)
        let label: Vec<u32> = g.held.iter().map(|&k| labels[k as usize]).collect();
        return group(members, &label);
    }
    // Union-find over local indices, every parent at most its child (so the root of a set is
    // its smallest index): Rem's algorithm with splicing joins the sets of `x` and `y` in one
    // walk up both paths, which stops early where they meet.
    let mut parent: Vec<u32> = (0..members.len() as u32).collect();
    for &k in &g.held {
        let k = k as usize;
        let ls = at[k];
        let s = blocks.slot[g.pix[k] as usize];
        if s == NONE {
            // One complete node: joined to the member at every adjacent clear position.
            for &k2 in up.of(k) {
                let b = at[k2 as usize];
                if at[k2 as usize + 1] > b {
                    unite(&mut parent, ls, b);
                }
            }
            continue;
        }
        // Every node at x + d_k2 is a member (the position is clear), so the block's local
        // indices there are offsets from at[k2].
        for (k2, f) in up.of_dir(k) {
            let b0 = at[k2 as usize];
            if at[k2 as usize + 1] == b0 {
                continue; // not clear, or no nodes
            }
            for &(i, j) in blocks.get(s, f) {
                unite(&mut parent, ls + i, b0 + j);
            }
        }
    }
    // Number the roots in order of their smallest member. Every parent is at most its child
    // (splicing only ever gives a node a smaller parent), so one pass in index order labels
    // each member from its parent's label, set before it (labels overwrite the parents in
    // place).
    let mut next = 0;
    for a in 0..members.len() {
        let p = parent[a] as usize;
        parent[a] = if p == a {
            next += 1;
            next - 1
        } else {
            parent[p]
        };
    }
    group(members, &parent)
}

/// Join the sets of `x` and `y` in a union-find forest where every parent is at most its
/// child (so a set's root is its smallest element): Rem's algorithm with splicing, one walk
/// up both paths that stops early where they meet.
#[inline]
pub(super) fn unite(parent: &mut [u32], mut x: u32, mut y: u32) {
    loop {
        let (px, py) = (parent[x as usize], parent[y as usize]);
        if px == py {
            return;
        }
        if px < py {
            parent[y as usize] = px;
            if py == y {
                return;
            }
            y = py;
        } else {
            parent[x as usize] = py;
            if px == x {
                return;
            }
            x = px;
        }
    }
}

/// Group `members` (sorted) by `label[local index]`; labels are numbered in order of their
/// first member, so components come out in order of their smallest member, members sorted.
/// When the labels never decrease (one component, or components in runs) the members stay
/// where they are.
pub(super) fn group(members: Vec<u32>, label: &[u32]) -> PointComps {
    let mut first: Vec<u32> = Vec::new();
    let mut runs = true;
    let mut last = 0;
    for &l in label {
        let l = l as usize;
        if l == first.len() {
            first.push(0);
        }
        runs &= l >= last;
        last = l;
        first[l] += 1;
    }
    // first[c] = start of component c, then used as the insertion cursor.
    let mut sum = 0;
    for f in first.iter_mut() {
        let n = *f;
        *f = sum;
        sum += n;
    }
    if runs {
        first.push(sum);
        return PointComps {
            first,
            mem: members,
        };
    }
    let mut cursor = first.clone();
    first.push(sum);
    let mut mem = vec![0u32; members.len()];
    for (&u, &l) in members.iter().zip(label) {
        let c = &mut cursor[l as usize];
        mem[*c as usize] = u;
        *c += 1;
    }
    PointComps { first, mem }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::cheb;
    use crate::tower::Tower;
    use crate::tower::testkit::{Instance, bfs_components};
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// The root of `x` in a union-find forest.
    fn root(parent: &[u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            x = parent[x as usize];
        }
        x
    }

    /// After any unions, every parent is at most its child, a set's root is its smallest
    /// element, and two elements share a root iff the unions connect them.
    #[test]
    fn unite_keeps_smallest_roots_and_joins_what_is_connected() {
        let mut rng = StdRng::seed_from_u64(1);
        for _ in 0..200 {
            let n = rng.random_range(1..40u32);
            let pairs: Vec<(u32, u32)> = (0..rng.random_range(0..2 * n))
                .map(|_| (rng.random_range(0..n), rng.random_range(0..n)))
                .collect();
            let mut parent: Vec<u32> = (0..n).collect();
            for &(a, b) in &pairs {
                unite(&mut parent, a, b);
                assert!(parent.iter().enumerate().all(|(i, &p)| p as usize <= i));
            }
            let nodes: Vec<u32> = (0..n).collect();
            let joined = |a: u32, b: u32| pairs.contains(&(a, b)) || pairs.contains(&(b, a));
            for comp in bfs_components(&nodes, joined) {
                for &u in &comp {
                    assert_eq!(root(&parent, u), comp[0], "{u} in {comp:?}");
                }
            }
        }
    }

    /// Grouping by labels numbered in order of first appearance keeps each label's members
    /// in order, components in label order, whether or not the labels come in runs.
    #[test]
    fn group_collects_members_by_label() {
        let mut rng = StdRng::seed_from_u64(2);
        for _ in 0..200 {
            let len = rng.random_range(1..30);
            let mut members: Vec<u32> = (0..len).map(|_| rng.random_range(0..100)).collect();
            members.sort_unstable();
            members.dedup();
            let mut label = Vec::new();
            let mut next = 0;
            for _ in &members {
                let l = if next == 0 || rng.random_bool(0.3) {
                    next += 1;
                    next - 1
                } else {
                    rng.random_range(0..next)
                };
                label.push(l);
            }
            let pc = group(members.clone(), &label);
            assert_eq!(pc.len(), next as usize);
            for c in 0..pc.len() {
                let want: Vec<u32> = members
                    .iter()
                    .zip(&label)
                    .filter(|&(_, &l)| l == c as u32)
                    .map(|(&u, _)| u)
                    .collect();
                assert_eq!(pc.comp(c), want, "component {c}");
            }
        }
    }

    /// The labels of a shell pattern are its components under Chebyshev adjacency, numbered
    /// in order of their first offset, `NONE` outside the pattern, and counted; a pattern
    /// seen before gives the same labels.
    #[test]
    fn mask_labels_are_the_components_of_the_pattern() {
        let mut rng = StdRng::seed_from_u64(3);
        for _ in 0..60 {
            let ndim = if rng.random_bool(0.5) { 2 } else { 3 };
            let shell = Shell::new(rng.random_range(1.0..3.0), 1.0, 0.5, ndim);
            let grid = crate::tower::testkit::free_space([3, 3, if ndim == 3 { 3 } else { 1 }]);
            let up = ShellUp::new(&shell, &grid.neighbour_offsets());
            let masks = MaskLabels::default();
            let p = rng.random_range(0.2..1.0);
            let on: Vec<bool> = (0..shell.len()).map(|_| rng.random_bool(p)).collect();
            let mut mask = vec![0u64; shell.len().div_ceil(64)];
            for (k, _) in on.iter().enumerate().filter(|(_, o)| **o) {
                mask[k / 64] |= 1 << (k % 64);
            }
            let labels = masks.labels(&mask, &up);
            let set: Vec<u32> = (0..shell.len() as u32)
                .filter(|&k| on[k as usize])
                .collect();
            let adjacent =
                |a: u32, b: u32| cheb(shell.offsets[a as usize], shell.offsets[b as usize]) == 1;
            let comps = bfs_components(&set, adjacent);
            assert_eq!(labels.count as usize, comps.len());
            for (c, comp) in comps.iter().enumerate() {
                for &k in comp {
                    assert_eq!(labels[k as usize], c as u32, "offset {k}");
                }
            }
            for k in (0..shell.len()).filter(|&k| !on[k]) {
                assert_eq!(labels[k], NONE);
            }
            assert_eq!(*masks.labels(&mask, &up), *labels);
        }
    }

    /// At every point of random instances, the local components are those a breadth-first
    /// search finds on the members (clear shell positions' nodes of the level above, joined
    /// by that level's edges), whichever path (free space, shell patterns, union-find over
    /// blocks) computes them.
    #[test]
    fn local_components_match_a_breadth_first_labelling() {
        let mut rng = StdRng::seed_from_u64(4);
        let mut copies = 0;
        for round in 0..24 {
            let dims = if round % 3 == 2 { [4, 4, 3] } else { [7, 6, 1] };
            let inst = Instance::random(&mut rng, dims, 1..=3, 5);
            let tower = Tower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |_| {})
                .expect("the start is clear");
            let (grid, pts, nbr) = (
                &inst.grid,
                inst.grid.points(),
                inst.grid.neighbour_offsets(),
            );
            for k in 1..tower.levels.len() {
                let above = &tower.levels[k];
                let arm = &tower.arms[k - 1];
                let up = ShellUp::new(arm.shell, &nbr);
                let masks = MaskLabels::default();
                let blocks = Blocks::new(grid, &pts, above, &nbr);
                let steps: Vec<isize> = arm.shell.steps(grid);
                let lone = lone_nodes(above, grid.len());
                let cx = Local {
                    grid,
                    arm,
                    up: &up,
                    masks: &masks,
                    above,
                    blocks: &blocks,
                    lone: &lone,
                    steps: &steps,
                };
                for (x, p) in pts.iter().enumerate() {
                    let got = local_components(&cx, x);
                    let mut members = Vec::new();
                    for (j, d) in arm.shell.offsets.iter().enumerate() {
                        if arm.table.clear(x, j) {
                            members.extend(above.nodes_at(grid.index(add(*p, *d))));
                        }
                    }
                    let want = bfs_components(&members, |u, v| above.neighbours(u).contains(&v));
                    copies += usize::from(want.len() > 1);
                    let got: Vec<Vec<u32>> = got.iter().map(<[u32]>::to_vec).collect();
                    assert_eq!(got, want, "round {round}, level {k}, point {x}");
                }
            }
        }
        assert!(copies > 0, "some point holds several components");
    }
}
