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

/// The points where a joint can be.
enum Within {
    /// Within `radius` cells of `base`.
    Disc { base: Point, radius: f64 },
    /// The points of a bitset over grid indices.
    Set(Vec<u64>),
}

impl Within {
    /// Whether the grid point `p`, at grid index `i`, is one of them.
    #[inline]
    fn contains(&self, i: usize, p: Point) -> bool {
        match self {
            Within::Disc { base, radius } => {
                let d = sub(p, *base);
                ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64) <= radius * radius
            }
            Within::Set(bits) => has_bit(bits, i),
        }
    }
}

/// Bit `i` of a bitset.
#[inline]
fn has_bit(bits: &[u64], i: usize) -> bool {
    bits[i / 64] >> (i % 64) & 1 == 1
}

/// Set bit `i` of a bitset.
#[inline]
fn set_bit(bits: &mut [u64], i: usize) {
    bits[i / 64] |= 1 << (i % 64);
}

/// Where each joint can be at all: `w[0]` is the base; `w[j]` holds `x + d` for every `x` in
/// `w[j - 1]` and every offset `d` of arm `j` with `(x, d)` clear (bitsets over grid indices,
/// joints `0..arms.len()`). Every configuration with clear attitudes has joint `j` in `w[j]`,
/// so a level restricted to them loses nothing; in passages, most of the reach of the arms
/// below lies behind obstacles.
fn joint_sets(grid: &Grid, arms: &[ArmSpace], base: usize) -> Vec<Vec<u64>> {
    let words = grid.len().div_ceil(64);
    let mut w = vec![vec![0u64; words]];
    set_bit(&mut w[0], base);
    for arm in &arms[..arms.len().saturating_sub(1)] {
        let prev = w.last().expect("non-empty");
        let points: Vec<usize> = (0..grid.len()).filter(|&i| has_bit(prev, i)).collect();
        let next = points
            .par_chunks(64)
            .fold(
                || vec![0u64; words],
                |mut m, chunk| {
                    for &x in chunk {
                        let p = grid.point(x);
                        for (k, d) in arm.shell.offsets.iter().enumerate() {
                            // A clear attitude ends inside the grid.
                            if arm.table.clear(x, k) {
                                set_bit(&mut m, grid.index(add(p, *d)));
                            }
                        }
                    }
                    m
                },
            )
            .reduce(|| vec![0u64; words], or_bits);
        w.push(next);
    }
    w
}

/// Bitwise or of two bitsets of the same length.
fn or_bits(mut a: Vec<u64>, b: Vec<u64>) -> Vec<u64> {
    for (x, y) in a.iter_mut().zip(b) {
        *x |= y;
    }
    a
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
        levels[n] = top_level(grid);
        let mut used = levels[n].bytes() as u64;
        // Joint k can only be where arms 1..k reach with clear attitudes.
        let mut joints = joint_sets(grid, &arms, grid.index(start[0]));
        let nbr = grid.neighbour_offsets();
        let mut blocks = Blocks::new(grid, &grid.points(), &levels[n], &nbr);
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
            let within = Within::Set(joints.pop().expect("one set per joint below the top"));
            let above = Above {
                level: &levels[k],
                blocks: &blocks,
                node: start_nodes[k],
            };
            let (below, s, b) = built(
                build_reachable(grid, arm, above, x, &within, left),
                k,
                k - 1,
                used + left,
            )?;
            blocks = b;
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
        let mut blocks = Blocks::new(grid, &grid.points(), &levels[0], &grid.neighbour_offsets());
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
            let within = Within::Disc {
                base: start[0],
                radius: reach[k] + 1e-9,
            };
            let above = Above {
                level: &levels[k - 1],
                blocks: &blocks,
                node: start_nodes[k - 1],
            };
            let (level, s, b) = built(
                build_reachable(grid, arm, above, x, &within, left),
                k,
                k,
                used + left,
            )?;
            blocks = b;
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
/// index, flattened: `to[first[k]..first[k + 1]]`, each with the forward direction that leads
/// there (`dir`, see [`Blocks`]).
struct ShellUp {
    first: Vec<u32>,
    to: Vec<u32>,
    dir: Vec<u8>,
}

impl ShellUp {
    fn new(shell: &Shell, nbr: &[Point]) -> ShellUp {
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

    #[inline]
    fn of(&self, k: usize) -> &[u32] {
        &self.to[self.first[k] as usize..self.first[k + 1] as usize]
    }

    /// [`ShellUp::of`] with the direction of each.
    #[inline]
    fn of_dir(&self, k: usize) -> impl Iterator<Item = (u32, usize)> + '_ {
        let r = self.first[k] as usize..self.first[k + 1] as usize;
        self.to[r.clone()]
            .iter()
            .zip(&self.dir[r])
            .map(|(&k2, &f)| (k2, f as usize))
    }
}

/// A point is *simple* at a level when it holds one node and that node is complete: then it
/// is joined to the node at every adjacent point that holds one (and none holds more).
#[inline]
fn simple(lvl: &Level, p: usize) -> bool {
    let r = lvl.nodes_at(p);
    r.len() == 1 && lvl.complete[r.start as usize]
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
struct Blocks {
    /// Block table of point `p`: `edges[slot[p]]` (`NONE` at simple points and points
    /// without nodes).
    slot: Vec<u32>,
    /// Block `(s, f)` is `edges[s].dir(f)`.
    edges: Vec<PairEdges>,
}

impl Blocks {
    /// The blocks of any level, from its neighbour lists (the top level, the cooperative
    /// tower's base, a level that was renumbered); `build_reachable` keeps a new level's
    /// from its pair edges instead.
    fn new(grid: &Grid, pts: &[Point], lvl: &Level, nbr: &[Point]) -> Blocks {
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
    fn from_edges(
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
    fn get(&self, s: u32, f: usize) -> &[(u32, u32)] {
        self.edges[s as usize].dir(f)
    }

    fn bytes(&self) -> usize {
        4 * self.slot.len() + self.edges.iter().map(PairEdges::bytes).sum::<usize>()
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
/// clear shell position; the members at any other point take their edges from its
/// [`Blocks`].
#[allow(clippy::too_many_arguments)]
fn local_components(
    grid: &Grid,
    pts: &[Point],
    arm: &ArmSpace,
    up: &ShellUp,
    masks: &MaskLabels,
    above: &Level,
    blocks: &Blocks,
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
    // Grid index of x + d_k, where clear.
    let mut pix = vec![0u32; shell.len()];
    for (k, d) in shell.offsets.iter().enumerate() {
        at.push(members.len() as u32);
        if !arm.table.clear(x, k) {
            all_complete = false;
            continue;
        }
        pix[k] = grid.index(add(xp, *d)) as u32;
        let nodes = above.nodes_at(pix[k] as usize);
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
        return group(members, &label);
    }
    // Union-find over local indices, every parent at most its child (so the root of a set is
    // its smallest index): Rem's algorithm with splicing joins the sets of `x` and `y` in one
    // walk up both paths, which stops early where they meet.
    let mut parent: Vec<u32> = (0..members.len() as u32).collect();
    for k in 0..shell.len() {
        let (ls, end) = (at[k], at[k + 1]);
        if ls == end {
            continue;
        }
        let s = blocks.slot[pix[k] as usize];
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
fn unite(parent: &mut [u32], mut x: u32, mut y: u32) {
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
fn group(members: Vec<u32>, label: &[u32]) -> PointComps {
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

/// The level a level is built from, with its [`Blocks`] and the start's node there.
#[derive(Clone, Copy)]
struct Above<'l> {
    level: &'l Level,
    blocks: &'l Blocks,
    node: u32,
}

/// [`build_reachable`]'s outcome as the tower's: no node for the start (arm `arm`), or level
/// `level` over the budget (`bytes`).
fn built(
    r: Result<Option<(Level, u32, Blocks)>, usize>,
    arm: usize,
    level: usize,
    bytes: u64,
) -> Result<(Level, u32, Blocks), BuildError> {
    match r {
        Ok(Some(b)) => Ok(b),
        Ok(None) => Err(BuildError::Start(MapError::NoNode { arm })),
        Err(nodes) => Err(BuildError::TooLarge {
            level,
            nodes,
            bytes,
        }),
    }
}

/// Build the part of level k-1 reachable from the start's node at `x_start` (the component
/// holding the start's node of level k, `from.node`), only at the points `within` where joint k-1 can be: for [`Tower`] the
/// ends of clear chains of the arms below from the base ([`joint_sets`]; level 0: the base
/// alone), for [`TipTower`] the reach of the arms below.
///
/// Restricting to the reachable part loses nothing: the members of a reachable level-(k-1)
/// node are all connected, within level k, to the start's level-k node, so they all lie in
/// the reachable part of level k. This is the paper's n-reachable set R(n). Restricting to
/// where the joint can be loses nothing either: no configuration with clear attitudes puts
/// joint k-1 anywhere else, so no motion passes elsewhere (the oracle tests compare the
/// verdict with exhaustive search). `Ok(None)` when the start has no node.
///
/// The level is built in bulk, each step in parallel over points, and cut to the start's
/// connected part at the end:
/// 1. the *candidates*, points `within` with a level-k node on their shell ([`candidates`]);
/// 2. local components at every candidate (steps 1-3), in chunks, checking the budget after
///    each;
/// 3. the edges of every pair of adjacent points, proved once for both directions by the
///    point with the lower grid index ([`pair_edges`], step 4);
/// 4. side by side: the adjacency; and the start's connected part (union-find over the edges
///    of step 3) with the copy of the members; then renumbering where some node is not
///    reached.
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
fn build_reachable(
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
    // Points with components, in grid order: `held[i]` at grid index `at_point[i]`;
    // `slot[x]` is the i of point x (NONE where it holds none).
    let mut held: Vec<PointComps> = Vec::new();
    let mut at_point: Vec<u32> = Vec::new();
    let mut slot = vec![NONE; v];
    let mut bytes = 4 * v as u64 + blocks.bytes() as u64;
    let mut n_nodes = 0usize;
    for chunk in cands.chunks(CHUNK) {
        let got: Vec<PointComps> = chunk
            .par_iter()
            .map(|&x| local_components(grid, &pts, arm, &up, &masks, above, blocks, x))
            .collect();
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
    clock.lap("components");
    let Some(c0) = (slot[x_start] != NONE)
        .then(|| {
            held[slot[x_start] as usize]
                .iter()
                .position(|c| c.binary_search(&s_above).is_ok())
        })
        .flatten()
    else {
        return Ok(None);
    };
    // Node id of component c at held point i: base[i] + c (grouped by point, in order).
    let mut base = Vec::with_capacity(held.len() + 1);
    base.push(0u32);
    for c in &held {
        base.push(base.last().expect("non-empty") + c.len() as u32);
    }
    let pairs = Pairs {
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
    // Every edge once, from the point with the lower index.
    let edges: Vec<PairEdges> = (0..held.len())
        .into_par_iter()
        .map(|i| pair_edges(&pairs, i))
        .collect();
    clock.lap("pairs");
    let s0 = base[slot[x_start] as usize] + c0 as u32;
    // The adjacency on one side; the start's connected part and the members of every node
    // (as if all are reached, the usual case) on the other: neither reads the other.
    let ((adj_first, adj, complete), (members, reached, n_reached)) = rayon::join(
        || {
            // Adjacency of all nodes (CSR). The fill leaves a row in order except where edges
            // from lower points came out of a labelled scan in scan order.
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
            // Complete: alone at its point, every adjacent point with components holds one,
            // and joined to each (one edge per adjacent point then).
            let complete: Vec<bool> = (0..held.len())
                .into_par_iter()
                .flat_map_iter(|i| {
                    let alone = held[i].len() == 1;
                    let ok = alone && {
                        let p = pts[at_point[i] as usize];
                        let mut with = 0;
                        let mut single = true;
                        for e in &nbr {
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
            (adj_first, adj, complete)
        },
        || {
            // The start's connected part, by union-find over the same edges.
            let mut parent: Vec<u32> = (0..n_nodes as u32).collect();
            for (i, pe) in edges.iter().enumerate() {
                pe.each(base[i], |a, b| unite(&mut parent, a, b));
            }
            // Every parent is at most its child: roots in one pass in index order.
            for n in 0..n_nodes {
                parent[n] = parent[parent[n] as usize];
            }
            let root = parent[s0 as usize];
            let reached: Vec<bool> = parent.iter().map(|&r| r == root).collect();
            let n_reached = reached.iter().filter(|&&r| r).count();
            (
                level_members(&held, &at_point, &base, v, None),
                reached,
                n_reached,
            )
        },
    );
    clock.lap("adjacency");
    let row = |n: usize| adj_first[n] as usize..adj_first[n + 1] as usize;
    let all = n_reached == n_nodes;
    let (pos_first, node_pos, mem_first, mem) = if all {
        members
    } else {
        drop(members);
        level_members(&held, &at_point, &base, v, Some(&reached))
    };
    let out = if all {
        // All reached (the usual case): the numbering stays, and the edges by point and
        // direction are the new level's blocks.
        let simple = |i: usize| held[i].len() == 1 && complete[base[i] as usize];
        let blocks = Blocks::from_edges(v, &at_point, edges, simple);
        let lvl = Level {
            pos_first,
            node_pos,
            adj_first,
            adj,
            mem_first,
            mem,
            complete,
        };
        (lvl, s0, blocks)
    } else {
        drop(edges);
        // Renumber the reached nodes in order (by point, then component); the neighbours of
        // a reached node are reached.
        let mut new_id = vec![NONE; n_nodes];
        let mut next = 0u32;
        for (n, r) in reached.iter().enumerate() {
            if *r {
                new_id[n] = next;
                next += 1;
            }
        }
        let mut lvl = Level {
            pos_first,
            node_pos,
            adj_first: Vec::with_capacity(n_reached + 1),
            adj: Vec::new(),
            mem_first,
            mem,
            complete: Vec::with_capacity(n_reached),
        };
        lvl.adj_first.push(0);
        for n in (0..n_nodes).filter(|&n| reached[n]) {
            lvl.adj
                .extend(adj[row(n)].iter().map(|&w| new_id[w as usize]));
            lvl.adj_first.push(lvl.adj.len() as u32);
            lvl.complete.push(complete[n]);
        }
        let blocks = Blocks::new(grid, &pts, &lvl, &nbr);
        (lvl, new_id[s0 as usize], blocks)
    };
    clock.lap("level");
    clock.report(cands.len(), held.len());
    Ok(Some(out))
}

/// The members of a new level's nodes: `(pos_first, node_pos, mem_first, mem)` (see
/// [`Level`]) for the components of every held point (`held[i]` at grid index
/// `at_point[i]`, node ids from `base[i]`), or only those `reached` (renumbered in order).
fn level_members(
    held: &[PointComps],
    at_point: &[u32],
    base: &[u32],
    v: usize,
    reached: Option<&[bool]>,
) -> (Vec<u32>, Vec<u32>, Vec<u32>, Vec<u32>) {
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
    let mut mem = Vec::with_capacity(n_mem);
    for (i, pc) in held.iter().enumerate() {
        let x = at_point[i];
        if reached.is_none() {
            // The point's members as they are, component after component.
            pos_first[x as usize + 1] = pc.len() as u32;
            node_pos.extend(std::iter::repeat_n(x, pc.len()));
            let shift = mem.len() as u32;
            mem.extend_from_slice(&pc.mem);
            mem_first.extend(pc.first[1..].iter().map(|f| f + shift));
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
    (pos_first, node_pos, mem_first, mem)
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

/// The points `within` that may hold components at level k-1: those with a level-k node
/// on their shell, and `x_start`. In grid order.
///
/// Over a set of points (the fixed-base tower's joint sets) each point looks for a node on
/// its shell and stops at the first; over a disc (the cooperative tip tower) each node marks
/// the points whose shell holds it (the shell is symmetric: `x = pos u - d` for a node `u`
/// and an offset `d`).
fn candidates(
    grid: &Grid,
    pts: &[Point],
    shell: &Shell,
    above: &Level,
    within: &Within,
    x_start: usize,
) -> Vec<usize> {
    let v = grid.len();
    if let Within::Set(w) = within {
        // Few points where the joint can be (the fixed-base tower): look from each of them
        // for a node on its shell, which inside the occupied region is found at once.
        let mut c: Vec<usize> = (0..v)
            .into_par_iter()
            .filter(|&x| {
                has_bit(w, x) && {
                    let p = pts[x];
                    shell.offsets.iter().any(|d| {
                        let q = add(p, *d);
                        grid.contains(q) && !above.nodes_at(grid.index(q)).is_empty()
                    })
                }
            })
            .collect();
        if let Err(at) = c.binary_search(&x_start) {
            c.insert(at, x_start);
        }
        return c;
    }
    let occupied: Vec<usize> = (0..v).filter(|&i| !above.nodes_at(i).is_empty()).collect();
    let mut marks: Vec<u64> = if occupied.len() == v {
        // Every point holds a node (the top level): every point `within` with a shell
        // offset inside the grid.
        let mut m = vec![0u64; v.div_ceil(64)];
        for (i, p) in pts.iter().enumerate() {
            if within.contains(i, *p) && shell.offsets.iter().any(|d| grid.contains(add(*p, *d))) {
                set_bit(&mut m, i);
            }
        }
        m
    } else {
        occupied
            .par_chunks(256)
            .fold(
                || vec![0u64; v.div_ceil(64)],
                |mut m, chunk| {
                    for &o in chunk {
                        let p = pts[o];
                        for d in &shell.offsets {
                            let q = sub(p, *d);
                            if grid.contains(q) {
                                let i = grid.index(q);
                                if within.contains(i, q) {
                                    set_bit(&mut m, i);
                                }
                            }
                        }
                    }
                    m
                },
            )
            .reduce(|| vec![0u64; v.div_ceil(64)], or_bits)
    };
    set_bit(&mut marks, x_start);
    (0..v).filter(|&i| has_bit(&marks, i)).collect()
}

/// What [`pair_edges`] reads.
struct Pairs<'s> {
    grid: &'s Grid,
    pts: &'s [Point],
    arm: &'s ArmSpace<'s>,
    above: &'s Level,
    nbr: &'s [Point],
    held: &'s [PointComps],
    at_point: &'s [u32],
    slot: &'s [u32],
    base: &'s [u32],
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
fn pair_edges(s: &Pairs, i: usize) -> PairEdges {
    let (grid, pts, arm, above) = (s.grid, s.pts, s.arm, s.above);
    let x = s.at_point[i] as usize;
    let p1 = pts[x];
    let here = &s.held[i];
    let n1 = here.len();
    let mut out: Vec<(u32, u32)> = Vec::new();
    let mut label = LABEL.take();
    let mut labelled = false;
    let mut seen: Vec<u32> = Vec::new();
    // Per component here: the shell offset and point of its first complete member, if any,
    // gathered the first time a point there holds one component. (More witnesses per
    // component cost more than the fallback scan they would save.)
    let mut lone: Vec<Option<(usize, Point)>> = Vec::new();
    let fd = s.nbr.len() / 2;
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
            // A level-k node is a member at x2 iff it lies on the shell of x2 with a clear
            // attitude.
            let member2 = |w: u32| -> bool {
                let pw = above.node_pos[w as usize] as usize;
                arm.shell
                    .find(sub(pts[pw], p2))
                    .is_some_and(|k| arm.table.clear(x2, k))
            };
            if lone.is_empty() {
                lone = here
                    .iter()
                    .map(|members1| {
                        let u = *members1.iter().find(|&&u| above.complete[u as usize])?;
                        let pu = pts[above.node_pos[u as usize] as usize];
                        let k = arm.shell.find(sub(pu, p1)).expect("members on the shell");
                        Some((k, pu))
                    })
                    .collect();
            }
            for (c, lone) in lone.iter().enumerate() {
                let members1 = here.comp(c);
                let joined = lone.is_some_and(|(k, pu)| {
                    // A clear attitude ends inside the grid.
                    arm.table.clear(x2, k) && !above.nodes_at(grid.index(add(pu, *e))).is_empty()
                }) || members1
                    .iter()
                    .any(|&u| member2(u) || above.neighbours(u).iter().any(|&w| member2(w)));
                if joined {
                    out.push((c as u32, 0));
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
    dir_off[fd] = out.len() as u32;
    PairEdges {
        local: out,
        fd: fd as u8,
        dir_off,
        dir_base,
    }
}

/// The edges [`pair_edges`] found from one point: those to the point in forward direction `f`
/// are `local[dir_off[f]..dir_off[f + 1]]`, as (component here, component there); the nodes
/// there are numbered from `dir_base[f]` (`NONE` where that point holds none). At most 13
/// forward directions (3D), so the offsets live inline.
struct PairEdges {
    local: Vec<(u32, u32)>,
    fd: u8,
    dir_off: [u32; 14],
    dir_base: [u32; 13],
}

impl PairEdges {
    /// Bytes used.
    fn bytes(&self) -> usize {
        std::mem::size_of::<PairEdges>() + 8 * self.local.len()
    }

    /// The edges to the point in forward direction `f`.
    #[inline]
    fn dir(&self, f: usize) -> &[(u32, u32)] {
        &self.local[self.dir_off[f] as usize..self.dir_off[f + 1] as usize]
    }

    /// Call `f(a, b)` for every edge, as node ids, the node here first; `b1` is the first
    /// node id here.
    #[inline]
    fn each(&self, b1: u32, mut f: impl FnMut(u32, u32)) {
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
}
