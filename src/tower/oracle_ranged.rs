//! Oracle for the tower inside the joint ranges (issue 17, "Must show 1"): on random small
//! instances, the verdict of [`ranged::build`] is compared with an exhaustive breadth-first
//! search over the discrete configuration graph of DESIGN §2 that applies the same range test,
//! written without towers; and every walk the tower's following gives is checked step by step.
//!
//! Ranges are drawn per joint: unlimited, or the angle between an arm and the arm below at
//! most 30 to 150 degrees; the base joint, when limited, bounds the first arm's angle from +x.
//! The test is on grid offsets, the same on both sides ([`Bends`] tabulates it).

use std::collections::{HashMap, VecDeque};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::ranged::{self, Bends};
use super::testkit::Instance;
use super::{MapError, Tower};
use crate::grid::{Point, add, sub};
use crate::planner::check_walk;

/// The angle between two grid offsets (radians).
fn angle(a: Point, b: Point) -> f64 {
    let v = |p: Point| nalgebra::Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
    v(a).angle(&v(b))
}

/// Whether arm `k` (0-based) along `d`, the arm below along `below`, keeps within `limits`.
fn bend_ok(limits: &[Option<f64>], k: usize, below: Option<Point>, d: Point) -> bool {
    let Some(limit) = limits[k] else { return true };
    let from = below.unwrap_or([1, 0, 0]);
    angle(from, d) <= limit + 1e-9
}

/// A range test: arm `k` (0-based) along an offset, the arm below along another (`None` for
/// the first arm).
type Bend<'a> = dyn Fn(usize, Option<Point>, Point) -> bool + 'a;

/// Whether arm `k` (0-based) along `d`, the arm below along `below` (+x for the first arm),
/// keeps within `limits[k] = (lo, hi)`: in the plane the signed angle from `below` to `d`, in
/// space the angle alone, against `hi`.
fn signed_ok(limits: &[Option<(f64, f64)>], k: usize, below: Option<Point>, d: Point) -> bool {
    let Some((lo, hi)) = limits[k] else {
        return true;
    };
    let from = below.unwrap_or([1, 0, 0]);
    if d[2] != 0 || from[2] != 0 {
        return angle(from, d) <= hi + 1e-9;
    }
    let (a, b) = (from.map(|c| c as f64), d.map(|c| c as f64));
    let signed = (a[0] * b[1] - a[1] * b[0]).atan2(a[0] * b[0] + a[1] * b[1]);
    (lo - 1e-9..=hi + 1e-9).contains(&signed)
}

/// Whether the arm `k` (0-based) from `x` to `p` is in the grid, in its shell, clear and
/// inside its range (`below` the offset of the arm below).
fn arm_ok(
    inst: &Instance,
    limits: &Bend,
    k: usize,
    x: Point,
    p: Point,
    below: Option<Point>,
) -> bool {
    inst.grid.contains(p)
        && inst.shells[k].find(sub(p, x)).is_some_and(|di| {
            inst.tables[k].clear(inst.grid.index(x), di) && limits(k, below, sub(p, x))
        })
}

/// Whether configuration `c` (base first) is valid.
fn valid(inst: &Instance, limits: &Bend, c: &[Point]) -> bool {
    (1..c.len()).all(|j| {
        let below = (j >= 2).then(|| sub(c[j - 1], c[j - 2]));
        arm_ok(inst, limits, j - 1, c[j - 1], c[j], below)
    })
}

/// Exhaustive breadth-first search: whether `goal` is reachable from `start` by moves that
/// shift every joint but the base by at most a cell, every configuration valid.
fn exhaustive(inst: &Instance, limits: &Bend, start: &[Point], goal: &[Point]) -> bool {
    let mut steps = inst.grid.neighbour_offsets();
    steps.push([0, 0, 0]);
    let mut seen: HashMap<Vec<Point>, ()> = HashMap::from([(start.to_vec(), ())]);
    let mut queue = VecDeque::from([start.to_vec()]);
    while let Some(c) = queue.pop_front() {
        if c == goal {
            return true;
        }
        // Joint by joint, every valid choice of the next joint's move.
        let mut partial: Vec<Vec<Point>> = vec![vec![c[0]]];
        for j in 1..c.len() {
            let mut next = Vec::new();
            for pre in &partial {
                for e in &steps {
                    let p = add(c[j], *e);
                    let below = (j >= 2).then(|| sub(pre[j - 1], pre[j - 2]));
                    if arm_ok(inst, limits, j - 1, pre[j - 1], p, below) {
                        let mut q = pre.clone();
                        q.push(p);
                        next.push(q);
                    }
                }
            }
            partial = next;
        }
        for n in partial {
            if seen.insert(n.clone(), ()).is_none() {
                queue.push_back(n);
            }
        }
    }
    false
}

/// A valid configuration drawn at random (a few tries), if one comes up.
fn draw_config(rng: &mut StdRng, inst: &Instance, limits: &Bend) -> Option<Vec<Point>> {
    (0..200)
        .filter_map(|_| inst.random_config(rng))
        .find(|c| valid(inst, limits, c))
}

/// Round `r`'s walk from `start` to `goal` keeps the moves' rules and every step inside the
/// ranges `test`.
fn walk_inside(
    inst: &Instance,
    test: &Bend,
    (start, goal): (&[Point], &[Point]),
    walk: &[Vec<Point>],
    r: usize,
) {
    check_walk(&inst.grid, &inst.arms(), start, goal, walk)
        .unwrap_or_else(|e| panic!("round {r}: the walk breaks a rule: {e}"));
    for (t, c) in walk.iter().enumerate() {
        assert!(
            valid(inst, test, c),
            "round {r}: step {t} leaves a range: {c:?}"
        );
    }
}

/// Round `r`'s shape: every fourth spatial (a 4x4x3 grid, 2-3 arms), the others planar (7x6,
/// 2-4 arms).
fn shape(r: usize) -> (bool, [i32; 3], std::ops::RangeInclusive<usize>) {
    if r % 4 == 3 {
        (true, [4, 4, 3], 2..=3)
    } else {
        (false, [7, 6, 1], 2..=4)
    }
}

/// What the rounds found, counted.
#[derive(Debug, Default)]
struct Counts {
    instances: usize,
    planar: usize,
    spatial: usize,
    paths: usize,
    no_paths: usize,
    /// Instances where the ranges decide: a path over the obstacles alone, none inside them.
    ranges_decide: usize,
}

/// One instance: the ranged verdict against the search, the walk checked.
fn round(rng: &mut StdRng, r: usize, counts: &mut Counts) {
    let (spatial, dims, arms) = shape(r);
    let (inst, limits, start, goal) = loop {
        let inst = Instance::random(rng, dims, arms.clone(), 4);
        let n = inst.shells.len();
        let limits: Vec<Option<f64>> = (0..n)
            .map(|k| {
                let p_limited = if k == 0 { 0.3 } else { 0.7 };
                rng.random_bool(p_limited)
                    .then(|| rng.random_range(30.0f64..150.0).to_radians())
            })
            .collect();
        let test = |k, b, d| bend_ok(&limits, k, b, d);
        let Some(start) = draw_config(rng, &inst, &test) else {
            continue;
        };
        let Some(goal) = draw_config(rng, &inst, &test) else {
            continue;
        };
        break (inst, limits, start, goal);
    };
    let test = |k, b, d| bend_ok(&limits, k, b, d);
    let arms = inst.arms();
    let bends = Bends::new(
        &arms,
        |k| limits[k].is_some(),
        |k, b, d| bend_ok(&limits, k, b, d),
    );
    let tower = ranged::build(&inst.grid, arms, &bends, &start, u64::MAX, |_| {})
        .expect("a valid start has a node");
    // The tower holds what the start reaches: a valid goal outside it is not reachable.
    let mapped = tower.map_config(&goal);
    if let Err(e) = &mapped {
        assert!(
            matches!(e, MapError::Unreachable { .. }),
            "round {r}: a valid goal: {e}"
        );
    }
    let found = mapped.as_ref().is_ok_and(|g| g[0] == tower.start_nodes[0]);
    let search = exhaustive(&inst, &test, &start, &goal);
    assert_eq!(
        found, search,
        "round {r}: ranged tower says {found}, exhaustive search {search}; limits {limits:?}, start {start:?}, goal {goal:?}"
    );
    counts.instances += 1;
    if spatial {
        counts.spatial += 1;
    } else {
        counts.planar += 1;
    }
    if !found {
        counts.no_paths += 1;
        let free = Tower::build(&inst.grid, inst.arms(), &start, u64::MAX, |_| {})
            .expect("the start is clear");
        if free.map_config(&goal).is_ok() {
            counts.ranges_decide += 1;
        }
        return;
    }
    counts.paths += 1;
    let n = tower.arms();
    let walk: Vec<Vec<Point>> = tower
        .follow(&tower.start_nodes, &mapped.expect("found"))
        .iter()
        .map(|st| (0..=n).map(|k| tower.point_of(k, st[k])).collect())
        .collect();
    walk_inside(&inst, &test, (&start, &goal), &walk, r);
}

/// The verdict agrees with the search on every instance, and every walk stays inside its
/// ranges at every step.
#[test]
fn the_ranged_tower_agrees_with_exhaustive_search() {
    let mut rng = StdRng::seed_from_u64(17);
    let mut counts = Counts::default();
    for r in 0..600 {
        round(&mut rng, r, &mut counts);
    }
    println!("{counts:?}");
    assert!(
        counts.instances >= 500 && counts.spatial >= 100,
        "{counts:?}"
    );
    // Both verdicts are exercised, and so are the instances where only the ranges block.
    assert!(counts.paths >= 100 && counts.no_paths >= 50, "{counts:?}");
    assert!(counts.ranges_decide >= 20, "{counts:?}");
}

/// A shortest walk of `lvl`'s nodes from `a` to `b` (breadth-first), if any.
fn level_walk(lvl: &super::Level, a: u32, b: u32) -> Option<Vec<u32>> {
    let mut parent: HashMap<u32, u32> = HashMap::from([(a, a)]);
    let mut queue = VecDeque::from([a]);
    while let Some(u) = queue.pop_front() {
        if u == b {
            let mut walk = vec![b];
            while *walk.last().expect("non-empty") != a {
                walk.push(parent[walk.last().expect("non-empty")]);
            }
            walk.reverse();
            return Some(walk);
        }
        for &w in lvl.neighbours(u) {
            if let std::collections::hash_map::Entry::Vacant(e) = parent.entry(w) {
                e.insert(u);
                queue.push_back(w);
            }
        }
    }
    None
}

/// One instance for the tip-rooted tower inside the ranges ([`ranged::build_tip`], the held
/// groups' tower): the goal maps to a node iff the search reaches it, and the following of a
/// walk of tip nodes stays inside the ranges. `None` where a path exists, else whether the
/// ranges decide (the obstacles alone allow one).
fn tip_round(rng: &mut StdRng, r: usize) -> Option<bool> {
    let (spatial, dims, arms) = shape(r);
    let (inst, limits, start, goal) = loop {
        let inst = Instance::random(rng, dims, arms.clone(), 4);
        let n = inst.shells.len();
        // (lo, hi) in radians: signed in the plane (lo and hi drawn apart, so the range is
        // lopsided and a bend read the wrong way round fails), the angle alone in space.
        let limits: Vec<Option<(f64, f64)>> = (0..n)
            .map(|k| {
                let p_limited = if k == 0 { 0.4 } else { 0.7 };
                rng.random_bool(p_limited).then(|| {
                    let hi = rng.random_range(30.0f64..150.0).to_radians();
                    let lo = rng.random_range(0.0f64..150.0).to_radians();
                    (if spatial { -hi } else { -lo }, hi)
                })
            })
            .collect();
        let test = |k, b, d| signed_ok(&limits, k, b, d);
        let (Some(start), Some(goal)) = (
            draw_config(rng, &inst, &test),
            draw_config(rng, &inst, &test),
        ) else {
            continue;
        };
        break (inst, limits, start, goal);
    };
    let test = |k, b, d| signed_ok(&limits, k, b, d);
    let arms = inst.arms();
    let bends = Bends::new(&arms, |k| limits[k].is_some(), test);
    let tower = ranged::build_tip(&inst.grid, arms, &bends, &start, u64::MAX, |_| {})
        .expect("a valid start has a node");
    assert!(
        tower.top().node_att.is_empty(),
        "round {r}: tip nodes carry no attitude"
    );
    let mapped = tower.map_config(&goal);
    if let Err(e) = &mapped {
        assert!(
            matches!(e, MapError::Unreachable { .. }),
            "round {r}: a valid goal: {e}"
        );
    }
    let search = exhaustive(&inst, &test, &start, &goal);
    assert_eq!(
        mapped.is_ok(),
        search,
        "round {r}: ranged tip tower says {}, exhaustive search {search}; limits {limits:?}, start {start:?}, goal {goal:?}",
        mapped.is_ok()
    );
    let Ok(g) = mapped else {
        let free = super::TipTower::build(&inst.grid, inst.arms(), &start, u64::MAX, |_| {})
            .expect("the start is clear");
        return Some(free.map_config(&goal).is_ok());
    };
    let n = tower.arms();
    let walk = level_walk(tower.top(), tower.start_nodes[n], g[n]).expect("reached");
    let (steps, _) = tower.follow(&walk, &tower.start_nodes, &g);
    let walk: Vec<Vec<Point>> = steps
        .iter()
        .map(|st| {
            (0..=n)
                .map(|k| {
                    inst.grid
                        .point(tower.levels[k].node_pos[st[k] as usize] as usize)
                })
                .collect()
        })
        .collect();
    walk_inside(&inst, &test, (&start, &goal), &walk, r);
    None
}

/// The tip-rooted tower inside the ranges (held groups) agrees with exhaustive search on
/// every instance, and every walk it follows stays inside its ranges at every step.
#[test]
fn the_ranged_tip_tower_agrees_with_exhaustive_search() {
    let mut rng = StdRng::seed_from_u64(1717);
    let (mut paths, mut no_paths, mut ranges_decide) = (0, 0, 0);
    for r in 0..600 {
        match tip_round(&mut rng, r) {
            None => paths += 1,
            Some(decide) => {
                no_paths += 1;
                ranges_decide += usize::from(decide);
            }
        }
    }
    let counts = format!("{paths} paths, {no_paths} without, {ranges_decide} by the ranges");
    println!("tip tower: {counts}");
    assert!(
        paths >= 100 && no_paths >= 50 && ranges_decide >= 20,
        "{counts}"
    );
}
