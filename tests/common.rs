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
