//! Contact classes: who owns each geom (an arm, an obstacle, the work-piece) and which
//! class a contact between two owners is in (DESIGN §7).

use mujoco_rs::wrappers::mj_model::MjtObjBase;
use serde::{Deserialize, Serialize};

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

/// Who owns each geom of `model` (the names come from the loader).
pub(super) fn geoms(model: &LoadedModel) -> Geoms {
    let m = &model.mj;
    let ngeom = m.ffi().ngeom as usize;
    let mut owner = vec![Owner::Other; ngeom];
    let id = |n: &str| m.name_to_id(MjtObjBase::mjOBJ_GEOM, n);
    let mut arm_geom = Vec::new();
    for (mi, man) in model.scene.manipulators.iter().enumerate() {
        let mut row = Vec::new();
        for (k, a) in man.arms.iter().enumerate() {
            let g = id(&a.geom).expect("arm geoms are named by the loader");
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
            .expect("obstacle geom exists");
        owner[g] = Owner::Obstacle(oi);
        obstacle_geom.push(g);
    }
    let mut holding = Vec::new();
    let mut workpiece_geom = Vec::new();
    if let Some(wp) = &model.scene.workpiece {
        for geom in &wp.geoms {
            let g = id(&geom.name).expect("work-piece geoms are named by the loader");
            owner[g] = Owner::Workpiece;
            workpiece_geom.push(g);
        }
        for gr in &wp.grasps {
            let arms = model.scene.manipulators[gr.manipulator].arms.len();
            holding.push((gr.manipulator, arms - 1));
        }
    }
    Geoms {
        owner,
        holding,
        workpiece_geom,
        arm_geom,
        obstacle_geom,
    }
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
