//! The per-manipulator stage: BFA ([`crate::planner`]) for every manipulator that does not
//! hold the work-piece, each on its own (collisions between arms are the harness's to
//! report, as in the paper).

use super::apart::{self, SelfInputs, debug};
use super::configs::Projections;
use super::keyframes::snap;
use super::reasons::{no_path_info, with_reason};
use super::tables::Tables;
use super::{PlanError, Progress};
use crate::clearance::Obstacles;
use crate::continuous::HingeRanges;
use crate::grid::{Grid, Point, Shell};
use crate::planfile::{ManipulatorFigures, VerdictInfo};
use crate::planner::{Verdict, solve_following, solve_ranged};
use crate::scene::Scene;
use crate::tower::ranged::Bends;

/// What the planning stages found, per manipulator (in scene order) and in total.
pub(super) struct Walks {
    /// Every manipulator's walk: per step, its joints' grid points (empty without a path,
    /// and for held manipulators until the cooperative stage fills it).
    pub(super) walks: Vec<Vec<Vec<Point>>>,
    /// The step at which every manipulator's walk begins (all 0 when they move side by
    /// side; phases when they move one at a time, [`super::sequence`]). Before it a
    /// manipulator holds its start, after its walk its goal.
    pub(super) offsets: Vec<usize>,
    /// Every manipulator's figures.
    pub(super) figs: Vec<ManipulatorFigures>,
    /// Largest tower held at once (bytes).
    pub(super) tower_bytes: usize,
    /// Off-line seconds so far (clearance included).
    pub(super) offline: f64,
    /// Real-time seconds so far.
    pub(super) realtime: f64,
    /// The first no-path verdict, if any.
    pub(super) no_path: Option<VerdictInfo>,
}

/// What the per-manipulator stage reads.
pub(super) struct SingleInputs<'a> {
    pub(super) scene: &'a Scene,
    pub(super) grid: &'a Grid,
    pub(super) shells: &'a [Vec<Shell>],
    pub(super) tables: &'a Tables,
    pub(super) margin: f64,
    /// Manipulators holding the work-piece (planned by the cooperative stage).
    pub(super) held: &'a [usize],
    /// Memory limit (bytes); the towers get what the tables leave.
    pub(super) limit: u64,
    /// The gap kept between the arms of each manipulator (metres), or `None` to let them
    /// touch (`--allow-arm-contacts`).
    pub(super) arm_margin: Option<f64>,
    /// The obstacles of `scene` (the arm-apart following checks its continuous plans).
    pub(super) obstacles: &'a Obstacles,
    /// The exact chains fitted so far.
    pub(super) fits: &'a Projections,
}

/// Plan every manipulator that does not hold the work-piece. Progress counts tower levels
/// over all manipulators.
pub(super) fn plan_each(
    inp: &SingleInputs,
    progress: &mut dyn FnMut(Progress),
) -> Result<Walks, PlanError> {
    let (scene, grid, tables) = (inp.scene, inp.grid, inp.tables);
    let total_arms = scene.total_arms();
    let mut out = Walks {
        walks: Vec::new(),
        offsets: vec![0; scene.manipulators.len()],
        figs: Vec::new(),
        tower_bytes: 0,
        offline: tables.seconds,
        realtime: 0.0,
        no_path: None,
    };
    let mut levels_done = 0;
    for (mi, m) in scene.manipulators.iter().enumerate() {
        if inp.held.contains(&mi) {
            out.walks.push(Vec::new());
            out.figs.push(ManipulatorFigures {
                name: m.name.clone(),
                ..ManipulatorFigures::default()
            });
            continue;
        }
        let start = snap(grid, &inp.shells[mi], &m.start, "start", m)?;
        let goal = snap(grid, &inp.shells[mi], &m.goal, "goal", m)?;
        let arms = tables.arms(&inp.shells[mi], mi);
        let base_done = levels_done;
        let budget = inp.limit.saturating_sub(tables.bytes as u64);
        let self_inputs = inp.arm_margin.map(|arm_margin| SelfInputs {
            scene,
            mi,
            grid,
            margin: inp.margin,
            arm_margin,
            obstacles: inp.obstacles,
            fits: inp.fits,
        });
        let follow = |t: &crate::tower::Tower, s: &[u32], g: &[u32]| match &self_inputs {
            Some(si) => apart::follow(si, t, s, g),
            None => Ok(t.follow(s, g)),
        };
        let progress = |l| {
            progress(Progress::Tower {
                done: base_done + l,
                total: total_arms,
            })
        };
        let (mut verdict, mut f) =
            solve_following(grid, arms, &start, &goal, budget, progress, follow)
                .map_err(|e| PlanError::tower(m.name.clone(), e))?;
        // The following keeps hinges inside their ranges, but on the tower over points it may
        // find no way where one exists, or none exists: the tower inside the ranges decides
        // (not under --allow-arm-contacts, which plans over the obstacles alone).
        let mut outgrew = None;
        if verdict.is_err()
            && let Some(bends) = self_inputs
                .as_ref()
                .and_then(|_| bends(m, &inp.shells[mi], mi, tables))
        {
            let arms = tables.arms(&inp.shells[mi], mi);
            // Components can multiply level by level inside ranges (fig6 at +-150 degrees: by
            // about 1.6 per level), so the fallback gets a bounded share of the memory.
            let cap = (RANGED_FACTOR * f.tower_bytes as u64).max(RANGED_FLOOR);
            match solve_ranged(grid, arms, &bends, (&start, &goal), budget.min(cap), follow) {
                Ok((v, rf)) => {
                    f.offline_seconds += rf.offline_seconds;
                    f.realtime_seconds += rf.realtime_seconds;
                    f.tower_bytes = f.tower_bytes.max(rf.tower_bytes);
                    if v.is_ok() {
                        verdict = v;
                    }
                }
                // Past the memory left: the refusal stands (it never claims "no path").
                Err(e) => outgrew = Some(budget.min(cap)).inspect(|_| debug(|| e.to_string())),
            }
        }
        levels_done += m.arms.len();
        out.offline += f.offline_seconds;
        out.realtime += f.realtime_seconds;
        out.tower_bytes = out.tower_bytes.max(f.tower_bytes);
        let mut mf = ManipulatorFigures {
            name: m.name.clone(),
            steps: 0,
            nodes_per_level: f.nodes_per_level,
            edges_per_level: f.edges_per_level,
            offline_seconds: f.offline_seconds,
            realtime_seconds: f.realtime_seconds,
        };
        let verdict = match verdict {
            Ok(v) => v,
            Err(why) => {
                let si = self_inputs
                    .as_ref()
                    .expect("only the arm-apart following refuses");
                if out.no_path.is_none() {
                    out.no_path = Some(outgrew_note(apart::refused_info(si, &why), outgrew));
                }
                out.walks.push(Vec::new());
                out.figs.push(mf);
                continue;
            }
        };
        match verdict {
            Verdict::Path(p) => {
                mf.steps = p.len();
                out.walks.push(p);
            }
            Verdict::NoPath(reason) if out.no_path.is_none() => {
                out.no_path = Some(no_path_info(&reason, m, grid, inp.margin));
                out.walks.push(Vec::new());
            }
            Verdict::NoPath(_) => out.walks.push(Vec::new()),
        }
        out.figs.push(mf);
    }
    Ok(out)
}

/// The tower inside the ranges may take this many times the bytes of the tower over points...
pub(super) const RANGED_FACTOR: u64 = 16;
/// ... and at least this many bytes (within the memory limit).
pub(super) const RANGED_FLOOR: u64 = 64 << 20;

/// The joint ranges of manipulator `mi` as the grid sees them (`None` unless it has a limited
/// joint and is planar, or spatial and straight at rest: [`HingeRanges::new`]): the bend test
/// of the arm-apart following ([`HingeRanges::allows`], unshrunk) on every pair of shell
/// offsets.
pub(super) fn bends(
    m: &crate::scene::Manipulator,
    shells: &[Shell],
    mi: usize,
    tables: &Tables,
) -> Option<Bends> {
    let r = HingeRanges::new(m)?;
    let v = |d: Point| nalgebra::Vector3::new(d[0] as f64, d[1] as f64, d[2] as f64);
    Some(Bends::new(
        &tables.arms(shells, mi),
        |k| r.limited(k),
        |k, below, d| r.allows(k, below.map(v).as_ref(), &v(d), 0.0),
    ))
}

/// An exit-4 verdict whose exact search inside the joint ranges did not fit its memory share
/// (`Some(bytes)`), said as such: it would have decided. `None`: `info` as it is.
pub(super) fn outgrew_note(info: VerdictInfo, outgrew: Option<u64>) -> VerdictInfo {
    let Some(bytes) = outgrew else { return info };
    with_reason(info, |reason| {
        format!(
            "{reason}; the exact search inside the joint ranges (the tower over points and attitudes at limited joints) did not fit its share of the memory ({:.0} MiB, at most 16 times the tower over points and within --max-memory), so it did not decide",
            bytes as f64 / (1u64 << 20) as f64
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An exit-4 reason whose exact search did not fit says so, with the share in MiB, and
    /// keeps everything else; a path is left alone.
    #[test]
    fn a_refusal_whose_exact_search_outgrew_its_share_says_so() {
        let info = VerdictInfo::NoPath {
            reason: "no arm-clear path found: arm 2".into(),
            manipulator: "m".into(),
            level: Some(2),
            point: None,
            reachable: Vec::new(),
            arm_contact: true,
        };
        let VerdictInfo::NoPath {
            reason,
            manipulator,
            level,
            arm_contact,
            ..
        } = outgrew_note(info, Some(64 << 20))
        else {
            panic!("still a no-path verdict");
        };
        assert!(reason.starts_with(
            "no arm-clear path found: arm 2; the exact search inside the joint ranges"
        ));
        assert!(reason.contains("(64 MiB,"), "{reason}");
        assert_eq!(
            (manipulator.as_str(), level, arm_contact),
            ("m", Some(2), true)
        );
        assert_eq!(outgrew_note(VerdictInfo::Path, Some(1)), VerdictInfo::Path);
    }
}
