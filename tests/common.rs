//! Helpers shared by every test module: where the bundled models are, loading one, running
//! the `bfa` binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use bfa::mjcf::{LoadedModel, load};

/// The repository's root (the crate's manifest folder).
pub fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The bundled model `models/<name>`.
pub fn model_path(name: &str) -> PathBuf {
    root().join("models").join(name)
}

/// `models/<name>` as a command-line argument.
pub fn model_arg(name: &str) -> String {
    model_path(name).display().to_string()
}

/// Load the bundled model `models/<name>` (a test failure names the loader's error).
pub fn model(name: &str) -> LoadedModel {
    load(&model_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// Run the `bfa` binary built with the tests.
pub fn bfa(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bfa"))
        .args(args)
        .output()
        .expect("run bfa")
}

/// Run `bfa`: (exit code, stdout, stderr); -1 when a signal ended it.
pub fn bfa_text(args: &[&str]) -> (i32, String, String) {
    let out = bfa(args);
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Every bundled model file (`models/*.xml`), sorted by name.
pub fn bundled_models() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("models"))
        .expect("models/ is readable")
        .map(|e| e.expect("a folder entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "xml"))
        .collect();
    v.sort();
    v
}

/// Write the model text `xml`, `bfa plan` it (extra flags `extra`) and, when that plans, `bfa
/// validate` the plan: the plan's exit code and stderr, and validate's exit code with the
/// report (JSON) when there is a plan.
pub fn plan_and_validate(
    xml: &str,
    extra: &[&str],
) -> (i32, String, Option<(i32, serde_json::Value)>) {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("m.xml");
    std::fs::write(&m, xml).unwrap();
    let m = m.display().to_string();
    let plan = dir.path().join("p.json").display().to_string();
    let report = dir.path().join("r.json").display().to_string();
    let mut args = vec!["plan", &m, "--out", &plan, "--quiet"];
    args.extend(extra);
    let (code, _, err) = bfa_text(&args);
    if code != 0 {
        return (code, err, None);
    }
    let (vcode, _, _) = bfa_text(&["validate", &m, &plan, "--report", &report]);
    let text = std::fs::read_to_string(&report).unwrap();
    (
        code,
        err,
        Some((vcode, serde_json::from_str(&text).unwrap())),
    )
}
