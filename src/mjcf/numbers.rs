//! Numbers: every number the loader takes from MuJoCo's compiled model is finite, checked
//! before anything converts it. MuJoCo reads `nan` and `inf` in XML as numbers (it only
//! warns "XML contains a 'NaN'") and carries them into the compiled model: a NaN orientation
//! made the rotation-from-matrix conversion of an obstacle's pose loop forever, an infinite
//! position made an obstacle vanish, a NaN hinge axis passed the planar check. Sizes are
//! MuJoCo's business (it rejects zero, negative and NaN sizes), the keyframes' numbers are
//! checked in `keyframes`, the `<custom>` numerics in `custom`.
//!
//! Positions and sizes (of bodies, joints, geoms and sites, and the world positions at the
//! reference configuration) are also at most [`MAX_LENGTH`] in magnitude: a work-piece geom
//! of size 2e98 made `validate` blame the plan ("moves the work-piece by up to 3.9e97 m");
//! coordinates that large leave contact checks without the precision they need.

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::{MjtJoint, MjtObjBase};

use super::{Extractor, ModelError, NotFinite, obj_name};

/// The largest magnitude (metres) of a position or size the loader takes: a thousand
/// kilometres, far beyond any work cell, where a double still resolves 1e-10 m, six orders
/// below the contact tolerance (1e-4 m). Past it, points and shapes lose the precision the
/// contact checks (MuJoCo's and parry3d's) and the grid need.
pub const MAX_LENGTH: f64 = 1e6;

/// A position or size beyond [`MAX_LENGTH`]: the element, the field and its values (the
/// detail of [`ModelError::TooLarge`]).
#[derive(Debug, thiserror::Error)]
#[error(
    "{element}: {field} is {values:?}, beyond {max:e} m in magnitude (MuJoCo compiles it from \
     {source_attrs}); bfa takes positions and sizes up to {max:e} m, past which contact \
     checks lose their precision",
    max = MAX_LENGTH
)]
pub struct TooLarge {
    /// The element, named as in [`NotFinite`].
    pub element: String,
    /// The compiled field (`pos`, `size`, `world position`).
    pub field: &'static str,
    /// Its values.
    pub values: Vec<f64>,
    /// The XML attributes MuJoCo computes the field from.
    pub source_attrs: &'static str,
}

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
/// Where a world position at the reference configuration comes from.
const WORLD_AT: &str = "the positions and orientations of it and its parent bodies at the \
                        reference configuration qpos0";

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

    /// [`Self::finite`], and every one of `values` at most [`MAX_LENGTH`] in magnitude.
    fn length(
        &self,
        element: impl Fn() -> String,
        field: &'static str,
        values: &[f64],
        source_attrs: &'static str,
    ) -> Result<(), ModelError> {
        self.finite(&element, field, values, source_attrs)?;
        self.bounded(element, field, values, source_attrs)
    }

    /// The error when one of `values` is beyond [`MAX_LENGTH`] in magnitude.
    fn bounded(
        &self,
        element: impl FnOnce() -> String,
        field: &'static str,
        values: &[f64],
        source_attrs: &'static str,
    ) -> Result<(), ModelError> {
        if values.iter().all(|v| v.abs() <= MAX_LENGTH) {
            return Ok(());
        }
        Err(ModelError::TooLarge {
            path: self.path.to_path_buf(),
            number: Box::new(TooLarge {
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
            self.length(body(b), "pos", &m.body_pos()[b], POS)?;
            self.finite(body(b), "quat", &m.body_quat()[b], QUAT)?;
        }
        let joint = |j: usize| move || format!("joint '{}'", self.joint_name(j));
        for j in 0..m.ffi().njnt as usize {
            self.length(joint(j), "pos", &m.jnt_pos()[j], POS)?;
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
            self.length(geom(g), "pos", &m.geom_pos()[g], POS_FROMTO)?;
            self.finite(geom(g), "quat", &m.geom_quat()[g], QUAT_FROMTO)?;
            self.length(geom(g), "size", &m.geom_size()[g], SIZE)?;
        }
        let site =
            |s: usize| move || format!("site '{}'", obj_name(m, MjtObjBase::mjOBJ_SITE, s, "site"));
        for s in 0..m.ffi().nsite as usize {
            self.length(site(s), "pos", &m.site_pos()[s], POS_FROMTO)?;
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
            self.bounded(body(b), "world position", &data.xpos()[b], WORLD_AT)?;
        }
        let geom = |g: usize| move || format!("geom '{}'", self.geom_name(g));
        for g in 0..m.ffi().ngeom as usize {
            self.finite(geom(g), "world position", &data.geom_xpos()[g], WORLD)?;
            self.bounded(geom(g), "world position", &data.geom_xpos()[g], WORLD_AT)?;
            self.finite(geom(g), "world orientation", &data.geom_xmat()[g], WORLD)?;
        }
        for s in 0..m.ffi().nsite as usize {
            let site = || format!("site '{}'", obj_name(m, MjtObjBase::mjOBJ_SITE, s, "site"));
            self.finite(site, "world position", &data.site_xpos()[s], WORLD)?;
            self.bounded(site, "world position", &data.site_xpos()[s], WORLD_AT)?;
        }
        Ok(())
    }
}
