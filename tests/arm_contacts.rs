//! Contacts between the arms of different manipulators (issue 16, DESIGN §9): independent
//! manipulators move one at a time with the others parked, so a plan from `bfa plan` has no
//! inter-manipulator contact in MuJoCo; when no order works the outcome is exit 4 with a
//! reason, never a colliding plan; `--allow-arm-contacts` gives the obstacle-only plan.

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
