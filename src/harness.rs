//! MuJoCo harness: kinematic replay (set qpos, `mj_kinematics` + `mj_collision`, never
//! dynamics) and the contacts MuJoCo finds.
//!
//! With [`crate::mjcf`], the only module that touches mujoco-rs types. MuJoCo's split is kept:
//! one read-only `MjModel`, one [`Probe`] (owning its `MjData`) per thread.

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

use crate::mjcf::obj_name;

/// One contact MuJoCo reported.
#[derive(Debug, Clone, PartialEq)]
pub struct Contact {
    /// Name of the first geom.
    pub geom1: String,
    /// Name of the second geom.
    pub geom2: String,
    /// Name of the first geom's body.
    pub body1: String,
    /// Name of the second geom's body.
    pub body2: String,
    /// Signed distance: negative means penetration (depth = -dist).
    pub dist: f64,
    /// Contact position in the world.
    pub pos: [f64; 3],
}

/// Errors of the harness.
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    /// A configuration does not fit the model.
    #[error("configuration has {got} coordinates but the model's qpos has {expected}")]
    QposSize { expected: usize, got: usize },
}

/// Kinematics and collision at single configurations, on per-thread data.
pub struct Probe<'m> {
    model: &'m MjModel,
    data: MjData<&'m MjModel>,
}

impl<'m> Probe<'m> {
    /// New probe with its own `MjData`.
    pub fn new(model: &'m MjModel) -> Self {
        Probe {
            model,
            data: MjData::new(model),
        }
    }

    /// Set `qpos`, run kinematics and collision, and return every contact MuJoCo reports
    /// (including those within a geom margin, with `dist >= 0`).
    pub fn contacts_at(&mut self, qpos: &[f64]) -> Result<Vec<Contact>, HarnessError> {
        let nq = self.model.ffi().nq as usize;
        if qpos.len() != nq {
            return Err(HarnessError::QposSize {
                expected: nq,
                got: qpos.len(),
            });
        }
        self.data.qpos_mut().copy_from_slice(qpos);
        self.data.kinematics();
        self.data.collision();
        let m = self.model;
        let body_of = |g: usize| {
            let b = m.geom_bodyid()[g] as usize;
            if b == 0 {
                "world".to_string()
            } else {
                obj_name(m, MjtObjBase::mjOBJ_BODY, b, "body")
            }
        };
        Ok(self
            .data
            .contact()
            .iter()
            .map(|c| {
                let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
                Contact {
                    geom1: obj_name(m, MjtObjBase::mjOBJ_GEOM, g1, "geom"),
                    geom2: obj_name(m, MjtObjBase::mjOBJ_GEOM, g2, "geom"),
                    body1: body_of(g1),
                    body2: body_of(g2),
                    dist: c.dist,
                    pos: c.pos,
                }
            })
            .collect())
    }
}
