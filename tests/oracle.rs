//! Oracle agreement (DESIGN §3): on random small instances, BFA's verdict equals exhaustive
//! breadth-first search over the discrete configuration graph, and every BFA path is a valid
//! walk in that graph. Seeded, reproducible.

use std::collections::{HashMap, VecDeque};

use bfa::clearance::{AttitudeTable, Obstacles, distance_field};
use bfa::grid::{Grid, Point, Shell, add, sub};
use bfa::planner::{Verdict, check_walk, solve};
use bfa::scene::{Obstacle, Shape};
use bfa::tower::ArmSpace;
use nalgebra::{Isometry3, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

struct Instance {
    grid: Grid,
    shells: Vec<Shell>,
    tables: Vec<AttitudeTable>,
    start: Vec<Point>,
    goal: Vec<Point>,
}

impl Instance {
    fn arms(&self) -> Vec<ArmSpace<'_>> {
        self.shells
            .iter()
            .zip(&self.tables)
            .map(|(shell, table)| ArmSpace { shell, table })
            .collect()
    }
}

fn random_config(rng: &mut StdRng, inst: &Instance, base: Point) -> Option<Vec<Point>> {
    let mut c = vec![base];
    for (shell, table) in inst.shells.iter().zip(&inst.tables) {
        let x = *c.last().unwrap();
        let xi = inst.grid.index(x);
        let ok: Vec<usize> = (0..shell.len()).filter(|&k| table.clear(xi, k)).collect();
        if ok.is_empty() {
            return None;
        }
        c.push(add(x, shell.offsets[ok[rng.random_range(0..ok.len())]]));
    }
    Some(c)
}

fn random_instance(rng: &mut StdRng, spatial: bool) -> Option<Instance> {
    let cell = 1.0;
    let dims = if spatial {
        [
            rng.random_range(4..=5),
            rng.random_range(4..=5),
            rng.random_range(3..=5),
        ]
    } else {
        [rng.random_range(6..=9), rng.random_range(6..=9), 1]
    };
    let grid = Grid {
        origin: Vector3::zeros(),
        cell,
        dims,
    };
    let ndim = grid.ndim();
    let narms = if spatial {
        rng.random_range(1..=3)
    } else {
        rng.random_range(1..=4)
    };
    let max_len = if narms == 4 {
        1.5
    } else if spatial {
        2.2
    } else {
        3.2
    };
    let mut obstacles = Vec::new();
    let mut wall_x = None;
    if rng.random_bool(0.6) {
        // A wall across the grid at x = wx with a window of random size (possibly none) at a
        // random place: splits the workspace often, so both verdicts are well represented.
        let wx = rng.random_range(1.5..dims[0] as f64 - 1.5);
        wall_x = Some(wx);
        let thick = rng.random_range(0.1..2.0);
        let gap = if rng.random_bool(0.2) {
            0.0
        } else {
            rng.random_range(0.3..2.0)
        };
        let gy = rng.random_range(0.0..dims[1] as f64);
        let (zlo, zhi) = (-1.0, dims[2] as f64 + 1.0);
        let (zc, zh) = ((zlo + zhi) / 2.0, (zhi - zlo) / 2.0);
        let ylo = -1.0;
        let yhi = dims[1] as f64 + 1.0;
        if rng.random_bool(0.5) {
            // A back wall behind a shallow cavity (a "mail slot"): arms lying flat in the
            // cavity are clear but cannot be reached through the window.
            let depth = rng.random_range(0.8..1.8);
            let bx = wx + thick / 2.0 + depth + 0.25;
            obstacles.push(Obstacle {
                name: "back_wall".into(),
                shape: Shape::Box {
                    half: Vector3::new(0.25, (yhi - ylo) / 2.0, zh),
                },
                pose: Isometry3::translation(bx, (ylo + yhi) / 2.0, zc),
            });
        }
        for (name, a, b) in [
            ("wall_lo", ylo, gy - gap / 2.0),
            ("wall_hi", gy + gap / 2.0, yhi),
        ] {
            if b > a {
                obstacles.push(Obstacle {
                    name: name.into(),
                    shape: Shape::Box {
                        half: Vector3::new(thick / 2.0, (b - a) / 2.0, zh),
                    },
                    pose: Isometry3::translation(wx, (a + b) / 2.0, zc),
                });
            }
        }
    }
    let clutter = if rng.random_bool(0.5) { 3..=9 } else { 0..=3 };
    for i in 0..rng.random_range(clutter) {
        let c = Vector3::new(
            rng.random_range(0.0..dims[0] as f64),
            rng.random_range(0.0..dims[1] as f64),
            if spatial {
                rng.random_range(0.0..dims[2] as f64)
            } else {
                0.0
            },
        );
        let half = Vector3::new(
            rng.random_range(0.15..1.0),
            rng.random_range(0.15..1.0),
            if spatial {
                rng.random_range(0.2..1.2)
            } else {
                1.0
            },
        );
        obstacles.push(Obstacle {
            name: format!("box{i}"),
            shape: Shape::Box { half },
            pose: Isometry3::translation(c.x, c.y, c.z),
        });
    }
    let obs = Obstacles::new(&obstacles);
    let field = distance_field(&grid, &obs);
    let mut shells = Vec::new();
    let mut tables = Vec::new();
    for _ in 0..narms {
        let len = rng.random_range(1.0..max_len);
        let shell = Shell::new(len, cell, 0.5, ndim);
        if shell.is_empty() {
            return None;
        }
        let radius = rng.random_range(0.05..0.3);
        tables.push(AttitudeTable::build(&grid, &shell, radius, &obs, &field));
        shells.push(shell);
    }
    let mut inst = Instance {
        grid,
        shells,
        tables,
        start: Vec::new(),
        goal: Vec::new(),
    };
    let base = [
        rng.random_range(0..dims[0]),
        rng.random_range(0..dims[1]),
        rng.random_range(0..dims[2]),
    ];
    if obs.point_distance(&inst.grid.world(base)) <= 0.3 {
        return None;
    }
    // Many candidates; when there is a wall, prefer start and goal tips on different sides
    // (through the window, or not at all), which makes infeasible instances common.
    let cands: Vec<Vec<Point>> = (0..40)
        .filter_map(|_| random_config(rng, &inst, base))
        .collect();
    if cands.is_empty() {
        return None;
    }
    let side = |c: &Vec<Point>| wall_x.map(|w| (c.last().unwrap()[0] as f64) < w);
    inst.start = cands[rng.random_range(0..cands.len())].clone();
    let other: Vec<&Vec<Point>> = cands
        .iter()
        .filter(|c| side(c) != side(&inst.start))
        .collect();
    inst.goal = if !other.is_empty() && rng.random_bool(0.6) {
        other[rng.random_range(0..other.len())].clone()
    } else {
        cands[rng.random_range(0..cands.len())].clone()
    };
    Some(inst)
}

/// Exhaustive breadth-first search over configurations (joints 1..N), moves as in DESIGN §2.
fn exhaustive(inst: &Instance) -> bool {
    let g = &inst.grid;
    let nbr: Vec<Point> = {
        let mut v = g.neighbour_offsets();
        v.push([0, 0, 0]);
        v
    };
    let key = |c: &[Point]| c.iter().map(|p| g.index(*p) as u32).collect::<Vec<u32>>();
    let mut seen: HashMap<Vec<u32>, ()> = HashMap::new();
    let mut queue = VecDeque::new();
    seen.insert(key(&inst.start), ());
    queue.push_back(inst.start.clone());
    let target = key(&inst.goal);
    while let Some(c) = queue.pop_front() {
        if key(&c) == target {
            return true;
        }
        // Depth-first over joints: joint k moves to an equal or adjacent point forming a clear
        // attitude with the new joint k-1.
        let mut next = vec![c[0]];
        fn rec(
            inst: &Instance,
            nbr: &[Point],
            c: &[Point],
            next: &mut Vec<Point>,
            out: &mut Vec<Vec<Point>>,
        ) {
            let k = next.len();
            if k == c.len() {
                out.push(next.clone());
                return;
            }
            for e in nbr {
                let q = add(c[k], *e);
                if !inst.grid.contains(q) {
                    continue;
                }
                let prev = next[k - 1];
                let Some(di) = inst.shells[k - 1].find(sub(q, prev)) else {
                    continue;
                };
                if !inst.tables[k - 1].clear(inst.grid.index(prev), di) {
                    continue;
                }
                next.push(q);
                rec(inst, nbr, c, next, out);
                next.pop();
            }
        }
        let mut out = Vec::new();
        rec(inst, &nbr, &c, &mut next, &mut out);
        for n in out {
            let kk = key(&n);
            if let std::collections::hash_map::Entry::Vacant(e) = seen.entry(kk) {
                e.insert(());
                queue.push_back(n);
            }
        }
    }
    false
}

/// Check instances until `want_feasible` feasible and `want_infeasible` infeasible ones have
/// been seen (every instance generated is checked, surplus ones too). Returns the counts.
fn run(seed: u64, want_feasible: usize, want_infeasible: usize, spatial: bool) -> (usize, usize) {
    let mut rng = StdRng::seed_from_u64(seed);
    let (mut feasible, mut infeasible) = (0, 0);
    let mut done = 0;
    while feasible < want_feasible || infeasible < want_infeasible {
        assert!(
            done < 20_000,
            "generator too lopsided: {feasible} feasible, {infeasible} infeasible"
        );
        let Some(inst) = random_instance(&mut rng, spatial) else {
            continue;
        };
        done += 1;
        let truth = exhaustive(&inst);
        let (verdict, _) = solve(&inst.grid, inst.arms(), &inst.start, &inst.goal, |_| {});
        match verdict {
            Verdict::Path(path) => {
                assert!(
                    truth,
                    "instance {done} (seed {seed}): BFA found a path, exhaustive search none"
                );
                check_walk(&inst.grid, &inst.arms(), &inst.start, &inst.goal, &path)
                    .unwrap_or_else(|e| panic!("instance {done} (seed {seed}): invalid walk: {e}"));
                feasible += 1;
            }
            Verdict::NoPath(reason) => {
                assert!(
                    !truth,
                    "instance {done} (seed {seed}): BFA says no path ({reason:?}), exhaustive search found one"
                );
                infeasible += 1;
            }
        }
    }
    (feasible, infeasible)
}

#[test]
fn bfa_verdict_matches_exhaustive_search_on_random_planar_instances() {
    let (f, i) = run(0x5eed_0001, 200, 100, false);
    eprintln!(
        "planar oracle: {} instances, {f} feasible, {i} infeasible",
        f + i
    );
    assert!(f + i >= 350);
}

#[test]
fn bfa_verdict_matches_exhaustive_search_on_random_spatial_instances() {
    let (f, i) = run(0x5eed_0002, 100, 50, true);
    eprintln!(
        "spatial oracle: {} instances, {f} feasible, {i} infeasible",
        f + i
    );
    assert!(f + i >= 150);
}
