//! `bfa bench --only cold`: plans made as a user makes them, a fresh process per run, beside
//! the same plans made warm, stage by stage.

use crate::common::{bfa_text, model_arg};

/// The cold table has a cold and a warm line per model, every stage a number, the cold
/// process's wall time covering its stages, and a finite cold/warm ratio of the compute.
/// `bfa plan` writes the model's load time into the plan file, which the cold runs read.
#[test]
fn bench_cold_runs_each_plan_in_a_fresh_process_stage_by_stage() {
    let m = model_arg("fig2_2arms.xml");
    let (code, out, err) = bfa_text(&["bench", &m, "--repeat", "1", "--only", "cold"]);
    assert_eq!(code, 0, "{err}");
    let header: Vec<&str> = out
        .lines()
        .find(|l| l.starts_with("model"))
        .expect("a header")
        .split_whitespace()
        .collect();
    let lines: Vec<&str> = out.lines().collect();
    let at = lines
        .iter()
        .position(|l| l.starts_with("fig2_2arms (path)"))
        .unwrap_or_else(|| panic!("{out}"));
    let cold: Vec<&str> = lines[at].split_whitespace().collect();
    let warm: Vec<&str> = lines[at + 1].split_whitespace().collect();
    // The cold line has the model and its verdict in two cells, the warm line no name.
    assert_eq!(cold.len(), header.len() + 1, "{out}");
    assert_eq!(warm.len(), header.len() - 2, "{out}");
    let num = |cells: &[&str], name: &str, shift: usize| -> f64 {
        let i = header.iter().position(|c| *c == name).expect(name);
        cells[i + shift - 1].trim_end_matches('x').parse().unwrap()
    };
    let stages = [
        "load", "clear", "tower", "follow", "contin", "short", "other",
    ];
    let cold_sum: f64 = stages.iter().map(|s| num(&cold, s, 2)).sum();
    assert!(
        (num(&cold, "wall", 2) - cold_sum).abs() < 5e-4,
        "the stages make up the wall time: {}",
        lines[at]
    );
    assert!(num(&cold, "load", 2) > 0.0, "{}", lines[at]);
    assert!(num(&warm, "load", 0) > 0.0, "{}", lines[at + 1]);
    let ratio = num(&cold, "cold/w", 2);
    assert!(ratio.is_finite() && ratio > 0.0, "{}", lines[at]);
}

/// The plan file of `bfa plan` carries the model's load time.
#[test]
fn a_plan_file_carries_the_model_load_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p.json");
    let (code, _, err) = bfa_text(&[
        "plan",
        &model_arg("fig2_2arms.xml"),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let p: bfa::planfile::PlanFile =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert!(p.figures.load_seconds > 0.0, "{:?}", p.figures);
}
