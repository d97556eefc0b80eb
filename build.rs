//! Embed an rpath to the project-local MuJoCo library (extracted from the PyPI wheel by
//! `scripts/setup-mujoco.sh`) so `bfa` and the tests run without `LD_LIBRARY_PATH`.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
