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

use std::path::{Path, PathBuf};

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::{MjtGeomBase, MjtJoint, MjtObjBase};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use sha2::{Digest, Sha256};

use crate::scene::{
    Arm, Bounds, Dim, JointKind, Manipulator, ModelSettings, Obstacle, Scene, Shape,
};

/// Errors from loading a model. Every variant names the file; convention errors also name
/// the element at fault.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("{path}: cannot read the model: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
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
    let bytes = std::fs::read(path).map_err(|source| ModelError::Io {
        path: path.to_path_buf(),
        source,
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

struct Extractor<'a> {
    path: &'a Path,
    m: &'a MjModel,
}

const LEN_TOL: f64 = 1e-6;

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

    fn scene(&self, sha: String) -> Result<Scene, ModelError> {
        let m = self.m;
        let nbody = m.ffi().nbody as usize;
        let ngeom = m.ffi().ngeom as usize;
        let parent = m.body_parentid();
        let jntnum = m.body_jntnum();
        let jntadr = m.body_jntadr();
        let weld = m.body_weldid();

        // Reference configuration (qpos0) kinematics: rest orientations and joint axes.
        let mut data = MjData::new(m);
        data.kinematics();

        // Classify bodies.
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); nbody];
        for b in 1..nbody {
            children[parent[b] as usize].push(b);
        }
        let mut joint_kinds = Vec::new();
        for b in 1..nbody {
            let n = jntnum[b] as usize;
            if n == 0 {
                continue;
            }
            if n > 1 {
                return Err(self.err(
                    format!("body '{}'", self.body_name(b)),
                    format!("has {n} joints; an arm body has exactly one joint (hinge or ball)"),
                ));
            }
            let j = jntadr[b] as usize;
            let ty = m.jnt_type()[j];
            match ty {
                MjtJoint::mjJNT_SLIDE => {
                    return Err(self.err(
                        format!("joint '{}'", self.joint_name(j)),
                        "is a slide joint; bfa arms turn about hinge or ball joints",
                    ));
                }
                MjtJoint::mjJNT_FREE => {
                    return Err(self.err(
                        format!("body '{}'", self.body_name(b)),
                        "has a free joint: held work-pieces are not supported by this version of bfa yet",
                    ));
                }
                _ => {}
            }
            let p = v3(&m.jnt_pos()[j]);
            if p.norm() > LEN_TOL {
                return Err(self.err(
                    format!("joint '{}'", self.joint_name(j)),
                    format!(
                        "sits at {p:?} in its body; a joint must sit at its body's origin (pos=\"0 0 0\")"
                    ),
                ));
            }
            joint_kinds.push(ty);
        }

        // Manipulator roots: jointed bodies whose parent has no joint (world or fixed body).
        let mut manipulators = Vec::new();
        let mut arm_bodies = vec![false; nbody];
        for b in 1..nbody {
            if jntnum[b] == 1 && (parent[b] == 0 || jntnum[parent[b] as usize] == 0) {
                // Only bodies welded to the world can carry a manipulator.
                let p = parent[b] as usize;
                if p != 0 && weld[p] != 0 {
                    return Err(self.err(
                        format!("body '{}'", self.body_name(b)),
                        "hangs from a moving body without a joint of its own",
                    ));
                }
                let man = self.manipulator(b, &children, &data)?;
                let mut c = b;
                loop {
                    arm_bodies[c] = true;
                    match children[c].iter().find(|&&k| jntnum[k] > 0) {
                        Some(&k) => c = k,
                        None => break,
                    }
                }
                manipulators.push(man);
            }
        }
        if manipulators.is_empty() {
            return Err(self.err(
                "worldbody",
                "has no manipulator (a chain of bodies with one hinge or ball joint each)",
            ));
        }

        // Dimension.
        let kinds: Vec<JointKind> = manipulators.iter().map(|mm| mm.kind).collect();
        let planar = matches!(kinds[0], JointKind::Hinge { .. });
        for (mm, k) in manipulators.iter().zip(&kinds) {
            if matches!(k, JointKind::Hinge { .. }) != planar {
                return Err(self.err(
                    format!("manipulator '{}'", mm.name),
                    "mixes with manipulators of the other joint type; all chains must be planar (hinge) or all spatial (ball)",
                ));
            }
        }
        let dim = if planar {
            let z = manipulators[0].base.z;
            for mm in &manipulators {
                if (mm.base.z - z).abs() > LEN_TOL {
                    return Err(self.err(
                        format!("manipulator '{}'", mm.name),
                        format!(
                            "has its base at z = {}, but planar chains must all move in one plane (z = {z})",
                            mm.base.z
                        ),
                    ));
                }
            }
            Dim::Planar { z }
        } else {
            Dim::Spatial
        };

        // Obstacles: collidable geoms of bodies welded to the world.
        let mut obstacles = Vec::new();
        for g in 0..ngeom {
            let b = m.geom_bodyid()[g] as usize;
            if weld[b] != 0 {
                if !arm_bodies[b] {
                    return Err(self.err(
                        format!("geom '{}'", self.geom_name(g)),
                        format!(
                            "belongs to body '{}', which moves but is not an arm",
                            self.body_name(b)
                        ),
                    ));
                }
                continue;
            }
            if m.geom_contype()[g] == 0 && m.geom_conaffinity()[g] == 0 {
                continue; // visual only
            }
            let size = m.geom_size()[g];
            let name = self.geom_name(g);
            for s in size {
                if !s.is_finite() || s < 0.0 {
                    return Err(self.err(format!("geom '{name}'"), format!("has size {size:?}")));
                }
            }
            let shape = match m.geom_type()[g] {
                MjtGeomBase::mjGEOM_BOX => Shape::Box { half: v3(&size) },
                MjtGeomBase::mjGEOM_SPHERE => Shape::Sphere { radius: size[0] },
                MjtGeomBase::mjGEOM_CAPSULE => Shape::Capsule {
                    radius: size[0],
                    half_length: size[1],
                },
                MjtGeomBase::mjGEOM_CYLINDER => Shape::Cylinder {
                    radius: size[0],
                    half_length: size[1],
                },
                MjtGeomBase::mjGEOM_PLANE => Shape::HalfSpace,
                other => {
                    return Err(self.err(
                        format!("geom '{name}'"),
                        format!(
                            "has type {other:?}; obstacles may be box, sphere, capsule, cylinder or plane"
                        ),
                    ));
                }
            };
            let pose = Isometry3::from_parts(
                Translation3::from(v3(&data.geom_xpos()[g])),
                mat_quat(&data.geom_xmat()[g]),
            );
            obstacles.push(Obstacle { name, shape, pose });
        }

        let settings = self.settings(dim)?;

        // Keyframes.
        let key = |name: &str| -> Result<usize, ModelError> {
            m.name_to_id(MjtObjBase::mjOBJ_KEY, name)
                .ok_or_else(|| ModelError::MissingKeyframe {
                    path: self.path.to_path_buf(),
                    name: name.to_string(),
                })
        };
        let (ks, kg) = (key("start")?, key("goal")?);
        for (k, label) in [(ks, "start"), (kg, "goal")] {
            let qpos = key_slice(m, k);
            if let Some(i) = qpos.iter().position(|v| !v.is_finite()) {
                return Err(self.err(
                    format!("keyframe '{label}'"),
                    format!("qpos[{i}] is not a finite number"),
                ));
            }
            data.qpos_mut().copy_from_slice(qpos);
            data.kinematics();
            for (mi, mm) in manipulators.iter_mut().enumerate() {
                let pts = self.chain_points(&data, mm)?;
                if let Dim::Planar { z } = dim
                    && let Some(p) = pts.iter().find(|p| (p.z - z).abs() > 1e-6)
                {
                    return Err(self.err(
                        format!("keyframe '{label}'"),
                        format!(
                            "puts a joint of manipulator '{}' at z = {} off the plane z = {z}",
                            mm.name, p.z
                        ),
                    ));
                }
                let _ = mi;
                if label == "start" {
                    mm.start = pts;
                    mm.start_body_quats = mm
                        .arms
                        .iter()
                        .map(|a| {
                            let b = m.name_to_id(MjtObjBase::mjOBJ_BODY, &a.body).unwrap_or(0);
                            quat(&data.xquat()[b])
                        })
                        .collect();
                } else {
                    mm.goal = pts;
                }
            }
        }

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
            start_qpos: key_slice(m, ks).to_vec(),
            goal_qpos: key_slice(m, kg).to_vec(),
            joint_names,
        })
    }

    fn chain_points(
        &self,
        data: &MjData<&MjModel>,
        mm: &Manipulator,
    ) -> Result<Vec<Vector3<f64>>, ModelError> {
        let m = self.m;
        let mut pts = Vec::with_capacity(mm.arms.len() + 1);
        for a in &mm.arms {
            let b = m
                .name_to_id(MjtObjBase::mjOBJ_BODY, &a.body)
                .ok_or_else(|| self.err(format!("body '{}'", a.body), "needs a unique name"))?;
            pts.push(v3(&data.xpos()[b]));
        }
        let s = m
            .name_to_id(MjtObjBase::mjOBJ_SITE, &mm.tip_site)
            .ok_or_else(|| self.err(format!("site '{}'", mm.tip_site), "needs a unique name"))?;
        pts.push(v3(&data.site_xpos()[s]));
        Ok(pts)
    }

    fn manipulator(
        &self,
        root: usize,
        children: &[Vec<usize>],
        data: &MjData<&MjModel>,
    ) -> Result<Manipulator, ModelError> {
        let m = self.m;
        let jntnum = m.body_jntnum();
        // Name: outermost ancestor below the world, else the root itself.
        let mut top = root;
        while m.body_parentid()[top] != 0 {
            top = m.body_parentid()[top] as usize;
        }
        let name = self.body_name(top);

        let mut chain = vec![root];
        loop {
            let last = *chain.last().unwrap();
            let jointed: Vec<usize> = children[last]
                .iter()
                .copied()
                .filter(|&k| jntnum[k] > 0)
                .collect();
            let fixed: Vec<usize> = children[last]
                .iter()
                .copied()
                .filter(|&k| jntnum[k] == 0)
                .collect();
            if let Some(&f) = fixed.first() {
                return Err(self.err(
                    format!("body '{}'", self.body_name(f)),
                    format!(
                        "has no joint but hangs from arm body '{}'; every body of a chain has one joint",
                        self.body_name(last)
                    ),
                ));
            }
            match jointed.len() {
                0 => break,
                1 => chain.push(jointed[0]),
                _ => {
                    return Err(self.err(
                        format!("body '{}'", self.body_name(last)),
                        format!(
                            "branches into {} jointed children ({}); bfa manipulators are serial chains",
                            jointed.len(),
                            jointed
                                .iter()
                                .map(|&k| format!("'{}'", self.body_name(k)))
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
            }
        }

        let first_joint = m.body_jntadr()[root] as usize;
        let kind_ty = m.jnt_type()[first_joint];
        let mut arms = Vec::new();
        let mut kind = None;
        let mut tip_site = String::new();
        for (i, &b) in chain.iter().enumerate() {
            let j = m.body_jntadr()[b] as usize;
            let jname = self.joint_name(j);
            let ty = m.jnt_type()[j];
            if ty != kind_ty {
                return Err(self.err(
                    format!("joint '{jname}'"),
                    format!(
                        "is a {ty:?} joint in a chain of {kind_ty:?} joints; one chain uses one joint type"
                    ),
                ));
            }
            let this_kind = if ty == MjtJoint::mjJNT_HINGE {
                let axis = v3(&data.xaxis()[j]);
                if axis.x.abs() > 1e-6 || axis.y.abs() > 1e-6 {
                    return Err(self.err(
                        format!("joint '{jname}'"),
                        format!(
                            "hinges about {axis:?} in the world; planar chains hinge about world z \
                             (a spatial chain needs ball joints)"
                        ),
                    ));
                }
                JointKind::Hinge {
                    sign: axis.z.signum(),
                }
            } else {
                JointKind::Ball
            };
            kind.get_or_insert(this_kind);
            // Arm vector: to the next body, or to the tip site.
            let local_vector = if i + 1 < chain.len() {
                v3(&m.body_pos()[chain[i + 1]])
            } else {
                let site = (0..m.ffi().nsite as usize).find(|&s| m.site_bodyid()[s] as usize == b);
                let Some(s) = site else {
                    return Err(self.err(
                        format!("body '{}'", self.body_name(b)),
                        "is the last arm of its chain but has no site; add <site name=... pos=.../> at the tip",
                    ));
                };
                tip_site = obj_name(m, MjtObjBase::mjOBJ_SITE, s, "site");
                v3(&m.site_pos()[s])
            };
            let length = local_vector.norm();
            if !length.is_finite() || length < 1e-9 {
                return Err(self.err(
                    format!("body '{}'", self.body_name(b)),
                    format!("has an arm of length {length}; the next joint or tip must be away from the joint"),
                ));
            }
            let (geom, radius) = self.arm_capsule(b, &local_vector)?;
            let adr = m.jnt_qposadr()[j] as usize;
            let width = if ty == MjtJoint::mjJNT_HINGE { 1 } else { 4 };
            let qpos0 = m.qpos0()[adr..adr + width].to_vec();
            let range = if m.jnt_limited()[j] {
                Some(m.jnt_range()[j])
            } else {
                None
            };
            arms.push(Arm {
                body: self.body_name(b),
                joint: jname,
                geom,
                length,
                radius,
                qpos_adr: adr,
                qpos0,
                local_vector,
                body_quat: quat(&m.body_quat()[b]),
                axis: v3(&m.jnt_axis()[j]),
                range,
            });
        }
        let base = v3(&data.xpos()[root]);
        let base_parent_quat = quat(&data.xquat()[m.body_parentid()[root] as usize]);
        Ok(Manipulator {
            name,
            kind: kind.expect("chain has at least one body"),
            base,
            base_parent_quat,
            arms,
            tip_site,
            start: Vec::new(),
            goal: Vec::new(),
            start_body_quats: Vec::new(),
        })
    }

    /// The one collidable capsule of an arm body, checked to run along the arm.
    fn arm_capsule(&self, b: usize, arm: &Vector3<f64>) -> Result<(String, f64), ModelError> {
        let m = self.m;
        let adr = m.body_geomadr()[b];
        let num = m.body_geomnum()[b];
        let mut found = None;
        for g in adr.max(0)..adr.max(0) + num {
            let g = g as usize;
            if m.geom_contype()[g] == 0 && m.geom_conaffinity()[g] == 0 {
                continue;
            }
            let gname = self.geom_name(g);
            if m.geom_type()[g] != MjtGeomBase::mjGEOM_CAPSULE {
                return Err(self.err(
                    format!("geom '{gname}'"),
                    format!(
                        "of arm body '{}' is a {:?}; an arm's collision geom is one capsule",
                        self.body_name(b),
                        m.geom_type()[g]
                    ),
                ));
            }
            if found.is_some() {
                return Err(self.err(
                    format!("body '{}'", self.body_name(b)),
                    "has more than one collidable geom; an arm is one capsule",
                ));
            }
            found = Some(g);
        }
        let g = found.ok_or_else(|| {
            self.err(
                format!("body '{}'", self.body_name(b)),
                "has no capsule geom; every arm carries a capsule from its joint to the next joint",
            )
        })?;
        let gname = self.geom_name(g);
        let size = m.geom_size()[g];
        let radius = size[0];
        if !radius.is_finite() || radius <= 0.0 {
            return Err(self.err(format!("geom '{gname}'"), format!("has radius {radius}")));
        }
        let center = v3(&m.geom_pos()[g]);
        let axis = quat(&m.geom_quat()[g]) * Vector3::z();
        let half = size[1];
        let l = arm.norm();
        let ok = (center - arm / 2.0).norm() < 1e-6 * l.max(1.0)
            && (2.0 * half - l).abs() < 1e-6 * l.max(1.0)
            && axis.cross(&(arm / l)).norm() < 1e-6;
        if !ok {
            return Err(self.err(
                format!("geom '{gname}'"),
                format!(
                    "does not run from its joint to the next joint (capsule centre {center:?}, \
                     half-length {half}; the arm is {arm:?}); use fromto=\"0 0 0 {} {} {}\"",
                    arm.x, arm.y, arm.z
                ),
            ));
        }
        Ok((gname, radius))
    }

    fn settings(&self, dim: Dim) -> Result<ModelSettings, ModelError> {
        let m = self.m;
        let numeric = |name: &str| -> Option<Vec<f64>> {
            let id = m.name_to_id(MjtObjBase::mjOBJ_NUMERIC, name)?;
            let adr = m.numeric_adr()[id] as usize;
            let size = m.numeric_size()[id] as usize;
            Some(m.numeric_data()[adr..adr + size].to_vec())
        };
        let mut s = ModelSettings::default();
        if let Some(v) = numeric("bfa_cell") {
            if v.len() != 1 || !v[0].is_finite() || v[0] <= 0.0 {
                return Err(self.err(
                    "custom numeric 'bfa_cell'",
                    format!("must be one positive number of metres, got {v:?}"),
                ));
            }
            s.cell = Some(v[0]);
        }
        if let Some(v) = numeric("bfa_bounds") {
            let bad = v.iter().any(|x| !x.is_finite());
            let b = match (dim, v.len()) {
                (Dim::Planar { z }, 4) if !bad => Bounds {
                    min: Vector3::new(v[0], v[1], z),
                    max: Vector3::new(v[2], v[3], z),
                },
                (Dim::Spatial, 6) if !bad => Bounds {
                    min: Vector3::new(v[0], v[1], v[2]),
                    max: Vector3::new(v[3], v[4], v[5]),
                },
                _ => {
                    return Err(self.err(
                        "custom numeric 'bfa_bounds'",
                        format!(
                            "must be 4 finite numbers (xmin ymin xmax ymax) for planar models or 6 \
                             (xmin ymin zmin xmax ymax zmax) for spatial ones, got {v:?}"
                        ),
                    ));
                }
            };
            if (0..3).any(|i| b.max[i] < b.min[i]) {
                return Err(self.err(
                    "custom numeric 'bfa_bounds'",
                    format!("has a maximum below its minimum: {v:?}"),
                ));
            }
            s.bounds = Some(b);
        }
        Ok(s)
    }
}

/// The qpos of a named keyframe, if the model has it.
pub fn keyframe_qpos(model: &LoadedModel, name: &str) -> Option<Vec<f64>> {
    let k = model.mj.name_to_id(MjtObjBase::mjOBJ_KEY, name)?;
    Some(key_slice(&model.mj, k).to_vec())
}

/// qpos of keyframe `k` (MuJoCo stores them flat, `nq` per key).
fn key_slice(m: &MjModel, k: usize) -> &[f64] {
    let nq = m.ffi().nq as usize;
    &m.key_qpos()[k * nq..(k + 1) * nq]
}
