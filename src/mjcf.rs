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
use mujoco_rs::wrappers::mj_model::{MjtEq, MjtGeomBase, MjtJoint, MjtObjBase};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use sha2::{Digest, Sha256};

use crate::scene::{
    Arm, Bounds, Constraint, Dim, DirectionRule, Grasp, JointKind, Manipulator, ModelSettings,
    Obstacle, OrientationRule, Scene, Shape, Workpiece, WorkpieceGeom,
};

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
        let mut free_bodies: Vec<usize> = Vec::new();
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
                    if parent[b] != 0 {
                        return Err(self.err(
                            format!("body '{}'", self.body_name(b)),
                            "has a free joint but is not directly under <worldbody>; a work-piece is a body of the world with a free joint",
                        ));
                    }
                    if let Some(&c) = children[b].first() {
                        return Err(self.err(
                            format!("body '{}'", self.body_name(c)),
                            format!(
                                "hangs from work-piece '{}'; a work-piece is one rigid body (put its geoms in one body)",
                                self.body_name(b)
                            ),
                        ));
                    }
                    if let Some(&other) = free_bodies.first() {
                        return Err(self.err(
                            format!("body '{}'", self.body_name(b)),
                            format!(
                                "is a second work-piece (after '{}'); bfa plans for one held work-piece",
                                self.body_name(other)
                            ),
                        ));
                    }
                    free_bodies.push(b);
                    continue;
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
            if jntnum[b] == 1
                && !free_bodies.contains(&b)
                && (parent[b] == 0 || jntnum[parent[b] as usize] == 0)
            {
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
        let mut wp_geoms: Vec<WorkpieceGeom> = Vec::new();
        for g in 0..ngeom {
            let b = m.geom_bodyid()[g] as usize;
            if free_bodies.contains(&b) {
                if m.geom_contype()[g] == 0 && m.geom_conaffinity()[g] == 0 {
                    continue;
                }
                let name = self.geom_name(g);
                let shape = self.shape_of(g)?;
                let local = Isometry3::from_parts(
                    Translation3::from(v3(&m.geom_pos()[g])),
                    quat(&m.geom_quat()[g]),
                );
                wp_geoms.push(WorkpieceGeom { name, shape, local });
                continue;
            }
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
            let name = self.geom_name(g);
            let shape = self.shape_of(g)?;
            let pose = Isometry3::from_parts(
                Translation3::from(v3(&data.geom_xpos()[g])),
                mat_quat(&data.geom_xmat()[g]),
            );
            obstacles.push(Obstacle { name, shape, pose });
        }

        let settings = self.settings(dim)?;
        let grasps = self.grasps(&free_bodies, &manipulators, &arm_bodies)?;
        let mut wp_poses: Vec<Isometry3<f64>> = Vec::new();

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
            if let Some(&wb) = free_bodies.first() {
                let pose = Isometry3::from_parts(
                    Translation3::from(v3(&data.xpos()[wb])),
                    quat(&data.xquat()[wb]),
                );
                if let Dim::Planar { .. } = dim {
                    let up = pose.rotation * Vector3::z();
                    if (up - Vector3::z()).norm() > 1e-6 {
                        return Err(self.err(
                            format!("keyframe '{label}'"),
                            format!(
                                "tilts work-piece '{}' out of the plane (its z axis points along {up:?}); in planar models it turns about world z only",
                                self.body_name(wb)
                            ),
                        ));
                    }
                }
                for gr in &grasps {
                    let mm = &manipulators[gr.manipulator];
                    let tip = if label == "start" {
                        mm.start.last()
                    } else {
                        mm.goal.last()
                    }
                    .copied()
                    .expect("tip");
                    let want = pose * nalgebra::Point3::from(gr.local);
                    let off = (tip - want.coords).norm();
                    if off > GRASP_TOL {
                        return Err(self.err(
                            format!("keyframe '{label}'"),
                            format!(
                                "puts the tip of manipulator '{}' {off:.3e} m from its grasp point on '{}' (equality '{}'); the tips must sit on the grasp points (within {GRASP_TOL:e} m)",
                                mm.name,
                                self.body_name(wb),
                                gr.equality
                            ),
                        ));
                    }
                }
                wp_poses.push(pose);
            }
        }
        let workpiece = match free_bodies.first() {
            None => None,
            Some(&wb) => {
                if grasps.is_empty() {
                    return Err(self.err(
                        format!("body '{}'", self.body_name(wb)),
                        "is a work-piece (free joint) that no manipulator holds; add a <connect> equality between a manipulator's tip and it",
                    ));
                }
                if wp_geoms.is_empty() {
                    return Err(self.err(
                        format!("body '{}'", self.body_name(wb)),
                        "is a work-piece without a collidable geom",
                    ));
                }
                let j = m.body_jntadr()[wb] as usize;
                Some(Workpiece {
                    body: self.body_name(wb),
                    joint: self.joint_name(j),
                    qpos_adr: m.jnt_qposadr()[j] as usize,
                    geoms: wp_geoms,
                    grasps,
                    start: wp_poses[0],
                    goal: wp_poses[1],
                })
            }
        };
        let constraints = self.constraints(dim, &manipulators)?;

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
            workpiece,
            constraints,
        })
    }

    /// The grasps: every equality must be a `connect` between a manipulator's tip and the
    /// work-piece (site form: the tip site and a site of the work-piece; body form: the
    /// work-piece and the manipulator's last arm body, anchored at its tip).
    fn grasps(
        &self,
        free_bodies: &[usize],
        manipulators: &[Manipulator],
        arm_bodies: &[bool],
    ) -> Result<Vec<Grasp>, ModelError> {
        let m = self.m;
        let neq = m.ffi().neq as usize;
        let mut out: Vec<Grasp> = Vec::new();
        let wp = free_bodies.first().copied();
        let last_body = |mi: usize| {
            let a = manipulators[mi].arms.last().expect("arms");
            m.name_to_id(MjtObjBase::mjOBJ_BODY, &a.body)
        };
        for e in 0..neq {
            let name = obj_name(m, MjtObjBase::mjOBJ_EQUALITY, e, "equality");
            let elem = format!("equality '{name}'");
            let ty = m.eq_type()[e];
            let (o1, o2) = (m.eq_obj1id()[e] as usize, m.eq_obj2id()[e] as usize);
            let objtype = m.eq_objtype()[e];
            if ty == MjtEq::mjEQ_WELD {
                return Err(self.err(
                    elem,
                    "is a weld: bfa models a point grasp with a free wrist (the paper's virtual arm hinges at the grasp point); use <connect> at the grasp point, or make the last arm part of the work-piece",
                ));
            }
            if ty != MjtEq::mjEQ_CONNECT {
                return Err(self.err(
                    elem,
                    format!("is a {ty:?} equality; bfa models only <connect> grasps between a tip and the work-piece"),
                ));
            }
            let Some(wb) = wp else {
                return Err(self.err(
                    elem,
                    "connects two bodies but the model has no work-piece (a body with a free joint) to hold",
                ));
            };
            let (manipulator, local) = if objtype == MjtObjBase::mjOBJ_SITE {
                let (s1, s2) = (o1, o2);
                let tip_of = |s: usize| {
                    let n = obj_name(m, MjtObjBase::mjOBJ_SITE, s, "site");
                    manipulators.iter().position(|mm| mm.tip_site == n)
                };
                let on_wp = |s: usize| m.site_bodyid()[s] as usize == wb;
                let (tip, other) = match (tip_of(s1), tip_of(s2)) {
                    (Some(t), _) if on_wp(s2) => (t, s2),
                    (_, Some(t)) if on_wp(s1) => (t, s1),
                    _ => {
                        return Err(self.err(
                            elem,
                            format!(
                                "connects sites '{}' and '{}'; a grasp connects a manipulator's tip site with a site of the work-piece '{}'",
                                obj_name(m, MjtObjBase::mjOBJ_SITE, s1, "site"),
                                obj_name(m, MjtObjBase::mjOBJ_SITE, s2, "site"),
                                self.body_name(wb)
                            ),
                        ));
                    }
                };
                (tip, v3(&m.site_pos()[other]))
            } else {
                let data = m.eq_data()[e];
                let a1 = Vector3::new(data[0], data[1], data[2]);
                let a2 = Vector3::new(data[3], data[4], data[5]);
                let (arm_body, wp_anchor, arm_anchor) = if o1 == wb {
                    (o2, a1, a2)
                } else if o2 == wb {
                    (o1, a2, a1)
                } else {
                    return Err(self.err(
                        elem,
                        format!(
                            "connects bodies '{}' and '{}', neither of which is the work-piece '{}'",
                            self.body_name(o1),
                            self.body_name(o2),
                            self.body_name(wb)
                        ),
                    ));
                };
                let Some(mi) = (0..manipulators.len()).find(|&i| last_body(i) == Some(arm_body))
                else {
                    let what = if arm_bodies[arm_body] {
                        "an arm that is not the last of its chain"
                    } else {
                        "not a manipulator's last arm"
                    };
                    return Err(self.err(
                        elem,
                        format!(
                            "holds the work-piece with body '{}', which is {what}; a grasp is at a tip",
                            self.body_name(arm_body)
                        ),
                    ));
                };
                let tip = manipulators[mi].arms.last().expect("arms").local_vector;
                if (arm_anchor - tip).norm() > GRASP_TOL {
                    return Err(self.err(
                        elem,
                        format!(
                            "holds arm body '{}' at {arm_anchor:?} in its frame, which is not its tip {tip:?} (MuJoCo takes that point from the model's reference configuration qpos0: put the work-piece where the tip is at qpos0, or use the site form site1=\"{}\")",
                            self.body_name(arm_body),
                            manipulators[mi].tip_site
                        ),
                    ));
                }
                (mi, wp_anchor)
            };
            if let Some(prev) = out.iter().find(|g| g.manipulator == manipulator) {
                return Err(self.err(
                    elem,
                    format!(
                        "is a second grasp of manipulator '{}' (after '{}'); a manipulator holds the work-piece at one point",
                        manipulators[manipulator].name, prev.equality
                    ),
                ));
            }
            out.push(Grasp {
                manipulator,
                equality: name,
                local,
            });
        }
        Ok(out)
    }

    /// Constraints from `<custom>` text entries named `bfa_constraint_*`: space-separated
    /// `key=value` tokens (see `models/README.md`).
    fn constraints(
        &self,
        dim: Dim,
        manipulators: &[Manipulator],
    ) -> Result<Vec<Constraint>, ModelError> {
        let m = self.m;
        let ntext = m.ffi().ntext as usize;
        let planar = matches!(dim, Dim::Planar { .. });
        let mut out = Vec::new();
        for t in 0..ntext {
            let label = obj_name(m, MjtObjBase::mjOBJ_TEXT, t, "text");
            if !label.starts_with("bfa_constraint") {
                continue;
            }
            let elem = format!("custom text '{label}'");
            let adr = m.text_adr()[t] as usize;
            let size = m.text_size()[t] as usize;
            let raw: String = m.text_data()[adr..adr + size]
                .iter()
                .take_while(|&&c| c != 0)
                .map(|&c| c as u8 as char)
                .collect();
            let mut tokens = raw.split_whitespace();
            let head = tokens.next().unwrap_or("");
            let mut kv: Vec<(String, String)> = Vec::new();
            let rest: Vec<&str> = if head == "workpiece" {
                tokens.collect()
            } else {
                std::iter::once(head).chain(tokens).collect()
            };
            for tok in rest {
                let Some((k, v)) = tok.split_once('=') else {
                    return Err(self.err(&elem, format!("token '{tok}' is not key=value")));
                };
                kv.push((k.to_string(), v.to_string()));
            }
            let get = |k: &str| kv.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.as_str());
            let nums = |k: &str, v: &str| -> Result<Vec<f64>, ModelError> {
                v.split(',')
                    .map(|x| {
                        x.trim()
                            .parse::<f64>()
                            .ok()
                            .filter(|f| f.is_finite())
                            .ok_or_else(|| {
                                self.err(&elem, format!("{k}={v}: '{x}' is not a finite number"))
                            })
                    })
                    .collect()
            };
            let region = |k: &str| -> Result<Option<Bounds>, ModelError> {
                let Some(v) = get(k) else { return Ok(None) };
                let n = nums(k, v)?;
                let b = match (planar, n.len()) {
                    (true, 4) => Bounds {
                        min: Vector3::new(n[0], n[1], f64::NEG_INFINITY),
                        max: Vector3::new(n[2], n[3], f64::INFINITY),
                    },
                    (false, 6) => Bounds {
                        min: Vector3::new(n[0], n[1], n[2]),
                        max: Vector3::new(n[3], n[4], n[5]),
                    },
                    _ => {
                        return Err(self.err(
                            &elem,
                            format!(
                                "{k}={v}: a region is xmin,ymin,xmax,ymax (planar) or xmin,ymin,zmin,xmax,ymax,zmax (spatial)"
                            ),
                        ));
                    }
                };
                if (0..3).any(|i| b.max[i] < b.min[i]) {
                    return Err(self.err(&elem, format!("{k}={v}: maximum below minimum")));
                }
                Ok(Some(b))
            };
            let allowed: &[&str] = if head == "workpiece" {
                &["when", "orientation", "angle_deg"]
            } else {
                &[
                    "manipulator",
                    "arm",
                    "when",
                    "end_in",
                    "axis",
                    "direction",
                    "tolerance_deg",
                ]
            };
            if let Some((k, _)) = kv.iter().find(|(k, _)| !allowed.contains(&k.as_str())) {
                return Err(self.err(
                    &elem,
                    format!("unknown key '{k}' (allowed here: {})", allowed.join(", ")),
                ));
            }
            if head == "workpiece" {
                let rule = match (get("orientation"), get("angle_deg")) {
                    (Some("fixed"), None) => OrientationRule::Fixed,
                    (Some("level"), None) => OrientationRule::Level,
                    (None, Some(v)) if planar => {
                        let n = nums("angle_deg", v)?;
                        if n.len() != 2 || n[1] < n[0] {
                            return Err(
                                self.err(&elem, format!("angle_deg={v}: give lo,hi with lo <= hi"))
                            );
                        }
                        OrientationRule::Angle {
                            lo: n[0].to_radians(),
                            hi: n[1].to_radians(),
                        }
                    }
                    _ => {
                        return Err(self.err(
                            &elem,
                            "a work-piece constraint needs orientation=fixed, orientation=level, or (planar) angle_deg=lo,hi",
                        ));
                    }
                };
                out.push(Constraint::Workpiece {
                    label,
                    when: region("when")?,
                    rule,
                });
                continue;
            }
            let Some(mname) = get("manipulator") else {
                return Err(self.err(
                    &elem,
                    "needs manipulator=<name> (or start with 'workpiece')",
                ));
            };
            let Some(mi) = manipulators.iter().position(|mm| mm.name == mname) else {
                return Err(self.err(
                    &elem,
                    format!(
                        "names manipulator '{mname}', which the model does not have (it has {})",
                        manipulators
                            .iter()
                            .map(|mm| format!("'{}'", mm.name))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ));
            };
            let n_arms = manipulators[mi].arms.len();
            let arm = match get("arm").map(|v| v.parse::<usize>()) {
                Some(Ok(a)) if (1..=n_arms).contains(&a) => a,
                _ => {
                    return Err(self.err(
                        &elem,
                        format!(
                            "needs arm=<1..{n_arms}> (manipulator '{mname}' has {n_arms} arms)"
                        ),
                    ));
                }
            };
            let dir = |k: &str| -> Result<Option<Vector3<f64>>, ModelError> {
                let Some(v) = get(k) else { return Ok(None) };
                let n = nums(k, v)?;
                let u = match n.len() {
                    2 => Vector3::new(n[0], n[1], 0.0),
                    3 => Vector3::new(n[0], n[1], n[2]),
                    _ => return Err(self.err(&elem, format!("{k}={v}: give x,y,z"))),
                };
                if u.norm() < 1e-12 {
                    return Err(self.err(&elem, format!("{k}={v}: zero vector")));
                }
                Ok(Some(u.normalize()))
            };
            let direction = match (dir("axis")?, dir("direction")?) {
                (Some(_), Some(_)) => {
                    return Err(self.err(&elem, "give axis= or direction=, not both"));
                }
                (Some(u), None) => Some(DirectionRule::Axis(u)),
                (None, Some(u)) => Some(DirectionRule::Direction(u)),
                (None, None) => None,
            };
            let tolerance = match get("tolerance_deg") {
                None => 5f64.to_radians(),
                Some(v) => match v.parse::<f64>() {
                    Ok(t) if t.is_finite() && (0.0..=180.0).contains(&t) => t.to_radians(),
                    _ => {
                        return Err(
                            self.err(&elem, format!("tolerance_deg={v}: give degrees in 0..180"))
                        );
                    }
                },
            };
            let end_in = region("end_in")?;
            if end_in.is_none() && direction.is_none() {
                return Err(self.err(
                    &elem,
                    "constrains nothing: give end_in=, axis= or direction=",
                ));
            }
            out.push(Constraint::Arm {
                label,
                manipulator: mi,
                arm,
                when: region("when")?,
                end_in,
                direction,
                tolerance,
            });
        }
        Ok(out)
    }

    /// The shape of geom `g`, checked (finite, non-negative sizes; a supported type).
    fn shape_of(&self, g: usize) -> Result<Shape, ModelError> {
        let m = self.m;
        let size = m.geom_size()[g];
        let name = self.geom_name(g);
        for s in size {
            if !s.is_finite() || s < 0.0 {
                return Err(self.err(format!("geom '{name}'"), format!("has size {size:?}")));
            }
        }
        Ok(match m.geom_type()[g] {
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
                        "has type {other:?}; obstacles and work-pieces may be box, sphere, capsule, cylinder or plane"
                    ),
                ));
            }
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
