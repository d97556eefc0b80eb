//! Bad plans (and reports) for `validate` and `record` (issue 20): each is exit 2 with a
//! message that names the plan file, the step, the joint or field and the value; never a
//! panic, a hang, a silent fix or a false "clear"; `record` leaves no file behind. Each bad
//! plan is a bundled model's plan (made by the binary) with one mutation.
//!
//! | bad input | exit | message (after `error: <plan file>: `) | test |
//! |---|---|---|---|
//! | ball quaternion scaled by 1e155 at every step (`validate` said clear) | 2 | `step 0: the quaternion of joint 'arm_j2' (qpos[4..8]) is [1e155, 0.0, 0.0, 0.0], of norm 1e155; a plan's quaternions must be of unit norm within 1e-6 (bfa does not normalise them)` | `a_scaled_ball_quaternion_is_rejected_not_clear` |
//! | ball quaternion scaled by 1 + 1e-5 | 2 | the same, of norm 1.00001e0 | `a_slightly_scaled_quaternion_is_rejected_a_rounded_one_passes` |
//! | ball quaternion scaled by 1 + 1e-9 | as the unmutated plan | (within the tolerance) | `a_slightly_scaled_quaternion_is_rejected_a_rounded_one_passes` |
//! | zero ball quaternion (MuJoCo took it as the identity) | 2 | `... joint 'arm_j1' (qpos[0..4]) is [0.0, 0.0, 0.0, 0.0], of norm 0e0 ...` | `a_zero_ball_quaternion_is_rejected_not_taken_as_identity` |
//! | zero free-joint (work-piece) quaternion | 2 | `... joint 'bar_free' (qpos[9..13]) ...` | `a_zero_work_piece_quaternion_is_rejected` |
//! | NaN in a qpos (library; JSON cannot hold one) | - | `step 2: qpos[1] (joint 'arm_j2') is NaN, not a finite number` | `a_non_finite_qpos_is_rejected_naming_the_joint` |
//! | qpos value 1e999 in the file | 2 | `not a valid bfa plan: number out of range ...` | `a_qpos_out_of_the_f64_range_is_invalid_json_for_a_plan` |
//! | a step's qpos one value short, `validate` | 2 | `step 4 has 1 qpos values, the model has 2` | `a_short_qpos_is_rejected_by_validate_and_record` |
//! | the same, `record --save` (it panicked, left a partial .rrd) | 2, no file | the same | `a_short_qpos_is_rejected_by_validate_and_record` |
//! | a step's qpos one value long, `record` | 2, no file | `step 4 has 3 qpos values, the model has 2` | `a_long_qpos_is_rejected_by_record` |
//! | `record` of a plan for another model (it recorded it) | 2, no file | `the plan was made for another model: model sha256 ... in the plan, ... for .../fig2_3arms.xml` | `record_rejects_a_plan_for_another_model_as_validate_does` |
//! | plan's joint names edited, `validate` and `record` | 2 | `the plan was made for another model: qpos size 2 and joints [...] in the plan, 2 and [...] in the model` | `record_rejects_a_plan_for_another_model_as_validate_does` |
//! | work-piece moved 1e9 m in one step (`validate` never ended) | 2, at once | `step 40 moves the work-piece 'bar' by up to 1.000e9 m from step 39: 2.000e11 checks no more than 0.0050 m apart, more than the 10000 a step may take (a step of a plan moves every joint about one grid cell)` | `a_work_piece_moved_far_in_one_step_is_rejected_at_once` |
//! | work-piece moved 1e4 m in one step (took 8 s) | 2, at once | the same, `1.000e4 m`, `2.000e6 checks` | `a_work_piece_moved_far_in_one_step_is_rejected_at_once` |
//! | work-piece moved 60 m in one step | 2 | the same, `by up to 60.0157 m`, `1.200e4 checks` | `a_work_piece_moved_within_the_check_cap_is_replayed` |
//! | work-piece moved 40 m in one step (8000 checks) | 1 | replayed: contacts | `a_work_piece_moved_within_the_check_cap_is_replayed` |
//! | an arm swung by 3 rad in one step (as the harness's fault injections do) | 0 or 1 | replayed, not refused | `an_arm_swung_across_its_reach_in_one_step_is_replayed_not_refused` |
//! | a hinge a full turn further from one step on (same poses; the turn's sweep was never checked) | 2 | `step 10 turns joint 'arm_j1' of manipulator 'arm' by 6.3794 rad from step 9; a step turns a hinge at most three quarters of a turn (4.7124 rad)` | `a_hinge_turning_the_long_way_round_is_rejected` |
//! | grid cell 0, `validate` and `record` | 2 | `grid: 'cell' is 0; it must be a positive finite number of metres` | `an_unusable_grid_is_rejected` |
//! | grid cell -0.05 | 2 | `grid: 'cell' is -0.05; ...` | `an_unusable_grid_is_rejected` |
//! | grid dims [0, 81, 1], `record` | 2 | `grid: 'dims' is [0, 81, 1]; it must be at least one point per axis` | `an_unusable_grid_is_rejected` |
//! | reachable point outside the grid (no-path plan), `record` | 2, no file | `verdict: reachable point 0 of level 0 is [-1, 0, 0], outside the plan's grid of [81, 81, 1] points` | `a_reachable_point_outside_the_grid_is_rejected` |
//! | `validate` of a no-path plan | 2 | `the plan has no steps (its verdict is no path): nothing to validate` | `a_no_path_plan_has_nothing_to_validate` |
//! | `record --report` of another plan's report | 2, no file | `<report>: the report's 'steps' is for 59 steps, the plan has 60` | `record_rejects_a_report_of_another_plan` |
//! | `record --report` of a report of version 9 | 2, no file | `<report>: this is a 'bfa-report' report of version 9; bfa reads 'bfa-report' version 1` | `record_rejects_a_report_of_another_plan` |
//! | arm geom not in the MuJoCo model (library; it panicked) | - | `the model's arm geom 'nowhere' is not found by name in the compiled MuJoCo model; bfa needs it named` | `an_arm_geom_missing_from_the_model_is_an_error_not_a_panic` |
//! | a model whose arm geom has no name, `plan` then `validate` (it panicked) | 2 | the loader's refusal, or the one above with `geom#<id>` | `an_unnamed_arm_geom_is_never_a_panic` |

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use bfa::harness::{ValidateError, ValidateOptions, validate};
use serde_json::Value;

use crate::common::{bfa_text, model, model_arg};

/// A bundled model planned by the binary in a fresh folder: (folder, plan file, plan JSON).
fn planned(name: &str) -> (tempfile::TempDir, PathBuf, Value) {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("plan.json");
    let (code, _, err) = bfa_text(&["plan", &model_arg(name), "--out", &s(&plan), "--quiet"]);
    assert!(code == 0 || code == 3, "plan {name}: {err}");
    let v = serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    (dir, plan, v)
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Write `v` as `<dir>/<name>` and return the path.
fn write(dir: &tempfile::TempDir, name: &str, v: &Value) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, serde_json::to_string_pretty(v).unwrap()).unwrap();
    p
}

/// `bfa validate <model> <plan>`: (exit code, stdout, stderr).
fn validate_cli(name: &str, plan: &Path) -> (i32, String, String) {
    bfa_text(&["validate", &model_arg(name), &s(plan)])
}

/// `bfa record <model> <plan> --save <dir>/out.rrd` (and `--report`): (exit code, stderr,
/// whether the .rrd exists afterwards).
fn record_cli(name: &str, plan: &Path, report: Option<&Path>) -> (i32, String, bool) {
    let rrd = plan.with_file_name("out.rrd");
    let mut args = vec!["record".to_string(), model_arg(name), s(plan)];
    if let Some(r) = report {
        args.extend(["--report".into(), s(r)]);
    }
    args.extend(["--save".into(), s(&rrd)]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, _, err) = bfa_text(&args);
    (code, err, rrd.exists())
}

/// Assert a clean refusal: exit 2, no panic, the plan file and every `parts` named.
fn refused(what: &str, (code, out, err): (i32, String, String), plan: &Path, parts: &[&str]) {
    assert_eq!(
        code, 2,
        "{what}: exit 2 expected\nstdout: {out}\nstderr: {err}"
    );
    assert!(!err.contains("panicked"), "{what}: {err}");
    assert!(err.contains(&s(plan)), "{what}: names the plan file: {err}");
    for p in parts {
        assert!(err.contains(p), "{what}: names {p:?}: {err}");
    }
}

/// The qpos of step `t`, mutable.
fn qpos(v: &mut Value, t: usize) -> &mut Vec<Value> {
    v["steps"][t]["qpos"].as_array_mut().unwrap()
}

fn scale(q: &mut [Value], from: usize, factor: f64) {
    for x in &mut q[from..from + 4] {
        *x = (x.as_f64().unwrap() * factor).into();
    }
}

#[test]
fn a_scaled_ball_quaternion_is_rejected_not_clear() {
    let (dir, plan, mut v) = planned("spatial_6arms.xml");
    let (code, _, err) = validate_cli("spatial_6arms.xml", &plan);
    assert!(
        code == 0 || code == 1,
        "the unmutated plan validates: {err}"
    );
    // arm_j2's quaternion is qpos[4..8]; scale it at every step, as a whole plan would be.
    let n = v["steps"].as_array().unwrap().len();
    for t in 0..n {
        scale(qpos(&mut v, t), 4, 1e155);
    }
    let bad = write(&dir, "scaled.json", &v);
    refused(
        "scaled quaternion",
        validate_cli("spatial_6arms.xml", &bad),
        &bad,
        &["step 0", "'arm_j2'", "qpos[4..8]", "e155", "unit norm"],
    );
    let (code, err, rrd) = record_cli("spatial_6arms.xml", &bad, None);
    assert!(code == 2 && !rrd && err.contains("'arm_j2'"), "{err}");
}

#[test]
fn a_slightly_scaled_quaternion_is_rejected_a_rounded_one_passes() {
    let (dir, plan, v) = planned("spatial_6arms.xml");
    let (code, out, _) = validate_cli("spatial_6arms.xml", &plan);
    let mut off = v.clone();
    scale(qpos(&mut off, 3), 8, 1.0 + 1e-5);
    let bad = write(&dir, "off.json", &off);
    refused(
        "quaternion of norm 1 + 1e-5",
        validate_cli("spatial_6arms.xml", &bad),
        &bad,
        &["step 3", "'arm_j3'", "qpos[8..12]", "1e-6"],
    );
    // Within the tolerance: the same verdict as the plan itself (nothing is refused).
    let mut near = v;
    scale(qpos(&mut near, 3), 8, 1.0 + 1e-9);
    let ok = write(&dir, "near.json", &near);
    let (code2, out2, err2) = validate_cli("spatial_6arms.xml", &ok);
    assert_eq!(code2, code, "{err2}");
    assert_eq!(
        out2.lines().last(),
        out.lines().last(),
        "the same verdict: {out2}"
    );
}

#[test]
fn a_zero_ball_quaternion_is_rejected_not_taken_as_identity() {
    let (dir, _, mut v) = planned("spatial_6arms.xml");
    for x in &mut qpos(&mut v, 5)[0..4] {
        *x = 0.0.into();
    }
    let bad = write(&dir, "zero.json", &v);
    refused(
        "zero quaternion",
        validate_cli("spatial_6arms.xml", &bad),
        &bad,
        &["step 5", "'arm_j1'", "[0.0, 0.0, 0.0, 0.0]", "norm 0e0"],
    );
}

#[test]
fn a_zero_work_piece_quaternion_is_rejected() {
    let (dir, _, mut v) = planned("fig10_bar_gap.xml");
    // bar_free: position qpos[6..9], quaternion qpos[9..13].
    for x in &mut qpos(&mut v, 7)[9..13] {
        *x = 0.0.into();
    }
    let bad = write(&dir, "zero.json", &v);
    refused(
        "zero work-piece quaternion",
        validate_cli("fig10_bar_gap.xml", &bad),
        &bad,
        &["step 7", "'bar_free'", "qpos[9..13]"],
    );
}

#[test]
fn a_non_finite_qpos_is_rejected_naming_the_joint() {
    let (_dir, plan, _) = planned("fig2_2arms.xml");
    let m = model("fig2_2arms.xml");
    let mut p = bfa::planfile::read(&plan).unwrap();
    p.steps[2].qpos[1] = f64::NAN;
    let e = validate(&m, &p, &ValidateOptions::default()).unwrap_err();
    assert!(
        matches!(
            e,
            ValidateError::NonFinite {
                step: 2,
                index: 1,
                ..
            }
        ),
        "{e:?}"
    );
    let text = e.to_string();
    assert!(text.contains("'arm_j2'") && text.contains("NaN"), "{text}");
    p.steps[2].qpos[1] = f64::INFINITY;
    let e = bfa::harness::check_plan_fits(&m, &p).unwrap_err();
    assert!(e.to_string().contains("is inf"), "{e}");
}

#[test]
fn a_qpos_out_of_the_f64_range_is_invalid_json_for_a_plan() {
    let (dir, plan, _) = planned("fig2_2arms.xml");
    let v: Value = serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    let mut text = serde_json::to_string(&v).unwrap();
    let first = v["steps"][0]["qpos"][0].to_string();
    text = text.replacen(&format!("\"qpos\":[{first}"), "\"qpos\":[1e999", 1);
    let bad = dir.path().join("huge.json");
    std::fs::write(&bad, text).unwrap();
    refused(
        "qpos 1e999",
        validate_cli("fig2_2arms.xml", &bad),
        &bad,
        &["out of range"],
    );
}

#[test]
fn a_short_qpos_is_rejected_by_validate_and_record() {
    let (dir, _, mut v) = planned("fig2_2arms.xml");
    qpos(&mut v, 4).pop();
    let bad = write(&dir, "short.json", &v);
    let msg = ["step 4 has 1 qpos values, the model has 2"];
    refused(
        "short qpos",
        validate_cli("fig2_2arms.xml", &bad),
        &bad,
        &msg,
    );
    let (code, err, rrd) = record_cli("fig2_2arms.xml", &bad, None);
    refused("record short qpos", (code, String::new(), err), &bad, &msg);
    assert!(!rrd, "no .rrd is left behind");
}

#[test]
fn a_long_qpos_is_rejected_by_record() {
    let (dir, _, mut v) = planned("fig2_2arms.xml");
    qpos(&mut v, 4).push(0.0.into());
    let bad = write(&dir, "long.json", &v);
    let (code, err, rrd) = record_cli("fig2_2arms.xml", &bad, None);
    refused(
        "record long qpos",
        (code, String::new(), err),
        &bad,
        &["step 4 has 3 qpos values, the model has 2"],
    );
    assert!(!rrd, "no .rrd is left behind");
}

#[test]
fn record_rejects_a_plan_for_another_model_as_validate_does() {
    let (dir, plan, mut v) = planned("fig2_2arms.xml");
    let (code, err, rrd) = record_cli("fig2_3arms.xml", &plan, None);
    refused(
        "record for another model",
        (code, String::new(), err.clone()),
        &plan,
        &["the plan was made for another model", "fig2_3arms.xml"],
    );
    assert!(!rrd, "no .rrd is left behind");
    let (_, _, verr) = validate_cli("fig2_3arms.xml", &plan);
    assert_eq!(
        verr, err,
        "record and validate refuse it with the same words"
    );

    v["model"]["joint_names"][1] = "elbow".into();
    let bad = write(&dir, "joints.json", &v);
    let parts = ["the plan was made for another model", "\"elbow\""];
    refused(
        "joint names",
        validate_cli("fig2_2arms.xml", &bad),
        &bad,
        &parts,
    );
    let (code, err, rrd) = record_cli("fig2_2arms.xml", &bad, None);
    refused(
        "record joint names",
        (code, String::new(), err),
        &bad,
        &parts,
    );
    assert!(!rrd);
}

/// Move the work-piece (fig10_bar_gap's bar, qpos[6..9]) by `dx` along x at step 40.
fn bar_moved(dx: f64) -> (tempfile::TempDir, PathBuf) {
    let (dir, _, mut v) = planned("fig10_bar_gap.xml");
    let q = qpos(&mut v, 40);
    q[6] = (q[6].as_f64().unwrap() + dx).into();
    let bad = write(&dir, "far.json", &v);
    (dir, bad)
}

#[test]
fn a_work_piece_moved_far_in_one_step_is_rejected_at_once() {
    for (dx, shown) in [(1e9, "by up to 1.000e9 m"), (1e4, "by up to 1.000e4 m")] {
        let (_dir, bad) = bar_moved(dx);
        let t0 = Instant::now();
        let got = validate_cli("fig10_bar_gap.xml", &bad);
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "no replay of the motion: {:?}",
            t0.elapsed()
        );
        refused(
            "far work-piece",
            got,
            &bad,
            &[
                "step 40 moves the work-piece 'bar'",
                shown,
                "from step 39",
                "more than the 10000 a step may take",
            ],
        );
    }
}

#[test]
fn a_work_piece_moved_within_the_check_cap_is_replayed() {
    // The bar's checks are 5 mm apart (a quarter of the thinnest arm radius): 40 m is about
    // 8000 checks, under the cap of 10000, so the step is replayed (and the bar, away from
    // its grasps and through the walls, is not clear); 60 m is about 12000, over it.
    let (_dir, ok) = bar_moved(40.0);
    let (code, out, err) = validate_cli("fig10_bar_gap.xml", &ok);
    assert_eq!(code, 1, "replayed, with contacts: {out}{err}");
    let (_dir, bad) = bar_moved(60.0);
    refused(
        "60 m",
        validate_cli("fig10_bar_gap.xml", &bad),
        &bad,
        &[
            "step 40",
            "by up to 60.",
            "e4 checks no more than 0.0050 m apart",
        ],
    );
}

#[test]
fn an_arm_swung_across_its_reach_in_one_step_is_replayed_not_refused() {
    // A teleport within the arm's reach is a plan the harness can replay (its fault
    // injections are such steps): bounded by the model, it is checked, not refused.
    let (dir, _, mut v) = planned("fig2_2arms.xml");
    let q = qpos(&mut v, 20);
    q[0] = (q[0].as_f64().unwrap() + 3.0).into();
    let swung = write(&dir, "swing.json", &v);
    let (code, out, err) = validate_cli("fig2_2arms.xml", &swung);
    assert!(code == 0 || code == 1, "replayed: {out}{err}");
}

#[test]
fn a_hinge_turning_the_long_way_round_is_rejected() {
    let (dir, plan, mut v) = planned("fig2_2arms.xml");
    let (code, _, err) = validate_cli("fig2_2arms.xml", &plan);
    assert_eq!(code, 0, "the unmutated plan is clear: {err}");
    // The same poses at every step, but from step 10 on arm_j1 is a full turn further: the
    // motion into step 10 sweeps the whole circle, which checks counted from its ends miss.
    let n = v["steps"].as_array().unwrap().len();
    for t in 10..n {
        let q = qpos(&mut v, t);
        q[0] = (q[0].as_f64().unwrap() + std::f64::consts::TAU).into();
    }
    let bad = write(&dir, "turn.json", &v);
    refused(
        "long turn",
        validate_cli("fig2_2arms.xml", &bad),
        &bad,
        &[
            "step 10",
            "'arm_j1'",
            "from step 9",
            "three quarters of a turn",
        ],
    );
}

#[test]
fn an_unusable_grid_is_rejected() {
    let (dir, _, v) = planned("fig2_2arms.xml");
    for (field, value, shown) in [
        ("cell", Value::from(0.0), "'cell' is 0;"),
        ("cell", Value::from(-0.05), "'cell' is -0.05;"),
        (
            "dims",
            serde_json::json!([0, 81, 1]),
            "'dims' is [0, 81, 1];",
        ),
    ] {
        let mut bad_v = v.clone();
        bad_v["grid"][field] = value;
        let bad = write(&dir, "grid.json", &bad_v);
        refused(
            field,
            validate_cli("fig2_2arms.xml", &bad),
            &bad,
            &["grid:", shown],
        );
        let (code, err, rrd) = record_cli("fig2_2arms.xml", &bad, None);
        refused(field, (code, String::new(), err), &bad, &["grid:", shown]);
        assert!(!rrd);
    }
}

#[test]
fn a_reachable_point_outside_the_grid_is_rejected() {
    let (dir, plan, mut v) = planned("fig2_2arms_nopath.xml");
    let (code, err, rrd) = record_cli("fig2_2arms_nopath.xml", &plan, None);
    assert!(code == 0 && rrd, "the no-path plan records: {err}");
    v["verdict"]["reachable"][0][0] = serde_json::json!([-1, 0, 0]);
    let bad = write(&dir, "outside.json", &v);
    std::fs::remove_file(plan.with_file_name("out.rrd")).unwrap();
    let (code, err, rrd) = record_cli("fig2_2arms_nopath.xml", &bad, None);
    refused(
        "reachable outside",
        (code, String::new(), err),
        &bad,
        &["reachable point 0 of level 0", "[-1, 0, 0]", "[81, 81, 1]"],
    );
    assert!(!rrd);
}

#[test]
fn a_no_path_plan_has_nothing_to_validate() {
    let (_dir, plan, _) = planned("fig2_2arms_nopath.xml");
    refused(
        "no path",
        validate_cli("fig2_2arms_nopath.xml", &plan),
        &plan,
        &["the plan has no steps"],
    );
}

#[test]
fn record_rejects_a_report_of_another_plan() {
    let (dir, plan, mut v) = planned("fig2_2arms.xml");
    let report = dir.path().join("report.json");
    let (code, _, err) = bfa_text(&[
        "validate",
        &model_arg("fig2_2arms.xml"),
        &s(&plan),
        "--report",
        &s(&report),
    ]);
    assert_eq!(code, 0, "{err}");
    // One more step (a copy of the last): the report is of the plan before.
    let last = v["steps"].as_array().unwrap().last().unwrap().clone();
    let n = v["steps"].as_array().unwrap().len();
    v["steps"].as_array_mut().unwrap().push(last);
    let longer = write(&dir, "longer.json", &v);
    let (code, err, rrd) = record_cli("fig2_2arms.xml", &longer, Some(&report));
    assert_eq!(code, 2, "{err}");
    assert!(!rrd && !err.contains("panicked"), "{err}");
    assert!(
        err.contains(&s(&report))
            && err.contains(&format!(
                "the report's 'steps' is for {n} steps, the plan has {}",
                n + 1
            )),
        "{err}"
    );
    let mut r: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    r["version"] = 9.into();
    let v9 = write(&dir, "v9.json", &r);
    let (code, err, rrd) = record_cli("fig2_2arms.xml", &plan, Some(&v9));
    assert!(code == 2 && !rrd, "{err}");
    assert!(err.contains(&s(&v9)) && err.contains("version 9"), "{err}");
}

#[test]
fn an_arm_geom_missing_from_the_model_is_an_error_not_a_panic() {
    let (_dir, plan, _) = planned("fig2_2arms.xml");
    let p = bfa::planfile::read(&plan).unwrap();
    let mut m = model("fig2_2arms.xml");
    m.scene.manipulators[0].arms[0].geom = "nowhere".into();
    let e = validate(&m, &p, &ValidateOptions::default()).unwrap_err();
    assert!(
        matches!(&e, ValidateError::NotInModel { name, .. } if name == "nowhere"),
        "{e:?}"
    );
    assert!(e.to_string().contains("arm geom 'nowhere'"), "{e}");
}

#[test]
fn an_unnamed_arm_geom_is_never_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(crate::common::model_path("fig2_2arms.xml")).unwrap();
    let unnamed = text.replacen("name=\"arm_arm1\" ", "", 1);
    assert_ne!(
        unnamed, text,
        "the fixture names its first arm geom arm_arm1"
    );
    let xml = dir.path().join("unnamed.xml");
    std::fs::write(&xml, unnamed).unwrap();
    let plan = dir.path().join("plan.json");
    let (code, _, err) = bfa_text(&["plan", &s(&xml), "--out", &s(&plan), "--quiet"]);
    assert!(!err.contains("panicked"), "{err}");
    if code == 2 {
        return; // the loader refuses the model: nothing to validate
    }
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = bfa_text(&["validate", &s(&xml), &s(&plan)]);
    assert_eq!(code, 2, "{err}");
    assert!(
        !err.contains("panicked") && err.contains("arm geom 'geom#"),
        "{err}"
    );
}
