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

/// Whether the arm `k` (0-based) from `x` to `p` is in the grid, in its shell, clear and
/// inside its range (`below` the offset of the arm below).
fn arm_ok(
    inst: &Instance,
    limits: &[Option<f64>],
    k: usize,
    x: Point,
    p: Point,
    below: Option<Point>,
) -> bool {
    inst.grid.contains(p)
        && inst.shells[k].find(sub(p, x)).is_some_and(|di| {
            inst.tables[k].clear(inst.grid.index(x), di) && bend_ok(limits, k, below, sub(p, x))
        })
}

/// Whether configuration `c` (base first) is valid.
fn valid(inst: &Instance, limits: &[Option<f64>], c: &[Point]) -> bool {
    (1..c.len()).all(|j| {
        let below = (j >= 2).then(|| sub(c[j - 1], c[j - 2]));
        arm_ok(inst, limits, j - 1, c[j - 1], c[j], below)
    })
}

/// Exhaustive breadth-first search: whether `goal` is reachable from `start` by moves that
/// shift every joint but the base by at most a cell, every configuration valid.
fn exhaustive(inst: &Instance, limits: &[Option<f64>], start: &[Point], goal: &[Point]) -> bool {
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
fn draw_config(rng: &mut StdRng, inst: &Instance, limits: &[Option<f64>]) -> Option<Vec<Point>> {
    (0..200)
        .filter_map(|_| inst.random_config(rng))
        .find(|c| valid(inst, limits, c))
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
    let spatial = r % 4 == 3;
    let (dims, arms) = if spatial {
        ([4, 4, 3], 2..=3)
    } else {
        ([7, 6, 1], 2..=4)
    };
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
        let Some(start) = draw_config(rng, &inst, &limits) else {
            continue;
        };
        let Some(goal) = draw_config(rng, &inst, &limits) else {
            continue;
        };
        break (inst, limits, start, goal);
    };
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
    let search = exhaustive(&inst, &limits, &start, &goal);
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
    check_walk(&inst.grid, &inst.arms(), &start, &goal, &walk)
        .unwrap_or_else(|e| panic!("round {r}: the walk breaks a rule: {e}"));
    for (t, c) in walk.iter().enumerate() {
        assert!(
            valid(&inst, &limits, c),
            "round {r}: step {t} leaves a range: {c:?}"
        );
    }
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
