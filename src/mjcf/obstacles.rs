//! Obstacles and work-piece geoms: every collidable geom that does not move is an obstacle
//! (posed in the world), every collidable geom of the work-piece body a work-piece geom
//! (posed in its body); geoms of other moving bodies must belong to arms.

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::{MjtGeomBase, MjtObjBase};
use nalgebra::{Isometry3, Translation3};

use super::{Bodies, Extractor, ModelError, mat_quat, quat, v3};
use crate::scene::{Obstacle, Shape, WorkpieceGeom};

impl Extractor<'_> {
    /// The obstacles (at the reference configuration `data`) and the work-piece's geoms.
    pub(super) fn geoms(
        &self,
        bodies: &Bodies,
        arm_bodies: &[bool],
        data: &MjData<&MjModel>,
    ) -> Result<(Vec<Obstacle>, Vec<WorkpieceGeom>), ModelError> {
        let m = self.m;
        let ngeom = m.ffi().ngeom as usize;
        let weld = m.body_weldid();
        let free_bodies = &bodies.free_bodies;
        // Obstacles: collidable geoms of bodies welded to the world.
        let mut obstacles = Vec::new();
        let mut wp_geoms: Vec<WorkpieceGeom> = Vec::new();
        for g in 0..ngeom {
            let b = m.geom_bodyid()[g] as usize;
            if free_bodies.contains(&b) {
                if m.geom_contype()[g] == 0 && m.geom_conaffinity()[g] == 0 {
                    continue;
                }
                let name = self.named_geom(g, || {
                    format!("a collidable geom of work-piece '{}'", self.body_name(b))
                })?;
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
            let xmat = &data.geom_xmat()[g];
            let rotation = mat_quat(xmat).ok_or_else(|| {
                self.err(
                    format!("geom '{name}'"),
                    format!("has a world orientation {xmat:?} that is not a rotation matrix"),
                )
            })?;
            let pose =
                Isometry3::from_parts(Translation3::from(v3(&data.geom_xpos()[g])), rotation);
            obstacles.push(Obstacle { name, shape, pose });
        }
        Ok((obstacles, wp_geoms))
    }

    /// The name of geom `g` (`what` it is, for the message): plans, reports and the harness
    /// find arm and work-piece geoms by name, so they must have one.
    pub(super) fn named_geom(
        &self,
        g: usize,
        what: impl FnOnce() -> String,
    ) -> Result<String, ModelError> {
        match self.m.id_to_name(MjtObjBase::mjOBJ_GEOM, g) {
            Some(n) if !n.is_empty() => Ok(n.to_string()),
            _ => Err(self.err(
                format!("geom#{g}"),
                format!(
                    "{} has no name; bfa refers to arm and work-piece geoms by name (in plans, reports and contacts): add name=\"...\"",
                    what()
                ),
            )),
        }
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
}
