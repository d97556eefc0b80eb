//! Contact classes: who owns each geom (an arm, an obstacle, the work-piece) and which
//! class a contact between two owners is in (DESIGN §7).

use mujoco_rs::wrappers::mj_model::MjtObjBase;
use serde::{Deserialize, Serialize};

use super::fits::ValidateError;
use crate::mjcf::LoadedModel;

/// Contact classes, by the bodies a contact touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Class {
    /// An arm and a static obstacle.
    ArmObstacle,
    /// Two arms of one manipulator (not adjacent: MuJoCo filters parent-child pairs).
    #[serde(rename = "self")]
    SelfCollision,
    /// Arms of two different manipulators.
    InterManipulator,
    /// The work-piece and an obstacle.
    WorkpieceObstacle,
    /// The work-piece and an arm other than the tips holding it.
    WorkpieceArm,
}

impl Class {
    /// The name used in reports.
    pub fn name(self) -> &'static str {
        match self {
            Class::ArmObstacle => "arm-obstacle",
            Class::SelfCollision => "self",
            Class::InterManipulator => "inter-manipulator",
            Class::WorkpieceObstacle => "workpiece-obstacle",
            Class::WorkpieceArm => "workpiece-arm",
        }
    }
}

/// Who a geom belongs to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum Owner {
    Obstacle(usize),
    Arm {
        man: usize,
        arm: usize,
    },
    /// A geom of the held work-piece.
    Workpiece,
    Other,
}

/// The geoms of a model by owner.
pub(super) struct Geoms {
    /// Geom id -> owner.
    pub(super) owner: Vec<Owner>,
    /// (manipulator, arm) pairs that hold the work-piece (the last arm of each grasping
    /// manipulator): their contacts with it are the grasp, not events.
    pub(super) holding: Vec<(usize, usize)>,
    /// Geom ids of the work-piece.
    pub(super) workpiece_geom: Vec<usize>,
    /// (manipulator, arm) -> geom id
    pub(super) arm_geom: Vec<Vec<usize>>,
    /// obstacle index -> geom id
    pub(super) obstacle_geom: Vec<usize>,
}

/// Who owns each geom of `model` (the names come from the loader). An arm, obstacle or
/// work-piece geom that is not found by its name is an error (the loader names all of them;
/// a model built otherwise may not).
pub(super) fn geoms(model: &LoadedModel) -> Result<Geoms, ValidateError> {
    let m = &model.mj;
    let ngeom = m.ffi().ngeom as usize;
    let mut owner = vec![Owner::Other; ngeom];
    let id = |n: &str| m.name_to_id(MjtObjBase::mjOBJ_GEOM, n);
    // `name_to_id` returns ids of the model's geoms, so every `owner[g]` below is in range
    // (the `geom#<id>` fallback is checked).
    let missing = |what: &'static str, name: &str| ValidateError::NotInModel {
        what,
        name: name.to_string(),
    };
    let mut arm_geom = Vec::new();
    for (mi, man) in model.scene.manipulators.iter().enumerate() {
        let mut row = Vec::new();
        for (k, a) in man.arms.iter().enumerate() {
            let g = id(&a.geom).ok_or_else(|| missing("arm geom", &a.geom))?;
            owner[g] = Owner::Arm { man: mi, arm: k };
            row.push(g);
        }
        arm_geom.push(row);
    }
    let mut obstacle_geom = Vec::new();
    for (oi, o) in model.scene.obstacles.iter().enumerate() {
        // Unnamed obstacles are called geom#<id> by the loader.
        let g = id(&o.name)
            .or_else(|| o.name.strip_prefix("geom#").and_then(|s| s.parse().ok()))
            .filter(|&g| g < ngeom)
            .ok_or_else(|| missing("obstacle geom", &o.name))?;
        owner[g] = Owner::Obstacle(oi);
        obstacle_geom.push(g);
    }
    let mut holding = Vec::new();
    let mut workpiece_geom = Vec::new();
    if let Some(wp) = &model.scene.workpiece {
        for geom in &wp.geoms {
            let g = id(&geom.name).ok_or_else(|| missing("work-piece geom", &geom.name))?;
            owner[g] = Owner::Workpiece;
            workpiece_geom.push(g);
        }
        for gr in &wp.grasps {
            // The loader's grasps name manipulators of the scene, each with at least one
            // arm; a grasp that does not is skipped rather than indexed.
            if let Some(arms) = model
                .scene
                .manipulators
                .get(gr.manipulator)
                .map(|m| m.arms.len())
                && arms > 0
            {
                holding.push((gr.manipulator, arms - 1));
            }
        }
    }
    Ok(Geoms {
        owner,
        holding,
        workpiece_geom,
        arm_geom,
        obstacle_geom,
    })
}

/// The class of a contact between geoms of owners `a` and `b`, if it is one to report
/// (a holding tip against the work-piece is the grasp, not a contact).
pub(super) fn classify(g: &Geoms, a: Owner, b: Owner) -> Option<Class> {
    use Owner::*;
    match (a, b) {
        (Arm { .. }, Obstacle(_)) | (Obstacle(_), Arm { .. }) => Some(Class::ArmObstacle),
        (Workpiece, Obstacle(_)) | (Obstacle(_), Workpiece) => Some(Class::WorkpieceObstacle),
        (Workpiece, Arm { man, arm }) | (Arm { man, arm }, Workpiece) => {
            (!g.holding.contains(&(man, arm))).then_some(Class::WorkpieceArm)
        }
        (Arm { man: m1, .. }, Arm { man: m2, .. }) if m1 == m2 => Some(Class::SelfCollision),
        (Arm { .. }, Arm { .. }) => Some(Class::InterManipulator),
        _ => None,
    }
}
