//! Closing a chain in joint space ([`reach`]): the least change of a manipulator's joints
//! that puts its tip on a given point, for motions between two closed configurations (the
//! shortening of a held group's plan).

use nalgebra::{Matrix2, Matrix3, UnitQuaternion, Vector2, Vector3};

use super::forward;
use crate::scene::{JointKind, Manipulator};

/// Newton iterations [`reach`] takes at most.
const ITERATIONS: usize = 40;
/// The tip distance (metres) at which [`reach`] stops.
const CLOSE: f64 = 1e-12;
/// Tikhonov damping of the Newton step (squared, in metres²): keeps the step bounded near a
/// singular pose without slowing the convergence elsewhere.
const DAMPING: f64 = 1e-10;
/// The most any joint turns in one Newton step (radians).
const MAX_STEP: f64 = 0.25;

/// Move the joints of `man` in `q` (its own entries only) so that its tip lies on `target`:
/// Newton steps of least joint change (the minimum-norm solution of the tip's linearised
/// error, damped), from the joints in `q`. Hinges change their angle; ball joints turn
/// their quaternion in the arm body's frame. Returns the tip's remaining distance (metres);
/// `q` holds the last iterate either way.
pub fn reach(man: &Manipulator, q: &mut [f64], target: &Vector3<f64>) -> f64 {
    let planar = matches!(man.kind, JointKind::Hinge { .. });
    let mut left = f64::INFINITY;
    for round in 0..=ITERATIONS {
        let (pts, quats) = forward(man, q);
        let tip = *pts.last().expect("a chain has a tip");
        let e = target - tip;
        left = if planar { e.xy().norm() } else { e.norm() };
        if left <= CLOSE || round == ITERATIONS {
            break;
        }
        // One column per joint coordinate: how the tip moves per radian of it.
        let mut cols: Vec<Vector3<f64>> = Vec::with_capacity(3 * man.arms.len());
        for (k, arm) in man.arms.iter().enumerate() {
            let r = tip - pts[k];
            match man.kind {
                JointKind::Hinge { .. } => {
                    cols.push((quats[k] * arm.axis.normalize()).cross(&r));
                }
                JointKind::Ball => {
                    cols.extend((0..3).map(|i| (quats[k] * Vector3::ith(i, 1.0)).cross(&r)));
                }
            }
        }
        let y = if planar {
            let m = cols.iter().fold(Matrix2::identity() * DAMPING, |m, c| {
                m + c.xy() * c.xy().transpose()
            });
            let Some(y) = m.lu().solve(&Vector2::new(e.x, e.y)) else {
                break;
            };
            Vector3::new(y.x, y.y, 0.0)
        } else {
            let m = (cols.iter()).fold(Matrix3::identity() * DAMPING, |m, c| m + c * c.transpose());
            let Some(y) = m.lu().solve(&e) else {
                break;
            };
            y
        };
        let mut dx: Vec<f64> = cols.iter().map(|c| c.dot(&y)).collect();
        let most = dx.iter().fold(0.0_f64, |m, d| m.max(d.abs()));
        if most > MAX_STEP {
            dx.iter_mut().for_each(|d| *d *= MAX_STEP / most);
        }
        for (k, arm) in man.arms.iter().enumerate() {
            let i = arm.qpos_adr;
            match man.kind {
                JointKind::Hinge { .. } => q[i] += dx[k],
                JointKind::Ball => {
                    let j = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                        q[i],
                        q[i + 1],
                        q[i + 2],
                        q[i + 3],
                    ));
                    let w = Vector3::new(dx[3 * k], dx[3 * k + 1], dx[3 * k + 2]);
                    let c = (j * UnitQuaternion::from_scaled_axis(w))
                        .into_inner()
                        .coords;
                    q[i..i + 4].copy_from_slice(&[c[3], c[0], c[1], c[2]]);
                }
            }
        }
    }
    left
}
