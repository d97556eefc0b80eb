//! MuJoCo through mujoco-rs: a bundled model loads, and kinematics + collision find exactly
//! the contacts the geometry implies.

use bfa::harness::Probe;

use crate::common::model;

#[test]
fn loads_the_bundled_planar_model_by_the_convention() {
    let m = model("planar_2arm_block.xml");
    let s = &m.scene;
    assert_eq!(s.manipulators.len(), 1);
    let man = &s.manipulators[0];
    assert_eq!(man.name, "m1");
    let lengths: Vec<f64> = man.arms.iter().map(|a| a.length).collect();
    assert!((lengths[0] - 0.5).abs() < 1e-12 && (lengths[1] - 0.7).abs() < 1e-12);
    assert_eq!(s.obstacles.len(), 1);
    assert_eq!(s.obstacles[0].name, "block");
    // Keyframe joint positions come from MuJoCo's kinematics.
    assert!((man.start[2] - nalgebra::Vector3::new(1.2, 0.0, 0.0)).norm() < 1e-9);
    assert!((man.goal[2] - nalgebra::Vector3::new(-1.2, 0.0, 0.0)).norm() < 1e-9);
}

#[test]
fn clear_configuration_has_no_contacts() {
    let m = model("planar_2arm_block.xml");
    let mut probe = Probe::new(&m.mj);
    let contacts = probe.contacts_at(&[0.0, 0.0]).unwrap();
    assert!(
        contacts.is_empty(),
        "arm along +x touches nothing: {contacts:?}"
    );
}

#[test]
fn arm_raised_into_the_block_reports_that_contact_with_penetration() {
    let m = model("planar_2arm_block.xml");
    let mut probe = Probe::new(&m.mj);
    // Arm pointing along +y: the second arm spans y in [0.5, 1.2]; the block spans [0.8, 1.2].
    let contacts = probe
        .contacts_at(&[std::f64::consts::FRAC_PI_2, 0.0])
        .unwrap();
    assert!(!contacts.is_empty(), "expected a contact");
    for c in &contacts {
        let mut pair = [c.geom1.as_str(), c.geom2.as_str()];
        pair.sort();
        assert_eq!(pair, ["block", "m1_arm2"], "unexpected contact {c:?}");
        assert!(c.dist < 0.0, "penetration has negative distance: {c:?}");
        // The arm's axis is x = 0 with radius 0.02 inside the box: depth is at least the radius.
        assert!(
            -c.dist >= 0.02 - 1e-9,
            "depth {} below the capsule radius",
            -c.dist
        );
    }
}

#[test]
fn wrong_qpos_size_is_an_error_not_a_panic() {
    let m = model("planar_2arm_block.xml");
    let mut probe = Probe::new(&m.mj);
    let err = probe.contacts_at(&[0.0]).unwrap_err();
    assert!(err.to_string().contains("qpos has 2"), "{err}");
}
