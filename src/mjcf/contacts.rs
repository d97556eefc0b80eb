//! Which arm pairs may collide, read from the compiled model the way MuJoCo's collision
//! filter decides it (`mj_collision`'s body and geom filters): the two geoms' bodies are not
//! welded together, not parent and child (unless the model disables that filter), not an
//! `<exclude>` pair, and `contype`/`conaffinity` match one way or the other.

use mujoco_rs::prelude::*;
use mujoco_rs::wrappers::mj_model::MjtObjBase;

use crate::scene::{ArmContacts, Manipulator, Workpiece};

/// MuJoCo's `mjDSBL_FILTERPARENT` bit of `opt.disableflags`.
const DISABLE_FILTERPARENT: i32 = 1 << 10;

/// The arm pairs of `manipulators` (arm geoms named by the loader) that MuJoCo lets collide,
/// and the pairs of an arm and a geom of `workpiece`.
pub(super) fn arm_contacts(
    m: &MjModel,
    manipulators: &[Manipulator],
    workpiece: Option<&Workpiece>,
) -> ArmContacts {
    let geoms: Vec<Option<usize>> = manipulators
        .iter()
        .flat_map(|man| man.arms.iter())
        .map(|a| m.name_to_id(MjtObjBase::mjOBJ_GEOM, &a.geom))
        .collect();
    let filter_parent = m.ffi().opt.disableflags & DISABLE_FILTERPARENT == 0;
    let weld = |b: usize| m.body_weldid()[b] as usize;
    let parent_weld = |b: usize| weld(m.body_parentid()[weld(b)] as usize);
    let excluded = |b1: usize, b2: usize| {
        m.exclude_signature().iter().any(|&s| {
            let s = s as usize;
            s == (b1 << 16) + b2 || s == (b2 << 16) + b1
        })
    };
    let collide = |g1: usize, g2: usize| {
        let (b1, b2) = (m.geom_bodyid()[g1] as usize, m.geom_bodyid()[g2] as usize);
        let (w1, w2) = (weld(b1), weld(b2));
        if w1 == w2 {
            return false;
        }
        if filter_parent && w1 != 0 && w2 != 0 && (w1 == parent_weld(b2) || w2 == parent_weld(b1)) {
            return false;
        }
        if excluded(b1, b2) {
            return false;
        }
        let (t1, a1) = (m.geom_contype()[g1], m.geom_conaffinity()[g1]);
        let (t2, a2) = (m.geom_contype()[g2], m.geom_conaffinity()[g2]);
        t1 & a2 != 0 || t2 & a1 != 0
    };
    let mut pairs = Vec::new();
    for a in 0..geoms.len() {
        for b in a + 1..geoms.len() {
            if let (Some(g1), Some(g2)) = (geoms[a], geoms[b])
                && collide(g1, g2)
            {
                pairs.push((a, b));
            }
        }
    }
    let wp_geoms: Vec<Option<usize>> = workpiece
        .map(|w| w.geoms.iter())
        .into_iter()
        .flatten()
        .map(|g| m.name_to_id(MjtObjBase::mjOBJ_GEOM, &g.name))
        .collect();
    let mut workpiece = Vec::new();
    for (a, g1) in geoms.iter().enumerate() {
        for (g, g2) in wp_geoms.iter().enumerate() {
            if let (Some(g1), Some(g2)) = (g1, g2)
                && collide(*g1, *g2)
            {
                workpiece.push((a, g));
            }
        }
    }
    ArmContacts { pairs, workpiece }
}
