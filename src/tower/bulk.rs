//! The bulk build of one level (DESIGN §3): the level below a level, restricted to the points
//! where its joint can be and cut to the part the start reaches ([`build_reachable`]), in
//! passes over its candidate points: local components, pair edges, adjacency and the start's
//! connected part, the copy of the members ([`level_members`]).

use rayon::prelude::*;

use super::NONE;
use super::components::{
    Local, MaskLabels, PointComps, ShellUp, local_components, lone_nodes, unite,
};
use super::level::{ArmSpace, Level};
use super::pairs::{Blocks, PairEdges, Pairs, pair_edges};
use super::within::{Within, candidates};
use crate::grid::{Grid, add};

/// The level a level is built from, with its [`Blocks`] and the start's node there.
#[derive(Clone, Copy)]
pub(super) struct Above<'l> {
    pub(super) level: &'l Level,
    pub(super) blocks: &'l Blocks,
    pub(super) node: u32,
}

/// The components found at the candidates of a new level, by point in grid order:
/// `comps[i]` at grid index `at_point[i]`, its nodes numbered from `base[i]` (grouped by
/// point, in order; `base` has one more entry, the number of nodes); `slot[x]` is the `i` of
/// point `x` (`NONE` where it holds none).
struct Held {
    comps: Vec<PointComps>,
    at_point: Vec<u32>,
    slot: Vec<u32>,
    base: Vec<u32>,
    n_nodes: usize,
}

/// A new level's adjacency (CSR, see [`Level`]) and complete flags, over all its nodes.
struct Adjacency {
    adj_first: Vec<u32>,
    adj: Vec<u32>,
    complete: Vec<bool>,
}

/// Build the part of level k-1 reachable from the start's node at `x_start` (the component
/// holding the start's node of level k, `from.node`), only at the points `within` where
/// joint k-1 can be: for [`Tower`](super::Tower) the ends of clear chains of the arms below
/// from the base ([`joint_sets`](super::within::joint_sets); level 0: the base alone), for
/// [`TipTower`](super::TipTower) the reach of the arms below.
///
/// Restricting to the reachable part loses nothing: the members of a reachable level-(k-1)
/// node are all connected, within level k, to the start's level-k node, so they all lie in
/// the reachable part of level k. This is the paper's n-reachable set R(n). Restricting to
/// where the joint can be loses nothing either: no configuration with clear attitudes puts
/// joint k-1 anywhere else, so no motion passes elsewhere (the oracle tests compare the
/// verdict with exhaustive search). `Ok(None)` when the start has no node; `Err(nodes)` when
/// the level grows past `budget_bytes` (`nodes` found so far).
///
/// The level is built in bulk, each step in parallel over points, and cut to the start's
/// connected part at the end:
/// 1. the *candidates*, points `within` with a level-k node on their shell
///    ([`candidates`](super::within::candidates));
/// 2. local components at every candidate (steps 1-3), in chunks, checking the budget after
///    each ([`held_components`]);
/// 3. the edges of every pair of adjacent points, proved once for both directions by the
///    point with the lower grid index ([`pair_edges`], step 4);
/// 4. side by side: the adjacency ([`adjacency`]); and the start's connected part
///    ([`reached_from`], union-find over the edges of step 3) with the copy of the members;
///    then renumbering where some node is not reached ([`keep_reached`]).
///
/// The new level's [`Blocks`] come back with it (they are the edges of step 3, kept by point
/// and direction).
///
/// A breadth-first search that computes components only where it arrives does the same work
/// on the paper's scenes (it reaches every component it computes) in tens of rounds per
/// level, each needing its own parallel passes.
///
/// Called from outside rayon's pool, every pass would be handed to the pool and waited for
/// from this thread; so the whole build runs on a worker of the pool.
pub(super) fn build_reachable(
    grid: &Grid,
    arm: &ArmSpace,
    from: Above,
    x_start: usize,
    within: &Within,
    budget_bytes: u64,
) -> Result<Option<(Level, u32, Blocks)>, usize> {
    if rayon::current_thread_index().is_none() {
        return rayon::scope(|_| build_reachable(grid, arm, from, x_start, within, budget_bytes));
    }
    let Above {
        level: above,
        blocks,
        node: s_above,
    } = from;
    let v = grid.len();
    // Grid coordinates of every point, looked up instead of divided out in the inner loops.
    let pts = grid.points();
    let nbr = grid.neighbour_offsets();
    let up = ShellUp::new(arm.shell, &nbr);
    let masks = MaskLabels::default();
    let mut clock = PhaseClock::new();
    let cands = candidates(grid, &pts, arm.shell, above, within, x_start);
    clock.lap("candidates");
    let steps: Vec<isize> = arm.shell.steps(grid);
    let lone = lone_nodes(above, v);
    let local = Local {
        grid,
        arm,
        up: &up,
        masks: &masks,
        above,
        blocks,
        lone: &lone,
        steps: &steps,
    };
    let held = held_components(&local, &cands, budget_bytes)?;
    clock.lap("components");
    let Some(c0) = (held.slot[x_start] != NONE)
        .then(|| {
            held.comps[held.slot[x_start] as usize]
                .iter()
                .position(|c| c.binary_search(&s_above).is_ok())
        })
        .flatten()
    else {
        return Ok(None);
    };
    let pairs = Pairs {
        grid,
        pts: &pts,
        arm,
        above,
        nbr: &nbr,
        held: &held.comps,
        at_point: &held.at_point,
        slot: &held.slot,
        base: &held.base,
    };
    // Every edge once, from the point with the lower index.
    let edges: Vec<PairEdges> = (0..held.comps.len())
        .into_par_iter()
        .map(|i| pair_edges(&pairs, i))
        .collect();
    clock.lap("pairs");
    let s0 = held.base[held.slot[x_start] as usize] + c0 as u32;
    let n_nodes = held.n_nodes;
    // The adjacency on one side; the start's connected part and the members of every node
    // (as if all are reached, the usual case) on the other: neither reads the other.
    let (adjacency, (members, reached, n_reached)) = rayon::join(
        || adjacency(&pairs, &edges, n_nodes),
        || {
            let reached = reached_from(&edges, &held.base, n_nodes, s0);
            let n_reached = reached.iter().filter(|&&r| r).count();
            let members = level_members(&held.comps, &held.at_point, &held.base, v, None);
            (members, reached, n_reached)
        },
    );
    clock.lap("adjacency");
    let out = if n_reached == n_nodes {
        keep_all(&held, members, adjacency, edges, s0)
    } else {
        drop(members);
        let lvl = level_members(&held.comps, &held.at_point, &held.base, v, Some(&reached));
        drop(edges);
        keep_reached(&pairs, lvl, &adjacency, &reached, s0)
    };
    clock.lap("level");
    clock.report(cands.len(), held.comps.len());
    Ok(Some(out))
}

/// Step 2 of [`build_reachable`]: the local components at every candidate (`cands`, in grid
/// order), in chunks of [`CHUNK`], checking after each that the level stays within
/// `budget_bytes` (`Err(nodes found so far)` when not).
fn held_components(cx: &Local, cands: &[usize], budget_bytes: u64) -> Result<Held, usize> {
    let v = cx.grid.len();
    let mut held: Vec<PointComps> = Vec::new();
    let mut at_point: Vec<u32> = Vec::new();
    let mut slot = vec![NONE; v];
    let mut bytes = 4 * v as u64 + cx.blocks.bytes() as u64;
    let mut n_nodes = 0usize;
    for chunk in cands.chunks(CHUNK) {
        let got: Vec<PointComps> = chunk.par_iter().map(|&x| local_components(cx, x)).collect();
        for (&x, c) in chunk.iter().zip(got) {
            if c.len() > 0 {
                bytes += 4 * (c.mem.len() + c.first.len()) as u64 + 56;
                n_nodes += c.len();
                slot[x] = held.len() as u32;
                held.push(c);
                at_point.push(x as u32);
            }
        }
        // Roughly what the finished level needs per node beyond its members.
        if bytes + 48 * n_nodes as u64 > budget_bytes {
            return Err(n_nodes);
        }
    }
    // Node id of component c at held point i: base[i] + c (grouped by point, in order).
    let mut base = Vec::with_capacity(held.len() + 1);
    base.push(0u32);
    for c in &held {
        base.push(base.last().expect("non-empty") + c.len() as u32);
    }
    Ok(Held {
        comps: held,
        at_point,
        slot,
        base,
        n_nodes,
    })
}

/// Adjacency of all `n_nodes` nodes of a new level (CSR) from the edges found from each held
/// point (`edges[i]` from `s.held[i]`), and which nodes are complete.
fn adjacency(s: &Pairs, edges: &[PairEdges], n_nodes: usize) -> Adjacency {
    let (grid, pts, nbr) = (s.grid, s.pts, s.nbr);
    let (held, at_point, slot, base) = (s.held, s.at_point, s.slot, s.base);
    // The fill leaves a row in order except where edges from lower points came out of a
    // labelled scan in scan order.
    let mut deg = vec![0u32; n_nodes + 1];
    for (i, pe) in edges.iter().enumerate() {
        pe.each(base[i], |a, b| {
            deg[a as usize + 1] += 1;
            deg[b as usize + 1] += 1;
        });
    }
    for n in 0..n_nodes {
        deg[n + 1] += deg[n];
    }
    let adj_first = deg;
    let mut fill: Vec<u32> = adj_first[..n_nodes].to_vec();
    let mut adj = vec![0u32; adj_first[n_nodes] as usize];
    for (i, pe) in edges.iter().enumerate() {
        pe.each(base[i], |a, b| {
            adj[fill[a as usize] as usize] = b;
            fill[a as usize] += 1;
            adj[fill[b as usize] as usize] = a;
            fill[b as usize] += 1;
        });
    }
    drop(fill);
    let row = |n: usize| adj_first[n] as usize..adj_first[n + 1] as usize;
    for n in 0..n_nodes {
        let r = &mut adj[row(n)];
        if !r.is_sorted() {
            r.sort_unstable();
        }
    }
    // Complete: alone at its point, every adjacent point with components holds one, and
    // joined to each (one edge per adjacent point then).
    let complete: Vec<bool> = (0..held.len())
        .into_par_iter()
        .flat_map_iter(|i| {
            let alone = held[i].len() == 1;
            let ok = alone && {
                let p = pts[at_point[i] as usize];
                let mut with = 0;
                let mut single = true;
                for e in nbr {
                    let q = add(p, *e);
                    let there = if grid.contains(q) {
                        slot[grid.index(q)]
                    } else {
                        NONE
                    };
                    if there != NONE {
                        with += 1;
                        single &= held[there as usize].len() == 1;
                    }
                }
                single && row(base[i] as usize).len() == with
            };
            (0..held[i].len()).map(move |c| ok && c == 0)
        })
        .collect();
    Adjacency {
        adj_first,
        adj,
        complete,
    }
}

/// The nodes of a new level (`n_nodes`, edges from each held point numbered from `base`) in
/// the start's connected part (the start's node `s0`), by union-find over the edges.
fn reached_from(edges: &[PairEdges], base: &[u32], n_nodes: usize, s0: u32) -> Vec<bool> {
    let mut parent: Vec<u32> = (0..n_nodes as u32).collect();
    for (i, pe) in edges.iter().enumerate() {
        pe.each(base[i], |a, b| unite(&mut parent, a, b));
    }
    // Every parent is at most its child: roots in one pass in index order.
    for n in 0..n_nodes {
        parent[n] = parent[parent[n] as usize];
    }
    let root = parent[s0 as usize];
    parent.iter().map(|&r| r == root).collect()
}

/// The new level when the start reaches every node (the usual case): the numbering stays,
/// `members` (see [`level_members`]) takes the adjacency, and the edges by point and
/// direction become the level's [`Blocks`]. The start's node `s0` stays as it is.
fn keep_all(
    held: &Held,
    members: Level,
    all: Adjacency,
    edges: Vec<PairEdges>,
    s0: u32,
) -> (Level, u32, Blocks) {
    let Adjacency {
        adj_first,
        adj,
        complete,
    } = all;
    let simple = |i: usize| held.comps[i].len() == 1 && complete[held.base[i] as usize];
    let blocks = Blocks::from_edges(held.slot.len(), &held.at_point, edges, simple);
    let lvl = Level {
        adj_first,
        adj,
        complete,
        ..members
    };
    (lvl, s0, blocks)
}

/// The new level when the start does not reach every node: `lvl` holds the members of the
/// reached nodes (renumbered in order, by point, then component); their adjacency and
/// complete flags are taken from `all` (the neighbours of a reached node are reached), and
/// the level's [`Blocks`] from its neighbour lists. Returns the start's node `s0` renumbered.
fn keep_reached(
    s: &Pairs,
    mut lvl: Level,
    all: &Adjacency,
    reached: &[bool],
    s0: u32,
) -> (Level, u32, Blocks) {
    let n_nodes = reached.len();
    let n_reached = lvl.len();
    let row = |n: usize| all.adj_first[n] as usize..all.adj_first[n + 1] as usize;
    let mut new_id = vec![NONE; n_nodes];
    let mut next = 0u32;
    for (n, r) in reached.iter().enumerate() {
        if *r {
            new_id[n] = next;
            next += 1;
        }
    }
    lvl.adj_first = Vec::with_capacity(n_reached + 1);
    lvl.complete = Vec::with_capacity(n_reached);
    lvl.adj_first.push(0);
    for n in (0..n_nodes).filter(|&n| reached[n]) {
        lvl.adj
            .extend(all.adj[row(n)].iter().map(|&w| new_id[w as usize]));
        lvl.adj_first.push(lvl.adj.len() as u32);
        lvl.complete.push(all.complete[n]);
    }
    let blocks = Blocks::new(s.grid, s.pts, &lvl, s.nbr);
    (lvl, new_id[s0 as usize], blocks)
}

/// The nodes of a new level and their members (`pos_first`, `node_pos`, `mem_first`, `mem`;
/// no adjacency yet) for the components of every held point (`held[i]` at grid index
/// `at_point[i]`, node ids from `base[i]`), or only those `reached` (renumbered in order).
fn level_members(
    held: &[PointComps],
    at_point: &[u32],
    base: &[u32],
    v: usize,
    reached: Option<&[bool]>,
) -> Level {
    let keep = |n: u32| reached.is_none_or(|r| r[n as usize]);
    let (mut n_nodes, mut n_mem) = (0, 0);
    for (i, pc) in held.iter().enumerate() {
        if reached.is_none() {
            n_nodes += pc.len();
            n_mem += pc.mem.len();
            continue;
        }
        for c in 0..pc.len() {
            if keep(base[i] + c as u32) {
                n_nodes += 1;
                n_mem += pc.comp(c).len();
            }
        }
    }
    let mut node_pos = Vec::with_capacity(n_nodes);
    let mut pos_first = vec![0u32; v + 1];
    let mut mem_first = Vec::with_capacity(n_nodes + 1);
    mem_first.push(0);
    let mut mem = if reached.is_none() {
        all_members(held, n_mem)
    } else {
        Vec::with_capacity(n_mem)
    };
    let mut shift = 0;
    for (i, pc) in held.iter().enumerate() {
        let x = at_point[i];
        if reached.is_none() {
            // The point's members as they are, component after component.
            pos_first[x as usize + 1] = pc.len() as u32;
            node_pos.extend(std::iter::repeat_n(x, pc.len()));
            mem_first.extend(pc.first[1..].iter().map(|f| f + shift));
            shift += pc.mem.len() as u32;
            continue;
        }
        for c in 0..pc.len() {
            if keep(base[i] + c as u32) {
                pos_first[x as usize + 1] += 1;
                node_pos.push(x);
                mem.extend_from_slice(pc.comp(c));
                mem_first.push(mem.len() as u32);
            }
        }
    }
    for i in 0..v {
        pos_first[i + 1] += pos_first[i];
    }
    Level {
        pos_first,
        node_pos,
        node_att: Vec::new(),
        adj_first: Vec::new(),
        adj: Vec::new(),
        mem_first,
        mem,
        complete: Vec::new(),
    }
}

/// The members of every held point, point after point (`n_mem` in all), copied on the pool:
/// blocks of points, each into its own part of the level's array.
fn all_members(held: &[PointComps], n_mem: usize) -> Vec<u32> {
    let mut mem = vec![0u32; n_mem];
    let mut parts: Vec<(&[PointComps], &mut [u32])> = Vec::new();
    let mut rest: &mut [u32] = &mut mem;
    for block in held.chunks(1024) {
        let len = block.iter().map(|pc| pc.mem.len()).sum();
        let (part, after) = rest.split_at_mut(len);
        parts.push((block, part));
        rest = after;
    }
    parts.into_par_iter().for_each(|(block, part)| {
        let mut at = 0;
        for pc in block {
            part[at..at + pc.mem.len()].copy_from_slice(&pc.mem);
            at += pc.mem.len();
        }
    });
    mem
}

/// Wall time per phase of [`build_reachable`], printed with `BFA_DEBUG_LEVELS` set.
struct PhaseClock {
    on: bool,
    last: std::time::Instant,
    laps: Vec<(&'static str, f64)>,
}

impl PhaseClock {
    fn new() -> PhaseClock {
        PhaseClock {
            on: std::env::var_os("BFA_DEBUG_LEVELS").is_some(),
            last: std::time::Instant::now(),
            laps: Vec::new(),
        }
    }
    fn lap(&mut self, what: &'static str) {
        if self.on {
            let now = std::time::Instant::now();
            self.laps
                .push((what, (now - self.last).as_secs_f64() * 1e3));
            self.last = now;
        }
    }
    fn report(&self, candidates: usize, held: usize) {
        if self.on {
            let laps: Vec<String> = self
                .laps
                .iter()
                .map(|(w, ms)| format!("{w} {ms:.2} ms"))
                .collect();
            eprintln!(
                "  candidates {candidates}, holding {held}: {}",
                laps.join(", ")
            );
        }
    }
}

/// Local components are computed in chunks of this many candidates, the budget checked after
/// each.
const CHUNK: usize = 4096;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::cheb;
    use crate::tower::Tower;
    use crate::tower::testkit::{Instance, assert_well_formed, bfs_components, withins};
    use rand::SeedableRng;
    use rand::rngs::StdRng;
    use std::collections::BTreeSet;

    /// A level built the plain way: every point `within` (and `x_start`), its members'
    /// components by breadth-first search, edges pair by pair, all of it before any cut.
    struct Full {
        /// `(grid index, members)` of every node, by point, then smallest member.
        nodes: Vec<(usize, Vec<u32>)>,
        adj: Vec<Vec<u32>>,
    }

    impl Full {
        fn new(
            grid: &Grid,
            arm: &ArmSpace,
            above: &Level,
            within: &Within,
            x_start: usize,
        ) -> Full {
            let pts = grid.points();
            let mut nodes = Vec::new();
            for (x, p) in pts.iter().enumerate() {
                if !within.contains(x, *p) && x != x_start {
                    continue;
                }
                let mut members = Vec::new();
                for (j, d) in arm.shell.offsets.iter().enumerate() {
                    if arm.table.clear(x, j) {
                        members.extend(above.nodes_at(grid.index(add(*p, *d))));
                    }
                }
                for c in bfs_components(&members, |u, v| above.neighbours(u).contains(&v)) {
                    nodes.push((x, c));
                }
            }
            let joined = |a: &[u32], b: &[u32]| {
                a.iter()
                    .any(|u| b.iter().any(|v| u == v || above.neighbours(*u).contains(v)))
            };
            let adj = nodes
                .iter()
                .map(|(x, m)| {
                    (0..nodes.len() as u32)
                        .filter(|&w| {
                            let (y, mw) = &nodes[w as usize];
                            cheb(pts[*x], pts[*y]) == 1 && joined(m, mw)
                        })
                        .collect()
                })
                .collect();
            Full { nodes, adj }
        }

        /// Whether node `n` is complete: alone at its point, every adjacent point holds at
        /// most one node, and `n` is joined to each.
        fn complete(&self, grid: &Grid, n: usize) -> bool {
            let at = |x: usize| self.nodes.iter().filter(|(y, _)| *y == x).count();
            let p = grid.point(self.nodes[n].0);
            at(self.nodes[n].0) == 1
                && grid.neighbour_offsets().iter().all(|e| {
                    let q = add(p, *e);
                    !grid.contains(q) || {
                        let there = at(grid.index(q));
                        there == 0
                            || there == 1
                                && self.adj[n]
                                    .iter()
                                    .any(|&w| self.nodes[w as usize].0 == grid.index(q))
                    }
                })
        }
    }

    /// The bulk build gives the start's connected part of the plain level: the same nodes in
    /// the same order, the same edges, the start's node, complete flags as on the plain
    /// level, and blocks that hold the new level's edges.
    #[test]
    fn build_reachable_is_the_start_part_of_the_plain_level() {
        let mut rng = StdRng::seed_from_u64(31);
        let mut cut = 0;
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
                let (above, arm) = (&tower.levels[k], &tower.arms[k - 1]);
                let blocks = Blocks::new(grid, &pts, above, &nbr);
                let x_start = grid.index(inst.start[k - 1]);
                let from = Above {
                    level: above,
                    blocks: &blocks,
                    node: tower.start_nodes[k],
                };
                for within in withins(&mut rng, grid, inst.base) {
                    let full = Full::new(grid, arm, above, &within, x_start);
                    let (lvl, s, got_blocks) =
                        build_reachable(grid, arm, from, x_start, &within, u64::MAX)
                            .expect("within the budget")
                            .expect("the start has a node");
                    assert_well_formed(&lvl, grid.len());
                    // The plain level's start node and its connected part, by search.
                    let s_full = full
                        .nodes
                        .iter()
                        .position(|(x, m)| *x == x_start && m.contains(&from.node))
                        .expect("the start is a member");
                    let all: Vec<u32> = (0..full.nodes.len() as u32).collect();
                    let parts = bfs_components(&all, |a, b| full.adj[a as usize].contains(&b));
                    let part = parts.iter().find(|c| c.contains(&(s_full as u32))).unwrap();
                    cut += usize::from(part.len() < full.nodes.len());
                    assert_eq!(lvl.len(), part.len(), "round {round}, level {k}");
                    let new_id = |old: u32| part.binary_search(&old).unwrap() as u32;
                    assert_eq!(s, new_id(s_full as u32));
                    for (n, &old) in part.iter().enumerate() {
                        let (x, members) = &full.nodes[old as usize];
                        let n = n as u32;
                        assert_eq!(lvl.node_pos[n as usize] as usize, *x);
                        assert_eq!(lvl.members(n), members.as_slice());
                        let adj: Vec<u32> =
                            full.adj[old as usize].iter().map(|&w| new_id(w)).collect();
                        assert_eq!(lvl.neighbours(n), adj.as_slice());
                        assert_eq!(lvl.complete[n as usize], full.complete(grid, old as usize));
                    }
                    let fresh = Blocks::new(grid, &pts, &lvl, &nbr);
                    for p in 0..grid.len() {
                        assert_eq!(got_blocks.slot[p] == NONE, fresh.slot[p] == NONE);
                        if fresh.slot[p] == NONE {
                            continue;
                        }
                        for f in 0..nbr.len() / 2 {
                            let a: BTreeSet<_> =
                                got_blocks.get(got_blocks.slot[p], f).iter().collect();
                            let b: BTreeSet<_> = fresh.get(fresh.slot[p], f).iter().collect();
                            assert_eq!(a, b, "blocks of point {p}, direction {f}");
                        }
                    }
                }
            }
        }
        assert!(cut > 0, "some level is cut to the start's part");
    }

    /// Without a node for the start there is no level; over the budget the build stops with
    /// the number of nodes found so far (one chunk here: every node at every candidate).
    #[test]
    fn build_reachable_reports_no_start_and_the_budget() {
        let mut rng = StdRng::seed_from_u64(32);
        for _ in 0..10 {
            let inst = Instance::random(&mut rng, [7, 6, 1], 2..=2, 4);
            let tower = Tower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |_| {})
                .expect("the start is clear");
            let (grid, pts, nbr) = (
                &inst.grid,
                inst.grid.points(),
                inst.grid.neighbour_offsets(),
            );
            let (above, arm) = (&tower.levels[2], &tower.arms[1]);
            let blocks = Blocks::new(grid, &pts, above, &nbr);
            let node = tower.start_nodes[2];
            let from = Above {
                level: above,
                blocks: &blocks,
                node,
            };
            let everywhere = Within::Set(vec![u64::MAX; grid.len().div_ceil(64)]);
            // The start's level-2 node is not on the shell of its own point.
            let own = above.node_pos[node as usize] as usize;
            assert!(
                build_reachable(grid, arm, from, own, &everywhere, u64::MAX)
                    .unwrap()
                    .is_none()
            );
            let x_start = grid.index(inst.start[1]);
            let full = Full::new(grid, arm, above, &everywhere, x_start);
            assert_eq!(
                build_reachable(grid, arm, from, x_start, &everywhere, 0).err(),
                Some(full.nodes.len())
            );
        }
    }
}
