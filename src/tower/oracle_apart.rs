//! Oracle for the arm-apart following (DESIGN §9, issue 16 "Must show 1"): on random small
//! instances, [`Tower::follow_apart`] is compared with an exhaustive breadth-first search over
//! the discrete configuration graph of DESIGN §2, written without towers, that applies the
//! same arm-apart test ([`SelfApart::below`]) to every configuration.
//!
//! A configuration is valid when every joint lies in the grid, every attitude is in its shell
//! and clear (as [`check_walk`] asks), and every arm `k` passes `keep.below(grid, k, &c[..k],
//! c[k], 0.0, STEP)`; a move changes every joint by at most one cell (Chebyshev), the base
//! fixed, both ends valid. The search answers whether an arm-apart path exists; the planner's
//! side is the tower's verdict and then the arm-apart following.
//!
//! Asserted on every instance: a returned walk is valid at every step and a valid walk from
//! start to goal; no walk is returned where the search finds none; no obstacle-only "no path"
//! where the search finds an arm-apart path; no proof of "no arm-apart path" (the joint
//! search run out of states, [`StuckArm::exhaustive`]) where the search finds one. Counted:
//! the instances where the search finds an arm-apart path and the following is stuck
//! (misses); the share found is printed, with the misses, and asserted at the 99%.
//!
//! A second run adds joint ranges (issue 17): every joint but the base one may be limited (the
//! angle between an arm and the arm below at most 30 to 150 degrees, or unlimited), the same
//! bend test on both sides (the search's validity and the following's test); where the
//! following is stuck, the tower inside the ranges decides and follows, as in the planner.

use std::collections::{BTreeMap, HashSet};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use super::ranged::{self, Bends};
use super::testkit::Instance;
use super::{Budgets, JOINT_BUDGET, STEP, StuckArm, Tower};
use crate::apart::SelfApart;
use crate::grid::{Point, add, sub};
use crate::planner::check_walk;

/// One instance of the oracle: an instance of the testkit, a start and a goal that both pass
/// the arm-apart test, and the test as the planner sets it up.
struct Case {
    inst: Instance,
    start: Vec<Point>,
    goal: Vec<Point>,
    keep: SelfApart,
    /// The test's radii, gap and the pairs `(j, k)` (0-based) it lets touch.
    radii: Vec<f64>,
    gap: f64,
    dropped: Vec<(usize, usize)>,
    /// Per arm (0-based): the largest angle its direction may make with the arm below's (a
    /// joint range about the straight chain, radians); `None`: unlimited (always the first).
    limits: Vec<Option<f64>>,
}

/// What the planner side said.
enum Outcome {
    /// Start and goal on different base nodes (or the goal not reached by the start's tower).
    NoPath,
    /// The arm-apart walk, grid points of every joint per step.
    Walk(Vec<Vec<Point>>),
    /// The arm-apart following found no way.
    Stuck(StuckArm),
    /// The tower inside the joint ranges separates start and goal (exact: no in-range path).
    NoPathInRange,
}

/// Whether arm `k` (1-based) from `prefix[k - 1]` to `p` is in the grid, in its shell, clear,
/// and apart from the arms below (`prefix` holds joints `0..k`).
fn arm_ok(case: &Case, k: usize, prefix: &[Point], p: Point) -> bool {
    let inst = &case.inst;
    if !inst.grid.contains(p) {
        return false;
    }
    let x = prefix[k - 1];
    let Some(di) = inst.shells[k - 1].find(sub(p, x)) else {
        return false;
    };
    inst.tables[k - 1].clear(inst.grid.index(x), di)
        && bend_ok(case, k, prefix, p)
        && case
            .keep
            .below(&inst.grid, k, &prefix[..k], p, 0.0, STEP)
            .is_ok()
}

/// Whether arm `k` (1-based) from `prefix[k - 1]` to `p` bends against the arm below within
/// its limit.
fn bend_ok(case: &Case, k: usize, prefix: &[Point], p: Point) -> bool {
    let Some(limit) = case.limits.get(k - 1).copied().flatten() else {
        return true;
    };
    let v = |a: Point, b: Point| {
        nalgebra::Vector3::new(
            (b[0] - a[0]) as f64,
            (b[1] - a[1]) as f64,
            (b[2] - a[2]) as f64,
        )
    };
    v(prefix[k - 2], prefix[k - 1]).angle(&v(prefix[k - 1], p)) <= limit + 1e-9
}

/// Whether configuration `c` (joints base first) is valid for `keep`.
fn valid(case: &Case, c: &[Point]) -> bool {
    c[0] == case.inst.base && (1..c.len()).all(|k| arm_ok(case, k, &c[..k], c[k]))
}

/// Calls `f` with every valid configuration one move from `cur`, joint by joint: `new` holds
/// the joints placed so far.
fn moves(
    case: &Case,
    steps: &[Point],
    cur: &[Point],
    new: &mut Vec<Point>,
    f: &mut dyn FnMut(&[Point]),
) {
    let k = new.len();
    if k == cur.len() {
        f(new);
        return;
    }
    for e in steps {
        let p = add(cur[k], *e);
        if arm_ok(case, k, new, p) {
            new.push(p);
            moves(case, steps, cur, new, f);
            new.pop();
        }
    }
}

/// A configuration's key: the grid index of every joint above the base, a byte each.
fn key(case: &Case, c: &[Point]) -> u64 {
    c[1..]
        .iter()
        .fold(0u64, |a, p| (a << 8) | case.inst.grid.index(*p) as u64)
}

/// Exhaustive breadth-first search from the start: a shortest arm-apart walk to the goal if
/// there is one, and how many configurations were visited.
fn exhaustive(case: &Case) -> (Option<Vec<Vec<Point>>>, usize) {
    let mut steps = case.inst.grid.neighbour_offsets();
    steps.push([0, 0, 0]);
    let goal = key(case, &case.goal);
    // Every configuration seen, with the index of the one it was reached from.
    let mut nodes: Vec<(Vec<Point>, usize)> = vec![(case.start.clone(), usize::MAX)];
    let mut seen = HashSet::from([key(case, &case.start)]);
    let mut new = Vec::with_capacity(case.start.len());
    let mut next = 0;
    while next < nodes.len() {
        let c = nodes[next].0.clone();
        let mut found = None;
        new.clear();
        new.push(c[0]);
        moves(case, &steps, &c, &mut new, &mut |n| {
            let kn = key(case, n);
            if seen.insert(kn) {
                if kn == goal {
                    found = Some(nodes.len());
                }
                nodes.push((n.to_vec(), next));
            }
        });
        if let Some(mut i) = found {
            let mut walk = Vec::new();
            while i != usize::MAX {
                walk.push(nodes[i].0.clone());
                i = nodes[i].1;
            }
            walk.reverse();
            return (Some(walk), seen.len());
        }
        next += 1;
    }
    (None, seen.len())
}

/// The arm-apart test of a round: radii 0.05 to 0.15 cells, a gap of 0.05 to 0.3 cells, every
/// non-adjacent pair kept apart except, in one round of eight, a few dropped at random.
fn draw_apart(rng: &mut StdRng, n: usize, round: usize) -> (Vec<f64>, f64, Vec<(usize, usize)>) {
    let radii: Vec<f64> = (0..n).map(|_| rng.random_range(0.05..0.15)).collect();
    let gap = rng.random_range(0.05..0.3);
    let dropped: Vec<(usize, usize)> = if round % 8 == 7 {
        (0..n)
            .flat_map(|k| (0..k.saturating_sub(1)).map(move |j| (j, k)))
            .filter(|_| rng.random_bool(0.4))
            .collect()
    } else {
        Vec::new()
    };
    (radii, gap, dropped)
}

/// The instance of round `round`: planar 7x6 (two rounds in five), 8x7, 6x5 or spatial 4x4x3
/// (3 arms at most there), 2 to 4 arms, up to 4 boxes; a start and a goal that pass the test
/// before it is relaxed to them ([`SelfApart::within`], which then changes nothing).
fn draw_case(rng: &mut StdRng, round: usize, ranges: bool) -> Case {
    let (dims, arms) = match round % 5 {
        0 | 1 => ([7, 6, 1], 2..=4),
        2 => ([8, 7, 1], 2..=4),
        3 => ([6, 5, 1], 2..=4),
        // 4 arms on 4x4x3 take seconds each to search exhaustively.
        _ => ([4, 4, 3], 2..=3),
    };
    loop {
        let inst = Instance::random(rng, dims, arms.clone(), 4);
        let (radii, gap, dropped) = draw_apart(rng, inst.shells.len(), round);
        let raw = SelfApart::new(&radii, |j, k| !dropped.contains(&(j, k)), gap);
        let mut case = Case {
            inst,
            start: Vec::new(),
            goal: Vec::new(),
            keep: raw.clone(),
            radii,
            gap,
            dropped,
            limits: Vec::new(),
        };
        if ranges {
            // From +-30 degrees to unlimited, joint by joint (the base joint unlimited).
            case.limits = (0..case.inst.shells.len())
                .map(|k| {
                    let d = [30.0, 60.0, 90.0, 120.0, 150.0, 180.0][rng.random_range(0..6)];
                    (k > 0 && d < 180.0).then(|| f64::to_radians(d))
                })
                .collect();
        }
        let mut draw = |case: &Case| {
            (0..40)
                .filter_map(|_| case.inst.random_config(rng))
                .find(|c| valid(case, c))
        };
        let Some(start) = draw(&case) else { continue };
        let Some(goal) = draw(&case) else { continue };
        if start == goal {
            continue;
        }
        case.keep = raw.within(&case.inst.grid, &[start.clone(), goal.clone()]);
        (case.start, case.goal) = (start, goal);
        return case;
    }
}

/// The planner's side: the tower's verdict, then the arm-apart following with the same test.
fn plan(case: &Case, joint_budget: usize) -> Outcome {
    let grid = &case.inst.grid;
    let tower = Tower::build(grid, case.inst.arms(), &case.start, u64::MAX, |_| {})
        .expect("the start is clear");
    let s = tower.map_config(&case.start).expect("the start maps");
    let Ok(g) = tower.map_config(&case.goal) else {
        return Outcome::NoPath;
    };
    if s[0] != g[0] {
        return Outcome::NoPath;
    }
    let apart = |k: usize, joints: &[Point], p: Point, progress: f64| {
        if !bend_ok(case, k, joints, p) {
            return Err(0);
        }
        case.keep.below(grid, k, joints, p, progress, STEP)
    };
    let found = match tower.follow_apart(&s, &g, &apart, Budgets::new(4_000_000, joint_budget)) {
        Err(_) if case.limits.iter().any(Option::is_some) => {
            // As the planner does: the tower inside the ranges decides, and follows.
            let arms = case.inst.arms();
            let bends = Bends::new(
                &arms,
                |k| case.limits[k].is_some(),
                |k, below, d| {
                    let v =
                        |p: Point| nalgebra::Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64);
                    let limit = case.limits[k].expect("limited");
                    v(below.expect("the base joint is unlimited")).angle(&v(d)) <= limit + 1e-9
                },
            );
            let ranged = ranged::build(grid, arms, &bends, &case.start, u64::MAX, |_| {})
                .expect("the start is valid");
            let Ok(g) = ranged.map_config(&case.goal) else {
                return Outcome::NoPathInRange;
            };
            return walk_of(
                &ranged,
                ranged.follow_apart(
                    &ranged.start_nodes,
                    &g,
                    &apart,
                    Budgets::new(4_000_000, joint_budget),
                ),
            );
        }
        r => r,
    };
    walk_of(&tower, found)
}

/// The outcome of a following on `tower`.
fn walk_of(tower: &Tower, found: Result<Vec<Vec<u32>>, StuckArm>) -> Outcome {
    match found {
        Ok(steps) => Outcome::Walk(
            steps
                .iter()
                .map(|s| {
                    s.iter()
                        .enumerate()
                        .map(|(k, &u)| tower.point_of(k, u))
                        .collect()
                })
                .collect(),
        ),
        Err(stuck) => Outcome::Stuck(stuck),
    }
}

/// Tallies over the rounds.
#[derive(Default)]
struct Tally {
    instances: usize,
    /// The exhaustive search finds an arm-apart path.
    feasible: usize,
    /// ... and the following returns a walk.
    found: usize,
    /// Obstacle-only "path exists" but no arm-apart path: the following must refuse.
    refused: usize,
    /// Refusals where the joint search ran out of states (a proof of no arm-apart path).
    proved: usize,
    /// Obstacle-only "no path".
    no_path: usize,
    /// A path over the obstacles, none inside the ranges (the tower inside the ranges).
    no_path_in_range: usize,
    /// Feasible and found, by kind of instance ("planar, 3 arms").
    by_kind: BTreeMap<String, (usize, usize)>,
    /// The misses: arms, length of the search's walk, what to print, the search's walk.
    misses: Vec<(usize, usize, String, Vec<Vec<Point>>)>,
}

/// Distance between segments `p0`-`p1` and `q0`-`q1` (closest points by clamped parameters,
/// written here apart from [`crate::apart::axis_distance`] so that the check is independent).
fn segment_distance(p0: Point, p1: Point, q0: Point, q1: Point) -> f64 {
    let v = |p: Point| [p[0] as f64, p[1] as f64, p[2] as f64];
    let (a, b, c, d) = (v(p0), v(p1), v(q0), v(q1));
    let dot = |x: [f64; 3], y: [f64; 3]| x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    let minus = |x: [f64; 3], y: [f64; 3]| [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
    let at = |o: [f64; 3], e: [f64; 3], t: f64| [o[0] + t * e[0], o[1] + t * e[1], o[2] + t * e[2]];
    let (u, w, r) = (minus(b, a), minus(d, c), minus(a, c));
    let (uu, ww, uw, ur, wr) = (dot(u, u), dot(w, w), dot(u, w), dot(u, r), dot(w, r));
    // The closest point of segment 2 to a point, and of segment 1 to one.
    let on2 = |x: [f64; 3]| {
        if ww > 0.0 {
            (dot(minus(x, c), w) / ww).clamp(0.0, 1.0)
        } else {
            0.0
        }
    };
    let on1 = |x: [f64; 3]| {
        if uu > 0.0 {
            (dot(minus(x, a), u) / uu).clamp(0.0, 1.0)
        } else {
            0.0
        }
    };
    let den = uu * ww - uw * uw;
    let s = if den > 1e-12 {
        ((uw * wr - ww * ur) / den).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let t = on2(at(a, u, s));
    let s = on1(at(c, w, t));
    let t = on2(at(a, u, s));
    let gap = minus(at(a, u, s), at(c, w, t));
    dot(gap, gap).sqrt()
}

/// The first pair of non-adjacent arms `(j, k)` (1-based) that may not touch and whose axes
/// in configuration `c` are closer than their radii and the gap, with their distance.
fn too_close(case: &Case, c: &[Point]) -> Option<(usize, usize, f64)> {
    let n = c.len() - 1;
    (0..n)
        .flat_map(|k| (0..k.saturating_sub(1)).map(move |j| (j, k)))
        .filter(|jk| !case.dropped.contains(jk))
        .map(|(j, k)| (j, k, segment_distance(c[j], c[j + 1], c[k], c[k + 1])))
        .find(|&(j, k, d)| d < case.radii[j] + case.radii[k] + case.gap - 1e-9)
        .map(|(j, k, d)| (j + 1, k + 1, d))
}

/// One round: the planner against the search, asserting what must hold.
fn round(tally: &mut Tally, seed: u64, r: usize, ranges: bool) {
    let mut rng = StdRng::seed_from_u64(seed ^ (r as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let case = draw_case(&mut rng, r, ranges);
    let (path, visited) = exhaustive(&case);
    let reach = path.is_some();
    let outcome = plan(&case, JOINT_BUDGET);
    let n = case.inst.shells.len();
    let tag = format!(
        "seed {seed} round {r}: grid {:?}, {n} arms, radii {:.2?}, gap {:.2}, dropped {:?}, \
         limits {:.2?}, start {:?}, goal {:?}",
        case.inst.grid.dims, case.radii, case.gap, case.dropped, case.limits, case.start, case.goal
    );
    tally.instances += 1;
    tally.feasible += reach as usize;
    let space = if case.inst.grid.ndim() == 2 {
        "planar"
    } else {
        "spatial"
    };
    let kind = tally
        .by_kind
        .entry(format!("{space}, {n} arms"))
        .or_default();
    kind.0 += reach as usize;
    kind.1 += matches!(outcome, Outcome::Walk(_)) as usize;
    match outcome {
        Outcome::NoPath => {
            assert!(
                !reach,
                "{tag}: obstacle-only no path, but the search finds an arm-apart path"
            );
            tally.no_path += 1;
        }
        Outcome::Walk(walk) => {
            assert!(reach, "{tag}: a walk where the search finds none");
            let arms = case.inst.arms();
            let checked = check_walk(&case.inst.grid, &arms, &case.start, &case.goal, &walk);
            assert_eq!(checked, Ok(()), "{tag}: not a valid walk");
            for (t, c) in walk.iter().enumerate() {
                assert!(valid(&case, c), "{tag}: step {t} {c:?} not arm-apart");
                if let Some((j, k, d)) = too_close(&case, c) {
                    panic!("{tag}: step {t} {c:?}: arms {j} and {k} {d:.3} apart");
                }
            }
            tally.found += 1;
        }
        Outcome::NoPathInRange => {
            assert!(
                !reach,
                "{tag}: no in-range path, but the search finds an arm-apart path"
            );
            tally.no_path_in_range += 1;
        }
        Outcome::Stuck(stuck) => {
            assert!(
                !(stuck.exhaustive && reach),
                "{tag}: the joint search says it searched every state, but the search finds an \
                 arm-apart path"
            );
            tally.proved += stuck.exhaustive as usize;
            let Some(path) = path else {
                tally.refused += 1;
                return;
            };
            let shells: Vec<usize> = case.inst.shells.iter().map(|s| s.len()).collect();
            let text = format!(
                "{tag}: shell sizes {shells:?}, visited {visited}, search's walk {} steps, \
                 stuck {stuck:?}",
                path.len() - 1
            );
            tally.misses.push((n, path.len(), text, path));
        }
    }
}

/// At least 500 random small instances: the arm-apart following never returns an invalid
/// walk, never a walk where the search finds none, never an obstacle-only "no path" where the
/// search finds an arm-apart path; the share of feasible instances it finds is printed with
/// the misses. Measured: see the floor below.
#[test]
fn follow_apart_agrees_with_exhaustive_search() {
    let mut tally = Tally::default();
    let seed = 16;
    for r in 0..1000 {
        round(&mut tally, seed, r, false);
    }
    let share = report(&tally);
    assert!(tally.instances >= 500);
    assert!(tally.feasible >= 100, "feasible {}", tally.feasible);
    // Measured (seed 16, 1000 rounds, 5-9 s): 935 feasible, 935 found (100%), the 3 refused
    // all proved by the joint search. Without the joint search (joint budget 0): 914 found
    // (97.8%; planar 3 arms 211 of 213, 4 arms 248 of 267, the misses' searches visiting 17
    // to 1038 configurations); 91.2% before the two-level fallback, 97.6% before the
    // backtracking. The target is 99%.
    assert!(share >= 0.99, "found {:.1}%", 100.0 * share);
    assert_eq!(
        tally.proved, tally.refused,
        "every refusal on these small chains is a proof"
    );
}

/// Joint ranges (issue 17): the same oracle with every joint but the base one limited, from
/// +-30 degrees to unlimited, the same bend test on both sides. What must hold holds as above;
/// where the following on the tower over points is stuck, the tower inside the ranges
/// ([`ranged`]) decides, as the planner does: its "no path" must be one where the search finds
/// no in-range arm-apart path, and its walk must pass the same checks. The share of in-range
/// arm-apart paths found is printed.
#[test]
fn follow_apart_with_joint_ranges_agrees_with_exhaustive_search() {
    let mut tally = Tally::default();
    let seed = 17;
    for r in 0..600 {
        round(&mut tally, seed, r, true);
    }
    let share = report(&tally);
    assert!(tally.instances >= 500);
    assert!(tally.feasible >= 100, "feasible {}", tally.feasible);
    assert!(
        tally.no_path_in_range >= 20,
        "{} decided by the ranges",
        tally.no_path_in_range
    );
    // Measured (seed 17, 600 rounds, 1.3 s): 506 with an in-range arm-apart path, 506 found
    // (100%; 499, 98.6%, without the joint search; 94.9% before the tower inside the
    // ranges); 65 where the obstacles allow a path and the ranges do not, all proved (exit 3;
    // before, exit 4), and 7 with an in-range path but no arm-apart one, all 7 proved by the
    // joint search.
    assert!(share >= 0.99, "found {:.1}%", 100.0 * share);
    assert_eq!(
        tally.proved, tally.refused,
        "every refusal on these small chains is a proof"
    );
}

/// Print the tally (share, kinds, misses, the smallest miss's walk) and return the share.
fn report(tally: &Tally) -> f64 {
    let share = tally.found as f64 / tally.feasible.max(1) as f64;
    println!(
        "instances {}, obstacle-only no path {}, no in-range path {}, arm-apart feasible {}, \
         found {} ({:.1}%), refused rightly {} ({} proved by the joint search), misses {}",
        tally.instances,
        tally.no_path,
        tally.no_path_in_range,
        tally.feasible,
        tally.found,
        100.0 * share,
        tally.refused,
        tally.proved,
        tally.misses.len()
    );
    for (kind, (feasible, found)) in &tally.by_kind {
        println!("{kind}: found {found} of {feasible}");
    }
    for (_, _, text, _) in &tally.misses {
        println!("miss: {text}");
    }
    if let Some((_, _, text, path)) = tally.misses.iter().min_by_key(|m| (m.0, m.1)) {
        println!("smallest miss: {text}\nthe search's walk:");
        for c in path {
            println!("  {c:?}");
        }
    }
    share
}

/// The backtracking of `follow_levels` (a regression guard): seed 16, round 910 is an
/// instance where the walk of the arms below leaves arm 4 no way, with arms 3 and 4 walking
/// again together too, until the arms below walk again off the nodes where it got stuck.
/// Without the backtracking the following refuses it (exit 4; checked with `BACKTRACKS` set
/// to 0); with it, it returns a walk, valid and arm-apart at every step.
#[test]
fn backtracking_finds_the_walk_where_the_arm_below_must_walk_again() {
    let (seed, r) = (16u64, 910usize);
    let case = drawn(seed, r);
    assert_eq!(
        case.inst.shells.len(),
        4,
        "the instance drawn is the 4-arm one"
    );
    assert!(
        exhaustive(&case).0.is_some(),
        "the search finds an arm-apart path"
    );
    // Without the joint search: the backtracking alone finds it.
    let Outcome::Walk(walk) = plan(&case, 0) else {
        panic!("no walk found");
    };
    assert_walk_apart(&case, &walk);
}

/// The joint search (a regression guard): seed 16, round 326 is a 3-arm instance where the
/// level-by-level following gives up (arm 3 blocked by arm 1, with backtracking), so without
/// the joint search it is stuck; with it, it returns a walk, valid and arm-apart at every step.
#[test]
fn the_joint_search_finds_the_walk_the_levelwise_following_misses() {
    let (seed, r) = (16u64, 326usize);
    let case = drawn(seed, r);
    assert!(
        exhaustive(&case).0.is_some(),
        "the search finds an arm-apart path"
    );
    let Outcome::Stuck(stuck) = plan(&case, 0) else {
        panic!("the levelwise following alone finds it: the guard no longer guards");
    };
    assert!(!stuck.exhaustive, "no joint search, no proof");
    let Outcome::Walk(walk) = plan(&case, JOINT_BUDGET) else {
        panic!("the joint search finds no walk");
    };
    assert_walk_apart(&case, &walk);
}

/// The case of round `r` of `seed`, without ranges, as [`round`] draws it.
fn drawn(seed: u64, r: usize) -> Case {
    let mut rng = StdRng::seed_from_u64(seed ^ (r as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    draw_case(&mut rng, r, false)
}

/// `walk` is a valid walk from the case's start to its goal, arm-apart at every step.
fn assert_walk_apart(case: &Case, walk: &[Vec<Point>]) {
    let arms = case.inst.arms();
    assert_eq!(
        check_walk(&case.inst.grid, &arms, &case.start, &case.goal, walk),
        Ok(())
    );
    for c in walk {
        assert!(valid(case, c) && too_close(case, c).is_none(), "{c:?}");
    }
}

/// A joint search cut short is no proof: the first instance of seed 16 that the full search
/// refuses with a proof, followed again with a joint budget of 50 states (and so 500 tests,
/// which run out first: without the test limit's flag this fails), is refused without one.
#[test]
fn a_joint_search_cut_short_claims_no_proof() {
    let mut proofs = 0;
    for r in 0..1000 {
        if proofs > 0 {
            break;
        }
        let case = drawn(16, r);
        let Outcome::Stuck(full) = plan(&case, JOINT_BUDGET) else {
            continue;
        };
        if !full.exhaustive {
            continue;
        }
        proofs += 1;
        let Outcome::Stuck(short) = plan(&case, 50) else {
            panic!("round {r}: a walk where the full search proved none");
        };
        assert!(!short.exhaustive, "round {r}: cut short, yet a proof");
    }
    assert!(proofs > 0, "no proved refusal in the rounds looked at");
}
