//! Numbers: every number the loader takes from MuJoCo's compiled model is finite, checked
//! before anything converts it. MuJoCo reads `nan` and `inf` in XML as numbers (it only
//! warns "XML contains a 'NaN'") and carries them into the compiled model: a NaN orientation
//! made the rotation-from-matrix conversion of an obstacle's pose loop forever, an infinite
//! position made an obstacle vanish, a NaN hinge axis passed the planar check. Sizes are
//! MuJoCo's business (it rejects zero, negative and NaN sizes), the keyframes' numbers are
//! checked in `keyframes`, the `<custom>` numerics in `custom`.

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::{MjtJoint, MjtObjBase};

use super::{Extractor, ModelError, NotFinite, obj_name};

/// Where MuJoCo takes a compiled position from.
const POS: &str = "its pos";
/// Where MuJoCo takes a compiled orientation from.
const QUAT: &str = "its quat, euler, axisangle, xyaxes or zaxis";
/// Where MuJoCo takes a compiled geom or site position from.
const POS_FROMTO: &str = "its pos or fromto";
/// Where MuJoCo takes a compiled geom or site orientation from.
const QUAT_FROMTO: &str = "its quat, euler, axisangle, xyaxes, zaxis or fromto";
/// Where MuJoCo takes a compiled geom or site size from.
const SIZE: &str = "its size or fromto";
/// Where the world poses at the reference configuration come from.
const WORLD: &str = "the positions and orientations of it and its parent bodies at the \
                     reference configuration qpos0, whose sum is too large for a number";

impl Extractor<'_> {
    /// The error when one of `values` (field `field` of `element`) is not finite.
    fn finite(
        &self,
        element: impl FnOnce() -> String,
        field: &'static str,
        values: &[f64],
        source_attrs: &'static str,
    ) -> Result<(), ModelError> {
        if values.iter().all(|v| v.is_finite()) {
            return Ok(());
        }
        Err(ModelError::NotFinite {
            path: self.path.to_path_buf(),
            number: Box::new(NotFinite {
                element: element(),
                field,
                values: values.to_vec(),
                source_attrs,
            }),
        })
    }

    /// Every number of the compiled model the loader reads, finite: bodies, joints (and the
    /// reference configuration qpos0), geoms, sites and equalities, in that order.
    pub(super) fn numbers(&self) -> Result<(), ModelError> {
        let m = self.m;
        let body = |b: usize| move || format!("body '{}'", self.body_name(b));
        for b in 1..m.ffi().nbody as usize {
            self.finite(body(b), "pos", &m.body_pos()[b], POS)?;
            self.finite(body(b), "quat", &m.body_quat()[b], QUAT)?;
        }
        let joint = |j: usize| move || format!("joint '{}'", self.joint_name(j));
        for j in 0..m.ffi().njnt as usize {
            self.finite(joint(j), "pos", &m.jnt_pos()[j], POS)?;
            self.finite(joint(j), "axis", &m.jnt_axis()[j], "its axis")?;
            self.finite(joint(j), "range", &m.jnt_range()[j], "its range")?;
            let adr = m.jnt_qposadr()[j] as usize;
            let width = match m.jnt_type()[j] {
                MjtJoint::mjJNT_FREE => 7,
                MjtJoint::mjJNT_BALL => 4,
                _ => 1,
            };
            let from = "its ref (hinges), or its body's pos and quat (free joints)";
            self.finite(joint(j), "qpos0", &m.qpos0()[adr..adr + width], from)?;
        }
        let geom = |g: usize| move || format!("geom '{}'", self.geom_name(g));
        for g in 0..m.ffi().ngeom as usize {
            self.finite(geom(g), "pos", &m.geom_pos()[g], POS_FROMTO)?;
            self.finite(geom(g), "quat", &m.geom_quat()[g], QUAT_FROMTO)?;
            self.finite(geom(g), "size", &m.geom_size()[g], SIZE)?;
        }
        let site =
            |s: usize| move || format!("site '{}'", obj_name(m, MjtObjBase::mjOBJ_SITE, s, "site"));
        for s in 0..m.ffi().nsite as usize {
            self.finite(site(s), "pos", &m.site_pos()[s], POS_FROMTO)?;
            self.finite(site(s), "quat", &m.site_quat()[s], QUAT_FROMTO)?;
            self.finite(site(s), "size", &m.site_size()[s], SIZE)?;
        }
        for e in 0..m.ffi().neq as usize {
            let element = || {
                format!(
                    "equality '{}'",
                    obj_name(m, MjtObjBase::mjOBJ_EQUALITY, e, "equality")
                )
            };
            self.finite(
                element,
                "data",
                &m.eq_data()[e],
                "its anchor (connect) or other data",
            )?;
        }
        Ok(())
    }

    /// The world poses at the reference configuration (`data`, after kinematics), finite:
    /// finite local numbers can still add up past the largest number.
    pub(super) fn world_numbers(&self, data: &MjData<&MjModel>) -> Result<(), ModelError> {
        let m = self.m;
        let body = |b: usize| move || format!("body '{}'", self.body_name(b));
        for b in 1..m.ffi().nbody as usize {
            self.finite(body(b), "world position", &data.xpos()[b], WORLD)?;
        }
        let geom = |g: usize| move || format!("geom '{}'", self.geom_name(g));
        for g in 0..m.ffi().ngeom as usize {
            self.finite(geom(g), "world position", &data.geom_xpos()[g], WORLD)?;
            self.finite(geom(g), "world orientation", &data.geom_xmat()[g], WORLD)?;
        }
        for s in 0..m.ffi().nsite as usize {
            let site = || format!("site '{}'", obj_name(m, MjtObjBase::mjOBJ_SITE, s, "site"));
            self.finite(site, "world position", &data.site_xpos()[s], WORLD)?;
        }
        Ok(())
    }
}
