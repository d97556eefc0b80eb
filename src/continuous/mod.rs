//! From grid configurations to the real, continuous arm (DESIGN §5).
//!
//! [`project`] turns the joint points of a grid configuration, whose arm lengths are only
//! approximately right, into exact-length joint positions that stay as close as possible to
//! the grid points: a damped Gauss-Newton (Levenberg-Marquardt) least-squares fit over the arm
//! directions of the whole chain, base fixed. Fitting the whole chain at once spreads the
//! length errors instead of pushing them up the chain, so they do not accumulate along long
//! chains. The sum of squares still lets one joint take most of a run's error: a straight run
//! of arms whose grid offsets are all too long (a diagonal run of 4-cell arms is 0.24 cells
//! too long per arm) is shortened mostly at its end. Where some joint ends up more than half a
//! cell off in some coordinate (the grid's Chebyshev metric), the fit is repeated inside a box
//! around the grid points (least squares plus a stiff penalty on every coordinate outside the
//! box), which shares the shortening out along the run; the box widens only where no chain
//! near the fit meets it. Closed chains ([`project_closed`], [`project_held`]) use the same
//! fit with the tip pinned. [`QposTracker`] then turns positions into MuJoCo qpos: hinge
//! angles (unwrapped against the previous step) or ball-joint quaternions (orientations
//! carried from step to step by the minimal rotation, so they change smoothly).
//!
//! Entry points, by room:
//! - `projection`: [`project`], [`project_closed`], [`close_chain`] (grid points to exact
//!   lengths; the fit and its box).
//! - `held`: [`project_held`] with [`HeldChain`], [`PoseFreedom`], [`HeldFit`] (the closed
//!   chains of one step together with the work-piece's pose).
//! - `qpos`: [`QposTracker`], [`interpolate_qpos`], [`forward`], [`free_joint_pose`]
//!   (positions to MuJoCo qpos and back).
//! - `reach`: [`reach`] (a chain closed onto a point in joint space, by the least joint
//!   change: the shortening's held motions).

mod held;
mod projection;
mod qpos;
mod reach;

pub use held::{HeldChain, HeldFit, PoseFreedom, project_held};
pub use projection::{close_chain, project, project_closed};
pub use qpos::{
    ChainTravel, HingeRanges, QposTracker, arm_speeds, arm_travel, forward, free_joint_pose,
    interpolate_qpos, joint_turn, quat_at, range_measure, straight_at_rest, travel_fraction,
    workpiece_travel,
};
pub use reach::reach;
