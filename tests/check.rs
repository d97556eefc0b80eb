//! `bfa check`: a moved obstacle makes the suite fail (naming the case and its recording) until
//! it is blessed; plans and JUnit are the same for any --jobs and across runs; the shards
//! cover every case exactly once; broken case files exit 2 naming the file; --max-memory
//! bounds each case.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

use crate::common::{bfa, root};

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Copy the `planar_2arm_block` case and its model into `dir` (the model next to the case).
fn copy_case(dir: &Path, model_text: &str) -> PathBuf {
    std::fs::write(dir.join("planar_2arm_block.xml"), model_text).unwrap();
    let case = std::fs::read_to_string(root().join("validation/planar_2arm_block.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&case).unwrap();
    v["model"] = "planar_2arm_block.xml".into();
    let p = dir.join("planar_2arm_block.json");
    std::fs::write(&p, serde_json::to_string_pretty(&v).unwrap() + "\n").unwrap();
    p
}

#[test]
fn a_moved_obstacle_fails_the_case_with_a_recording_until_blessed() {
    let dir = tempfile::tempdir().unwrap();
    let fail_dir = dir.path().join("failures");
    let model = std::fs::read_to_string(root().join("models/planar_2arm_block.xml")).unwrap();
    let case = copy_case(dir.path(), &model);
    let run = |extra: &[&str]| {
        let mut a = vec!["check", s(dir.path()), "--record-failures", s(&fail_dir)];
        a.extend_from_slice(extra);
        bfa(&a)
    };
    let o = run(&[]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "the copied case passes: {}",
        text(&o)
    );

    // The block moves from beside the sweep (0, 1) into the arm's way round (0, -0.75).
    let moved = model.replace(r#"pos="0 1.0 0""#, r#"pos="0 -0.75 0""#);
    assert_ne!(moved, model, "the fixture's block position changed");
    std::fs::write(dir.path().join("planar_2arm_block.xml"), &moved).unwrap();
    let before = std::fs::read_to_string(&case).unwrap();
    let o = run(&[]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(1), "a regression: {out}");
    let rrd = fail_dir.join("planar_2arm_block.rrd");
    let line = out
        .lines()
        .find(|l| l.starts_with("FAIL"))
        .unwrap_or_else(|| panic!("a FAIL line: {out}"));
    assert!(line.contains("planar_2arm_block"), "names the case: {line}");
    assert!(line.contains(s(&rrd)), "names its recording: {line}");
    assert!(
        std::fs::metadata(&rrd).unwrap().len() > 0,
        "recording written"
    );
    assert!(fail_dir.join("planar_2arm_block.plan.json").exists());

    let o = run(&["--bless"]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "bless: {out}");
    assert!(out.contains("blessed planar_2arm_block"), "{out}");
    assert!(out.contains(" -> "), "prints what changed: {out}");
    let after = std::fs::read_to_string(&case).unwrap();
    assert_ne!(before, after, "the expectation file shows the change");
    let (b, a): (serde_json::Value, serde_json::Value) = (
        serde_json::from_str(&before).unwrap(),
        serde_json::from_str(&after).unwrap(),
    );
    assert_ne!(b["expect"], a["expect"]);
    assert_eq!(b["model"], a["model"], "only the expectation is rewritten");

    let o = run(&[]);
    assert_eq!(o.status.code(), Some(0), "passes again: {}", text(&o));
}

/// Everything but `time="..."` attributes.
fn without_times(xml: &str) -> String {
    let mut out = String::new();
    let mut rest = xml;
    while let Some(i) = rest.find("time=\"") {
        out.push_str(&rest[..i]);
        let after = &rest[i + 6..];
        rest = &after[after.find('"').map_or(after.len(), |j| j + 1)..];
    }
    out.push_str(rest);
    out
}

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

#[test]
fn plans_and_junit_are_the_same_for_any_jobs_and_across_runs() {
    let dir = tempfile::tempdir().unwrap();
    let cases: Vec<PathBuf> = [
        "fig2_2arms",
        "fig2_2arms_nopath",
        "planar_2arm_block",
        "planar_3arm_sweep",
        "crossing_manipulators",
        "two_manipulators",
    ]
    .iter()
    .map(|n| root().join(format!("validation/{n}.json")))
    .collect();
    let mut runs = Vec::new();
    for (k, jobs) in ["1", "2", "2"].iter().enumerate() {
        let keep = dir.path().join(format!("plans{k}"));
        let junit = dir.path().join(format!("junit{k}.xml"));
        let mut a = vec![
            "check",
            "--jobs",
            jobs,
            "--keep-plans",
            s(&keep),
            "--junit",
            s(&junit),
            "--record-failures",
            s(dir.path()),
        ];
        a.extend(cases.iter().map(|p| s(p)));
        let o = bfa(&a);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        let xml = std::fs::read_to_string(&junit).unwrap();
        assert!(
            xml.contains(r#"tests="6" failures="0" errors="0""#),
            "{xml}"
        );
        runs.push((files(&keep), without_times(&xml)));
    }
    let names: Vec<&String> = runs[0].0.keys().collect();
    // planar_3arm_sweep has no arm-clear path (its goal keyframe crosses two arms) and
    // fig2_2arms_nopath no path: no report for either.
    assert_eq!(names.len(), 10, "6 plans and 4 reports: {names:?}");
    for (k, r) in runs.iter().enumerate().skip(1) {
        assert!(r.0 == runs[0].0, "run {k}: plan or report files differ");
        assert_eq!(r.1, runs[0].1, "run {k}: JUnit differs");
    }
}

#[test]
fn the_shards_cover_every_case_exactly_once() {
    let dir = root().join("validation");
    let mut all: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension().is_some_and(|x| x == "json"))
                .then(|| p.file_stem().unwrap().to_string_lossy().into_owned())
        })
        .collect();
    all.sort();
    assert!(all.len() >= 20, "{all:?}");
    let mut seen = Vec::new();
    for i in 1..=3 {
        let o = bfa(&["check", s(&dir), "--shard", &format!("{i}/3"), "--list"]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        let out = String::from_utf8_lossy(&o.stdout).into_owned();
        let names: Vec<String> = out
            .lines()
            .map(|l| l.split('\t').next().unwrap().to_string())
            .collect();
        assert!(!names.is_empty(), "shard {i}/3 is not empty");
        seen.extend(names);
    }
    seen.sort();
    assert_eq!(seen, all, "every case in exactly one shard");
    for bad in ["0/3", "4/3", "3", "a/b"] {
        let o = bfa(&["check", s(&dir), "--shard", bad, "--list"]);
        assert_eq!(o.status.code(), Some(2), "--shard {bad}: {}", text(&o));
        assert!(text(&o).contains("I/N"), "{}", text(&o));
    }
}

#[test]
fn a_broken_case_file_exits_2_naming_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let model = root().join("models/planar_2arm_block.xml");
    for (name, body, what) in [
        (
            "badjson",
            "{ \"model\": ".to_string(),
            "not a valid case file",
        ),
        (
            "unknown",
            format!(
                r#"{{"model": "{}", "expect": {{"verdict": "path", "colour": 1}}}}"#,
                s(&model)
            ),
            "unknown field `colour`",
        ),
        (
            "nomodel",
            r#"{"model": "nowhere.xml", "expect": {"verdict": "path"}}"#.to_string(),
            "not found",
        ),
        (
            "badclass",
            format!(
                r#"{{"model": "{}", "expect": {{"verdict": "path", "contacts": {{"elbow": 1}}}}}}"#,
                s(&model)
            ),
            "unknown contact class 'elbow'",
        ),
    ] {
        let p = dir.path().join(format!("{name}.json"));
        std::fs::write(&p, body).unwrap();
        let junit = dir.path().join("junit.xml");
        let o = bfa(&["check", s(&p), "--junit", s(&junit)]);
        let out = text(&o);
        assert_eq!(o.status.code(), Some(2), "{name}: {out}");
        assert!(out.contains(s(&p)) && out.contains(what), "{name}: {out}");
        let xml = std::fs::read_to_string(&junit).unwrap();
        assert!(xml.contains("<error "), "{name}: {xml}");
    }
}

/// `bfa check --max-memory` bounds every case's planning: each case plans under its share
/// (the limit over --jobs), so a limit below a case's tables is that case's refusal (broken,
/// exit 2, naming the limit), and a limit above them changes nothing.
#[test]
fn check_honours_max_memory_per_case() {
    let case = root().join("validation/fig2_2arms.json");
    // One job: its share is the whole limit (with more jobs it depends on the cores).
    let o = bfa(&["check", s(&case), "--jobs", "1", "--max-memory", "2M"]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(
        out.contains("BROKEN") && out.contains("over the limit of 2.0 MiB"),
        "{out}"
    );
    let o = bfa(&["check", s(&case), "--jobs", "1", "--max-memory", "1G"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}
