//! MJCF loader: compiles a model with MuJoCo and turns it into a [`Scene`] by the convention
//! of DESIGN §6 (see `models/README.md`).
//!
//! One of the two modules (with [`crate::harness`]) that touch mujoco-rs types. Entry point:
//! [`load`]. Preconditions: none; every departure from the convention is a
//! [`ModelError`] that names the file and the element.
//!
//! Convention, in short:
//! - A manipulator is a chain of bodies under the world (directly or under fixed bodies
//!   without joints). Each chain body has exactly one joint at its origin, all hinges about
//!   world z (planar) or all ball joints (spatial), and one capsule geom from its origin to the
//!   next body's origin. The last body carries a site: the tip.
//! - Obstacles: every other collidable geom that does not move (world or fixed bodies).
//! - Keyframes `start` and `goal`.
//! - `<custom>`: `<numeric name="bfa_cell" data="0.05"/>` and
//!   `<numeric name="bfa_bounds" data="xmin ymin xmax ymax"/>` (planar) or
//!   `data="xmin ymin zmin xmax ymax zmax"` (spatial).
//!
//! Index (the steps of `Extractor::scene`, in order):
//! - [`load`], [`LoadedModel`], [`ModelError`], [`hex`]: here.
//! - `manipulators`: body classification (joints, the work-piece body), manipulator chains,
//!   their arms and capsules, the dimension (planar or spatial).
//! - `obstacles`: obstacle and work-piece geoms and their shapes.
//! - `custom`: the `<custom>` section: settings (`bfa_cell`, `bfa_bounds`) and the text
//!   entries of constraints.
//! - `grasps`: the `<connect>` grasps and the [`crate::scene::Workpiece`].
//! - `keyframes`: the `start` and `goal` keyframes, checked; [`keyframe_qpos`].
//! - `constraints`: the `bfa_constraint_*` parser, a pure function over the text entries
//!   (no MuJoCo), with its [`ConstraintError`].

mod constraints;
mod custom;
mod grasps;
mod keyframes;
mod manipulators;
mod obstacles;

use std::path::{Path, PathBuf};

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use sha2::{Digest, Sha256};

use crate::scene::Scene;

pub use constraints::ConstraintError;
pub use keyframes::keyframe_qpos;

/// Errors from loading a model. Every variant names the file; convention errors also name
/// the element at fault.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read. (The OS error is part of the message, not a separate
    /// source, so a printed error chain names it once.)
    #[error("{path}: cannot read the model: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    /// MuJoCo refused the file (not MJCF, or an MJCF error); MuJoCo's own message follows.
    #[error("{path}: MuJoCo could not compile the model: {message}")]
    Compile { path: PathBuf, message: String },
    /// The model compiles but is outside bfa's MJCF convention.
    #[error("{path}: {element}: {message}")]
    Convention {
        path: PathBuf,
        element: String,
        message: String,
    },
    /// A `bfa_constraint_*` text entry of `<custom>` does not parse; the error names the
    /// entry. (Part of the message, not a separate source, as for [`ModelError::Io`].)
    #[error("{path}: {error}")]
    Constraint {
        path: PathBuf,
        /// (Boxed: the parser's error is large, and every loader result carries this enum.)
        error: Box<ConstraintError>,
    },
    /// A required keyframe is missing.
    #[error(
        "{path}: keyframe '{name}' is missing (add <key name=\"{name}\" qpos=\"...\"/> to <keyframe>)"
    )]
    MissingKeyframe { path: PathBuf, name: String },
}

/// A loaded model: the plain-geometry scene for the planner and the compiled MuJoCo model
/// for the harness.
pub struct LoadedModel {
    /// Path the model was loaded from.
    pub path: PathBuf,
    /// The scene.
    pub scene: Scene,
    /// The compiled MuJoCo model (read-only; make one `MjData` per thread).
    pub mj: MjModel,
}

impl std::fmt::Debug for LoadedModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoadedModel")
            .field("path", &self.path)
            .field("scene", &self.scene)
            .finish_non_exhaustive()
    }
}

/// Name of an object, or `<kind>#<id>` when it has none.
pub(crate) fn obj_name(m: &MjModel, ty: MjtObjBase, id: usize, kind: &str) -> String {
    match m.id_to_name(ty, id) {
        Some(n) if !n.is_empty() => n.to_string(),
        _ => format!("{kind}#{id}"),
    }
}

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

fn quat(a: &[f64; 4]) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(a[0], a[1], a[2], a[3]))
}

fn mat_quat(a: &[f64; 9]) -> UnitQuaternion<f64> {
    let m = nalgebra::Matrix3::new(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]);
    UnitQuaternion::from_matrix(&m)
}

/// Load and check a model. See the module docs for the convention.
pub fn load(path: &Path) -> Result<LoadedModel, ModelError> {
    let bytes = std::fs::read(path).map_err(|error| ModelError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let sha = hex(&Sha256::digest(&bytes));
    let mj = MjModel::from_xml(path).map_err(|e| ModelError::Compile {
        path: path.to_path_buf(),
        message: match e {
            mujoco_rs::error::MjModelError::LoadFailed(msg) => msg,
            other => other.to_string(),
        },
    })?;
    let scene = Extractor { path, m: &mj }.scene(sha)?;
    Ok(LoadedModel {
        path: path.to_path_buf(),
        scene,
        mj,
    })
}

/// Lower-case hex of a digest.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Reads a compiled model into a [`Scene`]; its steps live in the submodules.
struct Extractor<'a> {
    path: &'a Path,
    m: &'a MjModel,
}

const LEN_TOL: f64 = 1e-6;
/// How far a keyframe's tip may sit from its grasp point (metres).
const GRASP_TOL: f64 = 1e-6;

impl Extractor<'_> {
    fn err(&self, element: impl Into<String>, message: impl Into<String>) -> ModelError {
        ModelError::Convention {
            path: self.path.to_path_buf(),
            element: element.into(),
            message: message.into(),
        }
    }

    fn body_name(&self, b: usize) -> String {
        if b == 0 {
            return "world".into();
        }
        obj_name(self.m, MjtObjBase::mjOBJ_BODY, b, "body")
    }
    fn joint_name(&self, j: usize) -> String {
        obj_name(self.m, MjtObjBase::mjOBJ_JOINT, j, "joint")
    }
    fn geom_name(&self, g: usize) -> String {
        obj_name(self.m, MjtObjBase::mjOBJ_GEOM, g, "geom")
    }

    /// The scene, step by step; the first departure from the convention is the error.
    fn scene(&self, sha: String) -> Result<Scene, ModelError> {
        let m = self.m;
        // Reference configuration (qpos0) kinematics: rest orientations and joint axes.
        let mut data = MjData::new(m);
        data.kinematics();

        let bodies = self.bodies()?;
        let (mut manipulators, arm_bodies) = self.manipulators(&bodies, &data)?;
        let dim = self.dimension(&manipulators)?;
        let (obstacles, wp_geoms) = self.geoms(&bodies, &arm_bodies, &data)?;
        let settings = self.settings(dim)?;
        let grasps = self.grasps(&bodies.free_bodies, &manipulators, &arm_bodies)?;
        let keys = self.keyframes(
            &mut data,
            dim,
            &mut manipulators,
            &bodies.free_bodies,
            &grasps,
        )?;
        let workpiece = self.workpiece(&bodies.free_bodies, grasps, wp_geoms, &keys.wp_poses)?;
        let constraints = constraints::parse(&self.constraint_entries(), dim, &manipulators)
            .map_err(|error| ModelError::Constraint {
                path: self.path.to_path_buf(),
                error: Box::new(error),
            })?;

        let nq = m.ffi().nq as usize;
        let njnt = m.ffi().njnt as usize;
        let joint_names = (0..njnt).map(|j| self.joint_name(j)).collect();
        // The model name is the first entry of MuJoCo's name buffer.
        let model_name: String = m
            .names()
            .iter()
            .take_while(|&&c| c != 0)
            .map(|&c| c as u8 as char)
            .collect();
        Ok(Scene {
            model_name,
            model_sha256: sha,
            dim,
            manipulators,
            obstacles,
            settings,
            nq,
            start_qpos: keyframes::key_slice(m, keys.start).to_vec(),
            goal_qpos: keyframes::key_slice(m, keys.goal).to_vec(),
            joint_names,
            workpiece,
            constraints,
        })
    }
}

/// The bodies of a model, classified (the first step of [`Extractor::scene`]).
struct Bodies {
    /// The children of every body.
    children: Vec<Vec<usize>>,
    /// The work-piece body (a body of the world with a free joint): none or one.
    free_bodies: Vec<usize>,
}
