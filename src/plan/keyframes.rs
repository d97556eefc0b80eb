//! Keyframes on the grid: the checks a start or goal keyframe must pass (clear of obstacles,
//! inside the arm constraints), and their snapping to grid configurations (open chains by
//! nearest shell offsets; closed chains through the work-piece's grid pose).

use nalgebra::Vector3;

use super::PlanError;
use crate::clearance::Obstacles;
use crate::coop::Pose;
use crate::grid::{Grid, Point, Shell, add};
use crate::scene::{Constraint, Manipulator, Scene};
use crate::workpiece::{PoseSet, snap_closed};

/// Keyframes must be clear of obstacles (exact capsules, no margin; the work-piece's shapes
/// too) and obey the arm constraints.
pub(super) fn check(scene: &Scene, obstacles: &Obstacles, planar: bool) -> Result<(), PlanError> {
    for m in &scene.manipulators {
        for (key, pts) in [("start", &m.start), ("goal", &m.goal)] {
            for (k, a) in m.arms.iter().enumerate() {
                if let Some(o) = obstacles.capsule_blocker(&pts[k], &pts[k + 1], a.radius) {
                    return Err(PlanError::KeyframeCollision {
                        key: key.to_string(),
                        manipulator: m.name.clone(),
                        arm: k + 1,
                        geom: a.geom.clone(),
                        obstacle: obstacles.names[o].clone(),
                    });
                }
            }
        }
    }

    if let Some(wp) = &scene.workpiece {
        for (key, pose) in [("start", &wp.start), ("goal", &wp.goal)] {
            for g in &wp.geoms {
                if let Some(o) = obstacles.shape_blocker(&g.shape, &(pose * g.local), 0.0) {
                    return Err(PlanError::WorkpieceCollision {
                        key: key.to_string(),
                        geom: g.name.clone(),
                        obstacle: obstacles.names[o].clone(),
                    });
                }
            }
        }
    }
    // Keyframes must obey the arm constraints.
    for c in &scene.constraints {
        if let Constraint::Arm {
            manipulator, arm, ..
        } = c
        {
            let m = &scene.manipulators[*manipulator];
            for (key, pts) in [("start", &m.start), ("goal", &m.goal)] {
                if !c.allows_attitude(*manipulator, *arm, &pts[arm - 1], &pts[*arm], planar) {
                    return Err(PlanError::KeyframeConstraint {
                        key: key.to_string(),
                        label: c.label().to_string(),
                        what: format!("arm {arm} of manipulator '{}'", m.name),
                    });
                }
            }
        }
    }
    Ok(())
}

/// Snap a keyframe to a grid configuration: the base to its nearest grid point, then every
/// joint to the shell offset whose end is nearest the true joint.
pub(super) fn snap(
    grid: &Grid,
    shells: &[Shell],
    pts: &[Vector3<f64>],
    key: &str,
    man: &Manipulator,
) -> Result<Vec<Point>, PlanError> {
    let outside = |joint: usize| {
        let p = pts[joint];
        PlanError::OutsideBounds {
            key: key.to_string(),
            manipulator: man.name.clone(),
            joint,
            x: p.x,
            y: p.y,
            z: p.z,
        }
    };
    let mut out = vec![grid.nearest(&pts[0]).ok_or_else(|| outside(0))?];
    for (k, shell) in shells.iter().enumerate() {
        // The true joint must itself be inside the workspace.
        grid.nearest(&pts[k + 1]).ok_or_else(|| outside(k + 1))?;
        let x = out[k];
        let best = shell
            .offsets
            .iter()
            .map(|d| add(x, *d))
            .filter(|q| grid.contains(*q))
            .min_by(|a, b| {
                let da = (grid.world(*a) - pts[k + 1]).norm();
                let db = (grid.world(*b) - pts[k + 1]).norm();
                da.total_cmp(&db)
            })
            .ok_or_else(|| outside(k + 1))?;
        out.push(best);
    }
    Ok(out)
}

/// Whether attitude `d` of arm `k` at grid point `p` is clear.
pub(super) type AttitudeClear<'a> = dyn Fn(usize, Point, usize) -> bool + 'a;

/// One closed chain at a keyframe: its shells, true joint positions and attitude test.
pub(super) type ClosedKeyframe<'a> = (&'a [Shell], &'a [Vector3<f64>], &'a AttitudeClear<'a>);

/// The grid pose of the work-piece at a closed keyframe: among the grid points within one
/// cell of the body origin `at` (with the keyframe's orientation `nearest.orientation`), the
/// nearest pose whose closed chains snap to the grid (`snap_closed`) with every joint (tips
/// included) within one cell, clear poses first; when none does, the one with the smallest
/// worst deviation. Rounding the origin and
/// each grasp offset separately can leave a tip a cell from its grasp point, and the chain
/// then snaps up to two cells off; choosing the pose keeps it within a cell where the grid
/// allows. `nearest` (the rounded origin) when no candidate closes every chain.
pub(super) fn snap_keyframe_pose(
    ps: &PoseSet,
    grid: &Grid,
    obstacles: &Obstacles,
    at: Vector3<f64>,
    nearest: Pose,
    chains: &[ClosedKeyframe],
) -> Pose {
    let cheb = |v: Vector3<f64>| v.x.abs().max(v.y.abs()).max(v.z.abs());
    let mut at = at;
    if grid.ndim() == 2 {
        at.z = grid.origin.z;
    }
    let o = nearest.orientation;
    let mut best: Option<((bool, bool, f64, f64), Pose)> = None;
    for q in grid.around(&at, 1.0) {
        let w = Pose {
            point: q,
            orientation: o,
        };
        let mut worst: f64 = 0.0;
        let mut closes = true;
        for (gi, (shells, pts, clear)) in chains.iter().enumerate() {
            let tip = add(q, ps.grasp[o][gi]);
            let snapped = if grid.contains(tip) {
                snap_closed(grid, shells, *clear, pts, tip)
            } else {
                None
            };
            let Some(c) = snapped else {
                closes = false;
                break;
            };
            for (g, p) in c.iter().zip(pts.iter()).skip(1) {
                worst = worst.max(cheb(grid.world(*g) - p));
            }
        }
        if !closes {
            continue;
        }
        let key = (
            !ps.clear(w, obstacles),
            worst > grid.cell * (1.0 + 1e-9),
            (grid.world(q) - at).norm_squared(),
            worst,
        );
        if best.as_ref().is_none_or(|(b, _)| key < *b) {
            best = Some((key, w));
        }
    }
    best.map_or(nearest, |(_, w)| w)
}
