//! The unmutated inputs, made once per run: each base model's plan (timing figures zeroed,
//! so a seed replays byte for byte), its validation, and a "spiked" copy of the model with a
//! box on the plan's path, so every base with a path has a replay with contacts to compare a
//! mutated plan's verdict with.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde_json::Value;
use sha2::{Digest, Sha256};

use super::child;
use super::xml::with_spike;
use crate::common::model_path;

/// The bundled models the run mutates (cheap ones: `bfa plan` takes 0.01-0.2 s on them, the
/// two spatial ones 0.5-1.5 s) and their weight in the draw of model mutations (plan
/// mutations draw every base alike). They cover planar and spatial chains, independent and
/// cooperative manipulators (one grasp point and a virtual arm), constraints, contacts of
/// every kind at the base, and a no-path verdict.
pub const MODELS: [(&str, usize); 12] = [
    ("fig2_2arms", 4),
    ("fig2_4arms", 3),
    ("fig2_2arms_nopath", 2),
    ("planar_2arm_block", 4),
    ("planar_3arm_sweep", 3),
    ("fig5_corridor_8arms", 3),
    ("two_manipulators", 3),
    ("constraint_tip_locus", 2),
    ("fig8_three_point", 2),
    ("fig10_bar_gap", 2),
    ("spatial_6arms", 1),
    ("spatial_box_overhang", 1),
];

/// Contacts of one class in one motion (or at one step configuration) of a replay.
pub struct Dirty {
    pub step: usize,
    pub class: String,
    /// The deepest of them (metres).
    pub depth: f64,
}

/// What a replay of a base plan found: the motions (by step index, motion 0 being the first
/// configuration) and the step configurations with contacts, per class.
pub struct Replay {
    pub steps: Vec<Vec<f64>>,
    pub tolerance: f64,
    pub step_len: f64,
    pub motions: Vec<Dirty>,
    pub configs: Vec<Dirty>,
}

/// A contact a replay of a mutated plan must show: of `class`, in the motion into `step`.
pub struct Expected {
    pub step: usize,
    pub class: String,
    pub why: String,
}

/// A base model with contacts added on its plan's path.
pub struct Spiked {
    pub model: PathBuf,
    pub sha: String,
    pub replay: Replay,
}

pub struct Base {
    pub name: String,
    pub model: PathBuf,
    pub xml: String,
    pub sha: String,
    /// The plan (figures zeroed).
    pub plan: Value,
    /// qpos addresses of the quaternions (ball joints, the work-piece's free joint).
    pub quats: Vec<usize>,
    /// The base plan's replay on the base model, when it found contacts (exit 1).
    pub replay: Option<Replay>,
    pub spiked: Option<Spiked>,
}

pub fn sha256(text: &str) -> String {
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// `plan` with its model sha256 set to `sha` when it is still `from` (a mutation of that
/// field is kept).
pub fn restamp(plan: &mut Value, from: &str, sha: &str) {
    if let Some(s) = plan.pointer_mut("/model/sha256")
        && s.as_str() == Some(from)
    {
        *s = Value::String(sha.into());
    }
}

/// Zero the timing figures, which vary run to run.
fn zero_times(v: &mut Value) {
    match v {
        Value::Object(m) => {
            for (k, c) in m.iter_mut() {
                if k.contains("seconds") || k == "peak_rss_bytes" {
                    *c = serde_json::json!(0);
                } else {
                    zero_times(c);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(zero_times),
        _ => {}
    }
}

/// Run `bfa` for the set-up (generous limit: it must not fail).
fn setup_run(dir: &Path, tag: &str, args: &[String]) -> child::Run {
    child::run(dir, tag, args, Duration::from_secs(300), u64::MAX)
}

/// The replay of `plan` (file) on `model`: `None` when it is clear or not a replay (exit 0
/// or 2); a set-up failure for anything else.
fn replay(dir: &Path, tag: &str, model: &Path, plan: &Path, steps: &[Vec<f64>]) -> Option<Replay> {
    let report = dir.join(format!("{tag}.report.json"));
    let args = [
        "validate".into(),
        model.display().to_string(),
        plan.display().to_string(),
        "--report".into(),
        report.display().to_string(),
        "--threads".into(),
        "1".into(),
    ];
    let r = setup_run(dir, tag, &args);
    match r.code {
        Some(0 | 2) => return None,
        Some(1) => {}
        _ => panic!("set-up: `{}` ended with {:?}: {}", r.line, r.code, r.stderr),
    }
    let rep: Value = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let mut out = Replay {
        steps: steps.to_vec(),
        tolerance: rep["tolerance"].as_f64().unwrap(),
        step_len: rep["max_motion_per_check"].as_f64().unwrap(),
        motions: Vec::new(),
        configs: Vec::new(),
    };
    let add = |v: &mut Vec<Dirty>, step: usize, class: &str, depth: f64| match v
        .iter_mut()
        .find(|e| e.step == step && e.class == class)
    {
        Some(e) => e.depth = e.depth.max(depth),
        None => v.push(Dirty {
            step,
            class: class.into(),
            depth,
        }),
    };
    for e in rep["events"].as_array().unwrap() {
        let (s, t, d) = (
            e["step"].as_u64().unwrap() as usize,
            e["t"].as_f64().unwrap(),
            e["depth"].as_f64().unwrap(),
        );
        let class = e["class"].as_str().unwrap();
        // An event at a plan step itself (the motion's last check) or at the first one.
        if s == 0 || t == s as f64 {
            add(&mut out.configs, s, class, d);
        }
        if s > 0 {
            add(&mut out.motions, s, class, d);
        }
    }
    Some(out)
}

/// The qpos addresses of the model's quaternions (loaded in-process: it is a bundled model).
fn quaternions(name: &str) -> Vec<usize> {
    let m = bfa::mjcf::load(&model_path(&format!("{name}.xml"))).unwrap();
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

/// A box of 1.5 cells about the tip of the first manipulator at the plan's middle step: the
/// plan passes through it, in a few motions only (a joint near the base would be in the box
/// from the start), so most motions of a mutated plan keep the base's verdict.
fn spike_at(plan: &Value) -> ([f64; 3], f64) {
    let steps = plan["steps"].as_array().unwrap();
    let joints = steps[steps.len() / 2]["grid"][0].as_array().unwrap();
    let g = &joints[joints.len() - 1];
    let cell = plan["grid"]["cell"].as_f64().unwrap();
    let o = &plan["grid"]["origin"];
    let p = [0, 1, 2].map(|k| o[k].as_f64().unwrap() + cell * g[k].as_f64().unwrap());
    (p, 1.5 * cell)
}

/// Make base `name` in `dir`.
pub fn make(dir: &Path, name: &str) -> Base {
    let model = model_path(&format!("{name}.xml"));
    let xml = std::fs::read_to_string(&model).unwrap();
    let plan_path = dir.join(format!("{name}.plan.json"));
    let args = [
        "plan".into(),
        model.display().to_string(),
        "--out".into(),
        plan_path.display().to_string(),
        "--threads".into(),
        "1".into(),
        "--quiet".into(),
        // The obstacle-only plan: a base plan with its known arm-arm contacts (the default
        // plan of some bases is exit 4, no plan to mutate).
        "--allow-arm-contacts".into(),
    ];
    let r = setup_run(dir, &format!("{name}.plan"), &args);
    assert!(
        matches!(r.code, Some(0 | 3)),
        "set-up: `{}` ended with {:?}: {}",
        r.line,
        r.code,
        r.stderr
    );
    let mut plan: Value =
        serde_json::from_str(&std::fs::read_to_string(&plan_path).unwrap()).unwrap();
    zero_times(&mut plan);
    std::fs::write(&plan_path, serde_json::to_string_pretty(&plan).unwrap()).unwrap();
    let steps: Vec<Vec<f64>> = plan["steps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| serde_json::from_value(s["qpos"].clone()).unwrap())
        .collect();
    let sha = sha256(&xml);
    let replay_base = replay(dir, &format!("{name}.base"), &model, &plan_path, &steps);
    let spiked = (!steps.is_empty()).then(|| {
        let (pos, half) = spike_at(&plan);
        let text = with_spike(&xml, pos, half);
        let spiked_model = dir.join(format!("{name}.spiked.xml"));
        std::fs::write(&spiked_model, &text).unwrap();
        let spiked_sha = sha256(&text);
        let mut p = plan.clone();
        restamp(&mut p, &sha, &spiked_sha);
        let spiked_plan = dir.join(format!("{name}.spiked.plan.json"));
        std::fs::write(&spiked_plan, serde_json::to_string_pretty(&p).unwrap()).unwrap();
        let tag = format!("{name}.spiked");
        let replay = replay(dir, &tag, &spiked_model, &spiked_plan, &steps).unwrap_or_else(|| {
            panic!("set-up: the plan of {name} shows no contact through the box at {pos:?}")
        });
        Spiked {
            model: spiked_model,
            sha: spiked_sha,
            replay,
        }
    });
    Base {
        name: name.into(),
        model,
        xml,
        sha,
        plan,
        quats: quaternions(name),
        replay: replay_base,
        spiked,
    }
}

/// The quaternion blocks of `q` equal to those of `b` up to one positive factor each (the
/// same rotation), every other coordinate bit for bit: `Some(exact)`, `exact` when every
/// factor is 1 (the very same numbers).
fn same_config(q: &[f64], b: &[f64], quats: &[usize]) -> Option<bool> {
    if q.len() != b.len() {
        return None;
    }
    let in_quat = |i: usize| quats.iter().any(|&a| (a..a + 4).contains(&i));
    if (0..q.len()).any(|i| !in_quat(i) && q[i] != b[i]) {
        return None;
    }
    let mut exact = true;
    for &a in quats {
        let (qq, bb) = (&q[a..a + 4], &b[a..a + 4]);
        if qq == bb {
            continue;
        }
        exact = false;
        let k = (0..4)
            .max_by(|&i, &j| bb[i].abs().total_cmp(&bb[j].abs()))
            .unwrap();
        let c = qq[k] / bb[k];
        if !(c.is_finite() && c > 0.0) || (0..4).any(|i| (qq[i] - c * bb[i]).abs() > 1e-9 * c) {
            return None;
        }
    }
    Some(exact)
}

impl Replay {
    /// The contacts a correct replay of the plan `q` (its steps' qpos) must show: where `q`
    /// holds a configuration or a motion of the base plan that replayed with contacts, the
    /// same classes at that step. A match of scaled quaternions (the same rotations) counts
    /// only for contacts deeper than the tolerance by more than the motion between two
    /// checks (at plan steps: by 1e-6 m), so a change in rounding or in the number of checks
    /// cannot hide them.
    pub fn expected(&self, q: &[Vec<f64>], quats: &[usize]) -> Vec<Expected> {
        let b = &self.steps;
        let deep = |d: f64, margin: f64| d > self.tolerance + margin;
        let mut out: Vec<Expected> = Vec::new();
        let mut push = |step: usize, class: &str, why: String| {
            if !out.iter().any(|e| e.step == step && e.class == class) {
                out.push(Expected {
                    step,
                    class: class.into(),
                    why,
                });
            }
        };
        for (u, qu) in q.iter().enumerate() {
            for e in &self.configs {
                if let Some(exact) = same_config(qu, &b[e.step], quats)
                    && (exact || deep(e.depth, 1e-6))
                {
                    let why = format!(
                        "step {u} is base step {}, which has {} contacts {:.4} m deep",
                        e.step, e.class, e.depth
                    );
                    push(u, &e.class, why);
                }
            }
            if u == 0 {
                continue;
            }
            for e in &self.motions {
                let a = same_config(&q[u - 1], &b[e.step - 1], quats);
                let c = same_config(qu, &b[e.step], quats);
                if let (Some(x), Some(y)) = (a, c)
                    && ((x && y) || deep(e.depth, 2.0 * self.step_len))
                {
                    let why = format!(
                        "the motion into step {u} is the base's motion into step {}, which has \
                         {} contacts {:.4} m deep",
                        e.step, e.class, e.depth
                    );
                    push(u, &e.class, why);
                }
            }
        }
        out
    }
}

/// The first quaternion of `q` whose norm is off by more than a factor 2 (0 included), as
/// (step, qpos address, norm): a plan reader must reject it, not normalise it.
pub fn non_unit_quaternion(q: &[Vec<f64>], quats: &[usize]) -> Option<(usize, usize, f64)> {
    for (u, qu) in q.iter().enumerate() {
        for &a in quats.iter().filter(|&&a| a + 4 <= qu.len()) {
            let c = &qu[a..a + 4];
            let m = c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            // Scaled by the largest component, so 1e155 does not overflow when squared.
            let norm = if m > 0.0 {
                m * c.iter().map(|x| (x / m) * (x / m)).sum::<f64>().sqrt()
            } else {
                0.0
            };
            if !(0.5..=2.0).contains(&norm) {
                return Some((u, a, norm));
            }
        }
    }
    None
}

#[test]
fn a_scaled_quaternion_is_the_same_configuration_and_not_a_unit_one() {
    let b = vec![0.5, 1.0, 0.0, 0.0, 0.0];
    let quats = [1];
    let mut q = b.clone();
    assert_eq!(same_config(&q, &b, &quats), Some(true));
    q[1] = 1e155;
    assert_eq!(same_config(&q, &b, &quats), Some(false));
    assert_eq!(
        non_unit_quaternion(&[q.clone()], &quats),
        Some((0, 1, 1e155))
    );
    q[1] = -1.0;
    assert_eq!(same_config(&q, &b, &quats), None, "another rotation");
    q[1] = 1.0;
    q[0] = 0.5000001;
    assert_eq!(same_config(&q, &b, &quats), None, "another hinge angle");
    assert_eq!(non_unit_quaternion(&[b], &quats), None);
}
