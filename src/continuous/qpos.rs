//! Exact joint positions to MuJoCo qpos and back: [`QposTracker`] (hinge angles unwrapped
//! step to step, ball-joint quaternions carried by the minimal rotation), [`interpolate_qpos`]
//! between two configurations, and [`forward`] kinematics without MuJoCo.

use nalgebra::{UnitQuaternion, Vector3};

use crate::scene::{JointKind, Manipulator, Workpiece};

/// Turns exact joint positions of one manipulator into its qpos coordinates, step by step.
pub struct QposTracker<'a> {
    man: &'a Manipulator,
    /// Previous hinge angles (planar) or world orientations of the arm bodies (spatial).
    prev_angles: Vec<f64>,
    prev_quats: Vec<UnitQuaternion<f64>>,
    prev_dirs: Vec<Vector3<f64>>,
    rest_angles: Vec<f64>,
}

impl<'a> QposTracker<'a> {
    /// Start from the manipulator's `start` keyframe: `start_qpos` is the model's full qpos at
    /// that keyframe.
    pub fn new(man: &'a Manipulator, start_qpos: &[f64]) -> Self {
        let n = man.arms.len();
        // Rest world orientation of each arm body (all joints at qpos0).
        let mut w = man.base_parent_quat;
        let mut rest_angles = Vec::with_capacity(n);
        for a in &man.arms {
            w *= a.body_quat;
            let d = w * a.local_vector;
            rest_angles.push(d.y.atan2(d.x));
        }
        let prev_angles = man.arms.iter().map(|a| start_qpos[a.qpos_adr]).collect();
        let prev_dirs = (0..n)
            .map(|k| (man.start[k + 1] - man.start[k]).normalize())
            .collect();
        QposTracker {
            man,
            prev_angles,
            prev_quats: man.start_body_quats.clone(),
            prev_dirs,
            rest_angles,
        }
    }

    /// Write the joint coordinates for exact positions `pts` (base first) into `qpos`.
    pub fn write(&mut self, pts: &[Vector3<f64>], qpos: &mut [f64]) {
        let man = self.man;
        match man.kind {
            JointKind::Hinge { sign } => {
                let mut prev_rel = 0.0;
                for (k, a) in man.arms.iter().enumerate() {
                    let d = pts[k + 1] - pts[k];
                    let rel = d.y.atan2(d.x) - self.rest_angles[k];
                    let dq = sign * (rel - prev_rel);
                    prev_rel = rel;
                    let q = a.qpos0[0] + dq;
                    // Unwrap to the representative nearest the previous step.
                    let p = self.prev_angles[k];
                    let two_pi = std::f64::consts::TAU;
                    let q = q + two_pi * ((p - q) / two_pi).round();
                    self.prev_angles[k] = q;
                    qpos[a.qpos_adr] = q;
                }
            }
            JointKind::Ball => {
                let mut parent = man.base_parent_quat;
                for (k, a) in man.arms.iter().enumerate() {
                    let d = (pts[k + 1] - pts[k]).normalize();
                    let turn = UnitQuaternion::rotation_between(&self.prev_dirs[k], &d)
                        .unwrap_or_else(|| {
                            // Antiparallel (a half turn in one step cannot come from a grid
                            // path, but stay total): turn about any perpendicular axis.
                            let a = if d.x.abs() < 0.9 {
                                Vector3::x()
                            } else {
                                Vector3::y()
                            };
                            UnitQuaternion::from_axis_angle(
                                &nalgebra::Unit::new_normalize(d.cross(&a)),
                                std::f64::consts::PI,
                            )
                        });
                    let w = turn * self.prev_quats[k];
                    // Exact direction: correct the residual of the carried orientation.
                    let got = w * a.local_vector.normalize();
                    let fix = UnitQuaternion::rotation_between(&got, &d).unwrap_or_default();
                    let w = fix * w;
                    let q = (parent * a.body_quat).inverse() * w;
                    let c = q.quaternion().coords; // (i, j, k, w)
                    qpos[a.qpos_adr] = c[3];
                    qpos[a.qpos_adr + 1] = c[0];
                    qpos[a.qpos_adr + 2] = c[1];
                    qpos[a.qpos_adr + 3] = c[2];
                    self.prev_quats[k] = w;
                    self.prev_dirs[k] = d;
                    parent = w;
                }
            }
        }
    }
}

/// The configuration a fraction `t` of the way from qpos `a` to qpos `b`: hinge angles (and
/// any other scalar coordinate) linearly, ball-joint quaternions by slerp.
pub fn interpolate_qpos(
    manipulators: &[Manipulator],
    workpiece: Option<&Workpiece>,
    a: &[f64],
    b: &[f64],
    t: f64,
) -> Vec<f64> {
    let mut q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect();
    if let Some(w) = workpiece {
        // Free joint: position linearly (done above), orientation by slerp.
        slerp_into(&mut q, a, b, w.qpos_adr + 3, t);
    }
    for m in manipulators {
        if m.kind == JointKind::Ball {
            for arm in &m.arms {
                slerp_into(&mut q, a, b, arm.qpos_adr, t);
            }
        }
    }
    q
}

/// Write into `q[i..i + 4]` the slerp (shortest way round) of the quaternions (w x y z) at
/// `a[i..]` and `b[i..]`.
fn slerp_into(q: &mut [f64], a: &[f64], b: &[f64], i: usize, t: f64) {
    let quat = |v: &[f64]| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            v[i],
            v[i + 1],
            v[i + 2],
            v[i + 3],
        ))
    };
    let (qa, qb) = (quat(a), quat(b));
    let qb = if qa.coords.dot(&qb.coords) < 0.0 {
        UnitQuaternion::new_unchecked(-qb.into_inner())
    } else {
        qb
    };
    let c = qa.slerp(&qb, t).quaternion().coords;
    q[i..i + 4].copy_from_slice(&[c[3], c[0], c[1], c[2]]);
}

/// Forward kinematics without MuJoCo: the joint positions (base first, tip last) and the
/// world orientation of every arm body of `man` at the model configuration `qpos`. Follows
/// MuJoCo's convention: a body's frame is its parent's, then its `pos`/`quat`, then the joint
/// rotation (hinge: about its axis by `qpos - qpos0`; ball: the qpos quaternion).
pub fn forward(man: &Manipulator, qpos: &[f64]) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
    let mut pts = vec![man.base];
    let mut quats = Vec::with_capacity(man.arms.len());
    let mut w = man.base_parent_quat;
    for a in &man.arms {
        let j = match man.kind {
            JointKind::Hinge { .. } => UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(a.axis),
                qpos[a.qpos_adr] - a.qpos0[0],
            ),
            JointKind::Ball => UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                qpos[a.qpos_adr],
                qpos[a.qpos_adr + 1],
                qpos[a.qpos_adr + 2],
                qpos[a.qpos_adr + 3],
            )),
        };
        w = w * a.body_quat * j;
        let last = *pts.last().expect("base");
        pts.push(last + w * a.local_vector);
        quats.push(w);
    }
    (pts, quats)
}
