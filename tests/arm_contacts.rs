//! Contacts between arms (issue 16, DESIGN §9): the following keeps the arms of a manipulator
//! apart (the pairs MuJoCo lets collide), and independent manipulators move one at a time
//! with the others parked, so a plan from `bfa plan` has no self or inter-manipulator contact
//! in MuJoCo; when no arm-clear path is found the outcome is exit 4 with a reason, never a
//! colliding plan; `--allow-arm-contacts` gives the obstacle-only plan.

use crate::common::{bfa_text as bfa, root};

/// Two planar manipulators whose tips must swap places (each one's goal is where the other's
/// tip starts): moving one at a time, the mover's goal always meets the other one parked at
/// its start, so no order works. Moving both at once, the obstacles allow it.
const SWAP: &str = r#"<mujoco model="swap">
  <compiler angle="radian"/>
  <custom>
    <numeric name="bfa_cell" data="0.05"/>
    <numeric name="bfa_bounds" data="-2 -2 2 2"/>
  </custom>
  <worldbody>
    <body name="a" pos="-1 0 0">
      <joint name="a_j1" type="hinge" axis="0 0 1"/>
      <geom name="a_arm1" type="capsule" fromto="0 0 0 0.6 0 0" size="0.02"/>
      <body name="a_b2" pos="0.6 0 0">
        <joint name="a_j2" type="hinge" axis="0 0 1"/>
        <geom name="a_arm2" type="capsule" fromto="0 0 0 0.6 0 0" size="0.02"/>
        <site name="a_tip" pos="0.6 0 0"/>
      </body>
    </body>
    <body name="b" pos="1 0 0">
      <joint name="b_j1" type="hinge" axis="0 0 1"/>
      <geom name="b_arm1" type="capsule" fromto="0 0 0 0.6 0 0" size="0.02"/>
      <body name="b_b2" pos="0.6 0 0">
        <joint name="b_j2" type="hinge" axis="0 0 1"/>
        <geom name="b_arm2" type="capsule" fromto="0 0 0 0.6 0 0" size="0.02"/>
        <site name="b_tip" pos="0.6 0 0"/>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="start" qpos="0.091903 0.743490 -3.049690 0.743490"/>
    <key name="goal" qpos="-0.835392 0.743490 2.306200 0.743490"/>
  </keyframe>
</mujoco>"#;

/// A 4-arm planar chain in open space, curled one way at the start and the other way at the
/// goal: the obstacle-only following passes its first and last arms through each other.
const CURLED: &str = r#"<mujoco model="curl"><compiler angle="radian"/><custom><numeric name="bfa_cell" data="0.05"/><numeric name="bfa_bounds" data="-2 -2 2 2"/></custom>
<worldbody><body name="arm" pos="0 0 0"><joint name="arm_j1" type="hinge" axis="0 0 1"/><geom name="arm_arm1" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
<body name="arm_b2" pos="0.4 0 0"><joint name="arm_j2" type="hinge" axis="0 0 1"/><geom name="arm_arm2" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
<body name="arm_b3" pos="0.4 0 0"><joint name="arm_j3" type="hinge" axis="0 0 1"/><geom name="arm_arm3" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
<body name="arm_b4" pos="0.4 0 0"><joint name="arm_j4" type="hinge" axis="0 0 1"/><geom name="arm_arm4" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
<site name="arm_tip" pos="0.4 0 0"/></body></body></body></body></worldbody>
<keyframe><key name="start" qpos="0 1.3962634015954636 1.3962634015954636 1.3962634015954636"/><key name="goal" qpos="0 -1.3962634015954636 -1.3962634015954636 -1.3962634015954636"/></keyframe></mujoco>"#;

/// Three arms whose first arm is held in a slot (it turns only about 8 degrees) and whose
/// second cannot reach round the first's end (a wall): arms 2 and 3 fold above arm 1 at the
/// start and below it at the goal, so joint 3 must cross arm 1 on the way; the keyframes
/// themselves keep every pair apart.
const FOLDED: &str = r#"<mujoco model="proof_fold3"><compiler angle="radian"/><option gravity="0 0 0"/><custom><numeric name="bfa_cell" data="0.05"/><numeric name="bfa_bounds" data="-0.3 -0.65 0.9 0.65"/></custom>
<worldbody><geom name="wall_right" type="box" pos="0.8 0 0" size="0.05 0.6 0.1"/><geom name="wall_left" type="box" pos="-0.2 0 0" size="0.05 0.6 0.1"/>
<geom name="wall_top" type="box" pos="0.3 0.55 0" size="0.55 0.05 0.1"/><geom name="wall_bottom" type="box" pos="0.3 -0.55 0" size="0.55 0.05 0.1"/>
<geom name="slot_upper" type="box" pos="0.025 0.15 0" size="0.175 0.05 0.1"/><geom name="slot_lower" type="box" pos="0.025 -0.15 0" size="0.175 0.05 0.1"/>
<body name="arm" pos="0 0 0"><joint name="arm_j1" type="hinge" axis="0 0 1"/><geom name="arm_arm1" type="capsule" fromto="0 0 0 0.6 0 0" size="0.02"/>
<body name="arm_b2" pos="0.6 0 0"><joint name="arm_j2" type="hinge" axis="0 0 1"/><geom name="arm_arm2" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
<body name="arm_b3" pos="0.3 0 0"><joint name="arm_j3" type="hinge" axis="0 0 1"/><geom name="arm_arm3" type="capsule" fromto="0 0 0 0.25 0 0" size="0.02"/>
<site name="arm_tip" pos="0.25 0 0"/></body></body></body></worldbody>
<keyframe><key name="start" qpos="0 2.0943951023931957 0.5235987755982988"/><key name="goal" qpos="0 -2.0943951023931957 -0.5235987755982988"/></keyframe></mujoco>"#;

/// Three arms whose third arm crosses the first at the goal keyframe; the third arm is in
/// another collision group (`contype`/`conaffinity` 2 against the first arm's 1), so MuJoCo
/// never collides the two.
const SWEEP_FILTERED: &str = r#"<mujoco model="sweep_filtered"><compiler angle="radian"/><custom><numeric name="bfa_cell" data="0.05"/><numeric name="bfa_bounds" data="-2 -2 2 2"/></custom>
<worldbody><body name="arm" pos="0 0 0"><joint name="arm_j1" type="hinge" axis="0 0 1"/><geom name="arm_arm1" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
<body name="arm_b2" pos="0.4 0 0"><joint name="arm_j2" type="hinge" axis="0 0 1"/><geom name="arm_arm2" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
<body name="arm_b3" pos="0.4 0 0"><joint name="arm_j3" type="hinge" axis="0 0 1"/><geom name="arm_arm3" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02" contype="2" conaffinity="2"/>
<site name="arm_tip" pos="0.4 0 0"/></body></body></body></worldbody>
<keyframe><key name="start" qpos="0 2.6179938779914944 -1.5707963267948968"/><key name="goal" qpos="0 2.6179938779914944 -3.6651914291880923"/></keyframe></mujoco>"#;

fn events(report: &str, class: &str) -> u64 {
    let r: serde_json::Value = serde_json::from_str(report).unwrap();
    r["classes"][class]["count"].as_u64().unwrap()
}

/// The manipulators of `crossing_manipulators` must both swing through the middle: side by
/// side their arms meet (the paper's BFA, `--allow-arm-contacts`); one at a time they do not.
#[test]
fn crossing_reaches_plan_without_inter_manipulator_contact() {
    let dir = tempfile::tempdir().unwrap();
    let m = root().join("validation/models/crossing_manipulators.xml");
    let m = m.display().to_string();
    let mut counts = Vec::new();
    for extra in [None, Some("--allow-arm-contacts")] {
        let plan = dir.path().join("p.json").display().to_string();
        let report = dir.path().join("r.json").display().to_string();
        let mut args = vec!["plan", &m, "--out", &plan, "--quiet"];
        args.extend(extra);
        let (code, _, err) = bfa(&args);
        assert_eq!(code, 0, "{extra:?}: {err}");
        let (code, out, _) = bfa(&["validate", &m, &plan, "--report", &report]);
        let text = std::fs::read_to_string(&report).unwrap();
        counts.push((
            code,
            events(&text, "inter-manipulator"),
            events(&text, "arm-obstacle"),
        ));
        if extra.is_none() {
            assert_eq!(code, 0, "the default plan validates clear: {out}");
        }
    }
    assert_eq!(counts[0], (0, 0, 0), "one at a time: no contact at all");
    assert_eq!(counts[1].0, 1, "side by side the arms meet");
    assert!(
        counts[1].1 > 0,
        "side by side: inter-manipulator events {counts:?}"
    );
}

/// Tips that swap places: no order of one-at-a-time moves works, so `bfa plan` says so with
/// exit 4 (not 0 with a colliding plan, not 3: the obstacles alone allow a path), naming the
/// manipulator that cannot move and the one parked in its way; the plan file says
/// `arm_contact`. `--allow-arm-contacts` plans it (exit 0).
#[test]
fn swapping_tips_get_exit_4_with_the_blocking_manipulator_named() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("swap.xml");
    std::fs::write(&m, SWAP).unwrap();
    let m = m.display().to_string();
    let plan = dir.path().join("p.json").display().to_string();
    let (code, _, err) = bfa(&["plan", &m, "--out", &plan, "--quiet"]);
    assert_eq!(code, 4, "{err}");
    assert!(err.contains("no arm-clear path found"), "{err}");
    assert!(
        err.contains("manipulator 'a'") && err.contains("'b' parked at the start"),
        "{err}"
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    assert_eq!(v["verdict"]["kind"], "no_path");
    assert_eq!(v["verdict"]["arm_contact"], true);
    let (code, _, err) = bfa(&[
        "plan",
        &m,
        "--out",
        &plan,
        "--quiet",
        "--allow-arm-contacts",
    ]);
    assert_eq!(code, 0, "{err}");
}

/// Plan and validate the model text `xml` (extra plan flags `extra`): the plan's exit code and
/// stderr, and the report's self events with validate's exit code (none without a plan).
fn plan_and_validate(xml: &str, extra: &[&str]) -> (i32, String, Option<(i32, u64)>) {
    let (code, err, v) = crate::common::plan_and_validate(xml, extra);
    let self_events = |r: &serde_json::Value| r["classes"]["self"]["count"].as_u64().unwrap();
    (code, err, v.map(|(vcode, r)| (vcode, self_events(&r))))
}

/// The curled chain: the default plan keeps its arms apart (validate clear, no self event);
/// the obstacle-only plan (`--allow-arm-contacts`) passes them through each other.
#[test]
fn a_chain_curled_both_ways_plans_without_self_contact() {
    let (code, err, v) = plan_and_validate(CURLED, &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(v, Some((0, 0)), "default: clear, no self event");
    let (code, err, v) = plan_and_validate(CURLED, &["--allow-arm-contacts"]);
    assert_eq!(code, 0, "{err}");
    let (vcode, self_events) = v.unwrap();
    assert!(vcode == 1 && self_events > 0, "obstacle-only: {v:?}");
}

/// Which pairs are kept apart comes from the model as MuJoCo decides it: arms in different
/// collision groups, or an excluded body pair, may cross (the plan is made and validates
/// clear); in the same group the goal keyframe itself has the crossing, so there is no
/// arm-clear path (exit 4, naming the arms and the keyframe).
#[test]
fn arms_that_mujoco_does_not_collide_may_pass_each_other() {
    let (code, err, v) = plan_and_validate(SWEEP_FILTERED, &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(v, Some((0, 0)));
    let excluded = SWEEP_FILTERED
        .replace(r#" contype="2" conaffinity="2""#, "")
        .replace(
            "</worldbody>",
            r#"</worldbody><contact><exclude body1="arm" body2="arm_b3"/></contact>"#,
        );
    let (code, err, v) = plan_and_validate(&excluded, &[]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(v, Some((0, 0)));
    let same_group = SWEEP_FILTERED.replace(r#" contype="2" conaffinity="2""#, "");
    let (code, err, _) = plan_and_validate(&same_group, &[]);
    assert_eq!(code, 4, "{err}");
    assert!(
        err.contains("its arms 1 and 3 overlap") && err.contains("goal keyframe"),
        "{err}"
    );
}

/// Where every obstacle-free path passes one arm through another, a chain of at most 6 arms
/// gets a proof, not a shrug: exit 4 saying that the search of all arms at once went through
/// every arm-clear configuration (not "this is not a proof"), and the obstacle-only plan
/// (`--allow-arm-contacts`) that exists has arms 1 and 3 in contact in MuJoCo.
#[test]
fn a_chain_that_must_cross_itself_gets_exit_4_with_a_proof() {
    let (code, err, _) = plan_and_validate(FOLDED, &[]);
    assert_eq!(code, 4, "{err}");
    assert!(
        err.contains("no arm-clear path exists at this grid resolution")
            && !err.contains("not a proof"),
        "{err}"
    );
    let (code, err, v) = plan_and_validate(FOLDED, &["--allow-arm-contacts"]);
    assert_eq!(code, 0, "{err}");
    let (vcode, self_events) = v.unwrap();
    assert!(vcode == 1 && self_events > 0, "obstacle-only: {v:?}");
}

/// `--arm-margin` takes a gap in metres; a negative or non-numeric one is bad input (exit 2),
/// and it cannot go with `--allow-arm-contacts`.
#[test]
fn arm_margin_flag_is_checked() {
    let m = crate::common::model_arg("fig2_2arms.xml");
    for bad in ["-0.01", "x", "inf"] {
        let (code, _, err) = bfa(&["plan", &m, "--arm-margin", bad, "--quiet"]);
        assert_eq!(code, 2, "{bad}: {err}");
    }
    let (code, _, _) = bfa(&["plan", &m, "--arm-margin", "0.01", "--allow-arm-contacts"]);
    assert_eq!(code, 2);
}

/// `bfa bench` puts the cost of keeping the arms apart beside the obstacle-only plan, measured
/// in the same rounds: a positive time and ratio for every row; and the shortening's cut and
/// its time over the planning time.
#[test]
fn bench_shows_the_obstacle_only_time_beside_the_default() {
    let m = crate::common::model_arg("fig2_4arms.xml");
    let (code, out, err) = bfa(&["bench", &m, "--repeat", "1", "--only", "planner"]);
    assert_eq!(code, 0, "{err}");
    let header = out.lines().next().unwrap();
    let cols: Vec<&str> = header.split_whitespace().collect();
    let row = out.lines().find(|l| l.starts_with("fig2_4arms")).unwrap();
    let cells: Vec<&str> = row.split_whitespace().collect();
    assert_eq!(cells.len(), cols.len(), "{out}");
    let value = |name: &str| -> f64 {
        let i = cols.iter().position(|c| *c == name).expect(name);
        cells[i].trim_end_matches('%').parse().unwrap()
    };
    for name in ["obst_only_s", "apart_x", "short_x"] {
        let v = value(name);
        assert!(v.is_finite() && v > 0.0, "{name} {v}: {row}");
    }
    assert!(value("short_rad") < value("len_rad"), "{row}");
    assert!(value("shorter") > 25.0, "{row}");
}

/// The group holding a work-piece: Fig. 8's three manipulators carry their point and Fig.
/// 11's three carry their plate with no arm contact (validate clear, zero inter-manipulator,
/// self and work-piece-arm events), where the obstacle-only grid walks have such contacts
/// (validate exit 1). Fig. 11 with a 0.1 m arm-arm margin, where the following finds no
/// arm-clear walk, is exit 4 naming the work-piece and its manipulators, not a colliding plan.
#[test]
fn a_held_group_plans_apart_or_says_why_not() {
    let dir = tempfile::tempdir().unwrap();
    let model = |name: &str| root().join("models").join(name).display().to_string();
    let fig8 = model("fig8_three_point.xml");
    let plan = dir.path().join("p.json").display().to_string();
    let report = dir.path().join("r.json").display().to_string();
    let fig11 = model("fig11_plate.xml");
    for m in [&fig8, &fig11] {
        // The obstacle-only grid walk (shortening may happen to untangle it).
        let obstacle_only: &[&str] = &["--allow-arm-contacts", "--no-shorten"];
        for (extra, want_code, want_clear) in [(&[][..], 0, true), (obstacle_only, 1, false)] {
            let mut args = vec!["plan", m, "--out", &plan, "--quiet"];
            args.extend(extra);
            let (code, _, err) = bfa(&args);
            assert_eq!(code, 0, "{m} {extra:?}: {err}");
            let (code, out, err) = bfa(&["validate", m, &plan, "--report", &report]);
            assert_eq!(code, want_code, "{m} {extra:?}: {out}{err}");
            let text = std::fs::read_to_string(&report).unwrap();
            let arm_arm: u64 = ["inter-manipulator", "self", "workpiece-arm"]
                .iter()
                .map(|class| events(&text, class))
                .sum();
            assert_eq!(
                arm_arm == 0,
                want_clear,
                "{m} {extra:?}: {arm_arm} arm-arm events"
            );
        }
    }
    let (code, _, err) = bfa(&[
        "plan",
        &fig11,
        "--arm-margin",
        "0.1",
        "--out",
        &plan,
        "--quiet",
    ]);
    assert_eq!(code, 4, "{err}");
    assert!(
        err.contains("no arm-clear path found") && err.contains("holding 'plate'"),
        "{err}"
    );
    assert!(err.contains("of 'm"), "names a manipulator's arm: {err}");
}
