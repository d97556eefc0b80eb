//! Grasps and the work-piece: every equality is a `<connect>` between a manipulator's tip
//! and the work-piece (site form or body form); the work-piece is the one body with a free
//! joint, held by at least one grasp.

use mujoco_rs::wrappers::mj_model::{MjtEq, MjtObjBase};
use nalgebra::{Isometry3, Vector3};

use super::{Extractor, GRASP_TOL, ModelError, obj_name, v3};
use crate::scene::{Grasp, Manipulator, Workpiece, WorkpieceGeom};

impl Extractor<'_> {
    /// The grasps: every equality must be a `connect` between a manipulator's tip and the
    /// work-piece (site form: the tip site and a site of the work-piece; body form: the
    /// work-piece and the manipulator's last arm body, anchored at its tip).
    pub(super) fn grasps(
        &self,
        free_bodies: &[usize],
        manipulators: &[Manipulator],
        arm_bodies: &[bool],
    ) -> Result<Vec<Grasp>, ModelError> {
        let m = self.m;
        let neq = m.ffi().neq as usize;
        let mut out: Vec<Grasp> = Vec::new();
        let wp = free_bodies.first().copied();
        for e in 0..neq {
            let name = obj_name(m, MjtObjBase::mjOBJ_EQUALITY, e, "equality");
            let elem = format!("equality '{name}'");
            let ty = m.eq_type()[e];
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
                self.site_grasp(&elem, e, wb, manipulators)?
            } else {
                self.body_grasp(&elem, e, wb, manipulators, arm_bodies)?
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

    /// Equality `e` (element `elem`) in site form: (the manipulator whose tip site it
    /// connects, the other site's position in the work-piece `wb`).
    fn site_grasp(
        &self,
        elem: &str,
        e: usize,
        wb: usize,
        manipulators: &[Manipulator],
    ) -> Result<(usize, Vector3<f64>), ModelError> {
        let m = self.m;
        let (s1, s2) = (m.eq_obj1id()[e] as usize, m.eq_obj2id()[e] as usize);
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
        Ok((tip, v3(&m.site_pos()[other])))
    }

    /// Equality `e` (element `elem`) in body form: (the manipulator whose last arm body it
    /// connects at its tip, the anchor in the work-piece `wb`).
    fn body_grasp(
        &self,
        elem: &str,
        e: usize,
        wb: usize,
        manipulators: &[Manipulator],
        arm_bodies: &[bool],
    ) -> Result<(usize, Vector3<f64>), ModelError> {
        let m = self.m;
        let (o1, o2) = (m.eq_obj1id()[e] as usize, m.eq_obj2id()[e] as usize);
        let last_body = |mi: usize| {
            let a = manipulators[mi].arms.last().expect("arms");
            m.name_to_id(MjtObjBase::mjOBJ_BODY, &a.body)
        };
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
        let Some(mi) = (0..manipulators.len()).find(|&i| last_body(i) == Some(arm_body)) else {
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
        Ok((mi, wp_anchor))
    }

    /// The work-piece, if the model has one: held by at least one grasp, with a collidable
    /// geom, at its `start` and `goal` keyframe poses (`poses`, in that order).
    pub(super) fn workpiece(
        &self,
        free_bodies: &[usize],
        grasps: Vec<Grasp>,
        wp_geoms: Vec<WorkpieceGeom>,
        poses: &[Isometry3<f64>],
    ) -> Result<Option<Workpiece>, ModelError> {
        let m = self.m;
        Ok(match free_bodies.first() {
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
                    start: poses[0],
                    goal: poses[1],
                })
            }
        })
    }
}
