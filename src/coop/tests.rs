//! Tests of cooperative BFA (the parent module's).

use super::product::{Avoid, Relax};
use super::*;
use crate::tower::testkit::{free_arms, free_space, spaces};

/// Two one-arm manipulators (length 2 cells) with bases 4 cells apart hold one point: the
/// tips meet only near the middle column, and the point must pass (4, 2) to get from
/// (4, 1) to (4, 3).
fn two_rings(forbid_middle: bool) -> CoopVerdict {
    two_rings_with(forbid_middle, |grid, members, poses| {
        solve(grid, members, poses, u64::MAX, || {}).unwrap().0
    })
}

/// The problem of [`two_rings`], handed to `f` (grid, members, poses).
pub(super) fn two_rings_with<R>(
    forbid_middle: bool,
    f: impl FnOnce(&Grid, Vec<Member<'_>>, &PoseSpace<'_>) -> R,
) -> R {
    let grid = free_space([9, 5, 1]);
    let (shells, tables) = free_arms(&grid, &[2.0]);
    let member = |base: Point, start: Point, goal: Point| Member {
        arms: spaces(&shells, &tables),
        start: vec![base, start],
        goal: vec![base, goal],
        bends: None,
    };
    let members = vec![
        member([2, 2, 0], [4, 1, 0], [4, 3, 0]),
        member([6, 2, 0], [4, 1, 0], [4, 3, 0]),
    ];
    let clear = move |w: Pose| !(forbid_middle && w.point == [4, 2, 0]);
    let poses = PoseSpace {
        orientations: 1,
        cyclic: false,
        grasp: vec![vec![[0, 0, 0]; 2]],
        clear: &clear,
        start: Pose {
            point: [4, 1, 0],
            orientation: 0,
        },
        goal: Pose {
            point: [4, 3, 0],
            orientation: 0,
        },
    };
    f(&grid, members, &poses)
}

/// A product search that may see fewer nodes than it needs says it was cut short (what
/// [`solve_following`] turns into [`BuildError::ProductTooLarge`]), never a plain "not
/// found"; with room, it finds the goal.
#[test]
fn a_product_search_over_its_node_limit_says_so() {
    two_rings_product(false, |product, (start, goal)| {
        let search = |p: &Product| p.search(start, goal, (Relax::None, &Avoid::new()), usize::MAX);
        let (parent, found, capped) = search(product);
        assert!(found && !capped);
        product.max_seen = parent.len() - 2;
        let (_, found, capped) = search(product);
        assert!(!found && capped, "cut short, and says so");
    });
}

/// A state's successors read from the lists a product keeps (where an earlier search
/// expanded it) are those a fresh expansion makes, in the same order, with every pose a
/// search avoids left out; and the lists stay within their share of the node limit.
#[test]
fn kept_successor_lists_are_the_fresh_ones() {
    two_rings_product(false, |product, (start, goal)| {
        product.max_seen = 1 << 20;
        let (parent, found, _) =
            product.search(start, goal, (Relax::None, &Avoid::new()), usize::MAX);
        assert!(found);
        let mut states: Vec<product::State> = parent.keys().map(|k| k.state()).collect();
        states.sort_unstable();
        let mut opts = vec![Vec::new(); product.towers.len()];
        let (mut fresh, mut kept) = (Vec::new(), Vec::new());
        let mut left_out = 0;
        for (i, &s) in states.iter().enumerate() {
            let mut all = Vec::new();
            product.successors(s, (Relax::None, &Avoid::new()), &mut all, &mut opts);
            // Every other state: the pose of one of its successors avoided, and one that
            // holds none.
            let mut avoid = Avoid::new();
            if i % 2 == 0 && !all.is_empty() {
                avoid.poses.insert(product.field(all[all.len() / 2], 0));
                avoid.poses.insert(product.field(s, 0));
            }
            fresh.clear();
            product.successors(s, (Relax::None, &avoid), &mut fresh, &mut opts);
            for _ in 0..2 {
                kept.clear();
                product.successors_of(s, &avoid, &mut kept, &mut opts);
                assert_eq!(kept, fresh, "state {s:x}");
            }
            left_out += all.len() - fresh.len();
        }
        assert!(left_out > 0, "some avoided pose held successors");
        assert!(product.kept_states() <= product.max_seen / 8);
        assert!(product.kept_states() > 0);
    });
}

/// The product graph of [`two_rings`] and its start and goal states, handed to `f`.
fn two_rings_product<R>(
    forbid_middle: bool,
    f: impl FnOnce(&mut Product, (product::State, product::State)) -> R,
) -> R {
    two_rings_with(forbid_middle, |grid, members, poses| {
        let mut figures = CoopFigures::default();
        let goals: Vec<Vec<Point>> = members.iter().map(|m| m.goal.clone()).collect();
        let towers = build_towers(grid, members, u64::MAX, &mut figures, || {})
            .unwrap()
            .unwrap();
        let chains = map_goals(&towers, &goals, poses).unwrap();
        let mut product = Product::new(grid, &towers, poses).unwrap();
        let top = |c: &[u32]| *c.last().unwrap();
        let start_nodes: Vec<u32> = towers.iter().map(|t| top(&t.start_nodes)).collect();
        let goal_nodes: Vec<u32> = chains.iter().map(|c| top(c)).collect();
        let start = product.state(poses.start, &start_nodes);
        let goal = product.state(poses.goal, &goal_nodes);
        f(&mut product, (start, goal))
    })
}

/// The roomy walk searched beside the first search is the walk the roomy search finds
/// on its own, kept only with two threads and only where the first search found a path.
#[test]
fn the_roomy_walk_searched_beside_the_first_is_the_one_it_finds_alone() {
    for forbid_middle in [false, true] {
        two_rings_product(forbid_middle, |product, ends| {
            let product = &*product;
            let cap = 1000;
            let pool = |n| {
                rayon::ThreadPoolBuilder::new()
                    .num_threads(n)
                    .build()
                    .unwrap()
            };
            let ((_, found, _), beside) =
                pool(2).install(|| follower::first_search(product, ends, Some(cap)));
            assert_eq!(found, !forbid_middle);
            let (seen, alone_found, _) = product.search_within(
                ends.0,
                ends.1,
                (Relax::None, &Avoid::roomy()),
                (cap, product.max_seen / 2),
            );
            match beside {
                Some(s) => {
                    assert!(found && alone_found);
                    assert_eq!((s.cap, s.max_seen), (cap, product.max_seen / 2));
                    assert_eq!(s.walk, Some(product.walk(&seen, ends.0, ends.1)));
                }
                None => assert!(!found, "kept wherever the first search found a path"),
            }
            let (_, one) = pool(1).install(|| follower::first_search(product, ends, Some(cap)));
            assert!(
                one.is_none(),
                "one thread: the roomy search waits for its turn"
            );
        });
    }
}

#[test]
fn the_held_point_passes_the_middle() {
    let CoopVerdict::Path(steps) = two_rings(false) else {
        panic!("expected a path");
    };
    assert!(steps.iter().any(|s| s.pose.point == [4, 2, 0]));
    for s in &steps {
        assert_eq!(s.joints[0][1], s.joints[1][1], "both tips on the point");
    }
}

/// With the middle forbidden to the work-piece, each part alone is to blame: without the
/// work-piece's restriction the point passes the middle, and without either manipulator
/// the point could go round the other's ring.
#[test]
fn a_blocked_middle_is_blamed_on_every_part_that_alone_would_free_it() {
    match two_rings(true) {
        CoopVerdict::NoPath(CoopNoPath::Disconnected { blockers, .. }) => {
            assert_eq!(
                blockers,
                vec![
                    Blocker::Manipulator(0),
                    Blocker::Manipulator(1),
                    Blocker::Workpiece
                ]
            );
        }
        other => panic!("expected a disconnection, got {other:?}"),
    }
}

#[test]
fn check_walk_accepts_the_path_and_names_a_tip_off_its_grasp_point() {
    two_rings_with(false, |grid, members, poses| {
        let again = members.clone();
        let CoopVerdict::Path(mut steps) = solve(grid, members, poses, u64::MAX, || {}).unwrap().0
        else {
            panic!("expected a path");
        };
        assert_eq!(check_walk(grid, &again, poses, &steps), Ok(()));
        assert_eq!(
            check_walk(grid, &again, poses, &[]),
            Err(CoopWalkError::Empty)
        );
        let t = steps.len() / 2;
        steps[t].pose.point[0] += 1;
        let e = check_walk(grid, &again, poses, &steps).unwrap_err();
        assert_eq!(
            e,
            CoopWalkError::TipOffGrasp {
                step: t,
                manipulator: 0
            }
        );
        assert_eq!(
            e.to_string(),
            format!("step {t}: tip of manipulator 0 off its grasp point")
        );
    });
}

/// The messages read as the `String` errors they replaced did.
#[test]
fn coop_walk_error_messages_are_unchanged() {
    use CoopWalkError as E;
    let (step, manipulator) = (3, 1);
    let cases = [
        (
            E::PoseEnds,
            "path does not run from the start pose to the goal pose",
        ),
        (
            E::NotAtStart { manipulator },
            "first step of manipulator 1 is not its start",
        ),
        (
            E::NotAtGoal { manipulator },
            "last step of manipulator 1 is not its goal",
        ),
        (
            E::WorkpieceNotClear { step },
            "step 3: work-piece not clear",
        ),
        (E::PoseJumps { step }, "step 3: the work-piece pose jumps"),
        (
            E::BaseMoved { step, manipulator },
            "step 3: base of manipulator 1 moved",
        ),
        (
            E::OffGrid {
                step,
                manipulator,
                joint: 2,
            },
            "step 3: manipulator 1 joint 2 off grid",
        ),
        (
            E::NotInShell {
                step,
                manipulator,
                arm: 2,
            },
            "step 3: manipulator 1 arm 2 not in its shell",
        ),
        (
            E::NotClear {
                step,
                manipulator,
                arm: 2,
            },
            "step 3: manipulator 1 arm 2 not clear",
        ),
        (
            E::Jump {
                step,
                manipulator,
                joint: 0,
            },
            "step 3: manipulator 1 joint 0 jumps",
        ),
    ];
    for (e, text) in cases {
        assert_eq!(e.to_string(), text);
    }
}
