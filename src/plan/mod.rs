//! Scene-level planning: the whole run of `bfa plan` on a [`Scene`], as a short pipeline of
//! named stages, each in its own file:
//!
//! | stage | file | what |
//! |---|---|---|
//! | settings | `setup` | grid, margin, shells, the memory guard (before anything large) |
//! | keyframes | `keyframes` | start and goal clear and inside the constraints; snapping to the grid |
//! | tables | `tables` | clearance tables, each only where its arms can be |
//! | per manipulator | `single` | BFA ([`crate::planner`]) for every manipulator on its own |
//! | cooperative | `cooperative` | the work-piece's poses and cooperative BFA ([`crate::coop`]) |
//! | arms apart | `apart` | the arm-apart following of one manipulator, its continuous check |
//! | arms apart | `held_apart` | the arm-apart following of the group holding the work-piece |
//! | arms apart | `sequence` | independent manipulators one at a time, the others parked |
//! | continuous | `configs` | exact link lengths and qpos for every step |
//! | joint ranges | `ranges` | a plan leaving a joint's range is refused (exit 4) |
//! | shortening | `shorten` | shortcuts that keep every guarantee; a time for every step |
//! | verdict text | `reasons` | the words of a no-path verdict |
//!
//! The result is a [`PlanFile`] (the file format lives in [`crate::planfile`]); bad input is
//! a [`PlanError`] that names the culprit.
//!
//! Core module: depends on the scene, grid, clearance, tower and continuous modules only.
//! Manipulators without a shared work-piece are planned independently (collisions between
//! arms are the harness's to report, as in the paper); their walks run side by side, a
//! finished manipulator holding its goal.

mod apart;
mod configs;
mod cooperative;
mod error;
mod held_apart;
mod held_together;
mod keyframes;
mod ranges;
mod reasons;
mod sequence;
mod setup;
mod shorten;
mod single;
mod tables;
mod timing;

pub use error::PlanError;
pub use setup::{available_memory, peak_rss};
pub use shorten::{DEFAULT_JOINT_ACCEL, DEFAULT_JOINT_SPEED};

use crate::clearance::Obstacles;
use crate::planfile::{
    FORMAT, GridInfo, ModelInfo, PlanFigures, PlanFile, ShorteningFigures, VERSION, VerdictInfo,
    WorkpieceInfo,
};
use crate::scene::Scene;
use crate::workpiece;

/// Options of one planning run (command-line flags override the model's `<custom>` values).
#[derive(Debug, Clone, Default)]
pub struct PlanOptions {
    /// Grid cell (metres); default: the model's `bfa_cell`, else 0.05.
    pub cell: Option<f64>,
    /// Safety margin added to every arm radius in the clearance test (metres); default:
    /// `cell * (sqrt(D)/2 + 0.3)`, which covers the interpolation between grid steps and the
    /// projection to exact lengths.
    pub margin: Option<f64>,
    /// Memory limit for the tower (bytes); default: the machine's available memory.
    pub max_memory: Option<u64>,
    /// Plan as BFA does, looking at the obstacles only: arms may pass through each other
    /// (`--allow-arm-contacts`). Default: independent manipulators move one at a time so
    /// their arms stay apart ([`sequence`]).
    pub allow_arm_contacts: bool,
    /// The gap kept between the capsules of any two arms MuJoCo lets collide, in the
    /// continuous plan at the harness's checks (metres, `--arm-margin`); default: half the
    /// thinnest arm radius ([`default_arm_margin`]), which covers the motion between two of
    /// the harness's checks.
    pub arm_margin: Option<f64>,
    /// Leave the grid walk's continuous form as it is (`--no-shorten`): only time its steps.
    /// Default: shorten it ([`shorten`]).
    pub no_shorten: bool,
    /// Joint speed limit of the timing (rad/s, `--joint-speed`); default
    /// [`DEFAULT_JOINT_SPEED`].
    pub joint_speed: Option<f64>,
    /// Joint acceleration limit of the timing (rad/s², `--joint-accel`); default
    /// [`DEFAULT_JOINT_ACCEL`].
    pub joint_accel: Option<f64>,
}

/// The default arm-arm margin: half the thinnest arm radius. The harness checks a motion
/// where no arm point has moved more than a quarter of that radius since the last check, so
/// two arms approach by at most half of it between checks.
pub fn default_arm_margin(scene: &Scene) -> f64 {
    0.5 * scene
        .manipulators
        .iter()
        .flat_map(|m| m.arms.iter().map(|a| a.radius))
        .fold(f64::INFINITY, f64::min)
}

/// Progress events of a planning run.
#[derive(Debug, Clone, Copy)]
pub enum Progress {
    /// Building clearance tables: `done` of `total` arms.
    Clearance { done: usize, total: usize },
    /// Building towers: `done` of `total` levels over all manipulators.
    Tower { done: usize, total: usize },
}

/// Plan every manipulator of `scene`. Returns the plan (with a path or a no-path verdict) or
/// a [`PlanError`] for bad input.
pub fn plan(
    scene: &Scene,
    opts: &PlanOptions,
    mut progress: impl FnMut(Progress),
) -> Result<PlanFile, PlanError> {
    let s = setup::setup(scene, opts)?;
    let grid = &s.grid;
    let obstacles = Obstacles::new(&scene.obstacles);
    keyframes::check(scene, &obstacles, grid.ndim() == 2)?;
    setup::early_memory_guard(scene, grid, opts)?;
    let shells = setup::Shells::new(scene, grid);
    let memory = setup::memory_guard(grid, &shells, opts)?;
    let held = held_manipulators(scene);
    let tables = tables::build(
        &tables::TableInputs {
            scene,
            grid,
            shells: &shells.shells,
            obstacles: &obstacles,
            margin: s.margin,
            held: &held,
        },
        &mut progress,
    );
    let arm_margin = (!opts.allow_arm_contacts)
        .then(|| opts.arm_margin.unwrap_or_else(|| default_arm_margin(scene)));
    let fits = configs::Projections::default();
    let mut walks = single::plan_each(
        &single::SingleInputs {
            scene,
            grid,
            shells: &shells.shells,
            tables: &tables,
            margin: s.margin,
            held: &held,
            limit: memory.limit,
            arm_margin,
            obstacles: &obstacles,
            fits: &fits,
        },
        &mut progress,
    )?;
    if !opts.allow_arm_contacts {
        sequence::plan_parked(
            &sequence::ParkedInputs {
                scene,
                grid,
                shells: &shells.shells,
                margin: s.margin,
                held: &held,
                limit: memory.limit,
                arm_margin,
            },
            &mut walks,
        )?;
    }
    let (pose_set, coop) = cooperative::plan_held(
        &cooperative::CoopInputs {
            scene,
            grid,
            shells: &shells.shells,
            tables: &tables,
            obstacles: &obstacles,
            margin: s.margin,
            held: &held,
            limit: memory.limit,
            arm_margin,
            fits: &fits,
        },
        &mut walks,
        &mut progress,
    )?;
    let mut configs = configs::build(
        &configs::ConfigInputs {
            scene,
            grid,
            obstacles: &obstacles,
            walks: &walks.walks,
            offsets: &walks.offsets,
            held: &held,
            coop: coop.as_ref(),
            pose_set: pose_set.as_ref(),
            fits: &fits,
        },
        walks.no_path.is_none(),
    );
    if !opts.allow_arm_contacts {
        ranges::refuse(scene, &mut walks.no_path, &mut configs.steps);
    }
    let shortening = (walks.no_path.is_none() && !configs.steps.is_empty()).then(|| {
        let (margins, held) = ((s.margin, arm_margin), (&held[..], pose_set.as_ref()));
        let inp = shorten::ShortenInputs::new(scene, grid, &obstacles, margins, held, opts);
        shorten::stage(&inp, &mut configs.steps)
    });
    let figures = figures(
        &tables,
        &walks,
        &configs,
        (memory.estimated, coop.as_ref()),
        shortening,
    );
    Ok(PlanFile {
        format: FORMAT.to_string(),
        version: VERSION,
        model: model_info(scene),
        grid: grid_info(grid),
        margin: s.margin,
        shell_tolerance: shells.tolerances,
        manipulators: scene.manipulators.iter().map(|m| m.name.clone()).collect(),
        workpiece: pose_set.as_ref().map(|ps| workpiece_info(scene, &held, ps)),
        verdict: walks.no_path.unwrap_or(VerdictInfo::Path),
        steps: configs.steps,
        figures,
    })
}

/// The plan's figures: what the stages measured.
fn figures(
    tables: &tables::Tables,
    walks: &single::Walks,
    configs: &configs::Configs,
    (estimated_bytes, coop): (u64, Option<&cooperative::CoopRun>),
    shortening: Option<ShorteningFigures>,
) -> PlanFigures {
    PlanFigures {
        // `bfa plan` sets it: the model was loaded before the planner was called.
        load_seconds: 0.0,
        clearance_seconds: tables.seconds,
        offline_seconds: walks.offline,
        realtime_seconds: walks.realtime,
        continuous_seconds: configs.seconds,
        estimated_bytes,
        tower_bytes: (walks.tower_bytes + tables.bytes) as u64,
        peak_rss_bytes: peak_rss(),
        exact_clearance_queries: tables.exact_queries,
        max_joint_deviation: configs.max_dev,
        manipulators: walks.figs.clone(),
        product_nodes: coop.map(|c| c.product_nodes),
        max_closure_residual: configs.max_closure,
        shortening,
    }
}

/// The plan file's description of the grid.
fn grid_info(grid: &crate::grid::Grid) -> GridInfo {
    GridInfo {
        origin: [grid.origin.x, grid.origin.y, grid.origin.z],
        cell: grid.cell,
        dims: grid.dims,
    }
}

/// The manipulators holding the work-piece, in grasp order (none without one).
fn held_manipulators(scene: &Scene) -> Vec<usize> {
    (scene.workpiece.iter())
        .flat_map(|w| w.grasps.iter().map(|g| g.manipulator))
        .collect()
}

/// The identity of the model a plan is for.
fn model_info(scene: &Scene) -> ModelInfo {
    ModelInfo {
        name: scene.model_name.clone(),
        sha256: scene.model_sha256.clone(),
        nq: scene.nq,
        joint_names: scene.joint_names.clone(),
    }
}

/// How the work-piece was planned (there is a pose set only with a work-piece).
fn workpiece_info(scene: &Scene, held: &[usize], ps: &workpiece::PoseSet) -> WorkpieceInfo {
    WorkpieceInfo {
        body: ps.workpiece.body.clone(),
        held_by: held
            .iter()
            .map(|&mi| scene.manipulators[mi].name.clone())
            .collect(),
        orientations: ps.orientations,
        step_radians: ps.step,
        margin: ps.margin,
        grasp_offsets: ps.grasp.clone(),
    }
}
