//! Keyframes: `start` and `goal` must exist, give all `nq` numbers of qpos, be finite and
//! have unit quaternions (ball and free joints, within [`QUAT_TOL`]); at each, the planar
//! chains stay in their plane, the work-piece stays level (planar models) and every holding
//! tip sits on its grasp point. Also [`keyframe_qpos`] for the command line.

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::{MjtJoint, MjtObjBase};
use nalgebra::{Isometry3, Translation3, Vector3};

use super::{
    Extractor, GRASP_TOL, KeyQuaternion, KeyRange, LoadedModel, ModelError, QUAT_TOL, RANGE_TOL,
    norm, quat, v3,
};
use crate::scene::{Dim, Grasp, Manipulator};

/// The keyframes of a scene: their ids and the work-piece's poses at them.
pub(super) struct Keys {
    /// Id of keyframe `start`.
    pub(super) start: usize,
    /// Id of keyframe `goal`.
    pub(super) goal: usize,
    /// The work-piece's pose at `start` and at `goal` (empty without a work-piece).
    pub(super) wp_poses: Vec<Isometry3<f64>>,
}

impl Extractor<'_> {
    /// Look up and check keyframes `start` and `goal`, and fill every manipulator's `start`,
    /// `start_body_quats` and `goal` from them (kinematics on `data`).
    pub(super) fn keyframes(
        &self,
        data: &mut MjData<&MjModel>,
        dim: Dim,
        manipulators: &mut [Manipulator],
        free_bodies: &[usize],
        grasps: &[Grasp],
    ) -> Result<Keys, ModelError> {
        let m = self.m;
        let mut wp_poses: Vec<Isometry3<f64>> = Vec::new();
        let key = |name: &str| -> Result<usize, ModelError> {
            m.name_to_id(MjtObjBase::mjOBJ_KEY, name)
                .ok_or_else(|| ModelError::MissingKeyframe {
                    path: self.path.to_path_buf(),
                    name: name.to_string(),
                })
        };
        let (ks, kg) = (key("start")?, key("goal")?);
        for (k, label) in [(ks, "start"), (kg, "goal")] {
            self.key_as_written(label)?;
            let qpos = key_slice(m, k);
            if let Some(i) = qpos.iter().position(|v| !v.is_finite()) {
                return Err(self.err(
                    format!("keyframe '{label}'"),
                    format!("qpos[{i}] is not a finite number"),
                ));
            }
            data.qpos_mut().copy_from_slice(qpos);
            data.kinematics();
            for mm in manipulators.iter_mut() {
                let pts = self.chain_points(data, mm)?;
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
                wp_poses.push(self.workpiece_pose(data, label, wb, dim, grasps, manipulators)?);
            }
        }
        Ok(Keys {
            start: ks,
            goal: kg,
            wp_poses,
        })
    }

    /// Keyframe `label`'s qpos as written: all `nq` numbers (MuJoCo fills missing ones from
    /// qpos0, and rejects too many itself), finite, with every ball and free joint's
    /// quaternion of unit norm within [`QUAT_TOL`] (MuJoCo's compiler normalises them, a zero
    /// one to the identity: neither is taken silently).
    fn key_as_written(&self, label: &str) -> Result<(), ModelError> {
        let m = self.m;
        let nq = m.ffi().nq as usize;
        let Some((_, qpos)) = self.key_qpos.iter().find(|(n, _)| n == label) else {
            return Ok(()); // (not in the spec: nothing more to check than the compiled qpos)
        };
        if qpos.len() != nq {
            return Err(ModelError::KeyframeLength {
                path: self.path.to_path_buf(),
                key: label.to_string(),
                given: qpos.len(),
                nq,
            });
        }
        if let Some(i) = qpos.iter().position(|v| !v.is_finite()) {
            return Err(self.err(
                format!("keyframe '{label}'"),
                format!("qpos[{i}] is {}, not a finite number", qpos[i]),
            ));
        }
        for j in 0..m.ffi().njnt as usize {
            let adr = m.jnt_qposadr()[j] as usize;
            let (kind, first) = match m.jnt_type()[j] {
                MjtJoint::mjJNT_BALL => ("ball", adr),
                MjtJoint::mjJNT_FREE => ("free", adr + 3),
                _ => continue,
            };
            let q = &qpos[first..first + 4];
            // (Written so that a NaN norm fails too.)
            let unit = (norm(q) - 1.0).abs() <= QUAT_TOL;
            if !unit {
                return Err(ModelError::KeyframeQuaternion {
                    path: self.path.to_path_buf(),
                    quaternion: Box::new(KeyQuaternion {
                        key: label.to_string(),
                        kind,
                        joint: self.joint_name(j),
                        first,
                        quat: q.to_vec(),
                    }),
                });
            }
        }
        self.key_in_ranges(label, qpos)
    }

    /// Every limited hinge or slide joint's value at keyframe `label` inside its range, and
    /// every limited ball joint's rotation angle (as MuJoCo measures it: the angle of the
    /// joint's quaternion) at most its range's upper value; within [`RANGE_TOL`].
    fn key_in_ranges(&self, label: &str, qpos: &[f64]) -> Result<(), ModelError> {
        let m = self.m;
        for j in (0..m.ffi().njnt as usize).filter(|&j| m.jnt_limited()[j]) {
            let adr = m.jnt_qposadr()[j] as usize;
            let [lo, hi] = m.jnt_range()[j];
            let (kind, value, inside) = match m.jnt_type()[j] {
                MjtJoint::mjJNT_HINGE | MjtJoint::mjJNT_SLIDE => {
                    let v = qpos[adr];
                    ("value", v, v >= lo - RANGE_TOL && v <= hi + RANGE_TOL)
                }
                MjtJoint::mjJNT_BALL => {
                    let q = &qpos[adr..adr + 4];
                    let angle = 2.0 * norm(&q[1..]).atan2(q[0].abs());
                    ("rotation angle", angle, angle <= hi + RANGE_TOL)
                }
                _ => continue,
            };
            if !inside {
                return Err(ModelError::KeyframeRange {
                    path: self.path.to_path_buf(),
                    range: Box::new(KeyRange {
                        key: label.to_string(),
                        joint: self.joint_name(j),
                        kind,
                        value,
                        range: [lo, hi],
                    }),
                });
            }
        }
        Ok(())
    }

    /// The pose of work-piece `wb` at keyframe `label` (kinematics in `data`), checked
    /// against the plane and the grasps.
    fn workpiece_pose(
        &self,
        data: &MjData<&MjModel>,
        label: &str,
        wb: usize,
        dim: Dim,
        grasps: &[Grasp],
        manipulators: &[Manipulator],
    ) -> Result<Isometry3<f64>, ModelError> {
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
        for gr in grasps {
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
        Ok(pose)
    }
}

/// The qpos of a named keyframe, if the model has it.
pub fn keyframe_qpos(model: &LoadedModel, name: &str) -> Option<Vec<f64>> {
    let k = model.mj.name_to_id(MjtObjBase::mjOBJ_KEY, name)?;
    Some(key_slice(&model.mj, k).to_vec())
}

/// qpos of keyframe `k` (MuJoCo stores them flat, `nq` per key).
pub(super) fn key_slice(m: &MjModel, k: usize) -> &[f64] {
    let nq = m.ffi().nq as usize;
    &m.key_qpos()[k * nq..(k + 1) * nq]
}
