//! Joint ranges (issue 17): a manipulator planned on its own, and a held group, keep
//! their limited hinges inside their ranges, at every step of the continuous plan; the
//! obstacle-only plan (`--allow-arm-contacts`) does not. The issue's own example: a 4-arm
//! planar chain with joints 2-4 limited to +-1.75 rad, curled one way at the start and the
//! other at the goal.

use crate::common::plan_and_validate;

const LIMITED: &str = r#"<mujoco model="limited_chain">
  <compiler angle="radian"/>
  <option gravity="0 0 0"/>
  <custom>
    <numeric name="bfa_cell" data="0.05"/>
    <numeric name="bfa_bounds" data="-1.8 -1.8 1.8 1.8"/>
  </custom>
  <worldbody>
    <geom name="post" type="box" pos="0.9 0.9 0" size="0.15 0.15 0.1"/>
    <body name="arm" pos="0 0 0">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <geom name="a1" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
      <body name="b2" pos="0.4 0 0">
        <joint name="j2" type="hinge" axis="0 0 1" range="-1.75 1.75"/>
        <geom name="a2" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
        <body name="b3" pos="0.4 0 0">
          <joint name="j3" type="hinge" axis="0 0 1" range="-1.75 1.75"/>
          <geom name="a3" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
          <body name="b4" pos="0.4 0 0">
            <joint name="j4" type="hinge" axis="0 0 1" range="-1.75 1.75"/>
            <geom name="a4" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
            <site name="tip" pos="0.4 0 0"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="start" qpos="0 1.2 1.2 1.2"/>
    <key name="goal" qpos="3.14159 -1.2 -1.2 -1.2"/>
  </keyframe>
</mujoco>"#;

/// Plan (extra flags `extra`) and validate: validate's exit code and the report's joint-range
/// violations.
fn violations(extra: &[&str]) -> (i32, usize) {
    let (code, err, v) = plan_and_validate(LIMITED, extra);
    assert_eq!(code, 0, "{extra:?}: {err}");
    let (vcode, r) = v.expect("a plan");
    (vcode, r["joint_range_violations"].as_array().unwrap().len())
}

#[test]
fn a_limited_chain_plans_inside_its_ranges() {
    assert_eq!(violations(&[]), (0, 0), "the default plan validates clear");
    let (code, n) = violations(&["--allow-arm-contacts"]);
    assert_eq!(code, 1, "the obstacle-only plan does not validate");
    assert!(n > 0, "the obstacle-only plan leaves the ranges");
}

/// Where only the ranges block (the base joint limited to +-1.6 rad, a post on +x), `bfa plan`
/// proves there is no in-range path: exit 3 with a reason that says the obstacles alone allow
/// one; the obstacle-only plan exists and leaves the base joint's range.
#[test]
fn where_only_the_ranges_block_the_verdict_is_a_proof() {
    let m = crate::common::model_arg("planar_2arm_range_nopath.xml");
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("p.json").display().to_string();
    let (code, _, err) = crate::common::bfa_text(&["plan", &m, "--out", &plan, "--quiet"]);
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("inside its joint ranges") && err.contains("the obstacles alone allow a path"),
        "{err}"
    );
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    assert_eq!(written["verdict"]["kind"], "no_path", "{written}");
    assert_eq!(written["steps"].as_array().map(Vec::len), Some(0));
    obstacle_only_leaves_the_base_range("planar_2arm_range_nopath.xml");
}

/// The obstacle-only plan of bundled model `model` exists and leaves the base joint `j1`'s
/// range (so the ranges are what blocks the default plan).
fn obstacle_only_leaves_the_base_range(model: &str) {
    let xml = std::fs::read_to_string(crate::common::model_path(model)).unwrap();
    let (code, err, v) = plan_and_validate(&xml, &["--allow-arm-contacts"]);
    assert_eq!(code, 0, "{model}: {err}");
    let (vcode, r) = v.expect("a plan");
    assert_eq!(
        vcode, 1,
        "{model}: the obstacle-only plan does not validate"
    );
    let outside = r["joint_range_violations"].as_array().unwrap();
    assert!(
        outside.iter().any(|x| x.to_string().contains("j1")),
        "{model}: the base joint leaves its range: {outside:?}"
    );
}

/// A held group with ranges (`held_bar_post_limited150`: two 3-arm manipulators carrying a bar
/// under a post, every joint within 150 degrees): the default plan keeps every hinge inside
/// its range with the chains closed and validates clear; the obstacle-only plan leaves the
/// ranges, so the ranges do bind here.
#[test]
fn a_held_group_plans_inside_its_ranges() {
    let xml =
        std::fs::read_to_string(crate::common::model_path("held_bar_post_limited150.xml")).unwrap();
    plans_clear_inside_its_ranges(&xml);
    let (code, err, v) = plan_and_validate(&xml, &["--allow-arm-contacts"]);
    assert_eq!(code, 0, "{err}");
    let (vcode, r) = v.expect("a plan");
    assert_eq!(vcode, 1, "the obstacle-only plan does not validate");
    assert!(
        !r["joint_range_violations"].as_array().unwrap().is_empty(),
        "the obstacle-only plan leaves the ranges"
    );
}

/// A held group where only the ranges block (`held_ball_range_nopath`: one manipulator holding
/// a ball, its base joint limited to +-1.6 rad, a post on +x): exit 3 from the product graph
/// over the tip tower inside the ranges, with a reason that says so; the obstacle-only plan
/// exists and leaves the base joint's range.
#[test]
fn where_only_the_ranges_block_a_held_group_the_verdict_is_a_proof() {
    let m = crate::common::model_arg("held_ball_range_nopath.xml");
    let (code, _, err) = crate::common::bfa_text(&["plan", &m, "--quiet"]);
    assert_eq!(code, 3, "{err}");
    assert!(
        err.contains("no path inside the joint ranges for the manipulators holding 'ball'")
            && err.contains("the obstacles alone allow them to carry it"),
        "{err}"
    );
    obstacle_only_leaves_the_base_range("held_ball_range_nopath.xml");
}

/// `held_bar_post_limited150` with lopsided ranges close round the keyframes (the elbows and
/// wrists within 0.3 rad of their start-to-goal span, the bases free): the grid walk keeps the
/// hinges inside, but its continuous form (exact arm lengths) takes one a few milliradians
/// past, so the held following asks that range for more room and walks again. The plan
/// validates clear with no joint outside its range.
#[test]
fn a_held_group_keeps_its_continuous_plan_inside_tight_ranges() {
    let base =
        std::fs::read_to_string(crate::common::model_path("held_bar_post_limited150.xml")).unwrap();
    let joint = |name: &str, range: &str| {
        let from = format!(
            r#"<joint name="{name}" type="hinge" axis="0 0 1" range="-2.617994 2.617994"/>"#
        );
        let to = format!(r#"<joint name="{name}" type="hinge" axis="0 0 1"{range}/>"#);
        (from, to)
    };
    let mut xml = base.clone();
    for (name, range) in [
        ("m1_j1", ""),
        ("m1_j2", r#" range="-1.0684 -0.417864""#),
        ("m1_j3", r#" range="-1.12007 0.06679""#),
        ("m2_j1", ""),
        ("m2_j2", r#" range="0.417864 1.0684""#),
        ("m2_j3", r#" range="-0.06679 1.12007""#),
    ] {
        let (from, to) = joint(name, range);
        assert!(xml.contains(&from), "{name} in the bundled model");
        xml = xml.replace(&from, &to);
    }
    plans_clear_inside_its_ranges(&xml);
}

/// The default plan of model `xml` exists and validates clear, no joint outside its range.
fn plans_clear_inside_its_ranges(xml: &str) {
    let (code, err, v) = plan_and_validate(xml, &[]);
    assert_eq!(code, 0, "{err}");
    let (vcode, r) = v.expect("a plan");
    assert_eq!(vcode, 0, "the plan validates clear: {r}");
    assert_eq!(
        r["joint_range_violations"].as_array().map(Vec::len),
        Some(0)
    );
}

/// Ball joints (`spatial_6arms_limited60`: six ball-joint arms, every rotation angle at most
/// 60 degrees): a limited ball joint of a chain straight at rest keeps its start twist (none
/// here: for arms along +z, no z part in its quaternion), so its rotation angle is the bend
/// between two arms and the planner keeps it inside the range; the plan validates clear with
/// zero range violations.
#[test]
fn limited_ball_joints_plan_inside_their_rotation_angles() {
    let xml =
        std::fs::read_to_string(crate::common::model_path("spatial_6arms_limited60.xml")).unwrap();
    plans_clear_inside_its_ranges(&xml);
    let m = crate::common::model_arg("spatial_6arms_limited60.xml");
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("p.json").display().to_string();
    let (code, _, err) = crate::common::bfa_text(&["plan", &m, "--out", &plan, "--quiet"]);
    assert_eq!(code, 0, "{err}");
    let written: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    let steps = written["steps"].as_array().unwrap();
    let mut bent = 0;
    for (t, st) in steps.iter().enumerate() {
        let q: Vec<f64> = (st["qpos"].as_array().unwrap().iter())
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(q.len(), 24, "six ball joints");
        for j in 0..6 {
            let (w, x, y, z) = (q[4 * j], q[4 * j + 1], q[4 * j + 2], q[4 * j + 3]);
            assert!(z.abs() < 1e-9, "step {t}, joint {}: twist {z}", j + 1);
            let angle = 2.0 * (x * x + y * y).sqrt().atan2(w.abs());
            assert!(
                angle <= 60f64.to_radians() + 1e-9,
                "step {t}, joint {}",
                j + 1
            );
            bent += usize::from(angle > 0.1);
        }
    }
    assert!(bent > 0, "the plan bends its joints");
}
