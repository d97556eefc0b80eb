//! Bad numbers and names in a model (issue 20, the MJCF loader's part): every one is a clear
//! error, exit 2 from every subcommand, that names the file, the element (by name, or
//! `<kind>#<id>` when it has none) and the value. Never a hang, a panic, an obstacle that
//! silently vanishes, a padded keyframe or a quaternion normalised behind the user's back.
//!
//! MuJoCo reads `nan` and `inf` in XML as numbers (it only warns "XML contains a 'NaN'") and
//! compiles them into the model, so the loader checks every number it takes from the compiled
//! model before converting it. A keyframe's qpos is checked as written (MuJoCo's compiler pads
//! a short one from qpos0 and normalises its quaternions, a zero one to the identity).
//! Quaternions must have unit norm within `bfa::mjcf::QUAT_TOL` = 1e-4: a quaternion written
//! with 4 decimals is off by at most about 1e-4, the bundled models (6 decimals) by 2.7e-7.
//!
//! Every line is a test below (messages abridged: each starts with the file's path; `...` is
//! MuJoCo's list of source attributes, "its quat, euler, axisangle, xyaxes, zaxis or fromto"
//! for a geom's or site's quat).
//!
//! | bad input | exit | message |
//! |---|---|---|
//! | obstacle `euler="nan 0 0"` (inspect, plan, validate, check: was a hang) | 2 | `geom 'post': quat is [NaN, NaN, NaN, NaN], not finite (MuJoCo compiles it from ...)` |
//! | obstacle `quat="nan 1 0 0"` | 2 | `geom 'post': quat is [NaN, ...], not finite` |
//! | obstacle `axisangle="0 0 1 nan"` | 2 | `geom 'post': quat is [NaN, ...], not finite` |
//! | obstacle `xyaxes="1 0 0 0 nan 0"` | 2 | `geom 'post': quat is [NaN, ...], not finite` |
//! | obstacle `zaxis="0 inf 1"` | 2 | `geom 'post': quat is [NaN, ...], not finite` |
//! | obstacle `pos="inf 0.8 0"` (was dropped: exit 0) | 2 | `geom 'post': pos is [inf, 0.8, 0.0], not finite (MuJoCo compiles it from its pos or fromto)` |
//! | obstacle capsule `fromto="0 0.8 0 nan 0.8 0"` | 2 | MuJoCo's `nan size in geom` naming 'post' |
//! | obstacle in a body at `pos="1e308 0 0"` with `pos="1e308 ..."` (was `world position is [inf, ...]`) | 2 | `body 'far': pos is [1e308, 0.0, 0.0], beyond 1e6 m in magnitude (MuJoCo compiles it from its pos); ...` |
//! | unnamed obstacle `pos="nan 0.8 0"` | 2 | `geom 'geom#0': pos is [NaN, 0.8, 0.0], not finite` |
//! | static body `euler="0 0 nan"` around the obstacle | 2 | `body 'holder': quat is [NaN, ...], not finite (MuJoCo compiles it from its quat, euler, axisangle, xyaxes or zaxis)` |
//! | arm body `pos="0.4 inf 0"` | 2 | `body 'b2': pos is [0.4, inf, 0.0], not finite (MuJoCo compiles it from its pos)` |
//! | arm body `euler="nan 0 0"` | 2 | `body 'b2': quat is [NaN, ...], not finite` |
//! | arm capsule `fromto="0 0 0 nan 0 0"` | 2 | MuJoCo's `nan size in geom` naming 'a2' |
//! | arm capsule `euler="0 nan 0"` | 2 | `geom 'a2': quat is [NaN, ...], not finite` |
//! | tip site `pos="nan 0 0"` | 2 | `site 'tip': pos is [NaN, 0.0, 0.0], not finite` |
//! | tip site `euler="nan 0 0"` | 2 | `site 'tip': quat is [NaN, ...], not finite` |
//! | hinge `axis="nan 0 1"` (passed the planar check) | 2 | `joint 'j2': axis is [NaN, 0.0, 1.0], not finite (MuJoCo compiles it from its axis)` |
//! | hinge `range="nan 1"` (degrees) | 2 | `joint 'j2': range is [NaN, 0.017453292519943295], not finite (MuJoCo compiles it from its range)` |
//! | hinge `ref="nan"` | 2 | `joint 'j2': qpos0 is [NaN], not finite (MuJoCo compiles it from its ref (hinges), ...)` |
//! | connect `anchor="nan 0 0"` | 2 | `equality 'grasp2': data is [NaN, 0.0, 0.0, NaN, ...], not finite (MuJoCo compiles it from its anchor (connect) or other data)` |
//! | work-piece geom `pos="0 inf 0"` | 2 | `geom 'bar_box': pos is [0.0, inf, 0.0], not finite` |
//! | keyframe qpos `"0 nan"` | 2 | `keyframe 'start': qpos[1] is NaN, not a finite number` |
//! | keyframe qpos `"inf 0"` | 2 | `keyframe 'goal': qpos[0] is inf, not a finite number` |
//! | keyframe qpos too short, `"0"` (was padded, then blamed on an obstacle) | 2 | `keyframe 'start': qpos has 1 number, the model has nq = 2 (MuJoCo would fill the rest from the reference configuration qpos0; give all 2)` |
//! | keyframe without qpos | 2 | `keyframe 'goal': qpos has 0 numbers, the model has nq = 2 (...)` |
//! | keyframe qpos too long, `"0 0 0"` | 2 | MuJoCo's `keyframe 'start': invalid qpos size, expected 2, got 3` |
//! | ball quaternion `0 0 0 0` in a keyframe (was the identity) | 2 | `keyframe 'goal': qpos[0..4], the quaternion of ball joint 'j1', is [0.0, 0.0, 0.0, 0.0] of norm 0.0; give a unit quaternion (w x y z, \|norm - 1\| <= 1e-4): bfa does not normalise it` |
//! | ball quaternion `2 0 0 0` in a keyframe | 2 | `... 'j1', is [2.0, 0.0, 0.0, 0.0] of norm 2.0; ...` |
//! | ball quaternion `1e155 0 0 0` in a keyframe | 2 | `... of norm 1e155; ...` |
//! | ball quaternion of norm 1.001 in a keyframe | 2 | `... of norm 1.001; ...` |
//! | ball quaternion `0.7071 0.7071 0 0` (4 decimals) | 0 | loads |
//! | work-piece free-joint quaternion `0 0 0 0` in a keyframe | 2 | `keyframe 'start': qpos[9..13], the quaternion of free joint 'bar_free', is [0.0, 0.0, 0.0, 0.0] of norm 0.0; ...` |
//! | work-piece free-joint quaternion `0.5 0 0 0` in a keyframe | 2 | `... of norm 0.5; ...` |
//! | arm capsule without a name (`validate` panicked: exit 101) | 2 | `geom#2: the capsule of arm body 'b2' has no name; bfa refers to arm and work-piece geoms by name (in plans, reports and contacts): add name="..."` |
//! | arm capsule without a name, in `bfa check` (was a failing case: exit 1) | 2 | the same, for a broken case |
//! | work-piece geom without a name | 2 | `geom#8: a collidable geom of work-piece 'bar' has no name; bfa refers to arm and work-piece geoms by name (...)` |
//! | work-piece body without a name | 2 | `body#7: the work-piece (the body of free joint 'bar_free') has no name; bfa refers to it by name (...)` |
//! | `bfa_cell` `nan`, `inf`, `0`, `-0.05` or two numbers | 2 | `custom numeric 'bfa_cell': must be one positive number of metres, got [NaN]` |
//! | `bfa_bounds` with `nan` or `inf` | 2 | `custom numeric 'bfa_bounds': must be 4 finite numbers (xmin ymin xmax ymax) for planar models or 6 (...) for spatial ones, got [NaN, -1.0, 1.0, 1.0]` |
//! | `bfa_bounds` with 5 numbers (planar) or 4 (spatial) | 2 | the same |
//! | `bfa_bounds` with a maximum below its minimum | 2 | `custom numeric 'bfa_bounds': has a maximum below its minimum: [1.0, -1.0, -1.0, 1.0]` |
//! | limited hinge `range="-90 90"` (degrees), keyframe value 3.14159 rad (issue 17) | 2 | `keyframe 'goal': joint 'j1' has value 3.141590, outside its range [-1.570796, 1.570796] (radians for hinge and ball joints, as compiled)` |
//! | limited ball `range="0 30"`, keyframe turned 90 degrees | 2 | `keyframe 'goal': joint 'j1' has rotation angle 1.570796, outside its range [0.000000, 0.523599] (...)` |
//! | connect `anchor=""` (was SIGABRT: MuJoCo's XML reader threw `std::bad_optional_access`) | 2 | `line 52: connect 'grasp2': anchor="" holds no number; give 3 numbers, the grasp point in body1's frame (MuJoCo's XML reader aborts the process on an empty one)` |
//! | connect `anchor=" "` (white space only; was SIGABRT) | 2 | the same, `anchor=" "` |
//! | connect with an empty anchor in an `<include>`d file (was SIGABRT) | 2 | `in included file .../grasps.xml, line 4: connect 'grasp2': anchor="" holds no number; ...` |
//! | connect `anchor="abc"`, `"1 2"`, `"1 2 3 4"` | 2 | MuJoCo's `XML Error: bad format in attribute 'anchor'` (`does not have enough data`, `has too much data`), naming `Element 'connect', line 52` |
//! | work-piece geom `size="2e98 0.02 0.02"` (`validate` blamed the plan: "moves the work-piece by up to 3.9e97 m") | 2 | `geom 'bar_box': size is [2e98, 0.02, 0.02], beyond 1e6 m in magnitude (MuJoCo compiles it from its size or fromto); bfa takes positions and sizes up to 1e6 m, past which contact checks lose their precision` |
//! | obstacle `size="0.1 2e98 0.1"`, `pos="1e7 0.8 0"` | 2 | `geom 'post': size is [0.1, 2e98, 0.1], beyond 1e6 m ...`, `geom 'post': pos is [10000000.0, 0.8, 0.0], beyond 1e6 m ...` |
//! | obstacle in a body at `pos="9e5 0 0"` with `pos="9e5 0.8 0"` | 2 | `geom 'post': world position is [1800000.0, 0.8, 0.0], beyond 1e6 m in magnitude (MuJoCo compiles it from the positions and orientations of it and its parent bodies at the reference configuration qpos0); ...` |
//! | arm body `pos="2e98 0 0"`, tip site `pos="1e300 0 0"` | 2 | `body 'b2': pos is [2e98, 0.0, 0.0], beyond 1e6 m ...`, `site 'tip': pos is [1e300, 0.0, 0.0], beyond 1e6 m ...` |
//! | obstacle at `pos="1e6 0.8 0"` (the bound itself) | 0 | loads |
//!
//! Out of range sizes (zero, negative, NaN) and zero quaternions, axes or orientations written
//! in the XML are MuJoCo's own compile errors (exit 2 with MuJoCo's message).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use bfa::mjcf::load;

use crate::common::{model_path, root};

/// One planar manipulator of two arms and one obstacle (`post`).
const PLANAR: &str = r#"<mujoco model="t">
  <worldbody>
    <geom name="post" type="box" pos="0 0.8 0" size="0.1 0.1 0.1"/>
    <body name="m" pos="0 0 0">
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <geom name="a1" type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
      <body name="b2" pos="0.4 0 0">
        <joint name="j2" type="hinge" axis="0 0 1"/>
        <geom name="a2" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
        <site name="tip" pos="0.3 0 0"/>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="start" qpos="0 0"/>
    <key name="goal" qpos="3.14159 0"/>
  </keyframe>
</mujoco>"#;

/// The obstacle of [`PLANAR`], as written.
const POST: &str = r#"<geom name="post" type="box" pos="0 0.8 0" size="0.1 0.1 0.1"/>"#;

/// One spatial manipulator of two ball-joint arms and one obstacle.
const SPATIAL: &str = r#"<mujoco model="s">
  <worldbody>
    <geom name="post" type="box" pos="0.5 0 0.2" size="0.05 0.05 0.2"/>
    <body name="m" pos="0 0 0">
      <joint name="j1" type="ball"/>
      <geom name="a1" type="capsule" fromto="0 0 0 0 0 0.3" size="0.02"/>
      <body name="b2" pos="0 0 0.3">
        <joint name="j2" type="ball"/>
        <geom name="a2" type="capsule" fromto="0 0 0 0 0 0.3" size="0.02"/>
        <site name="tip" pos="0 0 0.3"/>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="start" qpos="1 0 0 0 1 0 0 0"/>
    <key name="goal" qpos="1 0 0 0 1 0 0 0"/>
  </keyframe>
</mujoco>"#;

/// The bundled Fig. 10 model: two manipulators holding a bar (a work-piece with a free joint).
fn bar() -> String {
    std::fs::read_to_string(model_path("fig10_bar_gap.xml")).unwrap()
}

/// `text` with `from` replaced by `to` (which must occur: a fixture edit that misses would
/// test the unchanged fixture).
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "the fixture contains {from}");
    text.replacen(from, to, 1)
}

/// [`PLANAR`] with `from` replaced by `to`.
fn planar(from: &str, to: &str) -> String {
    edit(PLANAR, from, to)
}

/// [`PLANAR`] with its obstacle written as `post`.
fn with_post(post: &str) -> String {
    edit(PLANAR, POST, post)
}

/// [`PLANAR`] with its obstacle, a box, placed by the attributes `place`.
fn box_post(place: &str) -> String {
    with_post(&format!(
        r#"<geom name="post" type="box" {place} size="0.1 0.1 0.1"/>"#
    ))
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// The loader's message for `text` (which it must reject); it names the file.
fn rejected(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "bad.xml", text);
    let s = load(&p)
        .expect_err("the model must be rejected")
        .to_string();
    assert!(
        s.starts_with(&p.display().to_string()),
        "names the file: {s}"
    );
    s
}

/// Assert that the loader rejects `text` with a message containing every one of `want`.
fn rejects(text: &str, want: &[&str]) {
    let s = rejected(text);
    for w in want {
        assert!(s.contains(w), "the message contains {w:?}: {s}");
    }
}

/// Run `bfa args` for at most `secs` seconds: (exit code, stderr and stdout); a run still
/// going then is killed and fails the test (the bad inputs here used to hang).
fn bfa_within(args: &[&str], secs: u64) -> (i32, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bfa"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run bfa");
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = r.read_to_string(&mut s);
            s
        })
    };
    let err = drain(Box::new(child.stderr.take().expect("stderr")));
    let out = drain(Box::new(child.stdout.take().expect("stdout")));
    let t0 = Instant::now();
    let status = loop {
        if let Some(st) = child.try_wait().expect("wait for bfa") {
            break st;
        }
        if t0.elapsed() > Duration::from_secs(secs) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("bfa {args:?} still ran after {secs} s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let text = err.join().unwrap() + &out.join().unwrap();
    (status.code().unwrap_or(-1), text)
}

/// A plan for [`PLANAR`] (any plan: the loader must reject the model before reading it).
fn some_plan(dir: &tempfile::TempDir) -> PathBuf {
    let model = write(dir, "good.xml", PLANAR);
    let plan = dir.path().join("good.json");
    let (code, err) = bfa_within(
        &[
            "plan",
            &model.display().to_string(),
            "--quiet",
            "--out",
            &plan.display().to_string(),
        ],
        120,
    );
    assert_eq!(code, 0, "{err}");
    plan
}

/// `bfa check` arguments for a case of the model `model` (in `dir`, the case's folder), with
/// any recording kept in `dir`.
fn check_args(dir: &tempfile::TempDir, model: &str) -> Vec<String> {
    let case = write(
        dir,
        "case.json",
        &format!(r#"{{"model": "{model}", "expect": {{"verdict": "path"}}}}"#),
    );
    let rec = dir.path().join("recordings").display().to_string();
    let case = case.display().to_string();
    ["check", &case, "--jobs", "1", "--record-failures", &rec]
        .map(String::from)
        .to_vec()
}

// ---- 1. Non-finite numbers: obstacles (the hang and the vanishing obstacle).

#[test]
fn the_fixtures_load() {
    let dir = tempfile::tempdir().unwrap();
    for (name, text) in [("p.xml", PLANAR), ("s.xml", SPATIAL)] {
        load(&write(&dir, name, text)).unwrap_or_else(|e| panic!("{e}"));
    }
    load(&write(&dir, "bar.xml", &bar())).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn an_obstacle_with_a_nan_euler_exits_2_from_every_subcommand_instead_of_hanging() {
    let dir = tempfile::tempdir().unwrap();
    let plan = some_plan(&dir);
    let bad = write(
        &dir,
        "bad.xml",
        &box_post(r#"pos="0 0.8 0" euler="nan 0 0""#),
    );
    let (bad, plan) = (bad.display().to_string(), plan.display().to_string());
    let check = check_args(&dir, "bad.xml");
    for args in [
        vec!["inspect", &bad],
        vec!["plan", &bad, "--quiet"],
        vec!["validate", &bad, &plan],
        check.iter().map(String::as_str).collect(),
    ] {
        let (code, err) = bfa_within(&args, 60);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains("bad.xml") && err.contains("geom 'post': quat is [NaN, NaN, NaN, NaN]"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn an_obstacle_with_a_nan_quat_is_rejected() {
    let text = box_post(r#"pos="0 0.8 0" quat="nan 1 0 0""#);
    rejects(&text, &["geom 'post': quat is [NaN", "not finite", "euler"]);
}

#[test]
fn an_obstacle_with_a_nan_axisangle_is_rejected() {
    let text = box_post(r#"pos="0 0.8 0" axisangle="0 0 1 nan""#);
    rejects(&text, &["geom 'post': quat is [NaN", "axisangle"]);
}

#[test]
fn an_obstacle_with_nan_xyaxes_is_rejected() {
    let text = box_post(r#"pos="0 0.8 0" xyaxes="1 0 0 0 nan 0""#);
    rejects(&text, &["geom 'post': quat is [NaN", "xyaxes"]);
}

#[test]
fn an_obstacle_with_an_infinite_zaxis_is_rejected() {
    let text = box_post(r#"pos="0 0.8 0" zaxis="0 inf 1""#);
    rejects(&text, &["geom 'post': quat is [NaN", "zaxis"]);
}

#[test]
fn an_obstacle_at_an_infinite_position_is_rejected_not_dropped() {
    let text = box_post(r#"pos="inf 0.8 0""#);
    let want = "geom 'post': pos is [inf, 0.8, 0.0], not finite";
    rejects(&text, &[want, "its pos or fromto"]);
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "bad.xml", &text).display().to_string();
    let (code, err) = bfa_within(&["plan", &p, "--quiet"], 60);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn an_obstacle_capsule_with_a_nan_fromto_is_rejected() {
    // MuJoCo derives the size from fromto and rejects the NaN size itself.
    rejects(
        &with_post(r#"<geom name="post" type="capsule" fromto="0 0.8 0 nan 0.8 0" size="0.05"/>"#),
        &["MuJoCo could not compile", "nan size", "'post'"],
    );
}

#[test]
fn an_obstacle_whose_world_position_overflows_is_rejected() {
    let post = r#"<body name="far" pos="1e308 0 0"><geom name="post" type="box" pos="1e308 0.8 0" size="0.1 0.1 0.1"/></body>"#;
    rejects(
        &with_post(post),
        &[
            // Each position is beyond the bound before their sum overflows.
            "body 'far': pos is [1e308, 0.0, 0.0], beyond 1e6 m in magnitude",
            "(MuJoCo compiles it from its pos)",
        ],
    );
}

#[test]
fn an_unnamed_obstacle_with_a_nan_position_is_named_by_its_index() {
    rejects(
        &with_post(r#"<geom type="box" pos="nan 0.8 0" size="0.1 0.1 0.1"/>"#),
        &["geom 'geom#0': pos is [NaN, 0.8, 0.0]"],
    );
}

#[test]
fn a_static_body_with_a_nan_euler_is_rejected() {
    let post = r#"<body name="holder" pos="0 0.8 0" euler="0 0 nan"><geom name="post" type="box" size="0.1 0.1 0.1"/></body>"#;
    rejects(
        &with_post(post),
        &[
            "body 'holder': quat is [NaN",
            "its quat, euler, axisangle, xyaxes or zaxis)",
        ],
    );
}

// ---- 1. Non-finite numbers: the manipulators.

#[test]
fn an_arm_body_at_an_infinite_position_is_rejected() {
    let text = planar(r#""b2" pos="0.4 0 0""#, r#""b2" pos="0.4 inf 0""#);
    let want = "body 'b2': pos is [0.4, inf, 0.0], not finite";
    rejects(&text, &[want, "its pos)"]);
}

#[test]
fn an_arm_body_with_a_nan_euler_is_rejected() {
    let text = planar(r#""b2" pos"#, r#""b2" euler="nan 0 0" pos"#);
    rejects(&text, &["body 'b2': quat is [NaN"]);
}

#[test]
fn an_arm_capsule_with_a_nan_fromto_is_rejected() {
    let text = planar(r#"fromto="0 0 0 0.3 0 0""#, r#"fromto="0 0 0 nan 0 0""#);
    rejects(&text, &["MuJoCo could not compile", "nan size", "'a2'"]);
}

#[test]
fn an_arm_capsule_with_a_nan_euler_is_rejected() {
    rejects(
        &planar(
            r#"<geom name="a2" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>"#,
            r#"<geom name="a2" type="capsule" pos="0.15 0 0" euler="0 nan 0" size="0.02 0.15"/>"#,
        ),
        &["geom 'a2': quat is [NaN"],
    );
}

#[test]
fn a_tip_site_at_a_nan_position_is_rejected() {
    let text = planar(r#""tip" pos="0.3 0 0""#, r#""tip" pos="nan 0 0""#);
    rejects(&text, &["site 'tip': pos is [NaN, 0.0, 0.0], not finite"]);
}

#[test]
fn a_tip_site_with_a_nan_euler_is_rejected() {
    let text = planar(r#""tip" pos"#, r#""tip" euler="nan 0 0" pos"#);
    rejects(&text, &["site 'tip': quat is [NaN"]);
}

#[test]
fn a_hinge_with_a_nan_axis_is_rejected() {
    // A NaN axis passed the "hinges about world z" check (NaN > 1e-6 is false).
    let text = planar(
        r#""j2" type="hinge" axis="0"#,
        r#""j2" type="hinge" axis="nan"#,
    );
    let want = "joint 'j2': axis is [NaN, 0.0, 1.0], not finite";
    rejects(&text, &[want, "its axis)"]);
}

#[test]
fn a_hinge_with_a_nan_range_is_rejected() {
    let text = planar(r#""j2" type"#, r#""j2" limited="true" range="nan 1" type"#);
    rejects(
        &text,
        &["joint 'j2': range is [NaN, ", "not finite", "its range)"],
    );
}

#[test]
fn a_hinge_with_a_nan_ref_is_rejected() {
    let text = planar(r#""j2" type"#, r#""j2" ref="nan" type"#);
    rejects(
        &text,
        &["joint 'j2': qpos0 is [NaN], not finite", "its ref"],
    );
}

// ---- 1. Non-finite numbers: the work-piece and its grasps.

#[test]
fn a_connect_anchor_with_a_nan_is_rejected() {
    let text = edit(&bar(), r#"anchor="-0.25"#, r#"anchor="nan"#);
    rejects(&text, &["equality 'grasp2': data is [NaN", "not finite"]);
}

#[test]
fn a_work_piece_geom_at_an_infinite_position_is_rejected() {
    let text = edit(
        &bar(),
        r#""bar_box" type"#,
        r#""bar_box" pos="0 inf 0" type"#,
    );
    rejects(
        &text,
        &["geom 'bar_box': pos is [0.0, inf, 0.0], not finite"],
    );
}

// ---- 1. and 2. Keyframes: non-finite, too short, too long.

#[test]
fn a_keyframe_with_a_nan_is_rejected_naming_the_index() {
    let text = planar(r#""start" qpos="0 0""#, r#""start" qpos="0 nan""#);
    rejects(
        &text,
        &["keyframe 'start': qpos[1] is NaN, not a finite number"],
    );
}

#[test]
fn a_keyframe_with_an_inf_is_rejected_naming_the_index() {
    let text = planar(r#"qpos="3.14159 0""#, r#"qpos="inf 0""#);
    rejects(
        &text,
        &["keyframe 'goal': qpos[0] is inf, not a finite number"],
    );
}

#[test]
fn a_keyframe_qpos_that_is_too_short_is_rejected_not_padded() {
    let text = planar(r#""start" qpos="0 0""#, r#""start" qpos="0""#);
    let s = rejected(&text);
    assert!(
        s.ends_with(
            "keyframe 'start': qpos has 1 number, the model has nq = 2 (MuJoCo would fill the \
             rest from the reference configuration qpos0; give all 2)"
        ),
        "{s}"
    );
    // The spatial fixture: 8 numbers, 5 given.
    let s = rejected(&edit(
        SPATIAL,
        r#"qpos="1 0 0 0 1 0 0 0""#,
        r#"qpos="1 0 0 0 1""#,
    ));
    let want = "keyframe 'start': qpos has 5 numbers, the model has nq = 8";
    assert!(s.contains(want), "{s}");
}

#[test]
fn a_keyframe_without_qpos_is_rejected_not_taken_as_qpos0() {
    let text = planar(r#" qpos="3.14159 0""#, "");
    rejects(
        &text,
        &["keyframe 'goal': qpos has 0 numbers, the model has nq = 2"],
    );
}

#[test]
fn a_keyframe_qpos_that_is_too_long_keeps_mujocos_message() {
    let text = planar(r#""start" qpos="0 0""#, r#""start" qpos="0 0 0""#);
    let want = "keyframe 'start': invalid qpos size, expected 2, got 3";
    rejects(&text, &["MuJoCo could not compile", want]);
}

// ---- 3. Keyframe quaternions.

/// [`SPATIAL`] with the goal keyframe's first ball quaternion written as `q`.
fn spatial_goal(q: &str) -> String {
    edit(
        SPATIAL,
        r#"<key name="goal" qpos="1 0 0 0 1 0 0 0"/>"#,
        &format!(r#"<key name="goal" qpos="{q} 1 0 0 0"/>"#),
    )
}

#[test]
fn a_zero_ball_quaternion_in_a_keyframe_is_rejected_not_taken_as_the_identity() {
    let s = rejected(&spatial_goal("0 0 0 0"));
    assert!(
        s.ends_with(
            "keyframe 'goal': qpos[0..4], the quaternion of ball joint 'j1', is [0.0, 0.0, 0.0, \
             0.0] of norm 0.0; give a unit quaternion (w x y z, |norm - 1| <= 1e-4): bfa does not \
             normalise it"
        ),
        "{s}"
    );
}

#[test]
fn a_scaled_ball_quaternion_in_a_keyframe_is_rejected_not_normalised() {
    rejects(
        &spatial_goal("2 0 0 0"),
        &["'j1', is [2.0, 0.0, 0.0, 0.0] of norm 2.0;"],
    );
}

#[test]
fn a_huge_ball_quaternion_in_a_keyframe_is_rejected() {
    rejects(&spatial_goal("1e155 0 0 0"), &["'j1'", "of norm 1e155;"]);
}

#[test]
fn a_ball_quaternion_of_norm_1_001_in_a_keyframe_is_rejected() {
    rejects(&spatial_goal("1.001 0 0 0"), &["'j1'", "of norm 1.001"]);
}

#[test]
fn a_ball_quaternion_written_with_4_decimals_loads() {
    // |(0.7071, 0.7071, 0, 0)| = 0.99999 (off by 1e-5, inside the tolerance).
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "ok.xml", &spatial_goal("0.7071 0.7071 0 0"));
    load(&p).unwrap_or_else(|e| panic!("{e}"));
}

/// The bar model with the start keyframe's free-joint quaternion (qpos[9..13]) written as `q`.
fn bar_start_quat(q: &str) -> String {
    let text = bar();
    let start = text
        .lines()
        .find(|l| l.contains(r#"key name="start""#))
        .unwrap()
        .to_string();
    assert!(start.ends_with(r#" 1.0 0.0 0.0 0.0"/>"#), "{start}");
    let bad = format!(
        "{} {q}\"/>",
        &start[..start.len() - r#" 1.0 0.0 0.0 0.0"/>"#.len()]
    );
    edit(&text, &start, &bad)
}

#[test]
fn a_zero_work_piece_quaternion_in_a_keyframe_is_rejected() {
    rejects(
        &bar_start_quat("0 0 0 0"),
        &[
            "keyframe 'start': qpos[9..13], the quaternion of free joint 'bar_free', is [0.0, 0.0, 0.0, 0.0] of norm 0.0;",
        ],
    );
}

#[test]
fn a_scaled_work_piece_quaternion_in_a_keyframe_is_rejected() {
    rejects(
        &bar_start_quat("0.5 0 0 0"),
        &["free joint 'bar_free'", "of norm 0.5;"],
    );
}

// ---- 4. Unnamed arm and work-piece geoms (validate panicked).

/// [`PLANAR`] with its second capsule unnamed.
fn unnamed_capsule() -> String {
    planar(
        r#"<geom name="a2" type="capsule""#,
        r#"<geom type="capsule""#,
    )
}

#[test]
fn an_arm_capsule_without_a_name_is_rejected_naming_its_body() {
    let s = rejected(&unnamed_capsule());
    assert!(
        s.ends_with(
            "geom#2: the capsule of arm body 'b2' has no name; bfa refers to arm and work-piece \
             geoms by name (in plans, reports and contacts): add name=\"...\""
        ),
        "{s}"
    );
}

#[test]
fn validate_on_a_model_with_an_unnamed_arm_capsule_exits_2_not_101() {
    // A plan of the same model with the capsule named, its header made to match the unnamed
    // model (same joints, the unnamed file's hash): before the loader rejected such a model,
    // `validate` read this plan and panicked.
    let dir = tempfile::tempdir().unwrap();
    let plan = some_plan(&dir);
    let text = unnamed_capsule();
    let bad = write(&dir, "bad.xml", &text);
    let sha = {
        use sha2::Digest;
        bfa::mjcf::hex(&sha2::Sha256::digest(text.as_bytes()))
    };
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    json["model"]["sha256"] = sha.into();
    std::fs::write(&plan, serde_json::to_string(&json).unwrap()).unwrap();
    let (bad, plan) = (bad.display().to_string(), plan.display().to_string());
    let (code, err) = bfa_within(&["validate", &bad, &plan], 60);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("bad.xml") && err.contains("arm body 'b2' has no name"),
        "{err}"
    );
}

#[test]
fn check_on_a_model_with_an_unnamed_arm_capsule_is_a_broken_case_not_a_failing_one() {
    let dir = tempfile::tempdir().unwrap();
    write(&dir, "bad.xml", &unnamed_capsule());
    let args = check_args(&dir, "bad.xml");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, text) = bfa_within(&args, 60);
    assert_eq!(code, 2, "{text}");
    assert!(text.contains("arm body 'b2' has no name"), "{text}");
}

#[test]
fn a_work_piece_geom_without_a_name_is_rejected_naming_the_work_piece() {
    let text = edit(&bar(), r#"<geom name="bar_box" type"#, r#"<geom type"#);
    rejects(
        &text,
        &["geom#8: a collidable geom of work-piece 'bar' has no name"],
    );
}

#[test]
fn a_work_piece_body_without_a_name_is_rejected() {
    // The equalities and the contact excludes name the bar: take them out with the name (the
    // model is then rejected for its unheld work-piece, after the name).
    let text = edit(&bar(), r#"<body name="bar" pos"#, r#"<body pos"#);
    let start = text.find("<contact>").unwrap();
    let end = text.find("</equality>").unwrap() + "</equality>".len();
    let text = format!("{}{}", &text[..start], &text[end..]);
    let want = "body#7: the work-piece (the body of free joint 'bar_free') has no name";
    rejects(&text, &[want]);
}

// ---- 5. The <custom> settings.

/// [`PLANAR`] with the numeric `name` written as `data`.
fn with_numeric(text: &str, name: &str, data: &str) -> String {
    edit(
        text,
        "<worldbody>",
        &format!(r#"<custom><numeric name="{name}" data="{data}"/></custom><worldbody>"#),
    )
}

#[test]
fn a_cell_that_is_not_one_positive_finite_number_is_rejected() {
    for (data, shown) in [
        ("nan", "[NaN]"),
        ("inf", "[inf]"),
        ("0", "[0.0]"),
        ("-0.05", "[-0.05]"),
        ("0.05 0.05", "[0.05, 0.05]"),
    ] {
        rejects(
            &with_numeric(PLANAR, "bfa_cell", data),
            &[&format!(
                "custom numeric 'bfa_cell': must be one positive number of metres, got {shown}"
            )],
        );
    }
}

#[test]
fn bounds_with_a_non_finite_number_are_rejected() {
    for (data, shown) in [
        ("nan -1 1 1", "[NaN, -1.0, 1.0, 1.0]"),
        ("-1 -1 inf 1", "[-1.0, -1.0, inf, 1.0]"),
    ] {
        rejects(
            &with_numeric(PLANAR, "bfa_bounds", data),
            &[
                "custom numeric 'bfa_bounds': must be 4 finite numbers",
                &format!("got {shown}"),
            ],
        );
    }
}

#[test]
fn bounds_with_the_wrong_count_are_rejected() {
    rejects(
        &with_numeric(PLANAR, "bfa_bounds", "-1 -1 1 1 1"),
        &[
            "custom numeric 'bfa_bounds': must be 4 finite numbers",
            "got [-1.0, -1.0, 1.0, 1.0, 1.0]",
        ],
    );
    rejects(
        &with_numeric(SPATIAL, "bfa_bounds", "-1 -1 1 1"),
        &[
            "custom numeric 'bfa_bounds'",
            "6 (xmin ymin zmin xmax ymax zmax)",
        ],
    );
}

#[test]
fn bounds_with_a_maximum_below_the_minimum_are_rejected() {
    rejects(
        &with_numeric(PLANAR, "bfa_bounds", "1 -1 -1 1"),
        &["custom numeric 'bfa_bounds': has a maximum below its minimum: [1.0, -1.0, -1.0, 1.0]"],
    );
    rejects(
        &with_numeric(SPATIAL, "bfa_bounds", "-1 -1 1 1 1 -1"),
        &["has a maximum below its minimum"],
    );
}

// ---- 6. Attributes MuJoCo's XML reader aborts on (before it reads the file).

/// The bar model with its body-form grasp's anchor written as `anchor`, and the line of it.
fn bar_anchor(anchor: &str) -> (String, usize) {
    let from = r#"body2="m2_b3" anchor="-0.25 0.0 0.0""#;
    let text = edit(&bar(), from, &format!(r#"body2="m2_b3" anchor="{anchor}""#));
    let line = 1 + text.lines().position(|l| l.contains("anchor=")).unwrap();
    (text, line)
}

#[test]
fn a_connect_with_an_empty_anchor_exits_2_instead_of_aborting() {
    for anchor in ["", " ", "\t "] {
        let dir = tempfile::tempdir().unwrap();
        let (text, line) = bar_anchor(anchor);
        let bad = write(&dir, "bad.xml", &text).display().to_string();
        let want = format!(
            "bad.xml: line {line}: connect 'grasp2': anchor=\"{anchor}\" holds no number; give 3 \
             numbers, the grasp point in body1's frame"
        );
        for args in [vec!["inspect", &bad], vec!["plan", &bad, "--quiet"]] {
            let (code, err) = bfa_within(&args, 60);
            assert_eq!(code, 2, "{args:?}: {err}");
            assert!(err.contains(&want), "{args:?}: {err}");
        }
    }
}

#[test]
fn a_connect_with_a_white_space_anchor_written_as_a_character_reference_is_rejected() {
    rejects(
        &bar_anchor("&#32;&#x9;").0,
        &["connect 'grasp2': anchor=\" \t\" holds no number"],
    );
}

#[test]
fn a_connect_with_an_empty_anchor_in_an_included_file_is_rejected() {
    let dir = tempfile::tempdir().unwrap();
    let (text, _) = bar_anchor("");
    let (a, b) = (
        text.find("<equality>").unwrap(),
        text.find("</equality>").unwrap(),
    );
    let eq = &text[a..b + "</equality>".len()];
    write(
        &dir,
        "grasps.xml",
        &format!("<mujoco>\n  {eq}\n</mujoco>\n"),
    );
    let main = text.replace(eq, r#"<include file="grasps.xml"/>"#);
    let p = write(&dir, "main.xml", &main);
    let s = load(&p).expect_err("rejected").to_string();
    assert!(s.starts_with(&p.display().to_string()), "{s}");
    let line = 2 + eq.lines().position(|l| l.contains("anchor=")).unwrap();
    let want = format!("grasps.xml, line {line}: connect 'grasp2': anchor=\"\" holds no number");
    assert!(s.contains(&want), "{s}");
    // The same file with the anchor given loads: the include is followed, not refused.
    let (good, _) = bar_anchor("-0.25 0.0 0.0");
    let (a, b) = (
        good.find("<equality>").unwrap(),
        good.find("</equality>").unwrap(),
    );
    let eq = &good[a..b + "</equality>".len()];
    write(
        &dir,
        "grasps.xml",
        &format!("<mujoco>\n  {eq}\n</mujoco>\n"),
    );
    load(&p).unwrap_or_else(|e| panic!("{e}"));
}

#[test]
fn a_connect_anchor_that_is_a_word_or_the_wrong_count_is_mujocos_error() {
    for (anchor, want) in [
        ("abc", "bad format in attribute 'anchor'"),
        ("1 2", "attribute 'anchor' does not have enough data"),
        ("1 2 3 4", "attribute 'anchor' has too much data"),
    ] {
        let (text, line) = bar_anchor(anchor);
        rejects(
            &text,
            &[
                "MuJoCo could not compile",
                want,
                &format!("Element 'connect', line {line}"),
            ],
        );
    }
}

#[test]
fn an_empty_anchor_in_a_comment_is_not_an_attribute() {
    let text = edit(
        &bar(),
        "<equality>",
        r#"<equality><!-- <connect anchor=""/> -->"#,
    );
    let dir = tempfile::tempdir().unwrap();
    load(&write(&dir, "ok.xml", &text)).unwrap_or_else(|e| panic!("{e}"));
}

// ---- 7. Positions and sizes beyond bfa::mjcf::MAX_LENGTH (1e6 m).

#[test]
fn a_work_piece_geom_of_size_2e98_is_rejected_by_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    let good = write(&dir, "good.xml", &bar());
    let plan = dir.path().join("good.json");
    let (g, p) = (good.display().to_string(), plan.display().to_string());
    let (code, err) = bfa_within(&["plan", &g, "--quiet", "--out", &p], 120);
    assert_eq!(code, 0, "{err}");
    let text = edit(
        &bar(),
        r#"size="0.3 0.02 0.02""#,
        r#"size="2e98 0.02 0.02""#,
    );
    let bad = write(&dir, "bad.xml", &text).display().to_string();
    // The plan re-stamped for the bad file, so validate gets past "made for another model".
    let sha = {
        use sha2::Digest;
        bfa::mjcf::hex(&sha2::Sha256::digest(text.as_bytes()))
    };
    let mut json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    json["model"]["sha256"] = sha.into();
    std::fs::write(&plan, serde_json::to_string(&json).unwrap()).unwrap();
    let want = "geom 'bar_box': size is [2e98, 0.02, 0.02], beyond 1e6 m in magnitude (MuJoCo \
                compiles it from its size or fromto)";
    for args in [
        vec!["inspect", &bad],
        vec!["plan", &bad, "--quiet"],
        vec!["validate", &bad, &p],
    ] {
        let (code, err) = bfa_within(&args, 60);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(
            err.contains("bad.xml") && err.contains(want),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn an_obstacle_of_a_huge_size_or_at_a_huge_position_is_rejected() {
    let beyond = "beyond 1e6 m in magnitude";
    rejects(
        &with_post(r#"<geom name="post" type="box" pos="0 0.8 0" size="0.1 2e98 0.1"/>"#),
        &["geom 'post': size is [0.1, 2e98, 0.1], ", beyond],
    );
    rejects(
        &box_post(r#"pos="1e7 0.8 0""#),
        &[
            "geom 'post': pos is [10000000.0, 0.8, 0.0], ",
            beyond,
            "its pos or fromto",
        ],
    );
}

#[test]
fn an_obstacle_whose_world_position_is_beyond_the_bound_is_rejected() {
    let post = r#"<body name="far" pos="9e5 0 0"><geom name="post" type="box" pos="9e5 0.8 0" size="0.1 0.1 0.1"/></body>"#;
    rejects(
        &with_post(post),
        &[
            "geom 'post': world position is [1800000.0, 0.8, 0.0], beyond 1e6 m in magnitude",
            "parent bodies at the reference configuration qpos0)",
        ],
    );
}

#[test]
fn an_arm_body_or_a_tip_site_at_a_huge_position_is_rejected() {
    let text = planar(r#""b2" pos="0.4 0 0""#, r#""b2" pos="2e98 0 0""#);
    rejects(&text, &["body 'b2': pos is [2e98, 0.0, 0.0], beyond 1e6 m"]);
    let text = planar(r#""tip" pos="0.3 0 0""#, r#""tip" pos="1e300 0 0""#);
    rejects(
        &text,
        &["site 'tip': pos is [1e300, 0.0, 0.0], beyond 1e6 m"],
    );
}

#[test]
fn an_obstacle_at_the_bound_itself_loads() {
    assert_eq!(bfa::mjcf::MAX_LENGTH, 1e6);
    let dir = tempfile::tempdir().unwrap();
    load(&write(&dir, "ok.xml", &box_post(r#"pos="1e6 0.8 0""#))).unwrap_or_else(|e| panic!("{e}"));
}

// ---- The bundled models: none of them trips a check.

#[test]
fn every_bundled_and_suite_model_still_loads() {
    let mut paths = crate::common::bundled_models();
    let suite = root().join("validation/models");
    for e in std::fs::read_dir(&suite).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "xml") {
            paths.push(p);
        }
    }
    assert!(paths.len() > 30, "{paths:?}");
    for p in paths {
        load(Path::new(&p)).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn a_keyframe_outside_a_joint_range_is_rejected_naming_the_joint_value_and_range() {
    let limited = planar(
        r#"<joint name="j1" type="hinge" axis="0 0 1"/>"#,
        r#"<joint name="j1" type="hinge" axis="0 0 1" range="-90 90"/>"#,
    );
    rejects(
        &limited,
        &[
            "keyframe 'goal': joint 'j1' has value 3.141590",
            "outside its range [-1.570796, 1.570796]",
        ],
    );
    // Inside the range it loads.
    let inside = edit(&limited, r#"qpos="3.14159 0""#, r#"qpos="1.5 0""#);
    let dir = tempfile::tempdir().unwrap();
    load(&write(&dir, "ok.xml", &inside)).unwrap_or_else(|e| panic!("{e}"));
    let p = write(&dir, "bad.xml", &limited).display().to_string();
    let (code, err) = bfa_within(&["plan", &p, "--quiet"], 60);
    assert_eq!(code, 2, "{err}");
    let ball = edit(
        &edit(
            SPATIAL,
            r#"<joint name="j1" type="ball"/>"#,
            r#"<joint name="j1" type="ball" range="0 30"/>"#,
        ),
        r#"<key name="goal" qpos="1 0 0 0 1 0 0 0"/>"#,
        r#"<key name="goal" qpos="0.7071068 0 0 0.7071068 1 0 0 0"/>"#,
    );
    rejects(
        &ball,
        &[
            "keyframe 'goal': joint 'j1' has rotation angle 1.570796",
            "[0.000000, 0.523599]",
        ],
    );
}
