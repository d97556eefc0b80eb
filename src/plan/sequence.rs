//! Independent manipulators one at a time, the others parked (DESIGN §9): the stage that keeps
//! the arms of different manipulators apart.
//!
//! BFA's verdict ([`super::single`]) looks at the obstacles only. When it finds a path for
//! every manipulator that holds nothing, this stage replaces their side-by-side walks by
//! phases: one manipulator moves from its start to its goal while every other one stands
//! still, at its goal keyframe when it has already moved and at its start keyframe when it has
//! not; their arms are obstacles of that phase (exact capsules at the keyframes, so the
//! clearance margin covers the moving arm's projection and interpolation as it does for any
//! obstacle). Each phase is an exact BFA problem with static obstacles. The orders are tried
//! in turn (all of them for up to three manipulators, else the given one and its reverse);
//! the first order whose every phase has a path is the plan.
//!
//! Honest outcomes: a plan from here has no contact between arms of different moving
//! manipulators; when no order works the verdict is "no arm-clear path found" (exit 4, the
//! reason names the manipulator that cannot move and the one parked in its way), never a
//! colliding plan, and never "no path" (the obstacles alone allow one). Not covered yet:
//! contacts within one manipulator (`self`) and between the holding group of a work-piece and
//! the independent manipulators (both move at once).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

use super::configs::Projections;
use super::single::{SingleInputs, Walks, plan_each};
use super::tables::{self, TableInputs};
use super::{PlanError, Progress};
use crate::clearance::Obstacles;
use crate::grid::{Grid, Point, Shell};
use crate::planfile::VerdictInfo;
use crate::scene::{Constraint, Manipulator, Obstacle, Scene, Shape};

/// What the parked stage reads.
pub(super) struct ParkedInputs<'a> {
    pub(super) scene: &'a Scene,
    pub(super) grid: &'a Grid,
    pub(super) shells: &'a [Vec<Shell>],
    pub(super) margin: f64,
    /// Manipulators holding the work-piece (they move together, not in phases).
    pub(super) held: &'a [usize],
    /// Memory limit (bytes).
    pub(super) limit: u64,
    /// The gap kept between the arms of the moving manipulator (`None`: they may touch).
    pub(super) arm_margin: Option<f64>,
}

/// The arms of `m` with joints at `pts` as obstacles (capsules along their segments).
fn parked_arms(m: &Manipulator, pts: &[Vector3<f64>]) -> Vec<Obstacle> {
    m.arms
        .iter()
        .enumerate()
        .map(|(k, a)| capsule(format!("{} (parked)", a.geom), pts[k], pts[k + 1], a.radius))
        .collect()
}

/// A capsule obstacle of `radius` from `lo` to `hi`.
fn capsule(name: String, lo: Vector3<f64>, hi: Vector3<f64>, radius: f64) -> Obstacle {
    let axis = hi - lo;
    let rot = UnitQuaternion::rotation_between(&Vector3::z(), &axis).unwrap_or_else(|| {
        // Antiparallel to z (or of zero length): a half turn about x.
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI)
    });
    Obstacle {
        name,
        shape: Shape::Capsule {
            radius,
            half_length: 0.5 * axis.norm(),
        },
        pose: Isometry3::from_parts(Translation3::from(0.5 * (lo + hi)), rot),
    }
}

/// The scene of one phase: manipulator `mi` alone, the obstacles and `parked` around it.
fn phase_scene(scene: &Scene, mi: usize, parked: Vec<Obstacle>) -> Scene {
    let mut s = scene.clone();
    s.manipulators = vec![scene.manipulators[mi].clone()];
    let first = scene.arm_index(mi, 0);
    let n = scene.manipulators[mi].arms.len();
    s.arm_contacts.pairs = (scene.arm_contacts.pairs.iter())
        .filter(|&&(a, b)| (first..first + n).contains(&a) && (first..first + n).contains(&b))
        .map(|&(a, b)| (a - first, b - first))
        .collect();
    s.obstacles.extend(parked);
    s.workpiece = None;
    s.arm_contacts.workpiece = Vec::new();
    s.constraints = scene
        .constraints
        .iter()
        .filter_map(|c| match c {
            Constraint::Arm { manipulator, .. } if *manipulator == mi => {
                let mut c = c.clone();
                if let Constraint::Arm { manipulator, .. } = &mut c {
                    *manipulator = 0;
                }
                Some(c)
            }
            _ => None,
        })
        .collect();
    s
}

/// A phase's outcome: the walk of the moving manipulator (or the reason it has none), and its
/// off-line and real-time seconds.
struct Phase {
    walk: Option<Vec<Vec<Point>>>,
    why: Option<VerdictInfo>,
    offline: f64,
    realtime: f64,
}

/// Plan manipulator `mi` with `parked` as obstacles.
fn phase(inp: &ParkedInputs, mi: usize, parked: Vec<Obstacle>) -> Result<Phase, PlanError> {
    let scene = phase_scene(inp.scene, mi, parked);
    let obstacles = Obstacles::new(&scene.obstacles);
    let shells = [inp.shells[mi].clone()];
    let tables = tables::build(
        &TableInputs {
            scene: &scene,
            grid: inp.grid,
            shells: &shells,
            obstacles: &obstacles,
            margin: inp.margin,
            held: &[],
        },
        &mut |_| {},
    );
    let w = plan_each(
        &SingleInputs {
            scene: &scene,
            grid: inp.grid,
            shells: &shells,
            tables: &tables,
            margin: inp.margin,
            held: &[],
            limit: inp.limit,
            arm_margin: inp.arm_margin,
            obstacles: &obstacles,
            // Its own: the phase scene numbers its one manipulator 0.
            fits: &Projections::default(),
        },
        &mut |_: Progress| {},
    )?;
    let mut walks = w.walks;
    Ok(Phase {
        walk: w.no_path.is_none().then(|| walks.remove(0)),
        why: w.no_path,
        offline: w.offline,
        realtime: w.realtime,
    })
}

/// The orders to try: every order for up to three manipulators (identity first), else the
/// given order and its reverse.
fn orders(movers: &[usize]) -> Vec<Vec<usize>> {
    if movers.len() > 3 {
        let rev: Vec<usize> = movers.iter().rev().copied().collect();
        return vec![movers.to_vec(), rev];
    }
    let mut out = Vec::new();
    let mut order = movers.to_vec();
    permute(&mut order, 0, &mut out);
    out
}

fn permute(v: &mut Vec<usize>, k: usize, out: &mut Vec<Vec<usize>>) {
    if k == v.len() {
        out.push(v.clone());
        return;
    }
    for i in k..v.len() {
        v[k..=i].rotate_right(1);
        permute(v, k + 1, out);
        v[k..=i].rotate_left(1);
    }
}

/// How the first order failed: which manipulator could not move, who was parked where.
struct Blocked {
    moving: usize,
    before: Vec<usize>,
    after: Vec<usize>,
    why: Option<VerdictInfo>,
}

/// Replace the side-by-side walks of the manipulators that hold nothing by phases with the
/// others parked, when there are two or more of them and every one has a path. On success
/// `walks` gets the phase walks and their offsets; when no order works, the "no arm-clear
/// path" verdict.
pub(super) fn plan_parked(inp: &ParkedInputs, walks: &mut Walks) -> Result<(), PlanError> {
    let movers: Vec<usize> = (0..inp.scene.manipulators.len())
        .filter(|mi| !inp.held.contains(mi))
        .collect();
    if movers.len() < 2 || walks.no_path.is_some() {
        return Ok(());
    }
    let mut first_failure: Option<Blocked> = None;
    'order: for order in orders(&movers) {
        let mut phase_walks = Vec::new();
        for (i, &mi) in order.iter().enumerate() {
            let mut parked = Vec::new();
            for (j, &other) in order.iter().enumerate() {
                let m = &inp.scene.manipulators[other];
                match j.cmp(&i) {
                    std::cmp::Ordering::Less => parked.extend(parked_arms(m, &m.goal)),
                    std::cmp::Ordering::Greater => parked.extend(parked_arms(m, &m.start)),
                    std::cmp::Ordering::Equal => {}
                }
            }
            let p = phase(inp, mi, parked)?;
            walks.offline += p.offline;
            walks.realtime += p.realtime;
            walks.figs[mi].offline_seconds += p.offline;
            walks.figs[mi].realtime_seconds += p.realtime;
            match p.walk {
                Some(w) => phase_walks.push((mi, w)),
                None => {
                    if first_failure.is_none() {
                        first_failure = Some(Blocked {
                            moving: mi,
                            before: order[..i].to_vec(),
                            after: order[i + 1..].to_vec(),
                            why: p.why,
                        });
                    }
                    continue 'order;
                }
            }
        }
        let mut offset = 0;
        for (mi, w) in phase_walks {
            walks.offsets[mi] = offset;
            offset += w.len();
            walks.figs[mi].steps = w.len();
            walks.walks[mi] = w;
        }
        return Ok(());
    }
    let b = first_failure.expect("an order failed");
    walks.no_path = Some(no_arm_clear_path(inp.scene, &b));
    Ok(())
}

/// The verdict when no order keeps the manipulators apart.
fn no_arm_clear_path(scene: &Scene, b: &Blocked) -> VerdictInfo {
    let names = |v: &[usize]| {
        v.iter()
            .map(|&i| format!("'{}'", scene.manipulators[i].name))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let mut parked = Vec::new();
    if !b.before.is_empty() {
        parked.push(format!("{} parked at the goal", names(&b.before)));
    }
    if !b.after.is_empty() {
        parked.push(format!("{} parked at the start", names(&b.after)));
    }
    let (why, level, point, reachable) = match &b.why {
        Some(VerdictInfo::NoPath {
            reason,
            level,
            point,
            reachable,
            ..
        }) => (reason.clone(), *level, *point, reachable.clone()),
        _ => (String::new(), None, None, Vec::new()),
    };
    let moving = &scene.manipulators[b.moving].name;
    VerdictInfo::NoPath {
        reason: format!(
            "no arm-clear path found: the obstacles alone allow a path, but moving the manipulators one at a time (every order tried), manipulator '{moving}' cannot get from its start to its goal with {} ({why}); `bfa plan --allow-arm-contacts` gives the plan that ignores contacts between arms",
            parked.join(" and ")
        ),
        manipulator: moving.clone(),
        level,
        point,
        reachable,
        arm_contact: true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_order_of_three_once_identity_first() {
        let o = orders(&[0, 1, 2]);
        assert_eq!(o.len(), 6);
        assert_eq!(o[0], vec![0, 1, 2]);
        let mut sorted = o.clone();
        sorted.sort();
        sorted.dedup();
        assert_eq!(sorted.len(), 6);
        assert_eq!(
            orders(&[3, 5, 7, 9]),
            vec![vec![3, 5, 7, 9], vec![9, 7, 5, 3]]
        );
    }

    #[test]
    fn a_parked_arm_is_a_capsule_along_its_segment() {
        for (lo, hi) in [
            (Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0)),
            (Vector3::new(1.0, 0.0, 0.0), Vector3::zeros()),
            (Vector3::zeros(), Vector3::new(0.0, 0.0, -1.0)),
        ] {
            let obstacles = Obstacles::new(&[capsule("a".into(), lo, hi, 0.1)]);
            let dir = (hi - lo).normalize();
            let side = if dir.z.abs() > 0.5 {
                Vector3::x()
            } else {
                Vector3::z()
            };
            let probe = |p: Vector3<f64>| {
                obstacles.shape_blocker(
                    &Shape::Sphere { radius: 0.01 },
                    &Isometry3::translation(p.x, p.y, p.z),
                    0.0,
                )
            };
            // Inside along the segment, clear beside and beyond its ends.
            assert_eq!(probe(lo + 0.5 * (hi - lo) + 0.05 * side), Some(0));
            assert_eq!(probe(hi - 0.01 * dir), Some(0));
            assert_eq!(probe(hi + 0.15 * side), None);
            assert_eq!(probe(hi + 0.15 * dir), None);
            assert_eq!(probe(lo - 0.15 * dir), None);
        }
    }
}
