//! Rerun recordings of plans and validation reports. The only module that touches rerun
//! types.
//!
//! Entity paths (stable; listed in the README):
//! - `world/bounds`: the grid's extent (wireframe box), static;
//! - `world/obstacles/<geom>`: every obstacle with its real shape and pose, static;
//! - `world/bases`: the manipulators' bases, static;
//! - `manipulators/<name>/arm<k>`: arm k as a capsule, one colour per manipulator, per step;
//! - `manipulators/<name>/joints`: the joints as points, per step;
//! - `workpiece`: the held work-piece's pose per step (a transform), with its geoms at
//!   `workpiece/<geom>` and its grasp points at `workpiece/grasps` (static, in its frame);
//! - `contacts/<class>`: every contact the report lists (the deepest per step and geom pair,
//!   first and worst of each class included), at its position, coloured by class, labelled
//!   with the two geoms and the depth, at its step;
//! - `clearance/<class>`: the smallest clearance of each class per step (scalar plot);
//! - `reachable/level<k>`: for a no-path verdict, the points each level reaches from the
//!   start (the paper's n-reachable sets), static.
//!
//! Layout: a blueprint ([`layout`]) opens the recording on the 3D view, three quarters of the
//! width, with the clearance plots beside it. The view's eye frames the grid's bounds: from
//! straight above for a planar plan, from the front right and above for a spatial one
//! ([`eye`]).
//!
//! Timelines: `step` (plan step) and `time` (the step's `t` from the plan's timing; 0.1 s
//! per step, nominal, for plans written before timing).
//!
//! Entry points: [`record`] logs to a stream, in named steps (world, manipulators,
//! work-piece, clearance, contacts, reachable sets); [`save`] writes an `.rrd` file. Errors are
//! rerun's, passed through in [`RecordError`].

use nalgebra::{UnitQuaternion, Vector3};
use rerun::RecordingStream;

use crate::continuous::forward;
use crate::harness::{REPORT_FORMAT, REPORT_VERSION, Report, ValidateError, check_plan_fits};
use crate::mjcf::LoadedModel;
use crate::planfile::{PlanFile, VerdictInfo};
use crate::scene::{Scene, Shape, Workpiece};

/// Nominal seconds per plan step on the `time` timeline, for plans without times.
pub const SECONDS_PER_STEP: f64 = 0.1;

/// The `time` of step `t` of `plan`: its `t`, else the nominal [`SECONDS_PER_STEP`] rate.
fn step_time(plan: &PlanFile, t: usize) -> f64 {
    (plan.steps.get(t).and_then(|s| s.t)).unwrap_or(t as f64 * SECONDS_PER_STEP)
}

/// Colours per manipulator (RGBA).
const PALETTE: [[u8; 4]; 6] = [
    [40, 110, 220, 255],
    [235, 130, 30, 255],
    [40, 170, 90, 255],
    [170, 60, 190, 255],
    [200, 60, 60, 255],
    [30, 170, 180, 255],
];

/// Colour per contact class.
fn class_colour(class: &str) -> [u8; 4] {
    match class {
        "arm-obstacle" => [230, 30, 30, 255],
        "self" => [250, 200, 0, 255],
        "inter-manipulator" => [240, 0, 200, 255],
        "workpiece-obstacle" => [255, 120, 0, 255],
        _ => [0, 200, 255, 255],
    }
}

fn p3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn quat(q: &UnitQuaternion<f64>) -> rerun::Quaternion {
    let c = q.quaternion().coords; // i j k w
    rerun::Quaternion::from_xyzw([c[0] as f32, c[1] as f32, c[2] as f32, c[3] as f32])
}

/// Why a recording could not be made: the plan or the report does not fit (checked before
/// anything is logged), or an error from rerun, passed through as it is.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The plan does not fit the model: the check [`crate::harness::validate`] makes
    /// ([`check_plan_fits`]).
    #[error(transparent)]
    Plan(#[from] ValidateError),
    /// The report was made for another model.
    #[error(
        "the report was made for another model (model sha256 {report} in the report, {model} in the model)"
    )]
    ReportModel { report: String, model: String },
    /// The report is not a bfa report of this version.
    #[error(
        "this is a '{format}' report of version {version}; bfa reads '{REPORT_FORMAT}' version {REPORT_VERSION}"
    )]
    ReportVersion { format: String, version: u32 },
    /// The report is of another plan: its steps are not the plan's.
    #[error("the report's {field} is for {got} steps, the plan has {steps}")]
    ReportSteps {
        field: String,
        got: usize,
        steps: usize,
    },
    /// The rerun crate's blueprint did not come out as bfa sets its 3D view's eye (a
    /// change in the crate; the recording is not written).
    #[error("the rerun crate's blueprint is not as expected: {0}")]
    Blueprint(&'static str),
    /// Logging to (or opening) the recording stream failed.
    #[error(transparent)]
    Stream(#[from] rerun::RecordingStreamError),
    /// A batch of components could not be serialized.
    #[error(transparent)]
    Serialize(#[from] rerun::SerializationError),
    /// The recording could not be flushed to its sink.
    #[error(transparent)]
    Flush(#[from] rerun::sink::SinkFlushError),
}

/// The grid's frame in the world: origin, cell and extent (the far corner minus the origin).
struct Frame {
    origin: Vector3<f64>,
    cell: f64,
    ext: Vector3<f64>,
}

impl Frame {
    /// The frame of a plan whose grid passed [`check_plan_fits`] (at least one point per axis,
    /// so `dims - 1` does not overflow).
    fn of(plan: &PlanFile) -> Frame {
        let cell = plan.grid.cell;
        Frame {
            origin: Vector3::from(plan.grid.origin),
            cell,
            ext: Vector3::new(
                (plan.grid.dims[0] - 1) as f64 * cell,
                (plan.grid.dims[1] - 1) as f64 * cell,
                (plan.grid.dims[2] - 1) as f64 * cell,
            ),
        }
    }
}

/// Check that `report` can be drawn over `plan` for `model`: a bfa report of this version,
/// for this model, of as many steps as the plan (its clearance plots and its events within
/// them).
pub fn check_report(
    model: &LoadedModel,
    plan: &PlanFile,
    report: &Report,
) -> Result<(), RecordError> {
    if report.format != REPORT_FORMAT || report.version != REPORT_VERSION {
        return Err(RecordError::ReportVersion {
            format: report.format.clone(),
            version: report.version,
        });
    }
    if report.model_sha256 != model.scene.model_sha256 {
        return Err(RecordError::ReportModel {
            report: report.model_sha256.clone(),
            model: model.scene.model_sha256.clone(),
        });
    }
    let steps = plan.steps.len();
    let wrong = |field: String, got: usize| RecordError::ReportSteps { field, got, steps };
    if report.steps != steps {
        return Err(wrong("'steps'".into(), report.steps));
    }
    for (class, per_step) in &report.step_clearance {
        if per_step.len() != steps {
            return Err(wrong(
                format!("'step_clearance' of {class}"),
                per_step.len(),
            ));
        }
    }
    if let Some((i, e)) = report
        .events
        .iter()
        .enumerate()
        .find(|(_, e)| e.step >= steps)
    {
        return Err(wrong(format!("event {i} (at step {})", e.step), e.step + 1));
    }
    Ok(())
}

/// Log everything about `plan` (and `report`, if given) for `model` to `rec`: the static
/// world, the manipulators, the work-piece, then from the report the clearance plots and the
/// contacts, and for a no-path verdict the reachable sets. First the plan is checked against
/// the model ([`check_plan_fits`], as `validate` does) and the report against both
/// ([`check_report`]): nothing is logged for a plan or report that does not fit.
pub fn record(
    rec: &RecordingStream,
    model: &LoadedModel,
    plan: &PlanFile,
    report: Option<&Report>,
) -> Result<(), RecordError> {
    check(model, plan, report)?;
    log_all(rec, model, plan, report)
}

/// [`check_plan_fits`] and [`check_report`].
fn check(model: &LoadedModel, plan: &PlanFile, report: Option<&Report>) -> Result<(), RecordError> {
    check_plan_fits(model, plan)?;
    if let Some(r) = report {
        check_report(model, plan, r)?;
    }
    Ok(())
}

/// [`record`] after its checks. Every index into a step's qpos below is in range: the plan
/// passed [`check_plan_fits`] (every step has the model's `nq` values), and the model's joint
/// addresses are inside its qpos.
fn log_all(
    rec: &RecordingStream,
    model: &LoadedModel,
    plan: &PlanFile,
    report: Option<&Report>,
) -> Result<(), RecordError> {
    let scene = &model.scene;
    let frame = Frame::of(plan);
    send_layout(rec, &frame, plan.grid.dims[2] == 1)?;
    log_world(rec, scene, &frame)?;
    log_manipulators(rec, scene, plan)?;
    if let Some(wp) = &scene.workpiece {
        log_workpiece(rec, wp, plan, &frame)?;
    }
    if let Some(r) = report {
        log_clearance(rec, plan, r)?;
        log_contacts(rec, plan, r)?;
    }
    if let VerdictInfo::NoPath { reachable, .. } = &plan.verdict {
        log_reachable(rec, reachable, &frame)?;
    }
    Ok(())
}

/// The static scene: the grid's bounds, the obstacles and the bases.
fn log_world(rec: &RecordingStream, scene: &Scene, frame: &Frame) -> Result<(), RecordError> {
    // Translucent, so arms inside planar obstacles' thickness (they share the plane) stay visible.
    let grey = [150u8, 155, 165, 110];
    let (o, ext) = (frame.origin, frame.ext);
    rec.log_static(
        "world/bounds",
        &rerun::Boxes3D::from_centers_and_half_sizes([p3(&(o + ext / 2.0))], [p3(&(ext / 2.0))])
            .with_colors([[120u8, 120, 120, 255]]),
    )?;
    for ob in &scene.obstacles {
        let path = format!("world/obstacles/{}", ob.name);
        log_shape(rec, path, &ob.shape, &ob.pose, grey, &ext)?;
    }
    rec.log_static(
        "world/bases",
        &rerun::Points3D::new(scene.manipulators.iter().map(|m| p3(&m.base)))
            .with_radii([0.03f32])
            .with_labels(scene.manipulators.iter().map(|m| m.name.clone()))
            .with_colors((0..scene.manipulators.len()).map(|i| PALETTE[i % PALETTE.len()])),
    )?;
    Ok(())
}

/// The plan: one column per entity over all steps (send_columns), not one log call per arm
/// per step, which keeps recording cheap next to planning and validation.
fn log_manipulators(
    rec: &RecordingStream,
    scene: &Scene,
    plan: &PlanFile,
) -> Result<(), RecordError> {
    let steps = plan.steps.len();
    let step_col = || rerun::log::TimeColumn::new_sequence("step", 0..steps as i64);
    let time_col = || {
        rerun::log::TimeColumn::new_duration_secs("time", (0..steps).map(|t| step_time(plan, t)))
    };
    for (mi, m) in scene.manipulators.iter().enumerate() {
        let colour = PALETTE[mi % PALETTE.len()];
        // `forward` gives arms + 1 points (base first), so `pts[k + 1]` is in range.
        let fk: Vec<Vec<Vector3<f64>>> =
            plan.steps.iter().map(|st| forward(m, &st.qpos).0).collect();
        for (k, a) in m.arms.iter().enumerate() {
            let caps = rerun::Capsules3D::from_endpoints_and_radii(
                fk.iter().map(|pts| p3(&pts[k])),
                fk.iter().map(|pts| p3(&pts[k + 1])),
                std::iter::repeat_n(a.radius as f32, steps),
            )
            .with_colors(std::iter::repeat_n(colour, steps));
            rec.send_columns(
                format!("manipulators/{}/arm{}", m.name, k + 1),
                [step_col(), time_col()],
                caps.columns_of_unit_batches()?,
            )?;
        }
        let per = m.arms.len() + 1;
        let joints = rerun::Points3D::new(fk.iter().flat_map(|pts| pts.iter().map(p3)))
            .with_radii(std::iter::repeat_n(
                (m.arms.first().map_or(0.0, |a| a.radius) * 1.4) as f32,
                per * steps,
            ))
            .with_colors(std::iter::repeat_n([30u8, 30, 30, 255], per * steps));
        rec.send_columns(
            format!("manipulators/{}/joints", m.name),
            [step_col(), time_col()],
            joints.columns(std::iter::repeat_n(per, steps))?,
        )?;
    }
    Ok(())
}

/// The work-piece: its geoms and grasp points static in its own frame, its pose per step
/// (a transform; the viewer moves the children with it).
fn log_workpiece(
    rec: &RecordingStream,
    wp: &Workpiece,
    plan: &PlanFile,
    frame: &Frame,
) -> Result<(), RecordError> {
    let colour = [220u8, 60, 60, 230];
    for g in &wp.geoms {
        let path = format!("workpiece/{}", g.name);
        if g.shape != Shape::HalfSpace {
            log_shape(rec, path, &g.shape, &g.local, colour, &frame.ext)?;
        }
    }
    rec.log_static(
        "workpiece/grasps",
        &rerun::Points3D::new(wp.grasps.iter().map(|g| p3(&g.local)))
            .with_radii([0.015f32])
            .with_colors([[250u8, 230, 0, 255]])
            .with_labels(wp.grasps.iter().map(|g| g.equality.clone())),
    )?;
    let a = wp.qpos_adr; // its 7 coordinates are inside every step's qpos (checked)
    for (t, st) in plan.steps.iter().enumerate() {
        let q = &st.qpos;
        let rot = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[a + 3],
            q[a + 4],
            q[a + 5],
            q[a + 6],
        ));
        rec.set_time_sequence("step", t as i64);
        rec.set_duration_secs("time", step_time(plan, t));
        rec.log(
            "workpiece",
            &rerun::Transform3D::from_translation_rotation(
                [q[a] as f32, q[a + 1] as f32, q[a + 2] as f32],
                quat(&rot),
            ),
        )?;
    }
    Ok(())
}

/// Clearance plots: logged row by row (few rows; the viewer builds its time-series view from
/// them).
fn log_clearance(rec: &RecordingStream, plan: &PlanFile, r: &Report) -> Result<(), RecordError> {
    for (class, per_step) in &r.step_clearance {
        for (t, d) in per_step.iter().enumerate() {
            if let Some(d) = d {
                rec.set_time_sequence("step", t as i64);
                rec.set_duration_secs("time", step_time(plan, t));
                rec.log(format!("clearance/{class}"), &rerun::Scalars::single(*d))?;
            }
        }
    }
    Ok(())
}

/// Contacts from the report: every listed event, grouped by class and step.
fn log_contacts(rec: &RecordingStream, plan: &PlanFile, r: &Report) -> Result<(), RecordError> {
    let mut groups: std::collections::BTreeMap<(&str, usize), Vec<&crate::harness::Event>> =
        Default::default();
    for e in &r.events {
        groups.entry((e.class.name(), e.step)).or_default().push(e);
    }
    for ((class, step), evs) in groups {
        rec.set_time_sequence("step", step as i64);
        rec.set_duration_secs("time", step_time(plan, step));
        rec.log(
            format!("contacts/{class}"),
            &rerun::Points3D::new(
                evs.iter()
                    .map(|e| [e.pos[0] as f32, e.pos[1] as f32, e.pos[2] as f32]),
            )
            .with_radii([0.03f32])
            .with_colors([class_colour(class)])
            .with_labels(
                evs.iter()
                    .map(|e| format!("{} - {} ({:.3} m)", e.geom1, e.geom2, e.depth)),
            ),
        )?;
    }
    Ok(())
}

/// Reachable sets of a no-path verdict: the points of each level, static.
fn log_reachable(
    rec: &RecordingStream,
    reachable: &[Vec<[i32; 3]>],
    frame: &Frame,
) -> Result<(), RecordError> {
    let (o, cell) = (frame.origin, frame.cell);
    let n = reachable.len().max(1);
    for (k, pts) in reachable.iter().enumerate() {
        let shade = (60 + 180 * k / n) as u8;
        rec.log_static(
            format!("reachable/level{k}"),
            &rerun::Points3D::new(
                pts.iter()
                    .map(|g| p3(&(o + cell * Vector3::new(g[0] as f64, g[1] as f64, g[2] as f64)))),
            )
            .with_radii([(cell * 0.25) as f32])
            .with_colors([[shade, 80, 255 - shade, 200]]),
        )?;
    }
    Ok(())
}

/// Log one static shape (MuJoCo frame conventions) at `pose`. A half-space is drawn as a thin
/// slab under its plane, as large as the workspace `ext`.
fn log_shape(
    rec: &RecordingStream,
    path: String,
    shape: &Shape,
    pose: &nalgebra::Isometry3<f64>,
    colour: [u8; 4],
    ext: &Vector3<f64>,
) -> Result<(), RecordError> {
    let c = pose.translation.vector;
    let r = pose.rotation;
    match *shape {
        Shape::Box { half } => rec.log_static(
            path,
            &rerun::Boxes3D::from_centers_and_half_sizes([p3(&c)], [p3(&half)])
                .with_quaternions([quat(&r)])
                .with_fill_mode(rerun::FillMode::Solid)
                .with_colors([colour]),
        )?,
        Shape::Sphere { radius } => rec.log_static(
            path,
            &rerun::Ellipsoids3D::from_centers_and_radii([p3(&c)], [radius as f32])
                .with_fill_mode(rerun::FillMode::Solid)
                .with_colors([colour]),
        )?,
        Shape::Capsule {
            radius,
            half_length,
        } => {
            let z = r * Vector3::z();
            rec.log_static(
                path,
                &rerun::Capsules3D::from_endpoints_and_radii(
                    [p3(&(c - half_length * z))],
                    [p3(&(c + half_length * z))],
                    [radius as f32],
                )
                .with_colors([colour]),
            )?
        }
        Shape::Cylinder {
            radius,
            half_length,
        } => rec.log_static(
            path,
            &rerun::Cylinders3D::from_lengths_and_radii(
                [2.0 * half_length as f32],
                [radius as f32],
            )
            .with_centers([p3(&c)])
            .with_quaternions([quat(&r)])
            .with_fill_mode(rerun::FillMode::Solid)
            .with_colors([colour]),
        )?,
        Shape::HalfSpace => {
            let half = Vector3::new(ext.x.max(1.0), ext.y.max(1.0), 0.005);
            rec.log_static(
                path,
                &rerun::Boxes3D::from_centers_and_half_sizes(
                    [p3(&(c - r * Vector3::new(0.0, 0.0, 0.005)))],
                    [p3(&half)],
                )
                .with_quaternions([quat(&r)])
                .with_fill_mode(rerun::FillMode::Solid)
                .with_colors([[110u8, 110, 110, 120]]),
            )?
        }
    }
    Ok(())
}

/// The layout a recording opens on: the 3D view as the main view (three quarters of the
/// width: the scene, the arms, the contacts and reachable sets) and the clearance plots beside
/// it. Also returns the 3D view's blueprint path (where its eye is set).
fn layout() -> Result<(rerun::blueprint::Blueprint, String), RecordError> {
    use rerun::blueprint::{Blueprint, ContainerLike, Horizontal, Spatial3DView, TimeSeriesView};
    let scene: ContainerLike = Spatial3DView::new("scene")
        .with_contents([
            "/world/**",
            "/manipulators/**",
            "/workpiece/**",
            "/contacts/**",
            "/reachable/**",
        ])
        .into();
    let ContainerLike::View(view) = &scene else {
        return Err(RecordError::Blueprint("the 3D view is not a view"));
    };
    let path = view.blueprint_path().to_string();
    let plots = TimeSeriesView::new("clearance (m)").with_contents(["/clearance/**"]);
    let blueprint =
        Blueprint::new(Horizontal::new([scene, plots.into()]).with_column_shares([3.0, 1.0]))
            .with_auto_views(false);
    Ok((blueprint, path))
}

/// Where the 3D view's eye starts: above the middle of the grid's bounds, looking straight
/// down with +y up, for a planar plan (one layer of grid points); from the front right and
/// above, +z up, for a spatial one. Either way far enough back that the bounds fill the
/// view. Returns the eye's position, the point it looks at and its up axis.
fn eye(frame: &Frame, planar: bool) -> ([f32; 3], [f32; 3], [f32; 3]) {
    let target = frame.origin + 0.5 * frame.ext;
    let span = frame
        .ext
        .x
        .max(frame.ext.y)
        .max(frame.ext.z)
        .max(frame.cell);
    let (offset, up) = if planar {
        (Vector3::new(0.0, 0.0, 1.1 * span), [0.0, 1.0, 0.0])
    } else {
        (Vector3::new(0.9, -1.3, 0.8) * span, [0.0, 0.0, 1.0])
    };
    let f = |v: Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
    (f(target + offset), f(target), up)
}

/// Send [`layout`] to `rec` with the 3D view's eye set ([`eye`]). The rerun crate's blueprint
/// API has no setter for a 3D view's eye, so the blueprint is captured in memory first and
/// the eye logged into the same blueprint store, at the view's property path, before the
/// whole is sent on with the blueprint's own activation.
fn send_layout(rec: &RecordingStream, frame: &Frame, planar: bool) -> Result<(), RecordError> {
    use rerun::external::re_sdk_types::blueprint::archetypes::EyeControls3D;
    use rerun::log::LogMsg;
    let (blueprint, view) = layout()?;
    let (proxy, storage) = rerun::RecordingStreamBuilder::new("bfa").memory()?;
    blueprint.send(&proxy, rerun::blueprint::BlueprintActivation::default())?;
    proxy.flush_blocking()?;
    let (mut msgs, mut activation) = (Vec::new(), None);
    for msg in storage.take() {
        match msg {
            LogMsg::BlueprintActivationCommand(cmd) => activation = Some(cmd),
            m if m.store_id().is_blueprint() => msgs.push(m),
            _ => {}
        }
    }
    let activation = activation.ok_or(RecordError::Blueprint("no activation command"))?;
    let id = activation.blueprint_id.clone();
    let (eye_rec, eye_storage) = rerun::RecordingStreamBuilder::new(id.application_id().clone())
        .recording_id(id.recording_id().clone())
        .blueprint()
        .memory()?;
    eye_rec.set_time_sequence("blueprint", 0);
    let (position, target, up) = eye(frame, planar);
    eye_rec.log(
        format!("{view}/EyeControls3D"),
        &EyeControls3D::new()
            .with_position(position)
            .with_look_target(target)
            .with_eye_up(up),
    )?;
    eye_rec.flush_blocking()?;
    msgs.extend((eye_storage.take().into_iter()).filter(|m| !matches!(m, LogMsg::SetStoreInfo(_))));
    rec.send_blueprint(msgs, activation);
    Ok(())
}

/// Record to an `.rrd` file. The checks of [`record`] come first: a plan or report that does
/// not fit leaves no file.
pub fn save(
    path: &std::path::Path,
    model: &LoadedModel,
    plan: &PlanFile,
    report: Option<&Report>,
) -> Result<(), RecordError> {
    check(model, plan, report)?;
    let rec = rerun::RecordingStreamBuilder::new("bfa").save(path)?;
    log_all(&rec, model, plan, report)?;
    rec.flush_blocking()?;
    Ok(())
}
