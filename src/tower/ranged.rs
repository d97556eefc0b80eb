//! The tower with joint ranges (DESIGN §9, issue 17): exact over the obstacles and the ranges
//! of the joints, on the grid.
//!
//! A range at joint `k` couples the attitudes of arms `k - 1` and `k` only. Where joint `k`
//! (`k >= 2`) is limited, a level-`(k-1)` node carries the attitude of arm `k - 1` as well as
//! its point: `(X, d, C)` with `X` joint `k - 1`, `d` the offset of arm `k - 1` (joint `k - 2`
//! stands at `X - d`), and `C` a component of the local graph on the members that the range
//! lets arm `k` take from there. The pair `(X, d)` is the node's *key*; an unlimited joint's
//! level keys its nodes by the point alone, as in DESIGN §3.
//! - The members of key `(X, d)` are the level-`k` nodes `u` at `X + d'` with `(X, d')` clear
//!   and the bend from `d` to `d'` inside the range (where level `k` carries attitudes too,
//!   `u`'s own is `d'`). The base joint's range is tested against the base frame.
//! - Members are joined when they are joined at level `k`; each component is one node.
//! - Two nodes are joined when their keys differ, their points are equal or adjacent, so are
//!   their lower joints `X - d` (a move shifts every joint by at most a cell), and some member
//!   of one and some member of the other are the same node or joined at level `k`.
//!
//! The induction of DESIGN §3 runs over these keys unchanged: two partial configurations with
//! the same key are connected by moves that keep the key fixed iff they map to one node, since
//! what the range at joint `k` asks depends only on the key and the level-`k` node. So a path
//! inside the ranges exists iff start and goal map to one base node, and
//! [`Tower::follow`](super::Tower::follow) walks it without a step undone.
//!
//! The cost is multiplied by the shell size at limited joints only: a key per clear attitude of
//! the arm below, each with the members its range leaves. Each level is built over the points
//! where its joint can be at all ([`joint_sets`]) and then cut to what the start's node there
//! reaches, as the tower over points is; a valid goal that maps to no node is not reachable.
//!
//! The tip-rooted tower inside the ranges ([`build_tip`], for the groups that hold a
//! work-piece) is this build over the chain taken the other way round ([`Bends::reversed`]):
//! its root is the tip, over every point where the tip can be, and its top the base alone.

use std::ops::Range;

use super::NONE;
use super::base::Tower;
use super::level::{ArmSpace, Level, MapError, base_level, check_config, top_level};
use super::stack::BuildError;
use super::tip::TipTower;
use super::within::{joint_sets, reach_sets};
use crate::grid::{Grid, Point, add, sub};

/// Which bends the joints allow, on grid offsets: per arm (0-based), `None` when its joint is
/// unlimited; for arm 0 the offsets allowed against the base frame, for arm `k > 0` the
/// pairs (offset of arm `k - 1`, offset of arm `k`) allowed, row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct Bends {
    allowed: Vec<Option<Vec<bool>>>,
    /// Per arm, the offsets allowed whatever the arm below does (`None`: all): the base
    /// joint's range seen from the tip, where the chain is taken the other way round
    /// ([`Bends::reversed`]). It keys no level.
    alone: Vec<Option<Vec<bool>>>,
    /// Shell size of every arm.
    sizes: Vec<usize>,
}

impl Bends {
    /// Tabulate `allows(k, below, d)` (arm `k` 0-based along grid offset `d`, the arm below
    /// along `below`, `None` for the first arm) for every arm for which `limited(k)` holds.
    pub fn new(
        arms: &[ArmSpace],
        limited: impl Fn(usize) -> bool,
        allows: impl Fn(usize, Option<Point>, Point) -> bool,
    ) -> Bends {
        let sizes: Vec<usize> = arms.iter().map(|a| a.shell.len()).collect();
        let allowed = (0..arms.len())
            .map(|k| {
                limited(k).then(|| {
                    let here = &arms[k].shell.offsets;
                    if k == 0 {
                        here.iter().map(|&d| allows(0, None, d)).collect()
                    } else {
                        let below = &arms[k - 1].shell.offsets;
                        below
                            .iter()
                            .flat_map(|&b| here.iter().map(move |&d| (b, d)))
                            .map(|(b, d)| allows(k, Some(b), d))
                            .collect()
                    }
                })
            })
            .collect();
        let alone = vec![None; sizes.len()];
        Bends {
            allowed,
            alone,
            sizes,
        }
    }

    /// The same test on the chain taken the other way round (arm `k` of the result is arm
    /// `N - 1 - k` of `arms`, its offsets negated; the shells are symmetric): a bend between
    /// two arms stays a bend between them, and the base joint's range becomes a test on the
    /// last arm alone. The tip-rooted tower inside the ranges ([`build_tip`]) is the
    /// base-rooted one of the reversed chain.
    pub fn reversed(&self, arms: &[ArmSpace]) -> Bends {
        let n = arms.len();
        // neg[r][di]: the index of -offset di in arm r's shell.
        let neg: Vec<Vec<usize>> = arms
            .iter()
            .map(|a| {
                (a.shell.offsets.iter())
                    .map(|&d| a.shell.find(sub([0, 0, 0], d)).expect("symmetric shell"))
                    .collect()
            })
            .collect();
        let real = |j: usize| n - 1 - j;
        let allowed = (0..n)
            .map(|j| {
                // Between reversed arms j-1 and j: the real bend at arm real(j) + 1.
                let up = real(j) + 1;
                (j > 0 && self.allowed[up].is_some()).then(|| {
                    let (r, size) = (real(j), self.sizes[real(j)]);
                    (0..self.sizes[up] * size)
                        .map(|i| self.ok(up, Some(neg[r][i % size]), neg[up][i / size]))
                        .collect()
                })
            })
            .collect();
        let alone = (0..n)
            .map(|j| {
                let r = real(j);
                (self.alone[r].is_some() || (r == 0 && self.allowed[0].is_some())).then(|| {
                    (0..self.sizes[r])
                        .map(|d| {
                            let d = neg[r][d];
                            self.alone[r].as_ref().is_none_or(|a| a[d])
                                && (r != 0 || self.ok(0, None, d))
                        })
                        .collect()
                })
            })
            .collect();
        Bends {
            allowed,
            alone,
            sizes: self.sizes.iter().rev().copied().collect(),
        }
    }

    /// Whether arm `k`'s (0-based) joint is limited.
    pub fn limited(&self, k: usize) -> bool {
        self.allowed[k].is_some()
    }

    /// Whether any joint is limited.
    pub fn any(&self) -> bool {
        self.allowed.iter().chain(&self.alone).any(Option::is_some)
    }

    /// Whether arm `k` (0-based) at shell offset `d` bends within its joint's range, the arm
    /// below at shell offset `below` (ignored for the first arm and for an unlimited joint).
    #[inline]
    pub fn ok(&self, k: usize, below: Option<usize>, d: usize) -> bool {
        if self.alone[k].as_ref().is_some_and(|a| !a[d]) {
            return false;
        }
        match &self.allowed[k] {
            None => true,
            Some(a) if k == 0 => a[d],
            Some(a) => a[below.expect("the arm below's offset") * self.sizes[k] + d],
        }
    }

    /// The first arm (1-based) of the configuration `joints` (base first, every offset in its
    /// shell) whose joint is outside its range.
    pub fn first_outside(&self, arms: &[ArmSpace], joints: &[Point]) -> Option<usize> {
        let idx = |k: usize| arms[k].shell.find(sub(joints[k + 1], joints[k]));
        (0..arms.len()).find_map(|k| {
            let d = idx(k)?;
            let below = if k == 0 { None } else { idx(k - 1) };
            (!self.ok(k, below, d)).then_some(k + 1)
        })
    }
}

/// Build the tower of one manipulator inside the joint ranges `bends` (see the module text).
/// `start` (joints base first) must be valid: on the grid, every arm in its shell and clear,
/// every joint inside its range (else [`BuildError::Start`]). The levels are built whole over
/// the points where each joint can be; [`BuildError::TooLarge`] when they grow past
/// `budget_bytes`.
pub fn build<'a>(
    grid: &'a Grid,
    arms: Vec<ArmSpace<'a>>,
    bends: &Bends,
    start: &[Point],
    budget_bytes: u64,
    progress: impl FnMut(usize),
) -> Result<Tower<'a>, BuildError> {
    let n = arms.len();
    let base = valid_start(grid, &arms, bends, start)?;
    let joints = joint_sets(grid, &arms, base);
    let top = (top_level(grid), grid.index(start[n]) as u32);
    let (levels, start_nodes) = build_levels(
        grid,
        &arms,
        bends,
        start,
        &joints,
        top,
        budget_bytes,
        progress,
    )?;
    Ok(Tower {
        grid,
        arms,
        levels,
        base,
        start_nodes,
    })
}

/// The tip-rooted tower ([`TipTower`], DESIGN §4) inside the joint ranges `bends`: the
/// base-rooted tower of the chain taken the other way round ([`Bends::reversed`]), its root
/// the tip (over every point where the tip can be) and its top the base alone. So where joint
/// `k + 1` is limited, a level-`k` node carries the attitude of arm `k + 1`, the arm above
/// it; the top level (over tip points) never carries one, and the product graph reads it as
/// it reads the tower over points. Exact for the same reason as [`build`] (the induction runs
/// from the base up instead). `start` as for [`build`]; a level past the budget is named in
/// the tip tower's numbering.
pub fn build_tip<'a>(
    grid: &'a Grid,
    arms: Vec<ArmSpace<'a>>,
    bends: &Bends,
    start: &[Point],
    budget_bytes: u64,
    progress: impl FnMut(usize),
) -> Result<TipTower<'a>, BuildError> {
    let n = arms.len();
    let base = valid_start(grid, &arms, bends, start)?;
    let rev_arms: Vec<ArmSpace> = arms.iter().rev().copied().collect();
    let rev_start: Vec<Point> = start.iter().rev().copied().collect();
    // Where joint k can be, from the base out; the reversed chain's joint i is joint n - i.
    let mut joints = reach_sets(grid, &arms, base);
    joints.reverse();
    let top = (base_level(grid, base), 0);
    let built = build_levels(
        grid,
        &rev_arms,
        &bends.reversed(&arms),
        &rev_start,
        &joints,
        top,
        budget_bytes,
        progress,
    );
    let (mut levels, mut start_nodes) = built.map_err(|e| match e {
        BuildError::TooLarge {
            level,
            nodes,
            bytes,
        } => BuildError::TooLarge {
            level: n - level,
            nodes,
            bytes,
        },
        e => e,
    })?;
    levels.reverse();
    start_nodes.reverse();
    Ok(TipTower {
        grid,
        arms,
        levels,
        base,
        start_nodes,
    })
}

/// The base's grid index, once `start` is known valid: on the grid, every arm in its shell
/// and clear, every joint inside its range.
fn valid_start(
    grid: &Grid,
    arms: &[ArmSpace],
    bends: &Bends,
    start: &[Point],
) -> Result<usize, BuildError> {
    assert_eq!(start.len(), arms.len() + 1, "one point per joint");
    check_inside(grid, arms, bends, start[0], start).map_err(BuildError::Start)?;
    Ok(grid.index(start[0]))
}

/// Whether configuration `joints` (base first) is valid inside the ranges `bends`, its base at
/// grid point `base`: every joint on the grid, every arm in its shell and clear, every joint
/// inside its range (else the first failure).
pub(crate) fn check_inside(
    grid: &Grid,
    arms: &[ArmSpace],
    bends: &Bends,
    base: Point,
    joints: &[Point],
) -> Result<(), MapError> {
    if let Some(j) = joints.iter().position(|p| !grid.contains(*p)) {
        return Err(MapError::OutsideGrid { joint: j });
    }
    if !grid.contains(base) {
        return Err(MapError::OutsideGrid { joint: 0 });
    }
    check_config(grid, arms, grid.index(base), joints)?;
    bends
        .first_outside(arms, joints)
        .map_or(Ok(()), |arm| Err(MapError::OutOfRange { arm }))
}

/// The levels of the tower of `arms` from `top` (its level N and the start's node there)
/// down to level 0, each over the points of `joints` (a bitset per joint, `joints[0]` the
/// root's), each cut to what the start's node reaches; and the start's node at every level.
#[allow(clippy::too_many_arguments)]
fn build_levels(
    grid: &Grid,
    arms: &[ArmSpace],
    bends: &Bends,
    start: &[Point],
    joints: &[Vec<u64>],
    top: (Level, u32),
    budget_bytes: u64,
    mut progress: impl FnMut(usize),
) -> Result<(Vec<Level>, Vec<u32>), BuildError> {
    let n = arms.len();
    let mut levels = vec![Level::default(); n + 1];
    let mut start_nodes = vec![0u32; n + 1];
    (levels[n], start_nodes[n]) = top;
    let mut used = levels[n].bytes() as u64;
    for k in (1..=n).rev() {
        let points: Vec<usize> = (0..grid.len())
            .filter(|&i| joints[k - 1][i / 64] >> (i % 64) & 1 == 1)
            .collect();
        let below = (k >= 2 && bends.limited(k - 1)).then(|| Below {
            arm: &arms[k - 2],
            joints: &joints[k - 2],
        });
        let t = std::time::Instant::now();
        // A level is cut to what the start reaches only once built; its build stops early
        // where even the uncut level would take several times what is left.
        let cap = budget_bytes
            .saturating_sub(used)
            .saturating_mul(UNCUT_SLACK);
        let space = (grid, &arms[k - 1], k - 1, bends);
        let lvl = level(space, &levels[k], &points, below, cap).map_err(|nodes| {
            BuildError::TooLarge {
                level: k - 1,
                nodes,
                bytes: budget_bytes,
            }
        })?;
        // The start's node: at its key, holding the start's node above.
        let att = (!lvl.node_att.is_empty()).then(|| {
            let d = sub(start[k - 1], start[k - 2]);
            arms[k - 2].shell.find(d).expect("checked") as u32
        });
        let s0 = holding(&lvl, grid.index(start[k - 1]), att, start_nodes[k])
            .expect("a valid start is a member at its key");
        let built = lvl.len();
        let (lvl, s0) = keep_reached(lvl, s0);
        if std::env::var_os("BFA_DEBUG_LEVELS").is_some() {
            eprintln!(
                "ranged level {} nodes {} (of {built} built) edges {} members {} in {:.3} s",
                k - 1,
                lvl.len(),
                lvl.edges(),
                lvl.mem.len(),
                t.elapsed().as_secs_f64()
            );
        }
        start_nodes[k - 1] = s0;
        used += lvl.bytes() as u64;
        if used > budget_bytes {
            return Err(BuildError::TooLarge {
                level: k - 1,
                nodes: lvl.len(),
                bytes: budget_bytes,
            });
        }
        levels[k - 1] = lvl;
        progress(n - k + 1);
    }
    Ok((levels, start_nodes))
}

/// `lvl` cut to the nodes its node `s` reaches, renumbered in order (so still grouped by
/// point, then attitude), and `s` renumbered. Exact: a path from the start projects to a walk
/// of every level from the start's node, and a local component holding a reached node is
/// reached whole (its members are joined at the level above).
fn keep_reached(lvl: Level, s: u32) -> (Level, u32) {
    let mut new_id = vec![NONE; lvl.len()];
    new_id[s as usize] = 0;
    let mut queue = std::collections::VecDeque::from([s]);
    let mut order = vec![s];
    while let Some(u) = queue.pop_front() {
        for &w in lvl.neighbours(u) {
            if new_id[w as usize] == NONE {
                new_id[w as usize] = 0;
                order.push(w);
                queue.push_back(w);
            }
        }
    }
    order.sort_unstable();
    for (i, &u) in order.iter().enumerate() {
        new_id[u as usize] = i as u32;
    }
    let mut out = Level {
        pos_first: vec![0; lvl.pos_first.len()],
        ..Level::default()
    };
    out.mem_first.push(0);
    out.adj_first.push(0);
    for &u in &order {
        let x = lvl.node_pos[u as usize];
        out.pos_first[x as usize + 1] += 1;
        out.node_pos.push(x);
        if !lvl.node_att.is_empty() {
            out.node_att.push(lvl.node_att[u as usize]);
        }
        out.mem.extend_from_slice(lvl.members(u));
        out.mem_first.push(out.mem.len() as u32);
        // Neighbours of a reached node are reached; renumbering keeps them sorted.
        out.adj
            .extend(lvl.neighbours(u).iter().map(|&w| new_id[w as usize]));
        out.adj_first.push(out.adj.len() as u32);
    }
    for i in 1..out.pos_first.len() {
        out.pos_first[i] += out.pos_first[i - 1];
    }
    out.complete = vec![false; order.len()];
    (out, new_id[s as usize])
}

/// The arm below a limited joint, whose attitude the new level's nodes carry: its shell and
/// clearance, and where its lower joint can be (a bitset over grid indices).
struct Below<'a, 'b> {
    arm: &'b ArmSpace<'a>,
    joints: &'b [u64],
}

/// The nodes of `lvl` at grid index `p` whose attitude is `att` (all of them for `None`, or
/// when the level carries none); nodes at a point are sorted by attitude.
fn at_key(lvl: &Level, p: usize, att: Option<u32>) -> Range<u32> {
    let r = lvl.nodes_at(p);
    match att {
        Some(a) if !lvl.node_att.is_empty() => {
            let s = &lvl.node_att[r.start as usize..r.end as usize];
            let lo = s.partition_point(|&x| x < a) as u32;
            let hi = s.partition_point(|&x| x <= a) as u32;
            r.start + lo..r.start + hi
        }
        _ => r,
    }
}

/// The node of `lvl` at grid index `x` and attitude `att` (see [`at_key`]) whose members
/// hold `u`, a node of the level above.
pub(super) fn holding(lvl: &Level, x: usize, att: Option<u32>, u: u32) -> Option<u32> {
    at_key(lvl, x, att).find(|&c| lvl.members(c).binary_search(&u).is_ok())
}

/// How many times what is left of the budget a level may take before it is cut to what the
/// start reaches (a build past it stops at once: [`BuildError::TooLarge`]).
const UNCUT_SLACK: u64 = 4;

/// Level `k` (the joint arm `k + 1`, 0-based `k`, hangs from) from the level above, `upper`,
/// over `points`: keys, members, local components, then the edges between the nodes. Stops
/// with the nodes made so far once its bytes pass `cap`.
fn level(
    (grid, arm, k, bends): (&Grid, &ArmSpace, usize, &Bends),
    upper: &Level,
    points: &[usize],
    below: Option<Below>,
    cap: u64,
) -> Result<Level, usize> {
    let upper_att = !upper.node_att.is_empty();
    let mut lvl = Level::default();
    let mut stamp = vec![NONE; upper.len()];
    let mut local = vec![0u32; upper.len()];
    let mut serial = 0u32;
    let mut node = 0usize;
    lvl.pos_first = vec![0; grid.len() + 1];
    let mut members: Vec<u32> = Vec::new();
    let mut parent: Vec<u32> = Vec::new();
    for &x in points {
        let p = grid.point(x);
        // The keys at x: the clear attitudes of the arm below ending here, or the point alone.
        let keys: Vec<Option<u32>> = match &below {
            None => vec![None],
            Some(b) => (0..b.arm.shell.len())
                .filter(|&di| {
                    let y = sub(p, b.arm.shell.offsets[di]);
                    grid.contains(y) && {
                        let yi = grid.index(y);
                        b.joints[yi / 64] >> (yi % 64) & 1 == 1 && b.arm.table.clear(yi, di)
                    }
                })
                .map(|di| Some(di as u32))
                .collect(),
        };
        for key in keys {
            serial += 1;
            members.clear();
            for (di, d) in arm.shell.offsets.iter().enumerate() {
                if !arm.table.clear(x, di) || !bends.ok(k, key.map(|a| a as usize), di) {
                    continue;
                }
                let q = grid.index(add(p, *d));
                let att = upper_att.then_some(di as u32);
                for u in at_key(upper, q, att) {
                    stamp[u as usize] = serial;
                    local[u as usize] = members.len() as u32;
                    members.push(u);
                }
            }
            // Union-find over the members, joined where the level above joins them.
            parent.clear();
            parent.extend(0..members.len() as u32);
            for (i, &u) in members.iter().enumerate() {
                for &v in upper.neighbours(u) {
                    if stamp[v as usize] == serial {
                        union(&mut parent, i as u32, local[v as usize]);
                    }
                }
            }
            let mut comps: Vec<Vec<u32>> = Vec::new();
            let mut slot = vec![NONE; members.len()];
            for (i, &u) in members.iter().enumerate() {
                let r = find(&mut parent, i as u32) as usize;
                if slot[r] == NONE {
                    slot[r] = comps.len() as u32;
                    comps.push(Vec::new());
                }
                comps[slot[r] as usize].push(u);
            }
            for mut c in comps {
                c.sort_unstable();
                lvl.node_pos.push(x as u32);
                if let Some(a) = key {
                    lvl.node_att.push(a);
                }
                lvl.mem_first.push(lvl.mem.len() as u32);
                lvl.mem.extend(c);
                node += 1;
            }
        }
        lvl.pos_first[x + 1] = node as u32;
        if (lvl.mem.len() * 4 + node * 12) as u64 > cap {
            return Err(node);
        }
    }
    lvl.mem_first.push(lvl.mem.len() as u32);
    for i in 1..lvl.pos_first.len() {
        lvl.pos_first[i] = lvl.pos_first[i].max(lvl.pos_first[i - 1]);
    }
    lvl.complete = vec![false; node];
    let cap = cap.saturating_sub((lvl.mem.len() * 4 + node * 12) as u64);
    if !edges(grid, &mut lvl, upper, below.as_ref(), cap) {
        return Err(node);
    }
    Ok(lvl)
}

/// The edges of `lvl` (its nodes and members built): between nodes of different, adjacent
/// keys with members that are the same node or joined in `upper` (see the module text).
/// `false` (the edges left unset) once they would take more than `cap` bytes.
fn edges(grid: &Grid, lvl: &mut Level, upper: &Level, below: Option<&Below>, cap: u64) -> bool {
    let nbr = grid.neighbour_offsets();
    let mut steps = nbr.clone();
    steps.push([0, 0, 0]);
    let mut mark = vec![NONE; upper.len()];
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for a in 0..lvl.len() as u32 {
        // Each pair is two entries of the adjacency (4 bytes each).
        if a % 1024 == 0 && pairs.len() as u64 * 8 > cap {
            return false;
        }
        for &u in lvl.members(a) {
            mark[u as usize] = a;
            for &w in upper.neighbours(u) {
                mark[w as usize] = a;
            }
        }
        let x1 = grid.point(lvl.node_pos[a as usize] as usize);
        // The adjacent keys: a point equal or adjacent, and (with attitudes) a lower joint
        // equal or adjacent; never the node's own key.
        let mut keys: Vec<(usize, Option<u32>)> = Vec::new();
        for e in &steps {
            let x2 = add(x1, *e);
            if !grid.contains(x2) {
                continue;
            }
            let x2i = grid.index(x2);
            match below {
                None if *e != [0, 0, 0] => keys.push((x2i, None)),
                None => {}
                Some(b) => {
                    let d1 = b.arm.shell.offsets[lvl.node_att[a as usize] as usize];
                    for f in &steps {
                        if *e == [0, 0, 0] && *f == [0, 0, 0] {
                            continue;
                        }
                        if let Some(d2) = b.arm.shell.find(sub(add(d1, *e), *f)) {
                            keys.push((x2i, Some(d2 as u32)));
                        }
                    }
                }
            }
        }
        for (x2, att) in keys {
            for b in at_key(lvl, x2, att) {
                if b > a && lvl.members(b).iter().any(|&w| mark[w as usize] == a) {
                    pairs.push((a, b));
                }
            }
        }
    }
    let mut adj: Vec<Vec<u32>> = vec![Vec::new(); lvl.len()];
    for (a, b) in pairs {
        adj[a as usize].push(b);
        adj[b as usize].push(a);
    }
    lvl.adj_first = Vec::with_capacity(lvl.len() + 1);
    lvl.adj_first.push(0);
    for mut row in adj {
        row.sort_unstable();
        lvl.adj.extend(row);
        lvl.adj_first.push(lvl.adj.len() as u32);
    }
    true
}

/// Root of `i` (path halving).
fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        parent[i as usize] = parent[parent[i as usize] as usize];
        i = parent[i as usize];
    }
    i
}

/// Join the sets of `a` and `b` (the smaller root wins, so roots are deterministic).
fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (lo, hi) = (ra.min(rb), ra.max(rb));
        parent[hi as usize] = lo;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tower::testkit::{free_arms, free_space, spaces};

    /// The base joint's offsets within `limit` radians of +x.
    fn base_within(arms: &[ArmSpace], limit: f64) -> Bends {
        let v = |d: Point| nalgebra::Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64);
        Bends::new(
            arms,
            |k| k == 0,
            |_, _, d| v(d).angle(&nalgebra::Vector3::x()) <= limit,
        )
    }

    /// One arm of length 1 on a strip two points wide, base in the middle (as the tower over
    /// points' own test): unlimited it swings over the top from left to right; with the base
    /// joint within 100 degrees of +x it reaches the point above the base but not the left.
    #[test]
    fn a_limited_base_joint_keeps_the_arm_on_its_side() {
        let grid = free_space([5, 2, 1]);
        let (shells, tables) = free_arms(&grid, &[1.0]);
        let start = [[2, 0, 0], [3, 0, 0]];
        let arms = spaces(&shells, &tables);
        let bends = base_within(&arms, 100f64.to_radians());
        let tower = build(&grid, arms, &bends, &start, u64::MAX, |_| {}).expect("valid start");
        // (3,0), (1,1), (2,1), (3,1) are points 3, 6, 7, 8; (1,0) and (1,1) are past 100 deg.
        assert_eq!(tower.levels[0].len(), 1);
        assert_eq!(tower.levels[0].members(0), [3, 7, 8]);
        assert!(tower.map_config(&[[2, 0, 0], [2, 1, 0]]).is_ok());
        assert_eq!(
            tower.map_config(&[[2, 0, 0], [1, 0, 0]]),
            Err(MapError::Unreachable { level: 0 })
        );
        let arms = spaces(&shells, &tables);
        let left = [[2, 0, 0], [1, 0, 0]];
        assert_eq!(
            build(&grid, arms, &bends, &left, u64::MAX, |_| {}).err(),
            Some(BuildError::Start(MapError::OutOfRange { arm: 1 })),
            "a start outside the range is named"
        );
    }

    /// Two arms on a 5x5 grid with the second joint limited to 45 degrees: a level carries
    /// attitudes, its nodes sorted by them at every point, and a build past its budget stops
    /// with the level it was building.
    #[test]
    fn a_limited_joint_keys_its_level_by_attitude_and_a_build_keeps_its_budget() {
        let grid = free_space([5, 5, 1]);
        let (shells, tables) = free_arms(&grid, &[1.0, 1.0]);
        let v = |d: Point| nalgebra::Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64);
        let arms = spaces(&shells, &tables);
        let bends = Bends::new(
            &arms,
            |k| k == 1,
            |_, b, d| v(b.expect("arm 2")).angle(&v(d)) <= 45f64.to_radians() + 1e-9,
        );
        let start = [[2, 2, 0], [3, 2, 0], [4, 2, 0]];
        let tower = build(&grid, arms, &bends, &start, u64::MAX, |_| {}).expect("valid start");
        let mid = &tower.levels[1];
        assert_eq!(
            mid.node_att.len(),
            mid.len(),
            "level 1 carries arm 1's attitude"
        );
        for x in 0..grid.len() {
            let atts = &mid.node_att[mid.nodes_at(x).start as usize..mid.nodes_at(x).end as usize];
            assert!(atts.windows(2).all(|w| w[0] <= w[1]), "sorted at point {x}");
        }
        assert_eq!(
            bends.first_outside(&tower.arms, &[[2, 2, 0], [3, 2, 0], [3, 3, 0]]),
            Some(2)
        );
        assert_eq!(
            bends.first_outside(&tower.arms, &[[2, 2, 0], [3, 2, 0], [4, 3, 0]]),
            None
        );
        let arms = spaces(&shells, &tables);
        let budget = tower.levels[2].bytes() as u64 + 16;
        assert!(matches!(
            build(&grid, arms, &bends, &start, budget, |_| {}),
            Err(BuildError::TooLarge { level: 1, .. })
        ));
    }
}
