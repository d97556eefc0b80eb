//! Shortening and timing (`bfa plan`'s last stage): shorter plans that keep every guarantee
//! of the grid walk they come from, checked here by a sampler of its own, denser than the
//! planner's, on the continuous motion.

use bfa::apart::axis_distance;
use bfa::clearance::{Obstacles, to_parry};
use bfa::continuous::{forward, free_joint_pose, interpolate_qpos, reach};
use bfa::planfile::PlanFile;
use bfa::scene::Scene;
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::query;
use parry3d_f64::shape::Segment;

use crate::common::{bfa_text, root};

/// Plan `model_file` (relative to the repository) with `extra` flags; the plan.
fn plan_of(model_file: &str, extra: &[&str]) -> PlanFile {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.json").display().to_string();
    let m = root().join(model_file).display().to_string();
    let mut args = vec!["plan", &m, "--out", &out, "--quiet"];
    args.extend(extra);
    let (code, _, err) = bfa_text(&args);
    assert_eq!(code, 0, "{model_file} {extra:?}: {err}");
    serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap()
}

/// The least obstacle clearance and the least gap between two arms MuJoCo lets collide, over
/// the straight motions between consecutive configurations of `qs`, each sampled at 200
/// points.
fn least_gaps(scene: &Scene, qs: &[Vec<f64>]) -> (f64, f64) {
    let obstacles = Obstacles::new(&scene.obstacles);
    let owner: Vec<(usize, usize)> = (scene.manipulators.iter().enumerate())
        .flat_map(|(mi, m)| (0..m.arms.len()).map(move |k| (mi, k)))
        .collect();
    let (mut obstacle, mut arms) = (f64::INFINITY, f64::INFINITY);
    for w in qs.windows(2) {
        for s in 0..=200 {
            let q = interpolate_qpos(
                &scene.manipulators,
                scene.workpiece.as_ref(),
                &w[0],
                &w[1],
                s as f64 / 200.0,
            );
            let pts: Vec<_> = scene
                .manipulators
                .iter()
                .map(|m| forward(m, &q).0)
                .collect();
            for (mi, m) in scene.manipulators.iter().enumerate() {
                for (k, arm) in m.arms.iter().enumerate() {
                    for i in 0..scene.obstacles.len() {
                        let d = obstacles.capsule_signed_distance(
                            &pts[mi][k],
                            &pts[mi][k + 1],
                            arm.radius,
                            i,
                        );
                        obstacle = obstacle.min(d);
                    }
                }
            }
            for &(a, b) in &scene.arm_contacts.pairs {
                let ((ma, ka), (mb, kb)) = (owner[a], owner[b]);
                let (pa, pb) = (&pts[ma], &pts[mb]);
                let d = axis_distance(&pa[ka], &pa[ka + 1], &pb[kb], &pb[kb + 1])
                    - scene.manipulators[ma].arms[ka].radius
                    - scene.manipulators[mb].arms[kb].radius;
                arms = arms.min(d);
            }
        }
    }
    (obstacle, arms)
}

fn qpos(p: &PlanFile) -> Vec<Vec<f64>> {
    p.steps.iter().map(|s| s.qpos.clone()).collect()
}

/// Where the straight line from start to goal passes through an obstacle (fig. 2) or through
/// the other manipulator (crossing reaches), the shortened plan does not take it: it is
/// shorter than the grid walk, and along it, sampled densely, no arm comes nearer an obstacle
/// than the planner's margin or than the grid walk itself came, and no two arms nearer than
/// the arm-arm margin or than the grid walk came.
#[test]
fn shortcuts_never_pass_through_an_obstacle_or_another_arm() {
    for (file, blocked_by_arms) in [
        ("models/fig2_2arms.xml", false),
        ("models/fig6_corridor_18arms_gap40.xml", false),
        ("validation/models/crossing_manipulators.xml", true),
    ] {
        let loaded = bfa::mjcf::load(&root().join(file)).unwrap();
        let scene = loaded.scene;
        let short = plan_of(file, &[]);
        let grid = plan_of(file, &["--no-shorten"]);
        let fig = short.figures.shortening.as_ref().expect("figures");
        assert!(fig.shortened);
        assert!(
            fig.length_after < 0.95 * fig.length_before,
            "{file}: {} -> {} rad",
            fig.length_before,
            fig.length_after
        );
        // The straight line is there to be taken, and it collides.
        let line = [scene.start_qpos.clone(), scene.goal_qpos.clone()];
        let (o, a) = least_gaps(&scene, &line);
        if blocked_by_arms {
            assert!(
                a < 0.0,
                "{file}: the straight line keeps the arms apart ({a})"
            );
        } else {
            assert!(o < 0.0, "{file}: the straight line is clear ({o})");
        }
        let arm_margin = bfa::plan::default_arm_margin(&scene);
        let (go, ga) = least_gaps(&scene, &qpos(&grid));
        let (so, sa) = least_gaps(&scene, &qpos(&short));
        // 1e-4 m: what the planner's own sampling may miss between its checks.
        assert!(
            so >= go.min(short.margin) - 1e-4,
            "{file}: obstacle clearance {so} (grid walk {go}, margin {})",
            short.margin
        );
        assert!(
            sa >= ga.min(arm_margin) - 1e-4,
            "{file}: arm gap {sa} (grid walk {ga}, margin {arm_margin})"
        );
        let (first, last) = (&short.steps[0], &short.steps[short.steps.len() - 1]);
        assert_eq!(
            first.qpos, grid.steps[0].qpos,
            "{file}: starts at the start"
        );
        assert_eq!(
            last.qpos,
            grid.steps[grid.steps.len() - 1].qpos,
            "{file}: ends at the goal"
        );
    }
}

/// A manipulator under a locus constraint keeps its motion (no shortcut may break its
/// constraint): the steps are the grid walk's own.
#[test]
fn constrained_manipulators_keep_their_motion() {
    let file = "models/constraint_tip_locus.xml";
    let short = plan_of(file, &[]);
    let grid = plan_of(file, &["--no-shorten"]);
    assert_eq!(qpos(&short), qpos(&grid), "{file}");
}

/// The work-piece's pose in qpos `q`.
fn wp_iso(scene: &Scene, q: &[f64]) -> Isometry3<f64> {
    free_joint_pose(q, scene.workpiece.as_ref().unwrap().qpos_adr)
}

/// The least clearance of the work-piece from the obstacles, and the least gap between it and
/// an arm that may touch it (not a holding top arm), over the straight motions between
/// consecutive configurations of `qs`, each sampled at 100 points.
fn work_piece_gaps(scene: &Scene, qs: &[Vec<f64>]) -> (f64, f64) {
    let wp = scene.workpiece.as_ref().unwrap();
    let obstacles = Obstacles::new(&scene.obstacles);
    let (mut obstacle, mut arms) = (f64::INFINITY, f64::INFINITY);
    for w in qs.windows(2) {
        for s in 0..=100 {
            let q = interpolate_qpos(
                &scene.manipulators,
                Some(wp),
                &w[0],
                &w[1],
                s as f64 / 100.0,
            );
            let iso = wp_iso(scene, &q);
            for g in &wp.geoms {
                for (_, d) in obstacles.shape_signed_distances(&g.shape, &(iso * g.local), 1.0) {
                    obstacle = obstacle.min(d);
                }
            }
            for (mi, m) in scene.manipulators.iter().enumerate() {
                let pts = forward(m, &q).0;
                for (k, arm) in m.arms.iter().enumerate() {
                    let top =
                        k + 1 == m.arms.len() && wp.grasps.iter().any(|g| g.manipulator == mi);
                    for (gi, g) in wp.geoms.iter().enumerate() {
                        if top
                            || !scene
                                .arm_contacts
                                .may_touch_workpiece(scene.arm_index(mi, k), gi)
                        {
                            continue;
                        }
                        let (shape, pose) = to_parry(&g.shape, &(iso * g.local));
                        let axis = Segment::new(Point3::from(pts[k]), Point3::from(pts[k + 1]));
                        let d =
                            query::distance(&Isometry3::identity(), &axis, &pose, &*shape).unwrap();
                        arms = arms.min(d - arm.radius);
                    }
                }
            }
        }
    }
    (obstacle, arms)
}

/// A held group's plan is shortened too, and keeps what the grid walk kept: at every step
/// every holder's tip on its grasp (1e-6 m, computed here from the joints), and along the
/// motion the arms and the work-piece at least the planner's margin (or as far as the grid
/// walk came) from the obstacles, the arms apart, and the work-piece clear of the arms that
/// may touch it. The straight line from start to goal carries the work-piece or an arm
/// through the wall, or the arms through each other (fig. 10, fig. 11), or the work-piece
/// alone through a post that no arm comes near (`held_bar_post`): the shortcuts did not take
/// it.
#[test]
fn held_shortcuts_keep_the_chains_closed_and_everything_clear() {
    for file in [
        "models/fig10_bar_gap.xml",
        "models/fig11_plate.xml",
        "models/held_bar_post.xml",
    ] {
        let scene = bfa::mjcf::load(&root().join(file)).unwrap().scene;
        let wp = scene.workpiece.as_ref().unwrap();
        let short = plan_of(file, &[]);
        let grid = plan_of(file, &["--no-shorten"]);
        let fig = short.figures.shortening.as_ref().expect("figures");
        assert!(
            fig.length_after < 0.8 * fig.length_before,
            "{file}: {} -> {} rad",
            fig.length_before,
            fig.length_after
        );
        // The straight line is there to be taken, and it collides.
        let line = [scene.start_qpos.clone(), scene.goal_qpos.clone()];
        let ((o, a), (wo, wa)) = (least_gaps(&scene, &line), work_piece_gaps(&scene, &line));
        assert!(
            o.min(a).min(wo).min(wa) < 0.0,
            "{file}: the straight line is clear ({o}, {a}, {wo}, {wa})"
        );
        for (t, q) in qpos(&short).iter().enumerate() {
            let iso = wp_iso(&scene, q);
            for g in &wp.grasps {
                let tip = *forward(&scene.manipulators[g.manipulator], q)
                    .0
                    .last()
                    .unwrap();
                let grasp = (iso * Point3::from(g.local)).coords;
                assert!(
                    (tip - grasp).norm() <= 1e-6,
                    "{file}: step {t}: tip {tip} vs grasp {grasp}"
                );
            }
        }
        let arm_margin = bfa::plan::default_arm_margin(&scene);
        let (go, ga) = least_gaps(&scene, &qpos(&grid));
        let (so, sa) = least_gaps(&scene, &qpos(&short));
        assert!(
            so >= go.min(short.margin) - 1e-4,
            "{file}: arm clearance {so} (grid walk {go})"
        );
        assert!(
            sa >= ga.min(arm_margin) - 1e-4,
            "{file}: arm gap {sa} (grid walk {ga})"
        );
        let (gwo, gwa) = work_piece_gaps(&scene, &qpos(&grid));
        let (swo, swa) = work_piece_gaps(&scene, &qpos(&short));
        assert!(
            swo >= gwo.min(short.margin) - 1e-4,
            "{file}: work-piece clearance {swo} (grid walk {gwo})"
        );
        assert!(
            swa >= gwa.min(arm_margin) - 1e-4,
            "{file}: work-piece to arm {swa} (grid walk {gwa})"
        );
        assert_eq!(
            short.steps[0].qpos, grid.steps[0].qpos,
            "{file}: starts at the start"
        );
        assert_eq!(
            short.steps.last().unwrap().qpos,
            grid.steps.last().unwrap().qpos,
            "{file}: ends at the goal"
        );
    }
}

/// Closing a chain in joint space: a tip moved a centimetre is put back on its point by a
/// small joint change, exactly; a point out of reach is not reached.
#[test]
fn reach_closes_a_chain_by_a_small_change() {
    let scene = bfa::mjcf::load(&root().join("models/fig10_bar_gap.xml"))
        .unwrap()
        .scene;
    let m = &scene.manipulators[0];
    let q0 = scene.start_qpos.clone();
    let tip = *forward(m, &q0).0.last().unwrap();
    let target = tip + Vector3::new(0.01, -0.01, 0.0);
    let mut q = q0.clone();
    let left = reach(m, &mut q, &target);
    assert!(left <= 1e-9, "left {left}");
    assert!((forward(m, &q).0.last().unwrap() - target).norm() <= 1e-9);
    let turned = (m.arms.iter())
        .map(|a| (q[a.qpos_adr] - q0[a.qpos_adr]).abs())
        .fold(0.0, f64::max);
    assert!(turned < 0.1, "a centimetre costs {turned} rad");
    let mut far = q0.clone();
    assert!(reach(m, &mut far, &(tip + Vector3::new(10.0, 0.0, 0.0))) > 1.0);
}

/// Every step has a time: from 0, rising, and no joint faster than the speed limit between
/// two steps; a higher limit gives a shorter plan in time, the same motion.
#[test]
fn steps_are_timed_under_the_joint_limits() {
    let file = "models/fig2_4arms.xml";
    let scene = bfa::mjcf::load(&root().join(file)).unwrap().scene;
    let slow = plan_of(file, &[]);
    let fast = plan_of(file, &["--joint-speed", "2", "--joint-accel", "8"]);
    for (p, v) in [(&slow, 1.0), (&fast, 2.0)] {
        assert_eq!(p.steps[0].t, Some(0.0));
        for w in p.steps.windows(2) {
            let (t0, t1) = (w[0].t.unwrap(), w[1].t.unwrap());
            assert!(t1 > t0, "time rises: {t0} then {t1}");
            for m in &scene.manipulators {
                for a in &m.arms {
                    let d = (w[1].qpos[a.qpos_adr] - w[0].qpos[a.qpos_adr]).abs();
                    assert!(
                        d <= v * (t1 - t0) + 1e-9,
                        "{} turns {d} rad in {} s",
                        a.joint,
                        t1 - t0
                    );
                }
            }
        }
    }
    assert_eq!(qpos(&slow), qpos(&fast), "the limits change the times only");
    let (ts, tf) = (
        slow.steps.last().unwrap().t.unwrap(),
        fast.steps.last().unwrap().t.unwrap(),
    );
    assert!(tf < ts, "faster limits, shorter duration: {tf} vs {ts}");
    let d = slow.figures.shortening.as_ref().unwrap().duration_seconds;
    assert!(
        (d - ts).abs() < 1e-9,
        "the figures' duration is the last step's time"
    );
}

/// Limits that are not positive numbers are bad input (exit 2, naming the flag).
#[test]
fn bad_joint_limits_are_refused() {
    let m = root().join("models/fig2_2arms.xml").display().to_string();
    for (arg, flag) in [
        ("--joint-speed=0", "--joint-speed"),
        ("--joint-accel=-1", "--joint-accel"),
        ("--joint-speed=fast", "--joint-speed"),
    ] {
        let (code, _, err) = bfa_text(&["plan", &m, arg]);
        assert_eq!(code, 2, "{arg}: {err}");
        assert!(err.contains(flag), "{arg}: {err}");
    }
}

/// The shortening's plane steps (`ChainTravel::plane_fraction`) stand on
/// [`Obstacles::segment_nearest`] and [`Obstacles::segment_plane`]: where a segment is apart
/// from an obstacle, the distance is the capsule distance's, bit for bit, the obstacle lies
/// wholly on the far side of the plane, and on a box the segment that distance away on the
/// near side. Every shape kind, turned at random, against random segments; a box's plane both
/// from its closed-form nearest point and from parry's.
#[test]
fn segment_planes_hold_every_obstacle_kind_on_their_far_side() {
    use bfa::scene::{Obstacle, Shape};
    use nalgebra::UnitQuaternion;
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(29);
    let shapes = [
        Shape::Box {
            half: Vector3::new(0.3, 0.1, 0.2),
        },
        Shape::Sphere { radius: 0.25 },
        Shape::Capsule {
            radius: 0.1,
            half_length: 0.3,
        },
        Shape::Cylinder {
            radius: 0.15,
            half_length: 0.25,
        },
        Shape::HalfSpace,
    ];
    let mut random = |r: f64| {
        Vector3::new(
            rng.random_range(-r..r),
            rng.random_range(-r..r),
            rng.random_range(-r..r),
        )
    };
    for shape in shapes {
        let mut apart = 0;
        for round in 0..400 {
            let pose = Isometry3::from_parts(
                random(0.2).into(),
                UnitQuaternion::from_scaled_axis(random(3.0)),
            );
            let obstacle = Obstacle {
                name: "o".into(),
                shape,
                pose,
            };
            let obstacles = Obstacles::new(std::slice::from_ref(&obstacle));
            let (a, b) = (random(1.5), random(1.5));
            let (d, near) = obstacles.segment_nearest(&a, &b, 0);
            if d <= 0.0 {
                continue;
            }
            let radius = 0.03;
            let capsule = obstacles.capsule_signed_distance(&a, &b, radius, 0);
            assert_eq!(
                (d - radius).to_bits(),
                capsule.to_bits(),
                "{shape:?} {round}"
            );
            assert_eq!(near.is_some(), matches!(shape, Shape::Box { .. }));
            // (A segment that all but touches has no room for any arm: the shortening never
            // reads its plane.)
            if d < 1e-4 {
                continue;
            }
            apart += 1;
            let (s, iso) = to_parry(&shape, &pose);
            for near in [near, None] {
                let (n, o) = (obstacles.segment_plane(&a, &b, 0, near))
                    .unwrap_or_else(|| panic!("{shape:?} {round}: apart by {d}, no plane"));
                assert!(
                    (n.norm() - 1.0).abs() < 1e-12,
                    "{shape:?} {round}: normal {n:?}"
                );
                // The segment: from a box's closed-form nearest point (exact) both ends at
                // least `d` above the plane. (Parry's GJK finds the nearest point only nearly,
                // which tilts the plane a little; the shortening reads the ends' own heights,
                // so only the obstacle's side matters there.)
                if near.is_some() {
                    for end in [a, b] {
                        let h = n.dot(&end) - o;
                        assert!(h >= d - 1e-9, "{round}: an end {h} above, distance {d}");
                    }
                }
                // The obstacle: its farthest point along the normal on the plane or below.
                let top = match s.as_support_map() {
                    Some(m) => n.dot(&m.support_point(&iso, &n).coords),
                    // The half-space (local z <= 0): unbounded unless the plane is its face.
                    None => {
                        let up = pose.rotation * Vector3::z();
                        assert!(
                            (n - up).norm() < 1e-9,
                            "{shape:?} {round}: normal {n:?}, face {up:?}"
                        );
                        n.dot(&pose.translation.vector)
                    }
                };
                assert!(
                    top <= o + 1e-9,
                    "{shape:?} {round}: the obstacle reaches {top}, plane {o}"
                );
            }
        }
        assert!(apart > 40, "{shape:?}: apart on {apart} of 400");
    }
}
