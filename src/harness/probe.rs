//! The probe: kinematics and collision at single configurations, on one thread's own
//! `MjData` (MuJoCo's split: one read-only `MjModel`, one [`Probe`] per thread), and the
//! names of geoms and bodies as reports give them.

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

/// Errors of the probe.
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    /// A configuration does not fit the model.
    #[error("configuration has {got} coordinates but the model's qpos has {expected}")]
    QposSize { expected: usize, got: usize },
}

/// Kinematics and collision at single configurations, on per-thread data.
pub struct Probe<'m> {
    model: &'m MjModel,
    pub(crate) data: MjData<&'m MjModel>,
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
        let names = Names(self.model);
        Ok(self
            .data
            .contact()
            .iter()
            .map(|c| {
                let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
                Contact {
                    geom1: names.geom(g1),
                    geom2: names.geom(g2),
                    body1: names.body_of(g1),
                    body2: names.body_of(g2),
                    dist: c.dist,
                    pos: c.pos,
                }
            })
            .collect())
    }
}

/// Names of a model's geoms and of their bodies, as contacts and reports give them.
#[derive(Clone, Copy)]
pub(super) struct Names<'m>(pub(super) &'m MjModel);

impl Names<'_> {
    /// The name of geom `g` (`geom#<g>` when it has none).
    pub(super) fn geom(self, g: usize) -> String {
        obj_name(self.0, MjtObjBase::mjOBJ_GEOM, g, "geom")
    }

    /// The name of geom `g`'s body (`world` for the world body).
    pub(super) fn body_of(self, g: usize) -> String {
        let b = self.0.geom_bodyid()[g] as usize;
        if b == 0 {
            "world".to_string()
        } else {
            obj_name(self.0, MjtObjBase::mjOBJ_BODY, b, "body")
        }
    }
}
