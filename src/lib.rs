//! # bfa — backtrack-free path planning for cooperating manipulators
//!
//! Plans collision-free motions for serial manipulators among obstacles with the Backtrack
//! Free path planning Algorithm (Tamura et al.), replays plans in MuJoCo to classify every
//! contact, and records them for review in Rerun. See `ARCHITECTURE.md` for the module map.
//!
//! Entry points:
//! - [`mjcf::load`]: MJCF model -> [`scene::Scene`] (+ the compiled MuJoCo model).
//! - [`planner::solve`]: BFA for one manipulator on the discrete model (grid, shells, attitude
//!   tables from [`clearance`]), built on [`tower::Tower`].
//! - [`coop::solve`]: cooperative BFA (several manipulators holding one work-piece) on
//!   tip-rooted towers ([`tower::TipTower`]) and the product graph over work-piece poses.
//! - [`plan::plan`]: the whole planning run on a scene -> [`plan::PlanFile`] (versioned JSON).
//! - [`apart`]: the geometry that keeps the arms of a manipulator apart (DESIGN §9).
//! - [`harness::Probe`]: MuJoCo kinematics + collision at a configuration.
//!
//! - [`record::record`]: a plan and its report as a Rerun recording.
//! - [`check::run`]: the regression suite (`bfa check`) over the case files of `validation/`.
//!
//! Only [`mjcf`] and [`harness`] touch mujoco-rs types and only [`record`] touches rerun
//! types; the planner core sees [`scene`] only.

pub mod apart;
pub mod bench;
pub mod check;
pub mod clearance;
pub mod continuous;
pub mod coop;
pub mod grid;
pub mod harness;
pub mod mjcf;
pub mod plan;
pub mod planfile;
pub mod planner;
pub mod record;
pub mod scene;
pub mod tower;
pub mod verdict;
pub mod workpiece;

/// The hash map of the planner's searches and caches: foldhash's fast hasher, with a fixed
/// seed. Maps of this kind are only looked up (or their contents sorted before use), so
/// nothing that comes out depends on the hasher or its seed.
pub(crate) type FastMap<K, V> = std::collections::HashMap<K, V, foldhash::fast::FixedState>;

/// The hash set that goes with [`FastMap`].
pub(crate) type FastSet<K> = std::collections::HashSet<K, foldhash::fast::FixedState>;
