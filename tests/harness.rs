//! The MuJoCo harness: plans of the bundled scenes validate clean, injected faults are caught
//! with the right class, deep penetrations that MuJoCo's collider misses are caught by the
//! parry3d cross-check, and plans for another model are refused.

use std::path::Path;

use bfa::continuous::forward;
use bfa::harness::{Class, Report, ValidateOptions, validate};
use bfa::mjcf::LoadedModel;
use bfa::plan::{PlanOptions, plan};
use bfa::planfile::{PlanFile, Step, VerdictInfo};

use crate::common::model;

/// The obstacle-only plan (`--allow-arm-contacts`): the harness tests replay plans with their
/// known arm-arm contacts (the default plans of some models are exit 4, no plan at all).
fn planned(m: &LoadedModel) -> PlanFile {
    let opts = PlanOptions {
        allow_arm_contacts: true,
        ..PlanOptions::default()
    };
    let p = plan(&m.scene, &opts, |_| {}).unwrap();
    assert_eq!(p.verdict, VerdictInfo::Path);
    p
}

fn count(r: &Report, c: Class) -> usize {
    r.classes[c.name()].count
}

#[test]
fn every_bundled_plan_validates_with_no_arm_obstacle_event() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".xml") && !n.contains("_nopath"))
        .collect();
    names.sort();
    for n in &names {
        let m = model(n);
        let p = planned(&m);
        let r = validate(&m, &p, &ValidateOptions::default()).unwrap();
        assert_eq!(
            count(&r, Class::ArmObstacle),
            0,
            "{n}: {:?}",
            r.classes["arm-obstacle"].first
        );
        assert_eq!(r.disagreements, 0, "{n}: {:?}", r.first_disagreement);
        assert!(r.checks > p.steps.len(), "{n}: substeps are checked");
        eprintln!(
            "{n}: {} checks, self {}, inter {}",
            r.checks,
            count(&r, Class::SelfCollision),
            count(&r, Class::InterManipulator)
        );
    }
    assert!(names.len() >= 10);
}

/// Set hinge `arm` (0-based) of manipulator `man` to `angle` in `qpos`.
fn set(m: &LoadedModel, qpos: &mut [f64], man: usize, arm: usize, angle: f64) {
    qpos[m.scene.manipulators[man].arms[arm].qpos_adr] = angle;
}

/// A one-step plan at `qpos` (the harness checks the first configuration alone).
fn at(p: &PlanFile, qpos: Vec<f64>) -> PlanFile {
    let mut q = p.clone();
    q.steps = vec![Step {
        grid: p.steps[0].grid.clone(),
        pose: None,
        qpos,
        t: None,
    }];
    q
}

#[test]
fn injected_faults_are_caught_with_the_right_class_and_no_false_alarms() {
    let (mut injected, mut caught, mut false_alarms) = (0, 0, 0);
    // 1. Configurations pushed into obstacles: fig2, arm 1 pointing straight down into the floor.
    let m = model("fig2_2arms.xml");
    let p = planned(&m);
    let clean = validate(&m, &p, &ValidateOptions::default()).unwrap();
    false_alarms += clean.classes.values().map(|c| c.count).sum::<usize>();
    for t in [5, p.steps.len() / 2, p.steps.len() - 3] {
        let mut bad = p.clone();
        set(
            &m,
            &mut bad.steps[t].qpos,
            0,
            0,
            -std::f64::consts::FRAC_PI_2,
        );
        let r = validate(&m, &bad, &ValidateOptions::default()).unwrap();
        injected += 1;
        let first = r.classes["arm-obstacle"].first.as_ref();
        let worst = r.classes["arm-obstacle"].worst.as_ref();
        if first.is_some_and(|e| e.step == t || e.step == t + 1)
            && worst.is_some_and(|e| e.geom1 == "D" || e.geom2 == "D")
        {
            caught += 1;
        } else {
            eprintln!("floor injection at step {t} reported as {first:?}");
        }
        assert!(
            count(&r, Class::ArmObstacle) > 0,
            "step {t}: arm in the floor is caught"
        );
        assert_eq!(count(&r, Class::InterManipulator), 0);
    }
    // 2. Two manipulators pushed into each other: both arms pointing at the centre.
    let m2 = model("two_manipulators.xml");
    let p2 = planned(&m2);
    let clean2 = validate(&m2, &p2, &ValidateOptions::default()).unwrap();
    false_alarms += clean2.classes.values().map(|c| c.count).sum::<usize>();
    let mut q = p2.steps[0].qpos.clone();
    set(&m2, &mut q, 0, 0, 0.0); // left points +x: reaches x = +0.05
    set(&m2, &mut q, 1, 0, std::f64::consts::PI); // right points -x: reaches x = -0.05
    let r = validate(&m2, &at(&p2, q), &ValidateOptions::default()).unwrap();
    injected += 1;
    if count(&r, Class::InterManipulator) > 0 && count(&r, Class::ArmObstacle) == 0 {
        caught += 1;
    } else {
        eprintln!("inter-manipulator injection: {:?}", r.classes);
    }
    // 3. A chain folded so a later arm crosses an earlier one: arm 3 of the sweep chain
    // pointing down across arm 1.
    let m3 = model("planar_3arm_sweep.xml");
    let p3 = planned(&m3);
    let mut q = p3.steps[0].qpos.clone();
    set(&m3, &mut q, 0, 0, 0.0);
    set(&m3, &mut q, 0, 1, 150f64.to_radians());
    set(&m3, &mut q, 0, 2, (230f64 - 150.0).to_radians());
    let r = validate(&m3, &at(&p3, q), &ValidateOptions::default()).unwrap();
    injected += 1;
    if count(&r, Class::SelfCollision) > 0 && count(&r, Class::ArmObstacle) == 0 {
        caught += 1;
    }
    eprintln!("fault injection: {injected} injected, {caught} caught, {false_alarms} false alarms");
    assert_eq!(caught, injected);
    assert_eq!(false_alarms, 0);
}

#[test]
fn a_third_arm_sweeping_across_the_first_is_self_at_the_right_step() {
    // Arm 1 along +x, arm 2 at 150 degrees, arm 3 sweeping its absolute direction from 60 to
    // 270 degrees in 21 steps: it crosses arm 1 on the way down.
    let m = model("planar_3arm_sweep.xml");
    let p = planned(&m);
    let man = &m.scene.manipulators[0];
    let mut hand = p.clone();
    hand.steps.clear();
    let n = 21;
    for i in 0..=n {
        let mut q = p.steps[0].qpos.clone();
        let a3 = 60.0 + 10.0 * i as f64;
        q[man.arms[0].qpos_adr] = 0.0;
        q[man.arms[1].qpos_adr] = 150f64.to_radians();
        q[man.arms[2].qpos_adr] = (a3 - 150.0).to_radians();
        hand.steps.push(Step {
            grid: p.steps[0].grid.clone(),
            pose: None,
            qpos: q,
            t: None,
        });
    }
    // Geometry: the first step at which arm 3 touches arm 1 (exact segment distance).
    let touching = |q: &[f64]| {
        let (pts, _) = forward(man, q);
        seg_dist(pts[0], pts[1], pts[2], pts[3]) < man.arms[0].radius + man.arms[2].radius
    };
    let first_touch = (0..=n)
        .find(|&i| touching(&hand.steps[i].qpos))
        .expect("the sweep crosses arm 1");
    assert!(first_touch > 0 && !touching(&hand.steps[first_touch - 1].qpos));
    let r = validate(&m, &hand, &ValidateOptions::default()).unwrap();
    let first = r.classes["self"]
        .first
        .as_ref()
        .expect("self collision reported");
    let mut pair = [first.geom1.as_str(), first.geom2.as_str()];
    pair.sort();
    assert_eq!(pair, ["arm_arm1", "arm_arm3"]);
    // Reported during the motion into the first touching step (substeps may see it earlier
    // than the step itself, never before the previous step).
    assert_eq!(
        first.step, first_touch,
        "reported at step {} substep {}",
        first.step, first.substep
    );
    assert_eq!(count(&r, Class::ArmObstacle), 0);
}

fn seg_dist(
    a0: nalgebra::Vector3<f64>,
    a1: nalgebra::Vector3<f64>,
    b0: nalgebra::Vector3<f64>,
    b1: nalgebra::Vector3<f64>,
) -> f64 {
    // Sampled segment-segment distance (fine enough for the test's 1-cm radii).
    let mut best = f64::INFINITY;
    for i in 0..=200 {
        let p = a0 + (a1 - a0) * (i as f64 / 200.0);
        for j in 0..=200 {
            let q = b0 + (b1 - b0) * (j as f64 / 200.0);
            best = best.min((p - q).norm());
        }
    }
    best
}

#[test]
fn piercing_configuration_is_caught_by_the_parry_cross_check() {
    // Arm 2 of planar_2arm_block pointing straight up pierces the box from below along its
    // axis, right through it: a case MuJoCo's capsule-box collider can get wrong.
    let m = model("planar_2arm_block.xml");
    let p = planned(&m);
    let q = vec![std::f64::consts::FRAC_PI_2, 0.0];
    let r = validate(&m, &at(&p, q), &ValidateOptions::default()).unwrap();
    let e = r.classes["arm-obstacle"].worst.as_ref().expect("caught");
    assert!(e.geom1 == "block" || e.geom2 == "block");
    assert!(
        e.depth >= 0.02 - 1e-9,
        "at least the radius deep: {}",
        e.depth
    );
    assert!(
        e.seen_by == "parry" || e.seen_by == "both",
        "parry saw it: {}",
        e.seen_by
    );
}

#[test]
fn a_work_piece_inside_an_obstacle_is_caught_by_the_parry_cross_check_too() {
    // The bar of fig10 put right inside wall_1 (its box lies wholly within the wall's).
    let m = model("fig10_bar_gap.xml");
    let p = planned(&m);
    let mut q = p.steps[0].qpos.clone();
    let a = m.scene.workpiece.as_ref().unwrap().qpos_adr;
    q[a..a + 7].copy_from_slice(&[0.8625, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let r = validate(&m, &at(&p, q), &ValidateOptions::default()).unwrap();
    let e = r.classes["workpiece-obstacle"]
        .worst
        .as_ref()
        .expect("caught");
    assert!(e.geom1 == "wall_1" || e.geom2 == "wall_1", "{e:?}");
    assert!(
        e.depth >= 0.02 - 1e-9,
        "at least the bar's half width deep: {}",
        e.depth
    );
    assert!(
        e.seen_by == "parry" || e.seen_by == "both",
        "parry saw it: {}",
        e.seen_by
    );
}

#[test]
fn a_plan_for_another_model_is_refused() {
    let a = model("fig2_2arms.xml");
    let b = model("fig2_3arms.xml");
    let p = planned(&a);
    let e = validate(&b, &p, &ValidateOptions::default()).unwrap_err();
    assert!(e.to_string().contains("another model"), "{e}");
    let mut wrong_version = p.clone();
    wrong_version.version = 99;
    let e = validate(&a, &wrong_version, &ValidateOptions::default()).unwrap_err();
    assert!(e.to_string().contains("version 99"), "{e}");
}

#[test]
fn the_report_is_the_same_for_any_thread_count() {
    let m = model("fig6_corridor_18arms_gap20.xml");
    let p = planned(&m);
    let r = validate(&m, &p, &ValidateOptions::default()).unwrap();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let r1 = one.install(|| validate(&m, &p, &ValidateOptions::default()).unwrap());
    assert_eq!(
        serde_json::to_string(&r).unwrap(),
        serde_json::to_string(&r1).unwrap()
    );
}

/// Two random configurations of the first manipulator of `scene` (the rest at the start):
/// hinges anywhere in [-2, 2] rad, ball joints up to about 1.5 rad from the identity.
fn random_motion(rng: &mut rand::rngs::StdRng, scene: &bfa::scene::Scene) -> (Vec<f64>, Vec<f64>) {
    use rand::Rng;
    let m = &scene.manipulators[0];
    let (mut a, mut b) = (scene.start_qpos.clone(), scene.start_qpos.clone());
    for arm in &m.arms {
        let i = arm.qpos_adr;
        if m.kind == bfa::scene::JointKind::Ball {
            for q in [&mut a, &mut b] {
                let axis = nalgebra::Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                let r = nalgebra::UnitQuaternion::from_scaled_axis(axis);
                q[i..i + 4].copy_from_slice(&[r.w, r.i, r.j, r.k]);
            }
        } else {
            a[i] = rng.random_range(-2.0..2.0);
            b[i] = rng.random_range(-2.0..2.0);
        }
    }
    (a, b)
}

/// The joint points of manipulator `m` at `n + 1` even samples of the interpolated motion
/// from `a` to `b` (the harness's interpolation).
fn sampled_joints(
    m: &bfa::scene::Manipulator,
    (a, b): (&[f64], &[f64]),
    n: usize,
) -> Vec<Vec<nalgebra::Vector3<f64>>> {
    let mans = std::slice::from_ref(m);
    (0..=n)
        .map(|s| {
            forward(
                m,
                &bfa::continuous::interpolate_qpos(mans, None, a, b, s as f64 / n as f64),
            )
            .0
        })
        .collect()
}

/// The harness counts its checks by how fast every arm point may move along the interpolated
/// motion ([`bfa::continuous::arm_speeds`]). The bound holds on motions whose joints turn a
/// long way (the ends of the arms then say little about the way between), planar and
/// spatial, and it is far tighter than the chain-length bound on a folded chain.
#[test]
fn arm_speeds_bound_every_arm_point_on_long_turns() {
    use bfa::continuous::{arm_speeds, arm_travel};
    use rand::SeedableRng;
    let mut rng = rand::rngs::StdRng::seed_from_u64(11);
    for file in [
        "fig6_corridor_18arms_gap25_limited150.xml",
        "spatial_6arms.xml",
    ] {
        let scene = model(file).scene;
        let (mut tighter, mut tries) = (0, 0);
        for _ in 0..40 {
            let m = &scene.manipulators[0];
            let (a, b) = random_motion(&mut rng, &scene);
            let bound = arm_speeds(m, &a, &b);
            let n = 4000;
            let pts = sampled_joints(m, (&a, &b), n);
            for w in pts.windows(2) {
                for (k, &most) in bound.iter().enumerate() {
                    // Both ends of arm k (a point inside moves no faster than the faster end
                    // of the two: the velocity is affine along the arm).
                    for p in [k, k + 1] {
                        let speed = (w[1][p] - w[0][p]).norm() * n as f64;
                        assert!(
                            speed <= most * (1.0 + 1e-9) + 1e-12,
                            "{file}: arm {k} point {p} moves at {speed}, bound {most}"
                        );
                    }
                }
            }
            let loose = arm_travel(m, &a, &b);
            tries += 1;
            tighter += usize::from(bound.last() < Some(&(0.8 * loose.last().unwrap())));
        }
        if file.starts_with("fig6") {
            assert!(
                tighter * 2 > tries,
                "{file}: tighter on {tighter} of {tries}"
            );
        }
    }
}

/// The shortening's conservative advancement reads its steps from
/// [`bfa::continuous::ChainTravel`]: from a configuration part way, `room_fraction` of the way
/// on no arm point has travelled more than `room`, and the gap between two arms of one chain
/// changes no faster than `between` says. Planar and spatial, on long random turns, checked
/// against 4000 samples of the interpolated motion.
#[test]
fn chain_travel_bounds_the_arms_motion_from_where_they_stand() {
    use bfa::apart::axis_distance;
    use bfa::continuous::{ChainTravel, interpolate_qpos};
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(19);
    for file in [
        "fig6_corridor_18arms_gap25_limited150.xml",
        "spatial_6arms.xml",
    ] {
        let scene = model(file).scene;
        let m = &scene.manipulators[0];
        let mans = std::slice::from_ref(m);
        let mut tighter = 0;
        for round in 0..30 {
            let (a, b) = random_motion(&mut rng, &scene);
            let chain = ChainTravel::new(m, &a, &b);
            let n = 4000;
            let at = |f: f64| forward(m, &interpolate_qpos(mans, None, &a, &b, f));
            let pts = sampled_joints(m, (&a, &b), n);
            // From a sample part way: the arms' speeds there, and how far they then go.
            let s0 = rng.random_range(0..n / 2);
            let (p0, quats) = at(s0 as f64 / n as f64);
            let speeds = chain.speeds_at(&p0, &quats);
            for (k, &speed) in speeds.iter().enumerate() {
                for room in [0.002, 0.02, 0.2] {
                    let h = chain.room_fraction(k, speed, room);
                    tighter += usize::from(h > 1.5 * room / chain.arm(k));
                    let last = (s0 + (h * n as f64).floor() as usize).min(n);
                    for p in [k, k + 1] {
                        let travelled: f64 =
                            (s0..last).map(|s| (pts[s + 1][p] - pts[s][p]).norm()).sum();
                        assert!(
                            travelled <= room * (1.0 + 1e-9) + 1e-12,
                            "{file} round {round}: arm {k} point {p} travels {travelled} in {h} \
                             of the way, room {room}"
                        );
                    }
                }
            }
            // Two arms of the chain: their gap changes no faster than `between`.
            let (lo, hi) = (0, m.arms.len() - 1);
            let gap = |p: &[nalgebra::Vector3<f64>]| {
                axis_distance(&p[lo], &p[lo + 1], &p[hi], &p[hi + 1])
            };
            let rate = chain.between(lo, hi);
            for w in pts.windows(2) {
                let change = (gap(&w[1]) - gap(&w[0])).abs() * n as f64;
                assert!(
                    change <= rate * (1.0 + 1e-6) + 1e-9,
                    "{file}: arms {lo} and {hi}: the gap changes at {change}, bound {rate}"
                );
            }
        }
        // On a folded planar chain the speed where it stands is far below the chain bound.
        if file.starts_with("fig6") {
            assert!(tighter > 0, "{file}: never tighter than the chain bound");
        }
    }
}

/// The shortening's finer steps read the arms' motion from [`bfa::continuous::ChainTravel`]:
/// `velocities_at` and `accelerations_at` are the motion's own first and second derivatives,
/// the velocity of any arm point changes no faster than `bend`, and from a configuration part
/// way no arm crosses a plane below it within `plane_fraction` of the way. Planar and spatial,
/// on long random turns, checked against 2000 samples of the interpolated motion.
#[test]
fn chain_travel_derivatives_and_plane_steps_hold_on_long_turns() {
    use bfa::continuous::{ChainTravel, interpolate_qpos};
    use nalgebra::Vector3;
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(23);
    let n = 2000;
    let nf = n as f64;
    for file in [
        "fig6_corridor_18arms_gap25_limited150.xml",
        "spatial_6arms.xml",
    ] {
        let scene = model(file).scene;
        let m = &scene.manipulators[0];
        let mans = std::slice::from_ref(m);
        let arms = m.arms.len();
        let (mut planes, mut wider) = (0, 0);
        for round in 0..12 {
            let (a, b) = random_motion(&mut rng, &scene);
            let chain = ChainTravel::new(m, &a, &b);
            let frames: Vec<_> = (0..=n)
                .map(|s| forward(m, &interpolate_qpos(mans, None, &a, &b, s as f64 / nf)))
                .collect();
            let vel: Vec<_> = (frames.iter())
                .map(|(p, q)| chain.velocities_at(p, q))
                .collect();
            let acc: Vec<_> = (frames.iter())
                .map(|(p, q)| chain.accelerations_at(p, q))
                .collect();
            let pos = |s: usize, p: usize| frames[s].0[p];
            for s in 1..n {
                let scale = 1.0 + (0..=arms).map(|p| acc[s][p].norm()).fold(0.0, f64::max);
                for (k, here) in vel[s].iter().enumerate() {
                    for (e, p) in [(0, k), (1, k + 1)] {
                        let v = (pos(s + 1, p) - pos(s - 1, p)) * (nf / 2.0);
                        let dv = (v - here[e]).norm();
                        assert!(
                            dv <= 1e-3 * scale,
                            "{file} {round}: arm {k} end {e} velocity off by {dv}"
                        );
                        let c = (pos(s + 1, p) - 2.0 * pos(s, p) + pos(s - 1, p)) * (nf * nf);
                        let da = (c - acc[s][p]).norm();
                        assert!(
                            da <= 1e-3 * scale,
                            "{file} {round}: point {p} acceleration off by {da}"
                        );
                        let jolt = (acc[s + 1][p] - acc[s][p]).norm() * nf;
                        let jerk = chain.jerk(k);
                        assert!(
                            jolt <= jerk * (1.0 + 1e-9) + 1e-9,
                            "{file} {round}: point {p} acceleration changes at {jolt}, bound {jerk}"
                        );
                        let rate = (vel[s + 1][k][e] - here[e]).norm() * nf;
                        let bend = chain.bend(k);
                        assert!(
                            rate <= bend * (1.0 + 1e-9) + 1e-9,
                            "{file} {round}: arm {k} end {e} velocity changes at {rate}, bound {bend}"
                        );
                    }
                }
            }
            // From a sample part way: a plane below each arm, facing it at random.
            let s0 = rng.random_range(0..n / 2);
            for (k, &[va, vb]) in vel[s0].iter().enumerate() {
                // Mostly against the arm's motion there, so it comes close.
                let away = (va + vb).try_normalize(1e-12).unwrap_or_else(Vector3::x);
                let normal = (Vector3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ) - 2.0 * away)
                    .normalize();
                let gap = rng.random_range(0.002..0.1);
                let off = normal.dot(&pos(s0, k)).min(normal.dot(&pos(s0, k + 1))) - gap;
                let end = |e: usize, p: usize| {
                    (
                        normal.dot(&pos(s0, p)) - off,
                        normal.dot(&[va, vb][e]),
                        normal.dot(&acc[s0][p]),
                    )
                };
                let cap = 1.0 - s0 as f64 / nf;
                let h = chain.plane_fraction(k, [end(0, k), end(1, k + 1)], cap);
                assert!(
                    h > 0.0 && h <= cap,
                    "{file} {round}: arm {k} plane step {h}"
                );
                wider +=
                    usize::from(h > 1.5 * chain.room_fraction(k, va.norm().max(vb.norm()), gap));
                planes += 1;
                let last = (s0 + (h * nf).floor() as usize).min(n);
                for s in s0..=last {
                    for p in [k, k + 1] {
                        let height = normal.dot(&pos(s, p)) - off;
                        assert!(
                            height >= -1e-9,
                            "{file} {round}: arm {k} point {p} crosses the plane at {s} ({height}), \
                             step {h} from {s0}"
                        );
                    }
                }
            }
        }
        assert!(
            wider * 4 > planes,
            "{file}: the plane step is wider on {wider} of {planes}"
        );
    }
}

/// A step whose last hinge turns three quarters of a turn: its far end travels the arc, not
/// the chord between where it starts and ends, and the harness checks it at least every
/// quarter radius of that arc (the report's promise: "no arm point moves more than ...
/// between checks").
#[test]
fn a_long_turn_is_checked_along_its_arc() {
    let m = model("planar_3arm_sweep.xml");
    let p = planned(&m);
    let man = &m.scene.manipulators[0];
    let last = man.arms.last().unwrap();
    let a = p.steps[0].qpos.clone();
    let mut b = a.clone();
    let turn = 4.5; // below the 3/4 turn a step may take
    b[last.qpos_adr] += turn;
    let swing = with_steps(&p, vec![a, b]);
    let r = validate(&m, &swing, &ValidateOptions::default()).unwrap();
    let arc = turn * last.length;
    let chord = 2.0 * last.length * (turn / 2.0).sin().abs();
    assert!(arc > 2.5 * chord, "the arc is much longer than the chord");
    // One check for the start, then the motion's.
    let along = (r.checks - 1) as f64 * r.max_motion_per_check;
    assert!(
        along >= arc,
        "{} checks {} m apart cover {along} m of a {arc} m arc",
        r.checks - 1,
        r.max_motion_per_check
    );
}

/// The report's min clearance covers the motion between the steps, not only the steps: a step
/// of Fig. 2's two arms whose last hinge swings 3 rad reports, per class, no more than the same motion cut into
/// 64 steps does at its steps (to within what two checks apart can differ: both arms of a pair
/// move at most `max_motion_per_check` between two checks), and the swing comes closer to
/// something than either end of it, so the figure is not the ends' alone.
#[test]
fn min_clearance_is_measured_between_the_steps() {
    let m = model("fig2_2arms.xml");
    let p = planned(&m);
    let last = m.scene.manipulators[0].arms.last().unwrap();
    let a = p.steps[0].qpos.clone();
    let mut b = a.clone();
    b[last.qpos_adr] += 3.0;
    let with = |qs| validate(&m, &with_steps(&p, qs), &ValidateOptions::default()).unwrap();
    let one = with(vec![a.clone(), b.clone()]);
    let cut = with(
        (0..=64)
            .map(|i| {
                let f = i as f64 / 64.0;
                bfa::continuous::interpolate_qpos(&m.scene.manipulators, None, &a, &b, f)
            })
            .collect(),
    );
    let slack = 2.0 * one.max_motion_per_check + 1e-9;
    let mut dips = 0;
    for (class, c) in &cut.min_clearance {
        let d = one.min_clearance[class].distance;
        assert!(
            d <= c.distance + slack,
            "{class}: one step reports {d} m, the 64 steps {} m",
            c.distance
        );
        let ends = &cut.step_clearance[class];
        let end = ends[0]
            .unwrap_or(f64::INFINITY)
            .min(ends[64].unwrap_or(f64::INFINITY));
        dips += (d < end - 0.05) as usize;
        eprintln!(
            "{class}: one step {d:.4} m, 64 steps {:.4} m, ends {end:.4} m",
            c.distance
        );
    }
    assert!(
        dips > 0,
        "the swing comes no closer to anything than its ends"
    );
}

/// Plan `p` with its steps replaced by the configurations `qs` (the first step's grid points
/// on each, no pose, no time).
fn with_steps(p: &PlanFile, qs: Vec<Vec<f64>>) -> PlanFile {
    let mut plan = p.clone();
    plan.steps = (qs.into_iter())
        .map(|qpos| Step {
            grid: p.steps[0].grid.clone(),
            pose: None,
            qpos,
            t: None,
        })
        .collect();
    plan
}
