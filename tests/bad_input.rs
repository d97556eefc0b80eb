//! Bad input gets a clear error that names the culprit, and the command line maps it to
//! exit code 2 (no path is 3, a plan 0).

use std::path::{Path, PathBuf};

use bfa::mjcf::{ModelError, load};
use bfa::plan::{PlanError, PlanOptions, plan};

const GOOD: &str = r#"<mujoco model="t">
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

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn model_err(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "m.xml", text);
    let e = load(&p).expect_err("model must be rejected");
    let s = e.to_string();
    assert!(s.contains("m.xml"), "the error names the file: {s}");
    s
}

#[test]
fn the_good_fixture_loads() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "m.xml", GOOD);
    load(&p).unwrap();
}

#[test]
fn slide_joint_is_rejected_naming_the_joint() {
    let s = model_err(&GOOD.replace(
        r#"name="j2" type="hinge" axis="0 0 1""#,
        r#"name="j2" type="slide" axis="1 0 0""#,
    ));
    assert!(s.contains("'j2'") && s.contains("slide"), "{s}");
}

#[test]
fn branching_chain_is_rejected_naming_the_body() {
    let branch = r#"<site name="tip" pos="0.3 0 0"/>
      </body>
      <body name="b3" pos="0.4 0 0">
        <joint name="j3" type="hinge" axis="0 0 1"/>
        <geom name="a3" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
        <site name="tip3" pos="0.3 0 0"/>"#;
    let text = GOOD
        .replace(r#"<site name="tip" pos="0.3 0 0"/>"#, branch)
        .replace(r#"qpos="0 0""#, r#"qpos="0 0 0""#)
        .replace(r#"qpos="3.14159 0""#, r#"qpos="3.14159 0 0""#);
    let s = model_err(&text);
    assert!(s.contains("'m'") && s.contains("branches"), "{s}");
}

#[test]
fn spatial_chain_on_hinges_is_rejected_naming_the_joint() {
    let s = model_err(&GOOD.replace(
        r#"name="j2" type="hinge" axis="0 0 1""#,
        r#"name="j2" type="hinge" axis="0 1 0""#,
    ));
    assert!(s.contains("'j2'") && s.contains("ball joints"), "{s}");
}

#[test]
fn missing_keyframe_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(
        &dir,
        "m.xml",
        &GOOD.replace(r#"<key name="goal" qpos="3.14159 0"/>"#, ""),
    );
    match load(&p).unwrap_err() {
        ModelError::MissingKeyframe { name, .. } => assert_eq!(name, "goal"),
        e => panic!("unexpected {e}"),
    }
}

#[test]
fn a_file_that_is_not_mjcf_passes_on_mujocos_message() {
    let s = model_err("this is not xml at all");
    assert!(s.contains("MuJoCo could not compile"), "{s}");
}

#[test]
fn negative_and_nan_sizes_are_rejected() {
    // MuJoCo's own message names the element.
    let s = model_err(&GOOD.replace(r#"size="0.1 0.1 0.1""#, r#"size="-0.1 0.1 0.1""#));
    assert!(
        s.contains("'post'") && s.contains("must be positive"),
        "{s}"
    );
    let s = model_err(&GOOD.replace(r#"size="0.1 0.1 0.1""#, r#"size="nan 0.1 0.1""#));
    assert!(s.contains("'post'") && s.contains("nan size"), "{s}");
}

fn scene(text: &str) -> bfa::scene::Scene {
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "m.xml", text);
    load(&p).unwrap().scene
}

#[test]
fn start_in_collision_names_the_arm_and_the_obstacle() {
    // Start with the arm raised into the post.
    let s = scene(&GOOD.replace(
        r#"<key name="start" qpos="0 0"/>"#,
        r#"<key name="start" qpos="1.5708 0"/>"#,
    ));
    match plan(&s, &PlanOptions::default(), |_| {}).unwrap_err() {
        PlanError::KeyframeCollision {
            key, arm, obstacle, ..
        } => {
            assert_eq!((key.as_str(), arm, obstacle.as_str()), ("start", 2, "post"));
        }
        e => panic!("unexpected {e}"),
    }
}

#[test]
fn a_cell_larger_than_the_shortest_arm_is_refused() {
    let s = scene(GOOD);
    let opts = PlanOptions {
        cell: Some(0.35),
        ..Default::default()
    };
    let e = plan(&s, &opts, |_| {}).unwrap_err();
    assert!(matches!(e, PlanError::CellTooLarge { .. }), "{e}");
    assert!(e.to_string().contains("'b2'"), "names the arm: {e}");
    let opts = PlanOptions {
        cell: Some(f64::NAN),
        ..Default::default()
    };
    assert!(matches!(
        plan(&s, &opts, |_| {}).unwrap_err(),
        PlanError::BadCell(_)
    ));
}

#[test]
fn a_grid_over_the_memory_limit_is_refused_with_a_coarser_cell_suggested() {
    let s = scene(GOOD);
    let opts = PlanOptions {
        cell: Some(0.01),
        max_memory: Some(1 << 20),
        ..Default::default()
    };
    match plan(&s, &opts, |_| {}).unwrap_err() {
        PlanError::MemoryLimit { suggest, cell, .. } => assert!(suggest > cell),
        e => panic!("unexpected {e}"),
    }
}

use crate::common::{bfa_text as bfa, model_arg as model};

#[test]
fn cli_exit_codes_are_0_for_a_plan_3_for_no_path_2_for_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.json");
    let out_s = out.display().to_string();
    let (code, _, _) = bfa(&["plan", &model("fig2_2arms.xml"), "--out", &out_s, "--quiet"]);
    assert_eq!(code, 0);
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(plan["format"], "bfa-plan");
    assert_eq!(plan["verdict"]["kind"], "path");

    let (code, _, err) = bfa(&[
        "plan",
        &model("fig2_2arms_nopath.xml"),
        "--out",
        &out_s,
        "--quiet",
    ]);
    assert_eq!(code, 3);
    assert!(err.contains("no path for manipulator 'arm'"), "{err}");
    let plan: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(plan["verdict"]["kind"], "no_path");
    assert!(
        err.contains(plan["verdict"]["reason"].as_str().unwrap()),
        "same reason in the file and on stderr"
    );

    let bad = write(&dir, "bad.xml", "<mujoco><worldbody/></mujoco>");
    let (code, _, err) = bfa(&["plan", &bad.display().to_string(), "--quiet"]);
    assert_eq!(code, 2);
    assert!(err.contains("bad.xml"), "{err}");

    let (code, _, err) = bfa(&["plan", &model("fig2_2arms.xml"), "--cell", "-1"]);
    assert_eq!(code, 2, "{err}");
    let (code, _, _) = bfa(&["frobnicate"]);
    assert_eq!(code, 2);
    let (code, out, _) = bfa(&["--help"]);
    assert_eq!(code, 0);
    assert!(out.contains("plan") && out.contains("inspect") && out.contains("Exit codes"));
}

#[test]
fn validate_refuses_truncated_foreign_and_mismatched_plans_with_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("p.json");
    let plan_s = plan.display().to_string();
    let (code, _, _) = bfa(&[
        "plan",
        &model("fig2_2arms.xml"),
        "--out",
        &plan_s,
        "--quiet",
    ]);
    assert_eq!(code, 0);
    let (code, out, _) = bfa(&["validate", &model("fig2_2arms.xml"), &plan_s]);
    assert_eq!(code, 0, "the plan validates clean: {out}");
    assert!(out.contains("verdict: clear"));

    let text = std::fs::read_to_string(&plan).unwrap();
    let cut = write(&dir, "cut.json", &text[..text.len() / 2]);
    let (code, _, err) = bfa(&[
        "validate",
        &model("fig2_2arms.xml"),
        &cut.display().to_string(),
    ]);
    assert_eq!(code, 2);
    assert!(
        err.contains("cut.json") && err.contains("invalid JSON"),
        "{err}"
    );

    let other = write(
        &dir,
        "v9.json",
        &text.replacen("\"version\": 1", "\"version\": 9", 1),
    );
    let (code, _, err) = bfa(&[
        "validate",
        &model("fig2_2arms.xml"),
        &other.display().to_string(),
    ]);
    assert_eq!(code, 2);
    assert!(err.contains("version 9"), "{err}");

    let (code, _, err) = bfa(&["validate", &model("fig2_3arms.xml"), &plan_s]);
    assert_eq!(code, 2);
    assert!(err.contains("another model"), "{err}");

    let broken = write(
        &dir,
        "broken.xml",
        "<mujoco><worldbody><geom type=\"box\"/></worldbody></mujoco>",
    );
    let (code, _, err) = bfa(&["validate", &broken.display().to_string(), &plan_s]);
    assert_eq!(code, 2);
    assert!(
        err.contains("broken.xml") && err.contains("MuJoCo could not compile"),
        "{err}"
    );
}

// ---- Work-pieces (issue: cooperating manipulators). The fixture is the bundled Fig. 10 model.

fn bar_model() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("models/fig10_bar_gap.xml"))
        .unwrap()
}

#[test]
fn the_bar_fixture_loads_with_both_grasp_forms() {
    let dir = tempfile::tempdir().unwrap();
    let p = write(&dir, "m.xml", &bar_model());
    let m = load(&p).unwrap();
    let wp = m.scene.workpiece.expect("work-piece");
    assert_eq!(wp.body, "bar");
    assert_eq!(wp.grasps.len(), 2);
    assert!((wp.grasps[0].local.x - 0.25).abs() < 1e-12, "site form");
    assert!(
        (wp.grasps[1].local.x + 0.25).abs() < 1e-12,
        "body form anchor"
    );
}

#[test]
fn a_grasp_on_something_that_is_not_a_tip_is_rejected_naming_the_equality() {
    // The site form with the work-piece's own two sites.
    let s = model_err(&bar_model().replace(
        r#"site1="m1_tip" site2="bar_g1""#,
        r#"site1="bar_g2" site2="bar_g1""#,
    ));
    assert!(s.contains("equality 'grasp1'") && s.contains("tip"), "{s}");
    // The body form holding a middle arm.
    let s = model_err(&bar_model().replace(r#"body2="m2_b3""#, r#"body2="m2_b2""#));
    assert!(
        s.contains("equality 'grasp2'") && s.contains("m2_b2"),
        "{s}"
    );
}

#[test]
fn a_weld_grasp_is_rejected_with_the_reason() {
    let s = model_err(&bar_model().replace(
        r#"<connect name="grasp1" site1="m1_tip" site2="bar_g1"/>"#,
        r#"<weld name="grasp1" site1="m1_tip" site2="bar_g1"/>"#,
    ));
    assert!(
        s.contains("'grasp1'") && s.contains("weld") && s.contains("point grasp"),
        "{s}"
    );
}

#[test]
fn a_keyframe_with_a_tip_off_its_grasp_point_is_rejected_naming_the_manipulator() {
    let text = bar_model();
    // Move the bar in the start keyframe by 5 cm (x of its free joint: qpos[6]).
    let start = text
        .lines()
        .find(|l| l.contains(r#"key name="start""#))
        .unwrap();
    let q: Vec<&str> = start.split('"').nth(3).unwrap().split(' ').collect();
    let mut moved: Vec<String> = q.iter().map(|s| s.to_string()).collect();
    moved[6] = format!("{}", q[6].parse::<f64>().unwrap() + 0.05);
    let bad = text.replace(start, &start.replace(&q.join(" "), &moved.join(" ")));
    let s = model_err(&bad);
    assert!(
        s.contains("keyframe 'start'") && s.contains("manipulator 'm1'") && s.contains("grasp"),
        "{s}"
    );
}

#[test]
fn a_constraint_naming_an_unknown_manipulator_or_key_is_rejected() {
    let with = |data: &str| {
        bar_model().replace(
            "<custom>",
            &format!(r#"<custom><text name="bfa_constraint_x" data="{data}"/>"#),
        )
    };
    let s = model_err(&with("manipulator=m9 arm=1 axis=1,0,0"));
    assert!(s.contains("bfa_constraint_x") && s.contains("'m9'"), "{s}");
    let s = model_err(&with("manipulator=m1 arm=1 colour=red"));
    assert!(
        s.contains("bfa_constraint_x") && s.contains("colour"),
        "{s}"
    );
    let s = model_err(&with("workpiece orientation=sideways"));
    assert!(s.contains("bfa_constraint_x"), "{s}");
}

#[test]
fn a_missing_model_file_exits_2_naming_the_file_and_the_os_error_once() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no_such_model.xml");
    let out = dir.path().join("p.json");
    let (code, _, err) = bfa(&[
        "plan",
        &missing.display().to_string(),
        "--out",
        &out.display().to_string(),
        "--quiet",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("no_such_model.xml") && err.contains("cannot read the model"),
        "{err}"
    );
    assert_eq!(
        err.matches("os error").count(),
        1,
        "the OS error is named once: {err}"
    );
    assert!(!out.exists(), "no plan file for bad input");
}

/// One `--threads` rule for every subcommand: 0 is bad input (exit 2, the message names the
/// flag), and so is a count that is not a number.
#[test]
fn threads_0_is_bad_input_for_every_subcommand() {
    let m = model("fig2_2arms.xml");
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("p.json");
    let plan_s = plan.display().to_string();
    let (code, _, _) = bfa(&["plan", &m, "--out", &plan_s, "--quiet"]);
    assert_eq!(code, 0);
    let cases: [Vec<&str>; 5] = [
        vec!["plan", &m, "--threads", "0"],
        vec!["validate", &m, &plan_s, "--threads", "0"],
        vec!["bench", "--threads", "0", "--only", "planner", &m],
        vec!["check", "validation/", "--jobs", "0"],
        vec!["plan", &m, "--threads", "two"],
    ];
    for args in cases {
        let (code, _, err) = bfa(&args);
        assert_eq!(code, 2, "{args:?} must be bad input: {err}");
        let flag = if args.contains(&"--jobs") {
            "--jobs"
        } else {
            "--threads"
        };
        assert!(
            err.contains(flag),
            "{args:?}: the message names {flag}: {err}"
        );
    }
}

/// `--threads` above the machine's cores is capped with a note, not obeyed: 100000 threads
/// would take a minute and most of a gigabyte to start for a job of milliseconds.
#[test]
fn threads_above_the_cores_are_capped_with_a_note() {
    let m = model("fig2_2arms.xml");
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("p.json");
    let plan_s = plan.display().to_string();
    let t0 = std::time::Instant::now();
    let (code, _, err) = bfa(&[
        "plan",
        &m,
        "--out",
        &plan_s,
        "--quiet",
        "--threads",
        "100000",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("note: --threads 100000"), "{err}");
    assert!(
        t0.elapsed().as_secs() < 30,
        "100000 threads were started: {:?}",
        t0.elapsed()
    );
}

/// Plan headers are read as they are written: `"version": "1"` (a string) is not version 1
/// and is not reported as "version 0"; a missing field is named as missing.
#[test]
fn a_plan_version_that_is_a_string_is_named_as_such() {
    let dir = tempfile::tempdir().unwrap();
    let plan = dir.path().join("p.json");
    let plan_s = plan.display().to_string();
    let m = model("fig2_2arms.xml");
    let (code, _, _) = bfa(&["plan", &m, "--out", &plan_s, "--quiet"]);
    assert_eq!(code, 0);
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&plan).unwrap()).unwrap();
    let cases: [(&str, serde_json::Value, &str); 4] = [
        (
            "version",
            "1".into(),
            "'version' is \"1\", not a whole number",
        ),
        ("version", serde_json::Value::Null, "no 'version' field"),
        ("format", 7.into(), "'format' is 7, not a string"),
        ("format", serde_json::Value::Null, "no 'format' field"),
    ];
    for (key, value, expect) in cases {
        let mut v = good.clone();
        if value.is_null() {
            v.as_object_mut().unwrap().remove(key);
        } else {
            v[key] = value;
        }
        let bad = dir.path().join("bad.json");
        std::fs::write(&bad, serde_json::to_string(&v).unwrap()).unwrap();
        let bad_s = bad.display().to_string();
        for cmd in ["validate", "record"] {
            let mut args = vec![cmd, &m, &bad_s];
            let rrd = dir.path().join("x.rrd").display().to_string();
            if cmd == "record" {
                args.extend(["--save", &rrd]);
            }
            let (code, _, err) = bfa(&args);
            assert_eq!(code, 2, "{cmd} {key}: {err}");
            assert!(
                err.contains(expect) && err.contains("bad.json"),
                "{cmd} {key}: {err}"
            );
        }
    }
}

/// A workspace of about 1e8 m, a cell of 1e-300 m or 2^22 points per axis is a grid too large
/// to index: it is named as such (not "the base is outside the workspace bounds", not an
/// index that wraps).
#[test]
fn a_grid_too_large_to_index_is_named_with_its_cell_and_bounds() {
    let mut huge = scene(GOOD);
    huge.settings.bounds = Some(bfa::scene::Bounds {
        min: nalgebra::Vector3::new(-1e8, -1e8, 0.0),
        max: nalgebra::Vector3::new(1e8, 1e8, 0.0),
    });
    let wide = PlanOptions {
        cell: Some(0.05),
        ..Default::default()
    };
    let tiny = PlanOptions {
        cell: Some(1e-300),
        ..Default::default()
    };
    // 2^22 points per axis: bounds of 2^22 cells.
    let mut axis = scene(GOOD);
    let side = f64::from(1u32 << 22) * 0.05;
    axis.settings.bounds = Some(bfa::scene::Bounds {
        min: nalgebra::Vector3::new(-side / 2.0, -side / 2.0, 0.0),
        max: nalgebra::Vector3::new(side / 2.0, side / 2.0, 0.0),
    });
    for (s, o) in [(&huge, &wide), (&scene(GOOD), &tiny), (&axis, &wide)] {
        match plan(s, o, |_| {}).unwrap_err() {
            e @ PlanError::GridTooLarge { .. } => {
                let text = e.to_string();
                assert!(text.contains("more than bfa can index"), "{text}");
            }
            e => panic!("unexpected {e}"),
        }
    }
}

/// The memory guard comes before anything large is built: at a 1 mm cell the spatial model
/// is refused at once (it took 15 s and 3 GiB building shells before the guard spoke), and a
/// grid that can be indexed but not held is refused with a cell that fits.
#[test]
fn the_memory_guard_refuses_a_fine_grid_before_building_anything() {
    for (cell, expect) in [
        ("0.001", "more than bfa can index"),
        ("0.004", "over the limit of 256.0 MiB"),
    ] {
        let t0 = std::time::Instant::now();
        let (code, _, err) = bfa(&[
            "plan",
            &model("spatial_6arms.xml"),
            "--cell",
            cell,
            "--max-memory",
            "256M",
            "--quiet",
        ]);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains(expect), "{err}");
        // A hang guard, not a speed goal: the refusal reads no table.
        assert!(t0.elapsed().as_secs() < 20, "took {:?}", t0.elapsed());
    }
}

/// `bfa bench --max-memory` bounds the plans it makes, as `bfa plan --max-memory` does.
#[test]
fn bench_honours_max_memory() {
    let (code, _, err) = bfa(&[
        "bench",
        &model("fig2_2arms.xml"),
        "--repeat",
        "1",
        "--only",
        "planner",
        "--max-memory",
        "1M",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("over the limit of 1.0 MiB"), "{err}");
}
