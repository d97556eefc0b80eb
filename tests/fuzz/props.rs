//! Property-based tests (proptest) over the number checks of the plan reader
//! (`bfa::planfile::read`, `bfa::harness::check_plan_fits`) and of the MJCF loader
//! (`bfa::mjcf::load`): arbitrary numbers, NaN, infinities, subnormals and huge values among
//! them, never panic; non-finite and non-unit values are refused with the error of the field
//! (exit 2 on the command line); valid ones are accepted unchanged: bit for bit by the
//! loader and by the plan reader (serde_json with `float_roundtrip`).
//!
//! Reproducible: the generator is seeded from `BFA_FUZZ_SEED` (default the CI seed 20) and
//! nothing is persisted; a failure prints the smallest input proptest shrank it to.

use std::sync::LazyLock;

use bfa::harness::{QUAT_TOLERANCE, ValidateError, check_plan_fits};
use bfa::mjcf::{LoadedModel, MAX_LENGTH, ModelError, QUAT_TOL, load};
use bfa::planfile::{self, GridInfo, ModelInfo, PlanFile, Step, VerdictInfo};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

use crate::common::model_path;

/// `cases` cases from the run's seed, nothing written to disk.
fn config(cases: u32) -> Config {
    let seed = std::env::var("BFA_FUZZ_SEED")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(super::SEED);
    Config {
        cases,
        rng_seed: RngSeed::Fixed(seed),
        failure_persistence: None,
        ..Config::default()
    }
}

/// The spatial box scene: ball joints and the work-piece's free joint (quaternions), and the
/// two-arm planar scene (hinges only).
static SPATIAL: LazyLock<LoadedModel> =
    LazyLock::new(|| load(&model_path("spatial_box_overhang.xml")).unwrap());
static PLANAR: LazyLock<LoadedModel> =
    LazyLock::new(|| load(&model_path("fig2_2arms.xml")).unwrap());

/// The qpos addresses of the quaternions of `m` (ball joints; a free joint's last four).
fn quats(m: &LoadedModel) -> Vec<usize> {
    let s = &m.scene;
    let mut q: Vec<usize> = s
        .manipulators
        .iter()
        .filter(|m| m.kind == bfa::scene::JointKind::Ball)
        .flat_map(|m| m.arms.iter().map(|a| a.qpos_adr))
        .collect();
    q.extend(s.workpiece.iter().map(|w| w.qpos_adr + 3));
    q
}

/// A plan of `m` that fits it: its identity, a small grid, the start and goal keyframes as
/// its two steps.
fn plan_of(m: &LoadedModel) -> PlanFile {
    let s = &m.scene;
    let step = |q: &[f64]| Step {
        grid: Vec::new(),
        pose: None,
        qpos: q.to_vec(),
        t: None,
    };
    PlanFile {
        format: planfile::FORMAT.into(),
        version: planfile::VERSION,
        model: ModelInfo {
            name: s.model_name.clone(),
            sha256: s.model_sha256.clone(),
            nq: s.nq,
            joint_names: s.joint_names.clone(),
        },
        grid: GridInfo {
            origin: [-1.0, -1.0, 0.0],
            cell: 0.05,
            dims: [41, 41, 1],
        },
        margin: 0.01,
        shell_tolerance: Vec::new(),
        manipulators: s.manipulators.iter().map(|m| m.name.clone()).collect(),
        workpiece: None,
        verdict: VerdictInfo::Path,
        steps: vec![step(&s.start_qpos), step(&s.goal_qpos)],
        figures: Default::default(),
    }
}

/// The norm of `q`, without overflow (the reference the checks are compared with).
fn hypot_norm(q: &[f64]) -> f64 {
    q.iter().fold(0.0, |a, &x| a.hypot(x))
}

/// Any number: every bit pattern (NaN, infinities, subnormals), and numbers of every
/// magnitude, plain ones near 1 included.
fn any_number() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        (-320i32..=308, any::<bool>())
            .prop_map(|(k, neg)| if neg { -1.0 } else { 1.0 } * 10f64.powi(k)),
        -4.0f64..4.0,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
    ]
}

/// The same number, bit for bit (so `-0.0` is not `0.0`, and a NaN never equals).
fn same_bits(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits()
}

/// Read `plan` back through its JSON file (as `validate` and `record` do).
fn round_trip(plan: &PlanFile) -> Result<PlanFile, planfile::PlanFileError> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("plan.json");
    std::fs::write(&p, serde_json::to_string_pretty(plan).unwrap()).unwrap();
    planfile::read(&p)
}

proptest! {
    #![proptest_config(config(256))]

    /// Any finite qpos value is read back bit for bit; any value at any step and index
    /// passes `check_plan_fits` exactly when it is finite and, inside a quaternion, leaves
    /// it unit within QUAT_TOLERANCE; otherwise the error names that step and index.
    #[test]
    fn any_qpos_value_is_refused_by_its_field_or_accepted_unchanged(
        spatial in any::<bool>(),
        step in 0usize..2,
        index in any::<prop::sample::Index>(),
        x in any_number(),
    ) {
        let m: &LoadedModel = if spatial { &SPATIAL } else { &PLANAR };
        let mut plan = plan_of(m);
        let i = index.index(m.scene.nq);
        plan.steps[step].qpos[i] = x;
        if x.is_finite() {
            let back = round_trip(&plan).unwrap();
            let got = back.steps[step].qpos[i];
            prop_assert!(same_bits(got, x), "{:e} read as {:e}", x, got);
        }
        let quat = quats(m).into_iter().find(|&a| (a..a + 4).contains(&i));
        let got = check_plan_fits(m, &plan);
        if !x.is_finite() {
            let ok = matches!(got, Err(ValidateError::NonFinite { step: s, index: k, .. })
                if s == step && k == i);
            prop_assert!(ok, "{:?}", got);
        } else if let Some(a) = quat {
            let norm = hypot_norm(&plan.steps[step].qpos[a..a + 4]);
            let off = (norm - 1.0).abs();
            prop_assume!((off - QUAT_TOLERANCE).abs() > 1e-12);
            if off <= QUAT_TOLERANCE {
                prop_assert!(got.is_ok(), "{:?}", got);
            } else {
                let ok = matches!(got, Err(ValidateError::Quaternion { step: s, index: k, .. })
                    if s == step && k == a);
                prop_assert!(ok, "norm {}: {:?}", norm, got);
            }
        } else {
            prop_assert!(got.is_ok(), "{:?}", got);
        }
    }

    /// Four arbitrary numbers as a ball joint's quaternion: accepted exactly when unit within
    /// QUAT_TOLERANCE (scaled ones, 1e155 included, and zero ones refused: never normalised).
    #[test]
    fn any_quaternion_is_accepted_only_when_unit(
        q in prop::array::uniform4(any_number()),
        scale in prop_oneof![Just(1.0), any_number()],
    ) {
        let m: &LoadedModel = &SPATIAL;
        let mut plan = plan_of(m);
        let a = quats(m)[0];
        let q = q.map(|x| x * scale);
        plan.steps[1].qpos[a..a + 4].copy_from_slice(&q);
        let got = check_plan_fits(m, &plan);
        if q.iter().any(|x| !x.is_finite()) {
            prop_assert!(matches!(got, Err(ValidateError::NonFinite { .. })), "{:?}", got);
        } else {
            let off = (hypot_norm(&q) - 1.0).abs();
            prop_assume!((off - QUAT_TOLERANCE).abs() > 1e-12);
            if off <= QUAT_TOLERANCE {
                prop_assert!(got.is_ok(), "{:?}", got);
            } else {
                prop_assert!(matches!(got, Err(ValidateError::Quaternion { .. })), "{:?}", got);
            }
        }
    }

    /// A unit quaternion scaled by any factor but (nearly) 1 is refused.
    #[test]
    fn a_unit_quaternion_scaled_is_refused(
        dir in prop::array::uniform4(-1.0f64..1.0),
        k in prop_oneof![-300i32..=300, Just(155), Just(-155)],
        c in 0.0f64..3.0,
    ) {
        let n = hypot_norm(&dir);
        prop_assume!(n > 1e-3);
        let m: &LoadedModel = &SPATIAL;
        let mut plan = plan_of(m);
        let a = quats(m)[0];
        let f = if k == 0 { c } else { 10f64.powi(k) };
        let q = dir.map(|x| x / n * f);
        plan.steps[0].qpos[a..a + 4].copy_from_slice(&q);
        let got = check_plan_fits(m, &plan);
        if q.iter().any(|x| !x.is_finite()) {
            prop_assert!(matches!(got, Err(ValidateError::NonFinite { .. })), "{:?}", got);
        } else if (f - 1.0).abs() > 2.0 * QUAT_TOLERANCE {
            prop_assert!(matches!(got, Err(ValidateError::Quaternion { .. })), "f {}: {:?}", f, got);
        } else if (f - 1.0).abs() < 0.5 * QUAT_TOLERANCE {
            prop_assert!(got.is_ok(), "{:?}", got);
        }
    }

    /// Any grid: accepted exactly when its origin is finite, its cell positive and finite and
    /// it has a point per axis; qpos of any other length is refused by its step.
    #[test]
    fn any_grid_or_qpos_length_is_refused_or_accepted_by_its_field(
        origin in prop::array::uniform3(any_number()),
        cell in any_number(),
        dims in prop::array::uniform3(prop_oneof![any::<i32>(), 1i32..100]),
        len in 0usize..40,
    ) {
        let m: &LoadedModel = &PLANAR;
        let mut plan = plan_of(m);
        plan.grid = GridInfo { origin, cell, dims };
        let good = origin.iter().all(|v| v.is_finite())
            && cell.is_finite() && cell > 0.0 && dims.iter().all(|&d| d >= 1);
        let got = check_plan_fits(m, &plan);
        if good {
            prop_assert!(got.is_ok(), "{:?}", got);
        } else {
            prop_assert!(matches!(got, Err(ValidateError::Grid { .. })), "{:?}", got);
        }
        let mut plan = plan_of(m);
        plan.steps[1].qpos.resize(len, 0.0);
        let got = check_plan_fits(m, &plan);
        if len == m.scene.nq {
            prop_assert!(got.is_ok(), "{:?}", got);
        } else {
            let ok = matches!(got, Err(ValidateError::QposLength { step: 1, got: g, .. }) if g == len);
            prop_assert!(ok, "{:?}", got);
        }
    }

    /// Any text where a plan's number was: the reader never panics; a finite number as Rust
    /// writes it (plainly or with an exponent) reads back bit for bit; what the reader takes
    /// is always finite (NaN, Infinity, 1e999 are refused by the JSON reader, naming the
    /// file).
    #[test]
    fn any_token_in_a_plan_file_is_read_unchanged_or_refused(
        x in any_number(),
        plain in any::<bool>(),
        other in prop::option::of(prop::sample::select(vec![
            "NaN", "-Infinity", "1e999", "-1e400", "0x10", "1e-400", "", "[]", "\"1\"",
            "null", "1.", ".5", "+1", "--1", "1e", "-0",
        ])),
    ) {
        let token = match other {
            Some(t) => t.to_string(),
            None if plain => x.to_string(),
            None => format!("{x:e}"),
        };
        let mut plan = plan_of(&PLANAR);
        let mark = "987654.125";
        plan.steps[0].qpos[1] = 987654.125;
        let text = serde_json::to_string_pretty(&plan).unwrap();
        prop_assert_eq!(text.matches(mark).count(), 1);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plan.json");
        std::fs::write(&path, text.replacen(mark, &token, 1)).unwrap();
        match planfile::read(&path) {
            Ok(read) => {
                let got = read.steps[0].qpos[1];
                prop_assert!(got.is_finite(), "{} read as {}", token, got);
                let want: f64 = token.parse().unwrap();
                prop_assert!(same_bits(got, want), "{} read as {:e}", token, got);
            }
            Err(e) => {
                let s = e.to_string();
                prop_assert!(s.starts_with(&path.display().to_string()), "{}", s);
                prop_assert!(other.is_some() || !x.is_finite(), "{} refused: {}", token, s);
            }
        }
    }

    /// Any bytes as a plan file: an error naming the file, never a panic.
    #[test]
    fn any_bytes_as_a_plan_file_are_refused_without_a_panic(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plan.json");
        std::fs::write(&path, &bytes).unwrap();
        if let Err(e) = planfile::read(&path) {
            prop_assert!(e.to_string().starts_with(&path.display().to_string()));
        }
    }
}

/// A one-obstacle planar model with the obstacle's `pos` x and its half size x written as
/// given, and its start keyframe's second hinge angle.
fn planar_model(pos_x: &str, half_x: &str) -> String {
    format!(
        r#"<mujoco model="p">
  <worldbody>
    <geom name="post" type="box" pos="{pos_x} 0.8 0" size="{half_x} 0.1 0.1"/>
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
</mujoco>"#
    )
}

/// A one-manipulator spatial model (two ball joints) with the start keyframe's first
/// quaternion written as `q`.
fn spatial_model(q: &str) -> String {
    format!(
        r#"<mujoco model="s">
  <worldbody>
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
    <key name="start" qpos="{q} 1 0 0 0"/>
    <key name="goal" qpos="1 0 0 0 1 0 0 0"/>
  </keyframe>
</mujoco>"#
    )
}

/// `x` as MJCF text: its shortest exact spelling, or a C spelling of a non-finite one.
fn mjcf(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf".into() } else { "-inf".into() }
    } else {
        format!("{x:e}")
    }
}

/// Load `text` from a scratch file.
fn load_text(text: &str) -> Result<LoadedModel, ModelError> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.xml");
    std::fs::write(&p, text).unwrap();
    load(&p)
}

proptest! {
    #![proptest_config(config(48))]

    /// Any obstacle position and half size: a finite one within MAX_LENGTH is taken bit for
    /// bit; a non-finite one, one beyond MAX_LENGTH, or a size MuJoCo refuses (zero,
    /// negative) is an error.
    #[test]
    fn any_obstacle_position_or_size_is_refused_or_taken_unchanged(
        x in any_number(),
        half in prop_oneof![Just(0.1), any_number()],
    ) {
        let got = load_text(&planar_model(&mjcf(x), &mjcf(half)));
        let good = x.is_finite() && x.abs() <= MAX_LENGTH
            && half.is_finite() && half > 0.0 && half <= MAX_LENGTH;
        // MuJoCo takes numbers below its smallest size (1e-15) as zero sizes, and rejects
        // subnormal spellings its parser rounds; both are errors, never a silent change.
        match got {
            Ok(m) => {
                prop_assert!(good, "pos {} half {} loaded", x, half);
                let o = m.scene.obstacles.iter().find(|o| o.name == "post").unwrap();
                prop_assert_eq!(o.pose.translation.vector.x.to_bits(), x.to_bits());
                let bfa::scene::Shape::Box { half: h } = o.shape else {
                    panic!("a box: {:?}", o.shape)
                };
                prop_assert_eq!(h.x.to_bits(), half.to_bits());
            }
            Err(e) => {
                let s = e.to_string();
                prop_assert!(!good || half < 1e-12 || x.abs() < 1e-300, "{}", s);
                prop_assert!(s.contains("post") || s.contains("MuJoCo"), "{}", s);
            }
        }
    }

    /// Any four numbers as a keyframe's ball quaternion: loaded only when unit within
    /// QUAT_TOL, otherwise refused naming the keyframe and the joint.
    #[test]
    fn any_keyframe_quaternion_is_refused_unless_unit(q in prop::array::uniform4(any_number())) {
        let text = spatial_model(&q.map(mjcf).join(" "));
        let got = load_text(&text);
        if q.iter().any(|x| !x.is_finite()) {
            let s = got.expect_err("non-finite").to_string();
            prop_assert!(s.contains("keyframe 'start'") || s.contains("MuJoCo"), "{}", s);
        } else {
            let off = (hypot_norm(&q) - 1.0).abs();
            prop_assume!((off - QUAT_TOL).abs() > 1e-9);
            if off <= QUAT_TOL {
                let m = got.map_err(|e| e.to_string());
                prop_assert!(m.is_ok(), "{:?}", m.as_ref().err());
                // Taken as written up to MuJoCo's own normalisation, within QUAT_TOL.
                let start = &m.unwrap().scene.start_qpos;
                for k in 0..4 {
                    prop_assert!((start[k] - q[k]).abs() <= 2.0 * QUAT_TOL, "{:?} -> {:?}", q, start);
                }
            } else {
                let s = got.expect_err("non-unit").to_string();
                prop_assert!(s.contains("keyframe 'start'") && s.contains("'j1'"), "{}", s);
            }
        }
    }
}
