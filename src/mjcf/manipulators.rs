//! Manipulators: the classification of bodies (one joint each, the work-piece body), the
//! chains under the world and their arms and capsules, and the dimension (planar or
//! spatial) they share.

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::{MjtGeomBase, MjtJoint, MjtObjBase};
use nalgebra::Vector3;

use super::{Bodies, Extractor, LEN_TOL, ModelError, obj_name, quat, v3};
use crate::scene::{Arm, Dim, JointKind, Manipulator};

impl Extractor<'_> {
    /// Classify bodies: every jointed body has one hinge or ball joint at its origin, or is
    /// the one work-piece (a rigid body of the world with a free joint).
    pub(super) fn bodies(&self) -> Result<Bodies, ModelError> {
        let m = self.m;
        let nbody = m.ffi().nbody as usize;
        let parent = m.body_parentid();
        let jntnum = m.body_jntnum();
        let jntadr = m.body_jntadr();

        let mut children: Vec<Vec<usize>> = vec![Vec::new(); nbody];
        for b in 1..nbody {
            children[parent[b] as usize].push(b);
        }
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
                    if m.id_to_name(MjtObjBase::mjOBJ_BODY, b)
                        .is_none_or(str::is_empty)
                    {
                        return Err(self.err(
                            format!("body#{b}"),
                            format!(
                                "the work-piece (the body of free joint '{}') has no name; bfa refers to it by name (in plans, reports and contacts): add name=\"...\"",
                                self.joint_name(j)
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
        }
        Ok(Bodies {
            children,
            free_bodies,
        })
    }

    /// The manipulators, one per root (a jointed body whose parent has no joint: the world
    /// or a fixed body), and which bodies are arms.
    pub(super) fn manipulators(
        &self,
        bodies: &Bodies,
        data: &MjData<&MjModel>,
    ) -> Result<(Vec<Manipulator>, Vec<bool>), ModelError> {
        let m = self.m;
        let nbody = m.ffi().nbody as usize;
        let parent = m.body_parentid();
        let jntnum = m.body_jntnum();
        let weld = m.body_weldid();
        let (children, free_bodies) = (&bodies.children, &bodies.free_bodies);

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
                let man = self.manipulator(b, children, data)?;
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
        Ok((manipulators, arm_bodies))
    }

    /// The dimension: all chains planar (hinges, in one plane) or all spatial (ball joints).
    pub(super) fn dimension(&self, manipulators: &[Manipulator]) -> Result<Dim, ModelError> {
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
            for mm in manipulators {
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
        Ok(dim)
    }

    /// The joint positions (base first) and the tip of `mm` in `data`'s kinematics.
    pub(super) fn chain_points(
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

    /// The manipulator whose chain starts at `root`: its arms (joint, capsule, vector to the
    /// next joint or the tip site), checked, at the reference configuration `data`.
    fn manipulator(
        &self,
        root: usize,
        children: &[Vec<usize>],
        data: &MjData<&MjModel>,
    ) -> Result<Manipulator, ModelError> {
        let m = self.m;
        // Name: outermost ancestor below the world, else the root itself.
        let mut top = root;
        while m.body_parentid()[top] != 0 {
            top = m.body_parentid()[top] as usize;
        }
        let name = self.body_name(top);

        let chain = self.chain(root, children)?;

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

    /// The bodies of the chain from `root` outwards: every body has one jointed child and no
    /// fixed one, except the last, which has none.
    fn chain(&self, root: usize, children: &[Vec<usize>]) -> Result<Vec<usize>, ModelError> {
        let jntnum = self.m.body_jntnum();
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
        Ok(chain)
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
        let gname = self.named_geom(g, || {
            format!("the capsule of arm body '{}'", self.body_name(b))
        })?;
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
}
