//! The BFA tower of component graphs (DESIGN §3) for one manipulator with a fixed base.
//!
//! Level `N` has one node per grid point (where the top arm's end may be), edges between
//! adjacent points. Level `k-1` is built from level `k` with arm `k`:
//! 1. the *members* of grid point `X` are the level-`k` nodes `u` at `X + d`, `d` in the shell
//!    of arm `k`, with attitude `(X, pos u)` clear;
//! 2. the local graph on the members of `X` joins `u` and `v` when `u`-`v` is a level-`k` edge;
//! 3. every connected component `C` of it is one level-`(k-1)` node `(X, C)` (the paper's
//!    feasible attitude set, several components at one `X` being its "copies of X");
//! 4. `(X1, C1)` and `(X2, C2)` at adjacent points are joined when some `u` in `C1` and `v` in
//!    `C2` are the same node or joined at level `k` (the paper's connecting point pair).
//!
//! A configuration maps to one node per level, top-down; a path exists iff start and goal map
//! to the same level-0 node at the base. Level 0 is built at the base point only.
//!
//! Entry points: [`Tower::build`], [`Tower::map_config`], [`Tower::follow`]; for the
//! cooperative planner the tip-rooted [`TipTower::build`], [`TipTower::map_config`],
//! [`TipTower::follow`]. Errors: [`BuildError`], [`MapError`].
//!
//! | module | concern |
//! |---|---|
//! | `level` | level data ([`Level`], [`ArmSpace`]), first levels, config checks ([`MapError`]) |
//! | `within` | where a joint can be: joint sets, reach discs, bitsets; a level's candidates |
//! | `stack` | the start checks and level loop of both towers ([`BuildError`]) |
//! | `bulk` | the bulk build of one level, cut to what the start reaches (`build_reachable`) |
//! | `components` | steps 1-3 at one point: members, local components (union-find, patterns) |
//! | `pairs` | step 4: edges between the components of adjacent points, and a level's edge blocks |
//! | `follow` | the real-time part: the walk of one level from the walk of the level below |
//! | `apart` | the same, keeping the new arm apart from the arms already placed (DESIGN §9) |
//! | `joint` | where that gives up: every level still to place searched at once, exhaustive within a budget |
//! | `base` | the base-rooted [`Tower`] |
//! | `ranged` | the tower inside the joint ranges: nodes keyed by (point, attitude) at limited joints ([`ranged::build`]) |
//! | `tip` | the tip-rooted [`TipTower`] (DESIGN §4) |

mod apart;
mod base;
mod bulk;
mod components;
mod follow;
mod joint;
mod level;
mod members;
#[cfg(test)]
mod oracle_apart;
#[cfg(test)]
mod oracle_ranged;
mod pairs;
pub mod ranged;
mod stack;
#[cfg(test)]
pub(crate) mod testkit;
mod tip;
mod within;

pub use apart::{ApartTest, BACKTRACKS, Budgets, LevelTest, Placed, STEP, Stuck, StuckLevel};
pub(crate) use apart::{Search, search};
pub use base::{StuckArm, Tower};
pub use joint::{JOINT_BUDGET, JOINT_LEVELS};
pub use level::{ArmSpace, Level, MapError, check_config};
pub use stack::BuildError;
pub use tip::TipTower;

/// "No node", "no slot", "no label": the sentinel of the tower's index tables.
const NONE: u32 = u32::MAX;
