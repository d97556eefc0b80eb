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
//!   next body's origin. The last body carries a site: the tip. Arm bodies, their capsules
//!   and the tip sites are named (plans and reports refer to them by name).
//! - Obstacles: every other collidable geom that does not move (world or fixed bodies).
//! - A work-piece (optional): a named body of the world with a free joint and named geoms.
//! - Keyframes `start` and `goal`, each with all `nq` numbers of `qpos` (MuJoCo would fill
//!   missing ones from `qpos0`), and unit quaternions for ball and free joints (within
//!   [`QUAT_TOL`]; bfa does not normalise them).
//! - Every number finite (MuJoCo reads `nan` and `inf` in XML as numbers).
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
//! - `numbers`: every number taken from the compiled model (positions, orientations, sizes,
//!   joint axes and ranges, equality data, and the world poses at the reference
//!   configuration) checked finite, the first step, before any conversion that could hang on
//!   a NaN (nalgebra's rotation-from-matrix iterates until it converges).
//! - `prescan` (before MuJoCo reads the file): attributes its XML reader aborts the process
//!   on (a `<connect>` anchor with no number), refused as [`ModelError::Attribute`].
//! - `keyframes`: the `start` and `goal` keyframes, checked (all `nq` numbers given, finite,
//!   unit quaternions); [`keyframe_qpos`].
//! - `constraints`: the `bfa_constraint_*` parser, a pure function over the text entries
//!   (no MuJoCo), with its [`ConstraintError`].

mod constraints;
mod contacts;
mod custom;
mod grasps;
mod keyframes;
mod manipulators;
mod numbers;
mod obstacles;
mod prescan;

use std::path::{Path, PathBuf};

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use sha2::{Digest, Sha256};

use crate::scene::Scene;

pub use constraints::ConstraintError;
pub use keyframes::keyframe_qpos;
pub use numbers::{MAX_LENGTH, TooLarge};
pub use prescan::BadAttribute;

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
    /// A number the loader takes from the compiled model is NaN or infinite.
    #[error("{path}: {number}")]
    NotFinite {
        path: PathBuf,
        /// (Boxed, as the quaternion below: every loader result carries this enum.)
        number: Box<NotFinite>,
    },
    /// A required keyframe's `qpos` does not have `nq` numbers (too long is MuJoCo's
    /// [`ModelError::Compile`] error; too short MuJoCo pads from `qpos0`).
    #[error(
        "{path}: keyframe '{key}': qpos has {given} number{}, the model has nq = {nq} (MuJoCo \
         would fill the rest from the reference configuration qpos0; give all {nq})",
        if *.given == 1 { "" } else { "s" }
    )]
    KeyframeLength {
        path: PathBuf,
        key: String,
        given: usize,
        nq: usize,
    },
    /// A position or size of the compiled model beyond [`MAX_LENGTH`].
    #[error("{path}: {number}")]
    TooLarge {
        path: PathBuf,
        number: Box<TooLarge>,
    },
    /// An attribute MuJoCo's XML reader would abort the process on, found before MuJoCo
    /// reads the file.
    #[error("{path}: {attribute}")]
    Attribute {
        path: PathBuf,
        attribute: Box<BadAttribute>,
    },
    /// A ball or free joint's quaternion in a required keyframe is not of unit norm (within
    /// [`QUAT_TOL`]).
    #[error("{path}: {quaternion}")]
    KeyframeQuaternion {
        path: PathBuf,
        quaternion: Box<KeyQuaternion>,
    },
    /// A required keyframe puts a limited joint outside its range (MuJoCo would start the
    /// motion in violation of the limit).
    #[error("{path}: {range}")]
    KeyframeRange { path: PathBuf, range: Box<KeyRange> },
}

/// A limited joint outside its range at a keyframe (the detail of
/// [`ModelError::KeyframeRange`]).
#[derive(Debug, thiserror::Error)]
#[error(
    "keyframe '{key}': joint '{joint}' has {kind} {value:.6}, outside its range [{:.6}, {:.6}] (radians for hinge and ball joints, as compiled)",
    .range[0], .range[1]
)]
pub struct KeyRange {
    /// The keyframe.
    pub key: String,
    /// The joint.
    pub joint: String,
    /// What is compared: the joint's `value`, or a ball joint's `rotation angle`.
    pub kind: &'static str,
    /// Its value.
    pub value: f64,
    /// The joint's range.
    pub range: [f64; 2],
}

/// A non-finite number of the compiled model: the element, the field and its values (the
/// detail of [`ModelError::NotFinite`]).
#[derive(Debug, thiserror::Error)]
#[error("{element}: {field} is {values:?}, not finite (MuJoCo compiles it from {source_attrs})")]
pub struct NotFinite {
    /// The element, named as in [`ModelError::Convention`] (`geom 'post'`, `body 'body#3'`).
    pub element: String,
    /// The compiled field (`pos`, `quat`, `size`, `axis`, ...).
    pub field: &'static str,
    /// Its values.
    pub values: Vec<f64>,
    /// The XML attributes MuJoCo computes the field from.
    pub source_attrs: &'static str,
}

/// A keyframe quaternion that is not of unit norm (the detail of
/// [`ModelError::KeyframeQuaternion`]).
#[derive(Debug, thiserror::Error)]
#[error(
    "keyframe '{key}': qpos[{first}..{}], the quaternion of {kind} joint '{joint}', is \
     {quat:?} of norm {:?}; give a unit quaternion (w x y z, |norm - 1| <= {tol:e}): bfa does \
     not normalise it",
    .first + 4,
    norm(.quat),
    tol = QUAT_TOL
)]
pub struct KeyQuaternion {
    /// The keyframe.
    pub key: String,
    /// `ball` or `free`.
    pub kind: &'static str,
    /// The joint.
    pub joint: String,
    /// Index of the quaternion's first number (w) in qpos.
    pub first: usize,
    /// The quaternion, w x y z.
    pub quat: Vec<f64>,
}

/// The Euclidean norm of `v`, without overflow (a sum of squares overflows from about
/// 1e154: `hypot` does not).
pub(crate) fn norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, &x| a.hypot(x))
}

/// How far a keyframe quaternion's norm may be from 1. Wide enough for quaternions written
/// with 4 decimals (rounding each of w x y z by at most 5e-5 moves the norm by at most
/// 5e-5 * (|w| + |x| + |y| + |z|) <= 1e-4 to first order), narrow enough to catch a typo or a
/// scaled quaternion. Scaling does not turn a quaternion, so MuJoCo's own normalisation of one
/// within this tolerance changes nothing that matters; a zero quaternion is never accepted.
pub const QUAT_TOL: f64 = 1e-4;

/// How far past its range a limited joint may be at a keyframe (radians or metres): rounding
/// of numbers written with a few digits, nothing a limit would notice.
pub const RANGE_TOL: f64 = 1e-6;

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

/// The rotation of MuJoCo's row-major 3x3 matrix `a`, or `None` when `a` is not a finite
/// rotation matrix (nalgebra's conversion iterates until it converges: forever on a NaN, and
/// it can stall on a matrix far from a rotation, so neither reaches it).
fn mat_quat(a: &[f64; 9]) -> Option<UnitQuaternion<f64>> {
    if a.iter().any(|x| !x.is_finite()) {
        return None;
    }
    let m = nalgebra::Matrix3::new(a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8]);
    let orthonormal = (m.transpose() * m - nalgebra::Matrix3::identity()).norm() < 1e-6;
    if !orthonormal || m.determinant() <= 0.0 {
        return None;
    }
    Some(UnitQuaternion::from_matrix(&m))
}

/// The scene of the bundled model `models/NAME.xml` (the unit tests' fixtures).
#[cfg(test)]
pub(crate) fn bundled_scene(name: &str) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("models/{name}.xml"));
    load(&path).expect("the bundled model loads").scene
}

/// Load and check a model. See the module docs for the convention.
pub fn load(path: &Path) -> Result<LoadedModel, ModelError> {
    let bytes = std::fs::read(path).map_err(|error| ModelError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let sha = hex(&Sha256::digest(&bytes));
    let compile_error = |message: String| ModelError::Compile {
        path: path.to_path_buf(),
        message,
    };
    let editing_error = |e: MjEditError| match e {
        MjEditError::ParseFailed(msg) | MjEditError::CompileFailed(msg) => compile_error(msg),
        other => compile_error(other.to_string()),
    };
    // Attributes MuJoCo's XML reader aborts the process on, first.
    prescan::check(path, &bytes)?;
    // Parsed to a spec, then compiled: what MuJoCo's mj_loadXML does, with the keyframes'
    // qpos as written kept from the spec (MuJoCo's compiler pads a short one from qpos0 and
    // normalises quaternions, a zero one to the identity).
    let mut spec = MjSpec::from_xml(path).map_err(editing_error)?;
    let key_qpos = spec
        .key_iter()
        .map(|k| (k.name().to_string(), k.qpos().to_vec()))
        .collect();
    let mj = spec.compile().map_err(editing_error)?;
    let scene = Extractor {
        path,
        m: &mj,
        key_qpos,
    }
    .scene(sha)?;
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
    /// (name, `qpos` as written) of every keyframe of the spec, in its order.
    key_qpos: Vec<(String, Vec<f64>)>,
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
        self.numbers()?;
        // Reference configuration (qpos0) kinematics: rest orientations and joint axes.
        let mut data = MjData::new(m);
        data.kinematics();
        self.world_numbers(&data)?;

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
        let arm_contacts = contacts::arm_contacts(m, &manipulators, workpiece.as_ref());
        Ok(Scene {
            arm_contacts,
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
