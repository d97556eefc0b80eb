//! The BFA tower of component graphs (DESIGN §3) for one manipulator with a fixed base.
//!
//! Level `N` has one node per grid point (where the top arm's end may be), edges between
//! adjacent points. Level `k-1` is built from level `k` with arm `k`:
//! 1. the *members* of grid point `X` are the level-`k` nodes `u` at `X + d`, `d` in the shell
//!    of arm `k`, with attitude `(X, pos u)` clear;
//! 2. the local graph on the members of `X` joins `u` and `v` when `u`-`v` is a level-`k` edge;
//! 3. every connected component `C` of it is one level-`(k-1)` node `(X, C)` (the paper's
//!    feasible attitude set, several components at one `X` being its "copies of X");
//! 4. `(X1, C1)` and `(X2, C2)` at adjacent points are joined when some `u` in `C1` and `v` in
//!    `C2` are the same node or joined at level `k` (the paper's connecting point pair).
//!
//! A configuration maps to one node per level, top-down; a path exists iff start and goal map
//! to the same level-0 node at the base. Level 0 is built at the base point only.
//!
//! Entry points: [`Tower::build`], [`Tower::map_config`], [`Tower::follow`].

use rayon::prelude::*;

use crate::clearance::AttitudeTable;
use crate::grid::{Grid, Point, Shell, add, sub};

const NONE: u32 = u32::MAX;

/// One level of the tower: nodes grouped by grid point, adjacency, and (below the top) the
/// members of each node (sorted node ids of the level above).
#[derive(Debug, Clone, Default)]
pub struct Level {
    /// Nodes at grid point `i` are `pos_first[i]..pos_first[i + 1]`.
    pub pos_first: Vec<u32>,
    /// Grid index of every node.
    pub node_pos: Vec<u32>,
    /// Neighbours of node `n` are `adj[adj_first[n]..adj_first[n + 1]]`, sorted.
    pub adj_first: Vec<u32>,
    /// Flattened neighbour lists.
    pub adj: Vec<u32>,
    /// Members of node `n` are `mem[mem_first[n]..mem_first[n + 1]]`, sorted (empty on the top).
    pub mem_first: Vec<u32>,
    /// Flattened member lists.
    pub mem: Vec<u32>,
    /// `complete[n]`: `n` is the only node at its point, every adjacent grid point holds at
    /// most one node, and `n` is joined to each of them. Lets the next level take a fast path
    /// in free space (and at the grid's walls, where some adjacent points hold none).
    pub complete: Vec<bool>,
}

impl Level {
    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.node_pos.len()
    }
    /// Whether the level has no nodes.
    pub fn is_empty(&self) -> bool {
        self.node_pos.is_empty()
    }
    /// Nodes at grid index `i`.
    #[inline]
    pub fn nodes_at(&self, i: usize) -> std::ops::Range<u32> {
        self.pos_first[i]..self.pos_first[i + 1]
    }
    /// Neighbours of node `n`.
    #[inline]
    pub fn neighbours(&self, n: u32) -> &[u32] {
        &self.adj[self.adj_first[n as usize] as usize..self.adj_first[n as usize + 1] as usize]
    }
    /// Members of node `n`.
    #[inline]
    pub fn members(&self, n: u32) -> &[u32] {
        &self.mem[self.mem_first[n as usize] as usize..self.mem_first[n as usize + 1] as usize]
    }
    /// Number of edges (each counted once).
    pub fn edges(&self) -> usize {
        self.adj.len() / 2
    }
    /// Bytes used.
    pub fn bytes(&self) -> usize {
        4 * (self.pos_first.len()
            + self.node_pos.len()
            + self.adj_first.len()
            + self.adj.len()
            + self.mem_first.len()
            + self.mem.len())
            + self.complete.len()
    }
}

/// An arm as the tower sees it: its shell and the clearance of its attitudes.
pub struct ArmSpace<'a> {
    /// Offsets `d` with `|cell*|d| - L| <= tol`.
    pub shell: &'a Shell,
    /// Clearance of the attitudes (point, offset), evaluated wherever a tower can read them
    /// (within the reach of the arms below; reads elsewhere panic, see [`AttitudeTable`]).
    pub table: &'a AttitudeTable,
}

/// The tower of one manipulator: `levels[k]` for `k = 0..=N`.
pub struct Tower<'a> {
    /// The grid.
    pub grid: &'a Grid,
    /// Arm `k` (1-based in the paper) is `arms[k - 1]`.
    pub arms: Vec<ArmSpace<'a>>,
    /// The levels, 0 (base) to N (top).
    pub levels: Vec<Level>,
    /// Grid index of the base.
    pub base: usize,
    /// The start configuration's node at every level.
    pub start_nodes: Vec<u32>,
}

/// Why a tower could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum BuildError {
    /// The start configuration has no node.
    Start(MapError),
    /// Level `level` grew past the memory budget (`bytes`) with `nodes` nodes found so far.
    TooLarge {
        level: usize,
        nodes: usize,
        bytes: u64,
    },
}

/// Why a configuration has no node at some level.
#[derive(Debug, Clone, PartialEq)]
pub enum MapError {
    /// Joint `joint` (0 = base) lies outside the grid.
    OutsideGrid { joint: usize },
    /// The offset of arm `arm` (1-based) is not in its shell (length off by more than tol).
    NotInShell { arm: usize },
    /// Attitude of arm `arm` (1-based) is not clear.
    NotClear { arm: usize },
    /// Arm `arm`'s attitude is clear but no configuration of the arms above it is feasible
    /// from there (it is not a member of any node).
    NoNode { arm: usize },
    /// The configuration is valid but not reachable from the start: it has no node at
    /// `level` (the highest such level) in the start's reachable part of the tower.
    Unreachable { level: usize },
}

/// The points where a joint can be: within `radius` cells of the base.
struct Within {
    base: Point,
    radius: f64,
}

impl Within {
    #[inline]
    fn contains(&self, p: Point) -> bool {
        let d = sub(p, self.base);
        ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64) <= self.radius * self.radius
    }
}

/// The local components at one point, flattened: the members of component `c` are
/// `mem[first[c]..first[c + 1]]`, sorted; components in order of their smallest member (long
/// narrow passages can hold thousands at one point).
#[derive(Default)]
struct PointComps {
    first: Vec<u32>,
    mem: Vec<u32>,
}

impl PointComps {
    /// Number of components.
    #[inline]
    fn len(&self) -> usize {
        self.first.len().saturating_sub(1)
    }
    /// Members of component `c`.
    #[inline]
    fn comp(&self, c: usize) -> &[u32] {
        &self.mem[self.first[c] as usize..self.first[c + 1] as usize]
    }
    /// Members of every component, component after component.
    fn iter(&self) -> impl Iterator<Item = &[u32]> {
        (0..self.len()).map(|c| self.comp(c))
    }
    /// All members grouped by component, with a label per member: `(c, member)`.
    fn labelled(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        (0..self.len()).flat_map(move |c| self.comp(c).iter().map(move |&u| (c as u32, u)))
    }
}

impl<'a> Tower<'a> {
    /// Build the tower, restricted to what is reachable from the start configuration
    /// `start` (grid points of joints 0..=N, base first). `progress` is called after each
    /// level with the number of levels done. Fails with the start's [`MapError`] when the
    /// start configuration has no node.
    pub fn build(
        grid: &'a Grid,
        arms: Vec<ArmSpace<'a>>,
        start: &[Point],
        budget_bytes: u64,
        mut progress: impl FnMut(usize),
    ) -> Result<Tower<'a>, BuildError> {
        let n = arms.len();
        assert_eq!(start.len(), n + 1, "one point per joint");
        for (j, p) in start.iter().enumerate() {
            if !grid.contains(*p) {
                return Err(BuildError::Start(MapError::OutsideGrid { joint: j }));
            }
        }
        let mut levels = vec![Level::default(); n + 1];
        let mut used = levels[n].bytes() as u64;
        levels[n] = top_level(grid);
        // Joint k can only be within the reach of arms 1..k from the base (in cells).
        let reach = reach(&arms);
        let mut start_nodes = vec![0u32; n + 1];
        start_nodes[n] = grid.index(start[n]) as u32;
        for k in (1..=n).rev() {
            let arm = &arms[k - 1];
            let x = grid.index(start[k - 1]);
            let Some(di) = arm.shell.find(sub(start[k], start[k - 1])) else {
                return Err(BuildError::Start(MapError::NotInShell { arm: k }));
            };
            if !arm.table.clear(x, di) {
                return Err(BuildError::Start(MapError::NotClear { arm: k }));
            }
            let left = budget_bytes.saturating_sub(used);
            let within = Within {
                base: start[0],
                radius: reach[k - 1] + 1e-9,
            };
            let below =
                match build_reachable(grid, arm, &levels[k], x, start_nodes[k], &within, left) {
                    Ok(Some(b)) => b,
                    Ok(None) => return Err(BuildError::Start(MapError::NoNode { arm: k })),
                    Err(nodes) => {
                        return Err(BuildError::TooLarge {
                            level: k - 1,
                            nodes,
                            bytes: used + left,
                        });
                    }
                };
            let (below, s) = below;
            used += below.bytes() as u64;
            if std::env::var_os("BFA_DEBUG_LEVELS").is_some() {
                eprintln!(
                    "level {} nodes {} edges {} members {}",
                    k - 1,
                    below.len(),
                    below.edges(),
                    below.mem.len()
                );
            }
            levels[k - 1] = below;
            start_nodes[k - 1] = s;
            progress(n - k + 1);
        }
        Ok(Tower {
            grid,
            arms,
            levels,
            base: grid.index(start[0]),
            start_nodes,
        })
    }

    /// Number of arms.
    pub fn arms(&self) -> usize {
        self.arms.len()
    }

    /// Map a configuration (grid points of joints 0..=N, base first) to its node at every
    /// level, `nodes[k]` for `k = 0..=N`. The tower holds only what the start reaches, so a
    /// configuration that the start cannot reach maps to `Err(Unreachable { level })`, the
    /// highest level at which it has no node.
    pub fn map_config(&self, joints: &[Point]) -> Result<Vec<u32>, MapError> {
        let n = self.arms();
        check_config(self.grid, &self.arms, self.base, joints)?;
        let mut nodes = vec![0u32; n + 1];
        nodes[n] = self.grid.index(joints[n]) as u32;
        for k in (1..=n).rev() {
            let x = self.grid.index(joints[k - 1]);
            let lvl = &self.levels[k - 1];
            let u = nodes[k];
            match lvl
                .nodes_at(x)
                .find(|&c| lvl.members(c).binary_search(&u).is_ok())
            {
                Some(c) => nodes[k - 1] = c,
                None => return Err(MapError::Unreachable { level: k - 1 }),
            }
        }
        Ok(nodes)
    }

    /// The real-time part: given start and goal node chains (from [`Tower::map_config`]) with
    /// `start[0] == goal[0]`, produce the walk of every level from base to top. Returns the
    /// configuration at every step as the node of each level, `steps[t][k]`.
    ///
    /// Precondition: `start[0] == goal[0]` (the verdict is "path exists").
    pub fn follow(&self, start: &[u32], goal: &[u32]) -> Vec<Vec<u32>> {
        assert_eq!(start[0], goal[0], "follow needs a feasible verdict");
        let n = self.arms();
        let mut steps: Vec<Vec<u32>> = vec![vec![start[0]]];
        let mut origin = vec![0usize];
        for k in 1..=n {
            (steps, origin) = expand(
                &self.levels[k - 1],
                &self.levels[k],
                &steps,
                &origin,
                start[k],
                goal[k],
            );
        }
        steps
    }

    /// Grid point of node `node` of level `k`.
    pub fn point_of(&self, k: usize, node: u32) -> Point {
        self.grid
            .point(self.levels[k].node_pos[node as usize] as usize)
    }

    /// Bytes used by the levels (clearance tables not included).
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(Level::bytes).sum()
    }
}

/// Check a configuration before mapping it: every joint on the grid, the base at `base`,
/// every arm offset in its shell and its attitude clear (attitudes first, so an infeasible
/// attitude is reported as such rather than as unreachable).
fn check_config(
    grid: &Grid,
    arms: &[ArmSpace],
    base: usize,
    joints: &[Point],
) -> Result<(), MapError> {
    assert_eq!(joints.len(), arms.len() + 1, "one point per joint");
    for (j, p) in joints.iter().enumerate() {
        if !grid.contains(*p) {
            return Err(MapError::OutsideGrid { joint: j });
        }
    }
    if grid.index(joints[0]) != base {
        return Err(MapError::OutsideGrid { joint: 0 });
    }
    for (k, arm) in arms.iter().enumerate() {
        let Some(di) = arm.shell.find(sub(joints[k + 1], joints[k])) else {
            return Err(MapError::NotInShell { arm: k + 1 });
        };
        if !arm.table.clear(grid.index(joints[k]), di) {
            return Err(MapError::NotClear { arm: k + 1 });
        }
    }
    Ok(())
}

/// Reach of the arms from the base, in cells: `r[k]` bounds how far joint `k` can be from the
/// base (sum of the longest shell offsets of arms `1..=k`).
fn reach(arms: &[ArmSpace]) -> Vec<f64> {
    let mut r = vec![0.0f64; arms.len() + 1];
    for (k, arm) in arms.iter().enumerate() {
        let far = arm
            .shell
            .offsets
            .iter()
            .map(|d| ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64).sqrt())
            .fold(0.0, f64::max);
        r[k + 1] = r[k] + far;
    }
    r
}

/// The tip-rooted tower of one manipulator (DESIGN §4), the base-rooted [`Tower`] built the
/// other way round: level 0 is the single node at the base, and level `k` is built from level
/// `k-1` by arm `k` with the same four steps (the members of `X` are the level-`(k-1)` nodes at
/// `X + d`, `d` in the shell, whose attitude to `X` is clear; shells are symmetric and a
/// capsule is the same from either end, so the arm's [`AttitudeTable`] serves unchanged). A
/// top-level node `(P, C)` is a connected family of configurations with the base at the base
/// and the tip at `P`; an edge says the tip can step to an adjacent point while the arms below
/// follow. Only the part reachable from the start configuration is built (the argument of
/// [`build_reachable`] holds level by level: a reachable level-`k` node's members are all
/// connected, at level `k-1`, to the start's node).
///
/// Entry points: [`TipTower::build`], [`TipTower::map_config`], [`TipTower::follow`].
pub struct TipTower<'a> {
    /// The grid.
    pub grid: &'a Grid,
    /// Arm `k` (1-based) is `arms[k - 1]`.
    pub arms: Vec<ArmSpace<'a>>,
    /// `levels[k]`: nodes over the positions of joint `k`; `levels[0]` is the base alone and
    /// `levels[N]` is over tip positions.
    pub levels: Vec<Level>,
    /// Grid index of the base.
    pub base: usize,
    /// The start configuration's node at every level.
    pub start_nodes: Vec<u32>,
}

impl<'a> TipTower<'a> {
    /// Build the tower from the base up, restricted to what the start configuration `start`
    /// (grid points of joints 0..=N, base first) reaches. `progress` is called after each
    /// level with the number of levels done.
    pub fn build(
        grid: &'a Grid,
        arms: Vec<ArmSpace<'a>>,
        start: &[Point],
        budget_bytes: u64,
        mut progress: impl FnMut(usize),
    ) -> Result<TipTower<'a>, BuildError> {
        let n = arms.len();
        assert_eq!(start.len(), n + 1, "one point per joint");
        for (j, p) in start.iter().enumerate() {
            if !grid.contains(*p) {
                return Err(BuildError::Start(MapError::OutsideGrid { joint: j }));
            }
        }
        let base = grid.index(start[0]);
        let v = grid.len();
        let mut pos_first = vec![0u32; v + 1];
        for slot in pos_first.iter_mut().skip(base + 1) {
            *slot = 1;
        }
        let mut levels = vec![Level {
            pos_first,
            node_pos: vec![base as u32],
            adj_first: vec![0, 0],
            adj: Vec::new(),
            mem_first: vec![0, 0],
            mem: Vec::new(),
            complete: vec![false],
        }];
        let mut used = levels[0].bytes() as u64;
        let reach = reach(&arms);
        let mut start_nodes = vec![0u32];
        for k in 1..=n {
            let arm = &arms[k - 1];
            let x = grid.index(start[k]);
            let Some(di) = arm.shell.find(sub(start[k - 1], start[k])) else {
                return Err(BuildError::Start(MapError::NotInShell { arm: k }));
            };
            if !arm.table.clear(x, di) {
                return Err(BuildError::Start(MapError::NotClear { arm: k }));
            }
            let left = budget_bytes.saturating_sub(used);
            let within = Within {
                base: start[0],
                radius: reach[k] + 1e-9,
            };
            let (level, s) = match build_reachable(
                grid,
                arm,
                &levels[k - 1],
                x,
                start_nodes[k - 1],
                &within,
                left,
            ) {
                Ok(Some(b)) => b,
                Ok(None) => return Err(BuildError::Start(MapError::NoNode { arm: k })),
                Err(nodes) => {
                    return Err(BuildError::TooLarge {
                        level: k,
                        nodes,
                        bytes: used + left,
                    });
                }
            };
            used += level.bytes() as u64;
            levels.push(level);
            start_nodes.push(s);
            progress(k);
        }
        Ok(TipTower {
            grid,
            arms,
            levels,
            base,
            start_nodes,
        })
    }

    /// Number of arms.
    pub fn arms(&self) -> usize {
        self.arms.len()
    }

    /// The top level (over tip positions).
    pub fn top(&self) -> &Level {
        &self.levels[self.arms()]
    }

    /// Map a configuration (joints 0..=N, base first) to its node at every level, bottom-up.
    /// A configuration the start cannot reach maps to `Err(Unreachable { level })`, the lowest
    /// level at which it has no node.
    pub fn map_config(&self, joints: &[Point]) -> Result<Vec<u32>, MapError> {
        let n = self.arms();
        check_config(self.grid, &self.arms, self.base, joints)?;
        let mut nodes = vec![0u32; n + 1];
        for k in 1..=n {
            let x = self.grid.index(joints[k]);
            let lvl = &self.levels[k];
            let u = nodes[k - 1];
            match lvl
                .nodes_at(x)
                .find(|&c| lvl.members(c).binary_search(&u).is_ok())
            {
                Some(c) => nodes[k] = c,
                None => return Err(MapError::Unreachable { level: k }),
            }
        }
        Ok(nodes)
    }

    /// The real-time part for one manipulator: given a walk of top-level nodes (consecutive
    /// nodes equal or joined) from `start[N]` to `goal[N]`, and the start and goal node chains
    /// (from [`TipTower::map_config`]), produce the walk of every level from the tip down to
    /// the base. Returns `steps[t][k]` (node of level `k`, base first) and, per step, the index
    /// of the walk step it belongs to (steps that move the arms while the tip holds still
    /// belong to the walk step they follow).
    pub fn follow(&self, walk: &[u32], start: &[u32], goal: &[u32]) -> (Vec<Vec<u32>>, Vec<usize>) {
        let n = self.arms();
        assert_eq!(walk.first(), Some(&start[n]), "walk starts at the start");
        assert_eq!(walk.last(), Some(&goal[n]), "walk ends at the goal");
        let mut steps: Vec<Vec<u32>> = walk.iter().map(|&u| vec![u]).collect();
        let mut origin: Vec<usize> = (0..walk.len()).collect();
        for k in (1..=n).rev() {
            (steps, origin) = expand(
                &self.levels[k],
                &self.levels[k - 1],
                &steps,
                &origin,
                start[k - 1],
                goal[k - 1],
            );
        }
        for s in &mut steps {
            s.reverse();
        }
        (steps, origin)
    }

    /// Grid point of node `node` of level `k`.
    pub fn point_of(&self, k: usize, node: u32) -> Point {
        self.grid
            .point(self.levels[k].node_pos[node as usize] as usize)
    }

    /// Bytes used by the levels.
    pub fn bytes(&self) -> usize {
        self.levels.iter().map(Level::bytes).sum()
    }
}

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
fn local_search(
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

/// Level N: one node per grid point, edges between adjacent points.
fn top_level(grid: &Grid) -> Level {
    let v = grid.len();
    let nbr = grid.neighbour_offsets();
    let mut adj_first = Vec::with_capacity(v + 1);
    let mut adj = Vec::with_capacity(v * nbr.len());
    adj_first.push(0);
    for i in 0..v {
        let p = grid.point(i);
        let mut row: Vec<u32> = nbr
            .iter()
            .map(|e| add(p, *e))
            .filter(|q| grid.contains(*q))
            .map(|q| grid.index(q) as u32)
            .collect();
        row.sort_unstable();
        adj.extend(row);
        adj_first.push(adj.len() as u32);
    }
    // Every point holds one node, joined to the node at every adjacent point in the grid.
    let complete = vec![true; v];
    Level {
        pos_first: (0..=v as u32).collect(),
        node_pos: (0..v as u32).collect(),
        adj_first,
        adj,
        mem_first: vec![0; v + 1],
        mem: Vec::new(),
        complete,
    }
}

/// For every shell offset `k`, the offsets adjacent to it (Chebyshev distance 1) with a higher
/// index, flattened: `to[first[k]..first[k + 1]]`.
struct ShellUp {
    first: Vec<u32>,
    to: Vec<u32>,
}

impl ShellUp {
    fn new(shell: &Shell, nbr: &[Point]) -> ShellUp {
        let mut first = vec![0u32];
        let mut to = Vec::new();
        for (k, d) in shell.offsets.iter().enumerate() {
            let mut row: Vec<u32> = nbr
                .iter()
                .filter_map(|e| shell.find(add(*d, *e)))
                .filter(|&j| j > k)
                .map(|j| j as u32)
                .collect();
            row.sort_unstable();
            to.extend(row);
            first.push(to.len() as u32);
        }
        ShellUp { first, to }
    }

    #[inline]
    fn of(&self, k: usize) -> &[u32] {
        &self.to[self.first[k] as usize..self.first[k + 1] as usize]
    }
}

/// Components of the shell's adjacency graph restricted to a set of positions (a bitset),
/// remembered across the points of one level: label per shell offset (`NONE` outside the
/// set), labels in order of their first offset.
#[derive(Default)]
struct MaskLabels {
    seen: std::sync::Mutex<ahash::AHashMap<Vec<u64>, std::sync::Arc<Vec<u32>>>>,
}

impl MaskLabels {
    /// At most this many patterns are remembered (about 1.3 kB each for a 3D shell of 300).
    const CAPACITY: usize = 4096;

    fn labels(&self, mask: &[u64], up: &ShellUp) -> std::sync::Arc<Vec<u32>> {
        if let Some(l) = self.seen.lock().expect("not poisoned").get(mask) {
            return l.clone();
        }
        let n = up.first.len() - 1;
        let on = |k: usize| mask[k / 64] >> (k % 64) & 1 == 1;
        let mut parent: Vec<u32> = (0..n as u32).collect();
        fn find(parent: &mut [u32], mut a: u32) -> u32 {
            while parent[a as usize] != a {
                parent[a as usize] = parent[parent[a as usize] as usize];
                a = parent[a as usize];
            }
            a
        }
        for k in (0..n).filter(|&k| on(k)) {
            for &k2 in up.of(k) {
                if on(k2 as usize) {
                    let (ra, rb) = (find(&mut parent, k as u32), find(&mut parent, k2));
                    if ra != rb {
                        parent[ra.max(rb) as usize] = ra.min(rb);
                    }
                }
            }
        }
        let mut label = vec![NONE; n];
        let mut next = 0;
        for k in (0..n).filter(|&k| on(k)) {
            let r = find(&mut parent, k as u32) as usize;
            if label[r] == NONE {
                label[r] = next;
                next += 1;
            }
            label[k] = label[r];
        }
        let label = std::sync::Arc::new(label);
        let mut seen = self.seen.lock().expect("not poisoned");
        if seen.len() < Self::CAPACITY {
            seen.insert(mask.to_vec(), label.clone());
        }
        label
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
/// clear shell position; any other member looks its neighbours up there.
fn local_components(
    grid: &Grid,
    pts: &[Point],
    arm: &ArmSpace,
    up: &ShellUp,
    masks: &MaskLabels,
    above: &Level,
    x: usize,
) -> PointComps {
    let shell = arm.shell;
    let xp = pts[x];
    let mut members: Vec<u32> = Vec::with_capacity(shell.len());
    // The members at x + d_k have local indices at[k]..at[k + 1] (none where not clear).
    let mut at = Vec::with_capacity(shell.len() + 1);
    let mut all_complete = shell.connected;
    // Every position with members holds one complete node (then the local graph is the
    // shell's adjacency graph on those positions), and which positions those are.
    let mut singles = true;
    let mut mask = vec![0u64; shell.len().div_ceil(64)];
    for (k, d) in shell.offsets.iter().enumerate() {
        at.push(members.len() as u32);
        if !arm.table.clear(x, k) {
            all_complete = false;
            continue;
        }
        let nodes = above.nodes_at(grid.index(add(xp, *d)));
        if nodes.len() != 1 || !above.complete[nodes.start as usize] {
            all_complete = false;
            singles &= nodes.is_empty();
        }
        if !nodes.is_empty() {
            mask[k / 64] |= 1 << (k % 64);
        }
        members.extend(nodes);
    }
    at.push(members.len() as u32);
    debug_assert!(members.windows(2).all(|w| w[0] < w[1]), "members sorted");
    if members.is_empty() {
        return PointComps::default();
    }
    if all_complete {
        // Every shell position is clear and holds one complete node: the local graph is the
        // shell's own adjacency graph, which is connected (`Shell::connected`).
        return PointComps {
            first: vec![0, members.len() as u32],
            mem: members,
        };
    }
    if singles {
        // The components depend only on which positions hold a node: many points share that
        // pattern (in free space it depends on the height and the grid's walls only).
        let labels = masks.labels(&mask, up);
        let label: Vec<u32> = (0..shell.len())
            .filter(|&k| at[k + 1] > at[k])
            .map(|k| labels[k])
            .collect();
        return group(&members, |a| label[a]);
    }
    // Union-find over local indices; the root of a set is its smallest index.
    let mut parent: Vec<u32> = (0..members.len() as u32).collect();
    fn find(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            parent[a as usize] = parent[parent[a as usize] as usize];
            a = parent[a as usize];
        }
        a
    }
    // Join b's set to the set whose root is ra; returns the root of the union.
    fn union(parent: &mut [u32], ra: u32, b: u32) -> u32 {
        let rb = find(parent, b);
        if ra < rb {
            parent[rb as usize] = ra;
            ra
        } else {
            parent[ra as usize] = rb;
            rb
        }
    }
    for k in 0..shell.len() {
        let (ls, end) = (at[k], at[k + 1]);
        for a in ls..end {
            let u = members[a as usize];
            let mut ra = find(&mut parent, a);
            if end - ls == 1 && above.complete[u as usize] {
                for &k2 in up.of(k) {
                    let b = at[k2 as usize];
                    if at[k2 as usize + 1] > b {
                        ra = union(&mut parent, ra, b);
                    }
                }
                continue;
            }
            // The nodes at an adjacent shell position x + d_k2 are consecutive ids, and so
            // are u's neighbours there (sorted): find them by bisection.
            let nb = above.neighbours(u);
            for &k2 in up.of(k) {
                let (b0, b1) = (at[k2 as usize], at[k2 as usize + 1]);
                if b0 == b1 {
                    continue; // not clear
                }
                let first = members[b0 as usize];
                let last = members[b1 as usize - 1];
                let lo = nb.partition_point(|&v| v < first);
                for &v in nb[lo..].iter().take_while(|&&v| v <= last) {
                    ra = union(&mut parent, ra, b0 + (v - first));
                }
            }
        }
    }
    // Number the roots in order of their smallest member.
    let mut label = vec![NONE; members.len()];
    let mut next = 0;
    for a in 0..members.len() {
        let r = find(&mut parent, a as u32) as usize;
        if label[r] == NONE {
            label[r] = next;
            next += 1;
        }
        label[a] = label[r];
    }
    group(&members, |a| label[a])
}

/// Group `members` (sorted) by `label(local index)`; labels are numbered in order of their
/// first member, so components come out in order of their smallest member, members sorted.
fn group(members: &[u32], label: impl Fn(usize) -> u32) -> PointComps {
    let mut first: Vec<u32> = Vec::new();
    for a in 0..members.len() {
        let l = label(a) as usize;
        if l >= first.len() {
            first.resize(l + 1, 0);
        }
        first[l] += 1;
    }
    // first[c] = start of component c, then used as the insertion cursor.
    let mut sum = 0;
    for f in first.iter_mut() {
        let n = *f;
        *f = sum;
        sum += n;
    }
    let mut cursor = first.clone();
    first.push(sum);
    let mut mem = vec![0u32; members.len()];
    for (a, &u) in members.iter().enumerate() {
        let c = &mut cursor[label(a) as usize];
        mem[*c as usize] = u;
        *c += 1;
    }
    PointComps { first, mem }
}

/// One grid point during the search of one level.
#[derive(Default)]
struct PointState {
    /// Local components (computed once the point is next to a reached node).
    comps: PointComps,
    /// Node id of each component, `NONE` until it is reached.
    ids: Vec<u32>,
    /// The edges of the point pairs this point proved; `None` until one of its components is
    /// reached.
    links: Option<Links>,
}

/// Edges between the components at a point `x` and those at the adjacent points `x + nbr[j]`
/// for the pairs `x` proved ("owns"). Each unordered pair of adjacent points is proved once,
/// for both directions, by the first of the two points to be reached (by the lower grid index
/// when both are reached in the same round).
struct Links {
    /// Bit `j`: `x` owns the pair with `x + nbr[j]`.
    owned: u32,
    /// Pairs with `x + nbr[j]` are `to[first[j]..first[j + 1]]`, each (component here,
    /// component there), sorted.
    first: Vec<u32>,
    to: Vec<(u32, u32)>,
}

impl Links {
    #[inline]
    fn owns(&self, j: usize) -> bool {
        self.owned >> j & 1 == 1
    }
    #[inline]
    fn with(&self, j: usize) -> &[(u32, u32)] {
        &self.to[self.first[j] as usize..self.first[j + 1] as usize]
    }
}

/// What the search of one level shares with its helpers.
struct Search<'s> {
    grid: &'s Grid,
    pts: &'s [Point],
    arm: &'s ArmSpace<'s>,
    above: &'s Level,
    /// Offsets of the adjacent points, and for each the index of its opposite.
    nbr: &'s [Point],
    opp: &'s [usize],
}

/// Build the part of level k-1 reachable from the start: breadth-first from the start's node
/// at `x_start` (the component holding `s_above`), computing local components only at the
/// points the search reaches, and only at points `within` the reach of the arms below from
/// the base (level 0: the base alone).
///
/// Restricting to the reachable part loses nothing: the members of a reachable level-(k-1)
/// node are all connected, within level k, to the start's level-k node, so they all lie in
/// the reachable part of level k. This is the paper's n-reachable set R(n). Restricting to
/// the reach of the arms below loses nothing either: no configuration puts joint k-1 farther
/// from the base, and every witness of a step lies within the next reach.
///
/// The search runs in breadth-first rounds (tens per level), each with three parallel passes:
/// local components at the points next to the frontier, the edges of the point pairs of the
/// frontier's new points ([`pair_links`]), and the frontier nodes' targets ([`point_targets`]).
/// Called from outside rayon's pool, every pass would be handed to the pool and waited for
/// from this thread; so the whole search runs on a worker of the pool, and small passes
/// stay on that worker.
fn build_reachable(
    grid: &Grid,
    arm: &ArmSpace,
    above: &Level,
    x_start: usize,
    s_above: u32,
    within: &Within,
    budget_bytes: u64,
) -> Result<Option<(Level, u32)>, usize> {
    if rayon::current_thread_index().is_none() {
        return rayon::scope(|_| {
            build_reachable(grid, arm, above, x_start, s_above, within, budget_bytes)
        });
    }
    let v = grid.len();
    let mut state: Vec<Option<Box<PointState>>> = (0..v).map(|_| None).collect();
    // Grid coordinates of every point, looked up instead of divided out in the inner loops.
    let pts = grid.points();
    let nbr = grid.neighbour_offsets();
    assert!(nbr.len() <= 32, "Links::owned holds one bit per direction");
    let opp: Vec<usize> = nbr
        .iter()
        .map(|e| {
            let back = sub([0, 0, 0], *e);
            nbr.iter()
                .position(|f| *f == back)
                .expect("offsets are symmetric")
        })
        .collect();
    let search = Search {
        grid,
        pts: &pts,
        arm,
        above,
        nbr: &nbr,
        opp: &opp,
    };
    let up = ShellUp::new(arm.shell, &nbr);
    let masks = MaskLabels::default();
    let start_comps = local_components(grid, &pts, arm, &up, &masks, above, x_start);
    let Some(c0) = start_comps
        .iter()
        .position(|c| c.binary_search(&s_above).is_ok())
    else {
        return Ok(None);
    };
    let mut bytes: u64 = 0;
    let mut ids = vec![NONE; start_comps.len()];
    ids[c0] = 0;
    state[x_start] = Some(Box::new(PointState {
        comps: start_comps,
        ids,
        links: None,
    }));
    let mut nodes: Vec<(u32, u32)> = vec![(x_start as u32, c0 as u32)];
    // The targets of node n are adj[adj_at[n].0..adj_at[n].1] (old ids).
    let mut adj: Vec<u32> = Vec::new();
    let mut adj_at: Vec<(u32, u32)> = vec![(0, 0)];
    let mut complete: Vec<bool> = vec![false];
    let mut frontier: Vec<u32> = vec![0];
    while !frontier.is_empty() {
        // The frontier grouped by point (the components at one point share the work).
        frontier.sort_unstable_by_key(|&n| nodes[n as usize]);
        let groups: Vec<&[u32]> = frontier
            .chunk_by(|&a, &b| nodes[a as usize].0 == nodes[b as usize].0)
            .collect();
        let point = |g: &[u32]| nodes[g[0] as usize].0 as usize;
        // Local components at every new point next to the frontier, in parallel.
        let mut needed: Vec<usize> = groups
            .iter()
            .flat_map(|g| {
                let p = pts[point(g)];
                nbr.iter().map(move |e| add(p, *e))
            })
            .filter(|q| grid.contains(*q) && within.contains(*q))
            .map(|q| grid.index(q))
            .filter(|&i| state[i].is_none())
            .collect();
        needed.sort_unstable();
        needed.dedup();
        let fresh: Vec<PointComps> = needed
            .par_iter()
            .map(|&i| local_components(grid, &pts, arm, &up, &masks, above, i))
            .collect();
        for (i, c) in needed.into_iter().zip(fresh) {
            bytes += 4 * c.mem.len() as u64 + 8 * c.len() as u64 + 160;
            state[i] = Some(Box::new(PointState {
                ids: vec![NONE; c.len()],
                comps: c,
                links: None,
            }));
        }
        if bytes > budget_bytes {
            return Err(nodes.len());
        }
        // The point pairs of the points reached for the first time, in parallel (sorted, as
        // the groups are).
        let first_reached: Vec<usize> = groups
            .iter()
            .map(|g| point(g))
            .filter(|&x| state[x].as_ref().expect("reached").links.is_none())
            .collect();
        let links: Vec<Links> = first_reached
            .par_iter()
            .map(|&x| pair_links(&search, &state, x, &first_reached))
            .collect();
        for (&x, l) in first_reached.iter().zip(links) {
            bytes += 8 * l.to.len() as u64 + 4 * l.first.len() as u64;
            state[x].as_mut().expect("reached").links = Some(l);
        }
        // Targets of the frontier nodes, by point, in parallel; ids are assigned in order
        // afterwards.
        let found: Vec<PointEdges> = groups
            .par_iter()
            .map(|g| {
                let which: Vec<u32> = g.iter().map(|&n| nodes[n as usize].1).collect();
                point_targets(&search, &state, point(g), &which)
            })
            .collect();
        let mut next = Vec::new();
        for (g, e) in groups.iter().zip(found) {
            for (i, &n) in g.iter().enumerate() {
                complete[n as usize] = e.complete[i];
                let begin = adj.len() as u32;
                for &(x2, c2) in e.targets(i) {
                    let slot = &mut state[x2 as usize].as_mut().expect("computed").ids[c2 as usize];
                    if *slot == NONE {
                        *slot = nodes.len() as u32;
                        nodes.push((x2, c2));
                        adj_at.push((0, 0));
                        complete.push(false);
                        next.push(*slot);
                    }
                    adj.push(*slot);
                }
                adj_at[n as usize] = (begin, adj.len() as u32);
            }
        }
        frontier = next;
    }
    // Renumber by (point, component) so nodes are grouped by point: walk the points in order.
    let mut order: Vec<u32> = Vec::with_capacity(nodes.len());
    let mut pos_first = vec![0u32; v + 1];
    for (x, st) in state.iter().enumerate() {
        if let Some(st) = st {
            order.extend(st.ids.iter().copied().filter(|&id| id != NONE));
        }
        pos_first[x + 1] = order.len() as u32;
    }
    let mut new_id = vec![0u32; nodes.len()];
    for (new, &old) in order.iter().enumerate() {
        new_id[old as usize] = new as u32;
    }
    let comp_of = |old: u32| {
        let (x, c) = nodes[old as usize];
        state[x as usize]
            .as_ref()
            .expect("computed")
            .comps
            .comp(c as usize)
    };
    let n_mem: usize = order.iter().map(|&old| comp_of(old).len()).sum();
    let mut lvl = Level {
        pos_first,
        node_pos: Vec::with_capacity(nodes.len()),
        adj_first: Vec::with_capacity(nodes.len() + 1),
        adj: Vec::with_capacity(adj.len()),
        mem_first: Vec::with_capacity(nodes.len() + 1),
        mem: Vec::with_capacity(n_mem),
        complete: Vec::with_capacity(nodes.len()),
    };
    lvl.mem_first.push(0);
    lvl.adj_first.push(0);
    for &old in &order {
        lvl.node_pos.push(nodes[old as usize].0);
        lvl.mem.extend_from_slice(comp_of(old));
        lvl.mem_first.push(lvl.mem.len() as u32);
        let (a, b) = adj_at[old as usize];
        let begin = lvl.adj.len();
        lvl.adj.extend(
            adj[a as usize..b as usize]
                .iter()
                .map(|&o| new_id[o as usize]),
        );
        let row = &mut lvl.adj[begin..];
        row.sort_unstable();
        debug_assert!(row.windows(2).all(|w| w[0] < w[1]), "targets are distinct");
        lvl.adj_first.push(lvl.adj.len() as u32);
        lvl.complete.push(complete[old as usize]);
    }
    Ok(Some((lvl, new_id[0])))
}

/// Step 4 for the pairs of adjacent points that `x` proves (see [`Links`]): which components at
/// `x` are joined to which at `x + nbr[j]`, for all components on both sides.
/// `first_reached` (sorted) are the points reached for the first time in this round.
///
/// By how many components the two points hold:
/// - one each (free space, mostly): the first witness decides. A complete member `u` at
///   `x + d` (joined to the node at every adjacent point) settles it with one look-up: it is
///   joined to the node at `pos u + e`, a member at `x + e` iff that attitude is clear.
/// - several here, one there: the same first-witness test for every component here.
/// - several there ("copies", thousands in long narrow passages): the members here are
///   labelled with their component once per point, and every component there looks up its
///   members and their neighbours, until it has found every component here.
fn pair_links(
    s: &Search,
    state: &[Option<Box<PointState>>],
    x: usize,
    first_reached: &[usize],
) -> Links {
    let (grid, pts, arm, above) = (s.grid, s.pts, s.arm, s.above);
    let p1 = pts[x];
    let here = &state[x].as_ref().expect("reached").comps;
    let n1 = here.len();
    let mut links = Links {
        owned: 0,
        first: Vec::with_capacity(s.nbr.len() + 1),
        to: Vec::new(),
    };
    let mut label = LABEL.take();
    let mut labelled = false;
    let mut seen: Vec<u32> = Vec::new();
    // Per component here: the shell offsets and points of a few complete members.
    let mut lone: Vec<Option<Vec<(u32, Point)>>> = vec![None; n1];
    for (j, e) in s.nbr.iter().enumerate() {
        links.first.push(links.to.len() as u32);
        let p2 = add(p1, *e);
        // Points outside the grid or beyond the reach of the arms below hold no nodes.
        if !grid.contains(p2) {
            continue;
        }
        let x2 = grid.index(p2);
        let Some(st2) = state[x2].as_ref() else {
            continue;
        };
        if st2.links.is_some() || (x2 < x && first_reached.binary_search(&x2).is_ok()) {
            continue; // x2 proves this pair
        }
        links.owned |= 1 << j;
        let there = &st2.comps;
        let n2 = there.len();
        if n2 == 0 {
            continue;
        }
        if n2 == 1 {
            // A level-k node is a member at x2 iff it lies on the shell of x2 with a clear
            // attitude.
            let member2 = |w: u32| -> bool {
                let pw = above.node_pos[w as usize] as usize;
                arm.shell
                    .find(sub(pts[pw], p2))
                    .is_some_and(|k| arm.table.clear(x2, k))
            };
            for (c, lone) in lone.iter_mut().enumerate() {
                let members1 = here.comp(c);
                let lone = lone.get_or_insert_with(|| {
                    members1
                        .iter()
                        .filter(|&&u| above.complete[u as usize])
                        .take(8)
                        .map(|&u| {
                            let pu = pts[above.node_pos[u as usize] as usize];
                            let k = arm.shell.find(sub(pu, p1)).expect("members on the shell");
                            (k as u32, pu)
                        })
                        .collect()
                });
                let joined = lone.iter().any(|&(k, pu)| {
                    // A clear attitude ends inside the grid.
                    arm.table.clear(x2, k as usize)
                        && !above.nodes_at(grid.index(add(pu, *e))).is_empty()
                }) || members1
                    .iter()
                    .any(|&u| member2(u) || above.neighbours(u).iter().any(|&w| member2(w)));
                if joined {
                    links.to.push((c as u32, 0));
                }
            }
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
        let begin = links.to.len();
        seen.fill(NONE);
        for (c2, members2) in there.iter().enumerate() {
            let mut left = n1;
            'scan: for &u in members2 {
                for &w in std::iter::once(&u).chain(above.neighbours(u)) {
                    let c = label[w as usize];
                    if c != NONE && seen[c as usize] != c2 as u32 {
                        seen[c as usize] = c2 as u32;
                        links.to.push((c, c2 as u32));
                        left -= 1;
                        if left == 0 {
                            break 'scan;
                        }
                    }
                }
            }
        }
        links.to[begin..].sort_unstable();
    }
    links.first.push(links.to.len() as u32);
    if labelled {
        for (_, u) in here.labelled() {
            label[u as usize] = NONE;
        }
    }
    LABEL.set(label);
    links
}

/// The targets of some components at one point: the `i`-th is joined to the components
/// `to[first[i]..first[i + 1]]` (grid index, component index) at the adjacent points.
struct PointEdges {
    first: Vec<u32>,
    to: Vec<(u32, u32)>,
    /// Per component: alone at its point, and joined to the component at every adjacent point
    /// that holds one (and none holds several).
    complete: Vec<bool>,
}

impl PointEdges {
    #[inline]
    fn targets(&self, c: usize) -> &[(u32, u32)] {
        &self.to[self.first[c] as usize..self.first[c + 1] as usize]
    }
}

/// The targets of the components `which` (sorted) at `x`, read from the proved pairs: those
/// `x` owns and, for the others, those of the adjacent point, turned round.
fn point_targets(
    s: &Search,
    state: &[Option<Box<PointState>>],
    x: usize,
    which: &[u32],
) -> PointEdges {
    let st = state[x].as_ref().expect("reached");
    let links = st.links.as_ref().expect("proved");
    let n = which.len();
    // (index in `which`, grid index, component there), in direction order per component.
    let mut found: Vec<(u32, u32, u32)> = Vec::with_capacity(n * s.nbr.len());
    let mut complete = vec![st.comps.len() == 1; n];
    let p = s.pts[x];
    for (j, e) in s.nbr.iter().enumerate() {
        let q = add(p, *e);
        if !s.grid.contains(q) {
            continue;
        }
        let x2 = s.grid.index(q);
        let Some(st2) = state[x2].as_ref() else {
            continue;
        };
        let n2 = st2.comps.len();
        if n2 > 1 {
            complete.fill(false);
        }
        if n2 == 0 {
            continue;
        }
        let begin = found.len();
        if links.owns(j) {
            // (component here, component there), sorted by the component here.
            let pairs = links.with(j);
            if n == st.comps.len() {
                // Every component here is asked for: which[i] == i.
                found.extend(pairs.iter().map(|&(c, c2)| (c, x2 as u32, c2)));
            } else {
                let mut at = 0;
                for (i, &c) in which.iter().enumerate() {
                    at += pairs[at..].partition_point(|&(h, _)| h < c);
                    for &(_, c2) in pairs[at..].iter().take_while(|&&(h, _)| h == c) {
                        found.push((i as u32, x2 as u32, c2));
                    }
                }
            }
        } else {
            let back = st2.links.as_ref().expect("the pair is proved");
            debug_assert!(back.owns(s.opp[j]));
            for &(c2, c) in back.with(s.opp[j]) {
                if let Ok(i) = which.binary_search(&c) {
                    found.push((i as u32, x2 as u32, c2));
                }
            }
        }
        if n2 == 1 {
            // Complete needs the lone component there joined: `found` holds each i at most
            // once for this direction.
            if found.len() - begin < n {
                let mut hit = vec![false; n];
                for &(i, _, _) in &found[begin..] {
                    hit[i as usize] = true;
                }
                for (c, h) in complete.iter_mut().zip(hit) {
                    *c &= h;
                }
            }
        }
    }
    if n > 1 {
        // By component, directions in order within each (a stable sort).
        found.sort_by_key(|&(i, _, _)| i);
    }
    let mut first = Vec::with_capacity(n + 1);
    first.push(0);
    let mut to = Vec::with_capacity(found.len());
    let mut i = 0;
    for &(c, x2, c2) in &found {
        while i < c {
            first.push(to.len() as u32);
            i += 1;
        }
        to.push((x2, c2));
    }
    while first.len() < n + 1 {
        first.push(to.len() as u32);
    }
    PointEdges {
        first,
        to,
        complete,
    }
}

thread_local! {
    /// Scratch of [`pair_links`]: the component of every member of one point, by level-k
    /// node (`NONE` elsewhere; restored after every use).
    static LABEL: std::cell::Cell<Vec<u32>> = const { std::cell::Cell::new(Vec::new()) };
}
