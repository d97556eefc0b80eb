//! `bfa bench`: plan a set of models several times and report the figures as a table
//! (median of the repeats, taken in rounds over all models): off-line and real-time seconds,
//! steps, nodes, tower memory.
//! Speed goals live here, not in timed test asserts.
//!
//! Entry points: [`run_all`] and [`table`] (the planner table over [`default_models`]),
//! [`harness_rate`], [`thread_scaling`], [`coop_scaling`] (a generated cooperative scene,
//! planned through [`crate::plan::plan`] like any model), [`chain_seconds`] and
//! [`cold::cold_rows`] (fresh processes against warm runs, stage by stage). Errors:
//! [`BenchError`].

pub mod cold;

use std::path::{Path, PathBuf};

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

use crate::plan::{PlanError, PlanOptions, plan};
use crate::planfile::VerdictInfo;
use crate::scene::{
    Arm, ArmContacts, Bounds, Dim, Grasp, JointKind, Manipulator, ModelSettings, Scene, Workpiece,
};

/// Why a bench part could not run. Errors of the library pass through as they are.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A model could not be loaded.
    #[error(transparent)]
    Model(#[from] crate::mjcf::ModelError),
    /// The planner rejected a model.
    #[error(transparent)]
    Plan(#[from] PlanError),
    /// Validation rejected a plan.
    #[error(transparent)]
    Validate(#[from] crate::harness::ValidateError),
    /// A recording could not be written.
    #[error(transparent)]
    Record(#[from] crate::record::RecordError),
    /// A thread pool could not be started.
    #[error(transparent)]
    Pool(#[from] rayon::ThreadPoolBuildError),
    /// The scratch folder could not be made.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The model's plan has no path, so there is nothing to validate.
    #[error("{model}: no path to validate")]
    NothingToValidate { model: PathBuf },
    /// The bare loop and validation checked a different number of configurations.
    #[error("bare loop ran {bare} checks, validate {validate}")]
    CheckCount { bare: usize, validate: usize },
    /// [`coop_scaling`]: a keyframe chain does not close on the grid (two thin shells do not
    /// always meet at a grid point).
    #[error("no {key} chain for manipulator {manipulator}")]
    NoChain { key: String, manipulator: usize },
    /// [`cold::cold_rows`]: a fresh `bfa plan` failed (or wrote no readable plan).
    #[error("{}: the fresh `bfa plan` process ended with {status}: {stderr}", model.display())]
    Fresh {
        model: PathBuf,
        status: String,
        stderr: String,
    },
    /// [`coop_scaling`]: the planner found no path in free space.
    #[error("no path in free space: {reason}")]
    NoPath { reason: String },
}

/// One row of the table.
#[derive(Debug, Clone)]
pub struct Row {
    /// Model file stem.
    pub name: String,
    /// Total arms.
    pub arms: usize,
    /// Grid points.
    pub grid_points: usize,
    /// "path" or "no path".
    pub verdict: &'static str,
    /// Steps of the plan.
    pub steps: usize,
    /// Median off-line seconds (clearance + towers).
    pub offline: f64,
    /// Median real-time seconds (verdict + following).
    pub realtime: f64,
    /// Median seconds for projection and qpos.
    pub continuous: f64,
    /// Nodes over all levels of all towers.
    pub nodes: usize,
    /// Largest level.
    pub max_level_nodes: usize,
    /// Bytes of towers and tables.
    pub tower_bytes: u64,
    /// Median seconds of the whole plan (off-line + real-time + continuous) with arm-arm
    /// contacts allowed (`--allow-arm-contacts`, the paper's obstacle-only BFA), measured in
    /// the same rounds: the cost of keeping the arms apart is the ratio to this.
    pub obstacle_only: f64,
    /// The obstacle-only plan's verdict ("path" or "no path").
    pub obstacle_only_verdict: &'static str,
    /// Median seconds of the shortening and timing stage (not in the times above).
    pub shorten: f64,
    /// Joint-space length of the plan (radians) before and after shortening, and the steps
    /// before (`steps` is after).
    pub length_before: f64,
    pub length_after: f64,
    pub steps_before: usize,
}

/// The models `bfa bench` runs by default: the paper's scenes and the benchmark chains.
pub fn default_models(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = [
        "fig2_2arms",
        "fig2_3arms",
        "fig2_4arms",
        "fig2_5arms",
        "fig2_6arms",
        "fig5_corridor_8arms",
        "fig6_corridor_18arms_gap60",
        "fig6_corridor_18arms_gap40",
        "fig6_corridor_18arms_gap25",
        "fig6_corridor_18arms_gap20",
        "fig6_corridor_18arms_gap15",
        // Every joint limited to +-150 degrees, beside the unlimited rows above (issue 17).
        "fig6_corridor_18arms_gap60_limited150",
        "fig6_corridor_18arms_gap25_limited150",
        "spatial_6arms",
        // Every ball joint's rotation angle within 60 degrees, beside the row above.
        "spatial_6arms_limited60",
        "bench_chain_6arms",
        "bench_chain_24arms",
        "fig8_three_point",
        "fig10_bar_gap",
        // Fig. 10 with every joint limited to +-150 degrees: the product graph over the tip
        // towers inside the ranges decides (issue 17).
        "fig10_bar_gap_limited150",
        "fig11_plate",
        "spatial_box_overhang",
        "spatial_box_overhang_limited160",
        // A held group with every joint limited to +-150 degrees, beside its unlimited row.
        "held_bar_post",
        "held_bar_post_limited150",
    ]
    .iter()
    .map(|n| dir.join(format!("{n}.xml")))
    .collect();
    v.retain(|p| p.exists());
    v
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Plan every model `repeat` times, in rounds: each round plans every model once, so a
/// change in the machine's load (shared machines drift by up to 2x over minutes) falls on
/// every model alike and the ratios between rows stay fair. `progress` is told each model as
/// it is loaded, then each round.
pub fn run_all(
    models: &[PathBuf],
    (repeat, max_memory): (usize, Option<u64>),
    mut progress: impl FnMut(&str),
) -> Result<Vec<Row>, BenchError> {
    let mut loaded = Vec::with_capacity(models.len());
    for m in models {
        progress(&format!("loading {}", m.display()));
        loaded.push(crate::mjcf::load(m)?);
    }
    let mut off = vec![Vec::new(); models.len()];
    let mut rt = vec![Vec::new(); models.len()];
    let mut cont = vec![Vec::new(); models.len()];
    let mut obst = vec![Vec::new(); models.len()];
    let mut short = vec![Vec::new(); models.len()];
    let default = limited(max_memory);
    let obstacle_only = PlanOptions {
        allow_arm_contacts: true,
        ..limited(max_memory)
    };
    // The counts of each model, from its first run (they are the same in every run); the
    // plans themselves are not kept.
    let mut rows: Vec<Row> = Vec::with_capacity(models.len());
    let rounds = repeat.max(1);
    for round in 0..rounds {
        progress(&format!("round {} of {rounds}", round + 1));
        for (i, l) in loaded.iter().enumerate() {
            let p = plan(&l.scene, &default, |_| {})?;
            off[i].push(p.figures.offline_seconds);
            rt[i].push(p.figures.realtime_seconds);
            cont[i].push(p.figures.continuous_seconds);
            short[i].push(p.figures.shortening.as_ref().map_or(0.0, |s| s.seconds));
            let q = plan(&l.scene, &obstacle_only, |_| {})?;
            let f = &q.figures;
            obst[i].push(f.offline_seconds + f.realtime_seconds + f.continuous_seconds);
            if round == 0 {
                let mut row = row_of(&models[i], &l.scene, &p);
                row.obstacle_only_verdict = verdict_word(&q.verdict);
                rows.push(row);
            }
        }
    }
    for (i, r) in rows.iter_mut().enumerate() {
        r.offline = median(std::mem::take(&mut off[i]));
        r.realtime = median(std::mem::take(&mut rt[i]));
        r.continuous = median(std::mem::take(&mut cont[i]));
        r.obstacle_only = median(std::mem::take(&mut obst[i]));
        r.shorten = median(std::mem::take(&mut short[i]));
    }
    Ok(rows)
}

/// "path", "no path", or "no arm-clear path" (exit 4).
fn verdict_word(v: &VerdictInfo) -> &'static str {
    match v {
        VerdictInfo::Path => "path",
        VerdictInfo::NoPath {
            arm_contact: true, ..
        } => "no arm-clear",
        VerdictInfo::NoPath { .. } => "no path",
    }
}

/// A model's file stem (its name in the tables).
fn stem(model: &Path) -> String {
    model
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_default()
}

/// The row of `model` from one of its plans, timings left at zero.
fn row_of(model: &Path, scene: &crate::scene::Scene, p: &crate::planfile::PlanFile) -> Row {
    let levels = || {
        p.figures
            .manipulators
            .iter()
            .flat_map(|m| m.nodes_per_level.iter().copied())
    };
    Row {
        name: stem(model),
        arms: scene.total_arms(),
        grid_points: p.grid.dims.iter().map(|&d| d as usize).product(),
        verdict: verdict_word(&p.verdict),
        steps: p.steps.len(),
        offline: 0.0,
        realtime: 0.0,
        continuous: 0.0,
        nodes: levels().sum(),
        max_level_nodes: levels().max().unwrap_or(0),
        tower_bytes: p.figures.tower_bytes,
        obstacle_only: 0.0,
        obstacle_only_verdict: "",
        shorten: 0.0,
        length_before: p
            .figures
            .shortening
            .as_ref()
            .map_or(0.0, |s| s.length_before),
        length_after: p
            .figures
            .shortening
            .as_ref()
            .map_or(0.0, |s| s.length_after),
        steps_before: p.figures.shortening.as_ref().map_or(0, |s| s.steps_before),
    }
}

/// The table as text.
pub fn table(rows: &[Row]) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:<28} {:>4} {:>7} {:>12} {:>5} {:>10} {:>10} {:>10} {:>9} {:>9} {:>9} {:>12} {:>9} {:>9} {:>9} {:>9} {:>8} {:>9}\n",
        "model",
        "arms",
        "points",
        "verdict",
        "steps",
        "offline_s",
        "realtime_s",
        "contin_s",
        "nodes",
        "max_lvl",
        "tower_MiB",
        "obst_only_s",
        "apart_x",
        "grid_stp",
        "len_rad",
        "short_rad",
        "shorter",
        "short_x"
    ));
    for r in rows {
        s.push_str(&format!(
            "{:<28} {:>4} {:>7} {:>12} {:>5} {:>10.4} {:>10.5} {:>10.4} {:>9} {:>9} {:>9.1} {:>12.4} {:>9.2} {:>9} {:>9.2} {:>9.2} {:>7.0}% {:>9.2}\n",
            r.name,
            r.arms,
            r.grid_points,
            r.verdict,
            r.steps,
            r.offline,
            r.realtime,
            r.continuous,
            r.nodes,
            r.max_level_nodes,
            r.tower_bytes as f64 / (1u64 << 20) as f64,
            r.obstacle_only,
            (r.offline + r.realtime + r.continuous) / r.obstacle_only,
            r.steps_before,
            r.length_before,
            r.length_after,
            if r.length_before > 0.0 {
                100.0 * (1.0 - r.length_after / r.length_before)
            } else {
                0.0
            },
            r.shorten / (r.offline + r.realtime)
        ));
    }
    s.push_str(
        "obst_only_s: the same plan with --allow-arm-contacts (obstacle-only, as the paper), same rounds; apart_x: default plan time over it\n",
    );
    s.push_str(
        "grid_stp, len_rad: the grid walk's steps and joint-space length; steps, short_rad: after shortening; shorter: length cut; short_x: shortening time over planning time (off-line + real-time), same rounds\n",
    );
    let find = |n: &str| rows.iter().find(|r| r.name == n);
    let gaps: Vec<&Row> = rows
        .iter()
        .filter(|r| r.name.starts_with("fig6_corridor_18arms_gap"))
        .collect();
    if gaps.len() > 1 {
        let lo = gaps.iter().map(|r| r.offline).fold(f64::INFINITY, f64::min);
        let hi = gaps.iter().map(|r| r.offline).fold(0.0, f64::max);
        s.push_str(&format!(
            "fig6 18 arms, all gaps: slowest {hi:.4} s, slowest/fastest {:.2}x (targets: <= 0.1 s, <= 1.5x)\n",
            hi / lo
        ));
    }
    if let (Some(a), Some(b)) = (find("bench_chain_6arms"), find("bench_chain_24arms")) {
        s.push_str(&format!(
            "24 arms vs 6 arms on the same grid: off-line {:.2}x (target <= 4.4x)\n",
            b.offline / a.offline
        ));
    }
    s
}

/// The default plan options under the memory limit `max_memory` (`--max-memory`; `None`: the
/// available memory).
fn limited(max_memory: Option<u64>) -> PlanOptions {
    PlanOptions {
        max_memory,
        ..PlanOptions::default()
    }
}

/// Harness throughput on `model`'s plan: checks per second of [`crate::harness::validate`]
/// on one thread against the bare kinematics + collision loop over the same configurations.
/// Returns (checks, validate seconds, bare seconds), medians of `repeat` runs.
pub fn harness_rate(
    model: &Path,
    (repeat, max_memory): (usize, Option<u64>),
) -> Result<(usize, f64, f64), BenchError> {
    let loaded = crate::mjcf::load(model)?;
    let p = plan(&loaded.scene, &limited(max_memory), |_| {})?;
    if p.steps.is_empty() {
        return Err(BenchError::NothingToValidate {
            model: model.to_path_buf(),
        });
    }
    let opts = crate::harness::ValidateOptions::default();
    let one = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let mut v = Vec::new();
    let mut b = Vec::new();
    let mut checks = 0;
    for _ in 0..repeat.max(1) {
        let t0 = std::time::Instant::now();
        let r = one.install(|| crate::harness::validate(&loaded, &p, &opts))?;
        v.push(t0.elapsed().as_secs_f64());
        checks = r.checks;
        let (n, secs) = crate::harness::bare_loop(&loaded, &p, &opts);
        if n != r.checks {
            return Err(BenchError::CheckCount {
                bare: n,
                validate: r.checks,
            });
        }
        b.push(secs);
    }
    Ok((checks, median(v), median(b)))
}

/// Seconds to plan, validate and record (to a scratch `.rrd`) `model`, in-process, medians of
/// `repeat` runs: (plan, validate, record).
pub fn chain_seconds(
    model: &Path,
    (repeat, max_memory): (usize, Option<u64>),
) -> Result<(f64, f64, f64), BenchError> {
    let loaded = crate::mjcf::load(model)?;
    let dir = std::env::temp_dir().join(format!("bfa-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let (mut a, mut b, mut c) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..repeat.max(1) {
        let t0 = std::time::Instant::now();
        let p = plan(&loaded.scene, &limited(max_memory), |_| {})?;
        a.push(t0.elapsed().as_secs_f64());
        let t1 = std::time::Instant::now();
        let r = crate::harness::validate(&loaded, &p, &crate::harness::ValidateOptions::default())?;
        b.push(t1.elapsed().as_secs_f64());
        let t2 = std::time::Instant::now();
        crate::record::save(&dir.join(format!("{i}.rrd")), &loaded, &p, Some(&r))?;
        c.push(t2.elapsed().as_secs_f64());
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok((median(a), median(b), median(c)))
}

/// Off-line seconds (clearance + towers) of planning `model` on a pool of 1 thread and on one
/// of 2 threads, medians of `repeat` runs: the cooperative towers are built in parallel.
pub fn thread_scaling(
    model: &Path,
    (repeat, max_memory): (usize, Option<u64>),
) -> Result<(f64, f64), BenchError> {
    let loaded = crate::mjcf::load(model)?;
    let mut out = Vec::new();
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()?;
        let mut v = Vec::new();
        for _ in 0..repeat.max(1) {
            let p = pool.install(|| plan(&loaded.scene, &limited(max_memory), |_| {}))?;
            v.push(p.figures.offline_seconds);
        }
        out.push(median(v));
    }
    Ok((out[0], out[1]))
}

/// Cooperative tower building and search against the number of arms: `m` manipulators of `n`
/// arms (0.3 m each) holding one point in free space on a 4 m x 4 m grid of 5 cm cells,
/// bases on a circle around the point, which moves 0.5 m. The instance is a [`Scene`]
/// ([`coop_scene`]) planned by [`plan`] like any model. Returns the median seconds of
/// `repeat` runs of the cooperative part (towers + product search + following, the held
/// manipulators' figures of the plan; not the clearance tables or the continuous
/// configurations) and the number of steps (of the grid walk: not shortened). Planned
/// obstacle-only (`--allow-arm-contacts`): this measures how cooperative BFA scales with the
/// arms; what keeping the arms apart costs is the `apart_x` column of the models' table.
pub fn coop_scaling(m: usize, n: usize, repeat: usize) -> Result<(f64, usize), BenchError> {
    let scene = coop_scene(m, n);
    // Free space needs no margin: the tables are those of capsules of radius 0.02 m.
    let opts = PlanOptions {
        cell: None,
        margin: Some(0.0),
        max_memory: Some(u64::MAX),
        allow_arm_contacts: true,
        arm_margin: None,
        // The scaling of the cooperative run is measured: its grid walk, unshortened.
        no_shorten: true,
        ..PlanOptions::default()
    };
    let mut times = Vec::new();
    let mut steps = 0;
    for _ in 0..repeat.max(1) {
        let p = plan(&scene, &opts, |_| {}).map_err(|e| match e {
            PlanError::GraspSnap { key, manipulator } => BenchError::NoChain {
                key,
                manipulator: scene
                    .manipulators
                    .iter()
                    .position(|x| x.name == manipulator)
                    .unwrap_or_default(),
            },
            e => BenchError::Plan(e),
        })?;
        if let VerdictInfo::NoPath { reason, .. } = p.verdict {
            return Err(BenchError::NoPath { reason });
        }
        // Every held manipulator carries the cooperative run's figures.
        let coop = &p.figures.manipulators[0];
        times.push(coop.offline_seconds + coop.realtime_seconds);
        steps = p.steps.len();
    }
    Ok((median(times), steps))
}

/// The scene of [`coop_scaling`]: `m` planar manipulators of `n` hinged arms of 0.3 m (radius
/// 0.02 m), bases on the 5 cm lattice of the 4 m x 4 m workspace, on a circle at 60% of the
/// reach around the held point, which moves from (0, -0.25) to (0, 0.25); no obstacles.
/// Keyframe joints lie on circular arcs of exact-length chords from the base to the point.
pub fn coop_scene(m: usize, n: usize) -> Scene {
    let cell = 0.05;
    let length = 0.3;
    let corner = Vector3::new(-2.0, -2.0, 0.0);
    // The lattice point nearest `v` (the planner's grid starts at `corner`).
    let on_lattice = |v: Vector3<f64>| {
        let q = (v - corner) / cell;
        corner + cell * Vector3::new((q.x + 0.5).floor(), (q.y + 0.5).floor(), 0.0)
    };
    let p_start = Vector3::new(0.0, -0.25, 0.0);
    let p_goal = Vector3::new(0.0, 0.25, 0.0);
    let radius = 0.6 * length * n as f64;
    let mut manipulators = Vec::with_capacity(m);
    let (mut start_qpos, mut goal_qpos) = (Vec::new(), Vec::new());
    let mut joint_names = Vec::new();
    for i in 0..m {
        let a = std::f64::consts::TAU * i as f64 / m as f64;
        let base = on_lattice(Vector3::new(radius * a.cos(), radius * a.sin(), 0.0));
        let start = arc_chain(base, p_start, n, length);
        let goal = arc_chain(base, p_goal, n, length);
        let (q_start, start_body_quats) = hinge_angles(&start);
        start_qpos.extend(q_start);
        goal_qpos.extend(hinge_angles(&goal).0);
        let arms: Vec<Arm> = (1..=n)
            .map(|k| Arm {
                body: format!("m{i}_arm{k}"),
                joint: format!("m{i}_joint{k}"),
                geom: format!("m{i}_arm{k}"),
                length,
                radius: 0.02,
                qpos_adr: i * n + k - 1,
                qpos0: vec![0.0],
                local_vector: Vector3::new(length, 0.0, 0.0),
                body_quat: UnitQuaternion::identity(),
                axis: Vector3::z(),
                range: None,
            })
            .collect();
        joint_names.extend(arms.iter().map(|a| a.joint.clone()));
        manipulators.push(Manipulator {
            name: format!("m{i}"),
            kind: JointKind::Hinge { sign: 1.0 },
            base,
            base_parent_quat: UnitQuaternion::identity(),
            arms,
            tip_site: format!("m{i}_tip"),
            start,
            goal,
            start_body_quats,
        });
    }
    for (q, p) in [(&mut start_qpos, p_start), (&mut goal_qpos, p_goal)] {
        q.extend([p.x, p.y, p.z, 1.0, 0.0, 0.0, 0.0]);
    }
    joint_names.push("point_free".to_string());
    let pose = |p: Vector3<f64>| Isometry3::translation(p.x, p.y, p.z);
    let arm_contacts = ArmContacts::defaults(&manipulators);
    Scene {
        arm_contacts,
        model_name: format!("coop_scaling_{m}x{n}"),
        model_sha256: String::new(),
        dim: Dim::Planar { z: 0.0 },
        manipulators,
        obstacles: Vec::new(),
        settings: ModelSettings {
            cell: Some(cell),
            bounds: Some(Bounds {
                min: corner,
                max: Vector3::new(2.0, 2.0, 0.0),
            }),
        },
        nq: m * n + 7,
        start_qpos,
        goal_qpos,
        joint_names,
        workpiece: Some(Workpiece {
            body: "point".to_string(),
            joint: "point_free".to_string(),
            qpos_adr: m * n,
            geoms: Vec::new(),
            grasps: (0..m)
                .map(|i| Grasp {
                    manipulator: i,
                    equality: format!("m{i}_grasp"),
                    local: Vector3::zeros(),
                })
                .collect(),
            start: pose(p_start),
            goal: pose(p_goal),
        }),
        constraints: Vec::new(),
    }
}

/// The hinge angles (each relative to the arm below, at rest every arm along world x) and the
/// arm bodies' world orientations of a planar chain with joints `pts`, base first.
fn hinge_angles(pts: &[Vector3<f64>]) -> (Vec<f64>, Vec<UnitQuaternion<f64>>) {
    let mut below = 0.0;
    pts.windows(2)
        .map(|w| {
            let d = w[1] - w[0];
            let a = d.y.atan2(d.x);
            let q = a - below;
            below = a;
            (q, UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a))
        })
        .unzip()
}

/// Joints of `n` arms of `length` on a circular arc of exact-length chords from `base` to
/// `tip` (the tip as near `tip` as `n` chords reach).
fn arc_chain(base: Vector3<f64>, tip: Vector3<f64>, n: usize, length: f64) -> Vec<Vector3<f64>> {
    let d = tip - base;
    let dist = d.norm();
    let ratio = (dist / length).min(n as f64 - 1e-9);
    // sin(n t / 2) / sin(t / 2) falls from n (t -> 0) to 0 (t = 2 pi / n): bisect.
    let f = |t: f64| (n as f64 * t / 2.0).sin() / (t / 2.0).sin();
    let (mut lo, mut hi) = (1e-9, std::f64::consts::TAU / n as f64);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > ratio { lo = mid } else { hi = mid }
    }
    let t = 0.5 * (lo + hi);
    let r = length / (2.0 * (t / 2.0).sin());
    let mid = base + d / 2.0;
    let perp = Vector3::new(-d.y, d.x, 0.0).normalize();
    let off = (r * r - dist * dist / 4.0).max(0.0).sqrt();
    // The arc spans n t; beyond a half turn the centre lies on the other side.
    let centre = if n as f64 * t > std::f64::consts::PI {
        mid - perp * off
    } else {
        mid + perp * off
    };
    let rot = |v: Vector3<f64>, a: f64| {
        Vector3::new(
            v.x * a.cos() - v.y * a.sin(),
            v.x * a.sin() + v.y * a.cos(),
            0.0,
        )
    };
    let v0 = base - centre;
    let best_sign = [1.0, -1.0]
        .into_iter()
        .min_by(|a, b| {
            let ea = (centre + rot(v0, a * n as f64 * t) - tip).norm();
            let eb = (centre + rot(v0, b * n as f64 * t) - tip).norm();
            ea.total_cmp(&eb)
        })
        .expect("two signs");
    (0..=n)
        .map(|k| centre + rot(v0, best_sign * k as f64 * t))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coop_scene_chains_have_exact_lengths_and_hold_the_point() {
        let scene = coop_scene(3, 4);
        assert_eq!(scene.total_arms(), 12);
        let wp = scene.workpiece.as_ref().unwrap();
        for m in &scene.manipulators {
            for (pts, at) in [(&m.start, &wp.start), (&m.goal, &wp.goal)] {
                for w in pts.windows(2) {
                    assert!(((w[1] - w[0]).norm() - 0.3).abs() < 1e-9);
                }
                assert!((pts[4] - at.translation.vector).norm() < 1e-6);
            }
        }
    }

    /// The instance kept its plan when it moved from hand-built tables to `plan::plan`.
    #[test]
    fn coop_scaling_plans_the_instance_of_the_old_bench() {
        assert_eq!(coop_scaling(2, 2, 1).unwrap().1, 13);
        assert_eq!(coop_scaling(3, 2, 1).unwrap().1, 11);
    }
}
