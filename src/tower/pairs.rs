//! Pair edges (step 4 of a level, DESIGN §3): the edges between the components of adjacent
//! points, found once from the point with the lower grid index ([`pair_edges`], kept as
//! [`PairEdges`]), and the edges of a finished level by point and direction ([`Blocks`]),
//! which the next level's local graphs and pair scans read.

use rayon::prelude::*;

use super::NONE;
use super::components::PointComps;
use super::level::{ArmSpace, Level, simple};
use crate::grid::{Grid, Point, add, sub};

/// What [`pair_edges`] reads.
pub(super) struct Pairs<'s> {
    pub(super) grid: &'s Grid,
    pub(super) pts: &'s [Point],
    pub(super) arm: &'s ArmSpace<'s>,
    pub(super) above: &'s Level,
    pub(super) nbr: &'s [Point],
    pub(super) held: &'s [PointComps],
    pub(super) at_point: &'s [u32],
    pub(super) slot: &'s [u32],
    pub(super) base: &'s [u32],
}

/// Step 4 for the held point `i` and each adjacent point with a higher grid index: the edges
/// between their components, for all components on both sides, by forward direction.
///
/// By how many components the two points hold:
/// - one each (free space, mostly): the first witness decides. A complete member `u` at
///   `x + d` (joined to the node at every adjacent point) settles it with one look-up: it is
///   joined to the node at `pos u + e`, a member at `x + e` iff that attitude is clear.
/// - several here, one there: the same first-witness test for every component here.
/// - several there ("copies", thousands in long narrow passages): the members here are
///   labelled with their component once per point, and every component there looks up its
///   members and their neighbours, until it has found every component here.
pub(super) fn pair_edges(s: &Pairs, i: usize) -> PairEdges {
    let (grid, pts, above) = (s.grid, s.pts, s.above);
    let x = s.at_point[i] as usize;
    let p1 = pts[x];
    let here = &s.held[i];
    let n1 = here.len();
    let fd = s.nbr.len() / 2;
    // Mostly one edge per component and forward direction: room for that up front, where the
    // pushes would grow it four or five times.
    let mut out: Vec<(u32, u32)> = Vec::with_capacity(fd * n1.min(4));
    let mut label = LABEL.take();
    let mut mark = MARK.take();
    let mut labelled = false;
    let mut seen: Vec<u32> = Vec::new();
    // Per component here: the shell offset and point of its first complete member, if any,
    // gathered the first time a point there holds one component. (More witnesses per
    // component cost more than the fallback scan they would save.)
    let mut lone: Vec<Option<(usize, Point)>> = Vec::new();
    let mut dir_off = [0u32; 14];
    let mut dir_base = [NONE; 13];
    for (f, e) in s.nbr[fd..].iter().enumerate() {
        dir_off[f] = out.len() as u32;
        let p2 = add(p1, *e);
        if !grid.contains(p2) {
            continue;
        }
        let x2 = grid.index(p2);
        if s.slot[x2] == NONE {
            continue;
        }
        let i2 = s.slot[x2] as usize;
        let there = &s.held[i2];
        dir_base[f] = s.base[i2];
        let n2 = there.len();
        if n2 == 1 {
            if lone.is_empty() {
                lone = first_complete(s, here, p1);
            }
            one_there(s, (here, there), (x2, *e), &lone, &mut mark, &mut out);
            continue;
        }
        if !labelled {
            if label.len() < above.len() {
                label.resize(above.len(), NONE);
            }
            for (c, u) in here.labelled() {
                label[u as usize] = c;
            }
            seen.resize(n1, NONE);
            labelled = true;
        }
        seen.fill(NONE);
        for (c2, members2) in there.iter().enumerate() {
            let mut left = n1;
            'scan: for &u in members2 {
                // A member of both points joins its components. Then its neighbours need no
                // look: one that is a member here is in u's component here (the local graph
                // holds every level-k edge between members).
                let c = label[u as usize];
                if c != NONE {
                    if seen[c as usize] != c2 as u32 {
                        seen[c as usize] = c2 as u32;
                        out.push((c, c2 as u32));
                        left -= 1;
                        if left == 0 {
                            break 'scan;
                        }
                    }
                    continue;
                }
                for &w in above.neighbours(u) {
                    let c = label[w as usize];
                    if c != NONE && seen[c as usize] != c2 as u32 {
                        seen[c as usize] = c2 as u32;
                        out.push((c, c2 as u32));
                        left -= 1;
                        if left == 0 {
                            break 'scan;
                        }
                    }
                }
            }
        }
    }
    if labelled {
        for (_, u) in here.labelled() {
            label[u as usize] = NONE;
        }
    }
    LABEL.set(label);
    MARK.set(mark);
    dir_off[fd] = out.len() as u32;
    PairEdges {
        local: out,
        fd: fd as u8,
        dir_off,
        dir_base,
    }
}

/// [`pair_edges`] where the adjacent point `x2` (forward direction `e`) holds one component
/// (`there`): each component here is joined to it by its witness (`lone`), or else by a
/// member or a neighbour of one that is a member there. Every member at `x2` is in its one
/// component: marked (once, where a component here needs more than its witness), a node is
/// looked up in one read. Pushes `(c, 0)` for every component `c` joined.
fn one_there(
    s: &Pairs,
    (here, there): (&PointComps, &PointComps),
    (x2, e): (usize, Point),
    lone: &[Option<(usize, Point)>],
    mark: &mut Vec<bool>,
    out: &mut Vec<(u32, u32)>,
) {
    let (grid, arm, above) = (s.grid, s.arm, s.above);
    let mut marked = false;
    for (c, lone) in lone.iter().enumerate() {
        let joined = lone.is_some_and(|(k, pu)| {
            // A clear attitude ends inside the grid.
            arm.table.clear(x2, k) && !above.nodes_at(grid.index(add(pu, e))).is_empty()
        }) || {
            if !marked {
                if mark.len() < above.len() {
                    mark.resize(above.len(), false);
                }
                there.comp(0).iter().for_each(|&w| mark[w as usize] = true);
                marked = true;
            }
            let member2 = |w: u32| mark[w as usize];
            (here.comp(c).iter())
                .any(|&u| member2(u) || above.neighbours(u).iter().any(|&w| member2(w)))
        };
        if joined {
            out.push((c as u32, 0));
        }
    }
    if marked {
        there.comp(0).iter().for_each(|&w| mark[w as usize] = false);
    }
}

/// Per component of `here` (the components at point `p1`): the shell offset and point of its
/// first complete member, if it has one.
fn first_complete(s: &Pairs, here: &PointComps, p1: Point) -> Vec<Option<(usize, Point)>> {
    let (pts, arm, above) = (s.pts, s.arm, s.above);
    here.iter()
        .map(|members1| {
            let u = *members1.iter().find(|&&u| above.complete[u as usize])?;
            let pu = pts[above.node_pos[u as usize] as usize];
            let k = arm.shell.find(sub(pu, p1)).expect("members on the shell");
            Some((k, pu))
        })
        .collect()
}

/// The edges [`pair_edges`] found from one point: those to the point in forward direction `f`
/// are `local[dir_off[f]..dir_off[f + 1]]`, as (component here, component there); the nodes
/// there are numbered from `dir_base[f]` (`NONE` where that point holds none). At most 13
/// forward directions (3D), so the offsets live inline.
pub(super) struct PairEdges {
    local: Vec<(u32, u32)>,
    fd: u8,
    dir_off: [u32; 14],
    dir_base: [u32; 13],
}

impl PairEdges {
    /// Bytes used.
    pub(super) fn bytes(&self) -> usize {
        std::mem::size_of::<PairEdges>() + 8 * self.local.len()
    }

    /// The edges to the point in forward direction `f`.
    #[inline]
    pub(super) fn dir(&self, f: usize) -> &[(u32, u32)] {
        &self.local[self.dir_off[f] as usize..self.dir_off[f + 1] as usize]
    }

    /// Call `f(a, b)` for every edge, as node ids, the node here first; `b1` is the first
    /// node id here.
    #[inline]
    pub(super) fn each(&self, b1: u32, mut f: impl FnMut(u32, u32)) {
        for d in 0..self.fd as usize {
            let b2 = self.dir_base[d];
            for &(c, c2) in self.dir(d) {
                f(b1 + c, b2 + c2);
            }
        }
    }
}

thread_local! {
    /// Scratch of [`pair_edges`]: the component of every member of one point, by level-k
    /// node (`NONE` elsewhere; restored after every use).
    static LABEL: std::cell::Cell<Vec<u32>> = const { std::cell::Cell::new(Vec::new()) };
    /// Scratch of [`pair_edges`]: the members of the one component at an adjacent point, by
    /// level-k node (restored after every use).
    static MARK: std::cell::Cell<Vec<bool>> = const { std::cell::Cell::new(Vec::new()) };
}

/// The edges of a level between the nodes at a point `p` and those at `p + f`, for each of
/// the *forward* directions `f` (the neighbour offsets with a higher grid index, in the order
/// of [`Grid::neighbour_offsets`], second half), as pairs of local indices `(i, j)`: the i-th
/// node at `p` and the j-th node at `p + f`. Kept for the points that are not [`simple`];
/// at a simple point the block is `(0, 0)` wherever `p + f` holds a node.
///
/// The local graphs and the point pairs of the next level read the edges between two given
/// points many times over (once for every point whose shell holds both); a block holds just
/// those, where a node's neighbour list holds all its directions.
pub(super) struct Blocks {
    /// Block table of point `p`: `edges[slot[p]]` (`NONE` at simple points and points
    /// without nodes).
    pub(super) slot: Vec<u32>,
    /// Block `(s, f)` is `edges[s].dir(f)`.
    edges: Vec<PairEdges>,
}

impl Blocks {
    /// The blocks of any level, from its neighbour lists (the top level, the cooperative
    /// tower's base, a level that was renumbered); `build_reachable` keeps a new level's
    /// from its pair edges instead.
    pub(super) fn new(grid: &Grid, pts: &[Point], lvl: &Level, nbr: &[Point]) -> Blocks {
        let fd = nbr.len() / 2;
        // Forward direction of a neighbour offset, by its code (dx+1) + 3(dy+1) + 9(dz+1).
        let code = |e: Point| ((e[0] + 1) + 3 * (e[1] + 1) + 9 * (e[2] + 1)) as usize;
        let mut fwd = [u8::MAX; 27];
        for (f, e) in nbr[fd..].iter().enumerate() {
            fwd[code(*e)] = f as u8;
        }
        let v = grid.len();
        let busy: Vec<u32> = (0..v)
            .filter(|&p| !lvl.nodes_at(p).is_empty() && !simple(lvl, p))
            .map(|p| p as u32)
            .collect();
        let edges: Vec<PairEdges> = busy
            .par_iter()
            .map(|&p| {
                let (p, pp) = (p as usize, pts[p as usize]);
                let mut by_dir: Vec<Vec<(u32, u32)>> = vec![Vec::new(); fd];
                let nodes = lvl.nodes_at(p);
                for u in nodes.clone() {
                    for &w in lvl.neighbours(u) {
                        if w < u {
                            continue; // at a point with a lower index
                        }
                        let pw = lvl.node_pos[w as usize] as usize;
                        let f = fwd[code(sub(pts[pw], pp))] as usize;
                        by_dir[f].push((u - nodes.start, w - lvl.pos_first[pw]));
                    }
                }
                let mut local = Vec::new();
                let mut dir_off = [0u32; 14];
                for (f, b) in by_dir.iter_mut().enumerate() {
                    dir_off[f] = local.len() as u32;
                    local.append(b);
                }
                dir_off[fd] = local.len() as u32;
                PairEdges {
                    local,
                    fd: fd as u8,
                    dir_off,
                    dir_base: [NONE; 13],
                }
            })
            .collect();
        Blocks::from_edges(v, &busy, edges, |_| false)
    }

    /// The blocks of a level just built, from the edges found from each held point
    /// (`at_point[i]`), skipping the points where `simple(i)`. The edges are kept as they
    /// are, not copied.
    pub(super) fn from_edges(
        v: usize,
        at_point: &[u32],
        edges: Vec<PairEdges>,
        simple: impl Fn(usize) -> bool,
    ) -> Blocks {
        let mut slot = vec![NONE; v];
        let mut kept = Vec::with_capacity(edges.len());
        for (i, pe) in edges.into_iter().enumerate() {
            if !simple(i) {
                slot[at_point[i] as usize] = kept.len() as u32;
                kept.push(pe);
            }
        }
        Blocks { slot, edges: kept }
    }

    /// The block of a point that is not simple, in direction `f`.
    #[inline]
    pub(super) fn get(&self, s: u32, f: usize) -> &[(u32, u32)] {
        self.edges[s as usize].dir(f)
    }

    pub(super) fn bytes(&self) -> usize {
        4 * self.slot.len() + self.edges.iter().map(PairEdges::bytes).sum::<usize>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::cheb;
    use crate::tower::Tower;
    use crate::tower::components::{Local, MaskLabels, ShellUp, local_components, lone_nodes};
    use crate::tower::testkit::Instance;
    use rand::SeedableRng;
    use rand::rngs::StdRng;
    use std::collections::BTreeSet;

    /// Random instances with their towers (the levels to build the next level from).
    fn instances(seed: u64, rounds: usize) -> Vec<Instance> {
        let mut rng = StdRng::seed_from_u64(seed);
        (0..rounds)
            .map(|round| {
                let dims = if round % 3 == 2 { [4, 4, 3] } else { [7, 6, 1] };
                Instance::random(&mut rng, dims, 1..=3, 5)
            })
            .collect()
    }

    /// The edges from every point's [`pair_edges`] are, once each, the pairs of components
    /// at adjacent points joined by a shared member or a level-k edge between their members
    /// (checked pair by pair over all components at every two adjacent points).
    #[test]
    fn pair_edges_match_a_brute_force_adjacency() {
        let mut checked = 0;
        for inst in instances(21, 18) {
            let tower = Tower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |_| {})
                .expect("the start is clear");
            let (grid, pts, nbr) = (
                &inst.grid,
                inst.grid.points(),
                inst.grid.neighbour_offsets(),
            );
            for k in 1..tower.levels.len() {
                let (above, arm) = (&tower.levels[k], &tower.arms[k - 1]);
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
                let (mut held, mut at_point, mut slot, mut base) =
                    (vec![], vec![], vec![], vec![0]);
                for x in 0..grid.len() {
                    let c = local_components(&cx, x);
                    slot.push(if c.len() > 0 { held.len() as u32 } else { NONE });
                    if c.len() > 0 {
                        base.push(base.last().unwrap() + c.len() as u32);
                        held.push(c);
                        at_point.push(x as u32);
                    }
                }
                let s = Pairs {
                    grid,
                    pts: &pts,
                    arm,
                    above,
                    nbr: &nbr,
                    held: &held,
                    at_point: &at_point,
                    slot: &slot,
                    base: &base,
                };
                let mut got = Vec::new();
                for (i, &b1) in base[..held.len()].iter().enumerate() {
                    pair_edges(&s, i).each(b1, |a, b| got.push((a, b)));
                }
                let mut want = Vec::new();
                for (i, here) in held.iter().enumerate() {
                    for (j, there) in held.iter().enumerate().skip(i + 1) {
                        let (x1, x2) = (at_point[i] as usize, at_point[j] as usize);
                        if cheb(pts[x1], pts[x2]) != 1 {
                            continue;
                        }
                        for (c1, m1) in here.iter().enumerate() {
                            for (c2, m2) in there.iter().enumerate() {
                                let joined = m1.iter().any(|u| {
                                    m2.iter()
                                        .any(|v| u == v || above.neighbours(*u).contains(v))
                                });
                                if joined {
                                    want.push((base[i] + c1 as u32, base[j] + c2 as u32));
                                }
                            }
                        }
                    }
                }
                let set: BTreeSet<(u32, u32)> = got.iter().copied().collect();
                assert_eq!(set.len(), got.len(), "every edge once");
                assert_eq!(set, want.into_iter().collect(), "level {k}");
                checked += got.len();
            }
        }
        assert!(checked > 0);
    }

    /// A level's blocks hold exactly its edges from each point that is not simple to the
    /// point in each forward direction, as local indices; simple points have none.
    #[test]
    fn blocks_hold_the_edges_by_point_and_direction() {
        for inst in instances(22, 12) {
            let tower = Tower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |_| {})
                .expect("the start is clear");
            let (grid, pts, nbr) = (
                &inst.grid,
                inst.grid.points(),
                inst.grid.neighbour_offsets(),
            );
            let fd = nbr.len() / 2;
            for lvl in &tower.levels {
                let blocks = Blocks::new(grid, &pts, lvl, &nbr);
                for (p, pp) in pts.iter().enumerate() {
                    let nodes = lvl.nodes_at(p);
                    if nodes.is_empty() || simple(lvl, p) {
                        assert_eq!(blocks.slot[p], NONE, "point {p}");
                        continue;
                    }
                    let s = blocks.slot[p];
                    assert_ne!(s, NONE);
                    for (f, e) in nbr[fd..].iter().enumerate() {
                        let q = add(*pp, *e);
                        let mut want = BTreeSet::new();
                        if grid.contains(q) {
                            let there = lvl.nodes_at(grid.index(q));
                            for u in nodes.clone() {
                                for w in there.clone() {
                                    if lvl.neighbours(u).contains(&w) {
                                        want.insert((u - nodes.start, w - there.start));
                                    }
                                }
                            }
                        }
                        let got: BTreeSet<(u32, u32)> = blocks.get(s, f).iter().copied().collect();
                        assert_eq!(got, want, "point {p}, direction {f}");
                    }
                }
            }
        }
    }
}
