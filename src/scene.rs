//! The planning scene: manipulators, arms, obstacles and keyframes, in plain geometry.
//!
//! This is what the MJCF loader ([`crate::mjcf`]) produces and what the planner consumes.
//! It holds no MuJoCo or Rerun types: the planner core depends on geometry and the grid only.
//! Everything is in world coordinates, metres, radians.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// Whether the chains move in a plane (hinge joints about world z) or in space (ball joints).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Dim {
    /// Planar chains: every hinge axis is parallel to world z and every base lies at height `z`.
    /// The grid is two-dimensional, in the plane at that height.
    Planar {
        /// Height of the plane the chains move in.
        z: f64,
    },
    /// Spatial chains with ball joints; the grid is three-dimensional.
    Spatial,
}

impl Dim {
    /// Number of grid dimensions (2 or 3).
    pub fn grid_dims(self) -> usize {
        match self {
            Dim::Planar { .. } => 2,
            Dim::Spatial => 3,
        }
    }
}

/// The joint type shared by every joint of a manipulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointKind {
    /// Hinge about world z (planar chains). `sign` is +1 when the joint axis points along +z
    /// in the world, -1 when it points along -z.
    Hinge { sign: f64 },
    /// Ball joint (spatial chains): four quaternion coordinates in qpos.
    Ball,
}

/// One arm (link) of a manipulator: a capsule from its joint to the next joint (or the tip).
#[derive(Debug, Clone, PartialEq)]
pub struct Arm {
    /// Name of the MJCF body that carries this arm.
    pub body: String,
    /// Name of the arm's joint (at the body's origin).
    pub joint: String,
    /// Name of the arm's capsule geom.
    pub geom: String,
    /// Exact length: joint to next joint (or tip site).
    pub length: f64,
    /// Capsule radius.
    pub radius: f64,
    /// Address of the joint's first coordinate in MuJoCo's qpos.
    pub qpos_adr: usize,
    /// The joint's coordinate at the model's reference configuration (qpos0): the hinge angle,
    /// or the identity quaternion for a ball joint.
    pub qpos0: Vec<f64>,
    /// The arm vector (joint to next joint) in the arm body's own frame.
    pub local_vector: Vector3<f64>,
    /// Orientation of the arm body relative to its parent body (MJCF `quat`/`euler` of the body).
    pub body_quat: UnitQuaternion<f64>,
    /// Joint axis in the arm body's frame (hinges; unused for ball joints).
    pub axis: Vector3<f64>,
    /// Joint range `[lo, hi]` when the joint is limited (radians for hinges, the maximum
    /// rotation angle in `hi` for ball joints).
    pub range: Option<[f64; 2]>,
}

/// A serial manipulator with a fixed base.
#[derive(Debug, Clone, PartialEq)]
pub struct Manipulator {
    /// Name: the outermost body of its tree (a fixed base body, or the first arm body).
    pub name: String,
    /// Joint type of all its joints.
    pub kind: JointKind,
    /// Position of the first joint (fixed).
    pub base: Vector3<f64>,
    /// World orientation of the first arm body's parent (identity when it hangs from the world).
    pub base_parent_quat: UnitQuaternion<f64>,
    /// Arms from the base (index 0) to the top.
    pub arms: Vec<Arm>,
    /// Name of the tip site at the end of the top arm.
    pub tip_site: String,
    /// Joint positions at the `start` keyframe: `arms.len() + 1` points, base first, tip last.
    pub start: Vec<Vector3<f64>>,
    /// Joint positions at the `goal` keyframe, like `start`.
    pub goal: Vec<Vector3<f64>>,
    /// World orientation of every arm body at the `start` keyframe (used to continue ball
    /// joint orientations smoothly along a plan).
    pub start_body_quats: Vec<UnitQuaternion<f64>>,
}

impl Manipulator {
    /// The shortest arm length.
    pub fn shortest_arm(&self) -> f64 {
        self.arms
            .iter()
            .map(|a| a.length)
            .fold(f64::INFINITY, f64::min)
    }
}

/// Shape of an obstacle, in its own frame (centred at the origin; capsules and cylinders
/// along their local z axis, as in MuJoCo).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// Box with half extents.
    Box { half: Vector3<f64> },
    /// Sphere.
    Sphere { radius: f64 },
    /// Capsule along local z.
    Capsule { radius: f64, half_length: f64 },
    /// Cylinder along local z.
    Cylinder { radius: f64, half_length: f64 },
    /// MuJoCo plane: the half-space below the frame's x-y plane (local z <= 0).
    HalfSpace,
}

/// A static obstacle: a collidable geom that does not move.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// MJCF geom name (or `geom#<id>` when unnamed).
    pub name: String,
    /// Its shape.
    pub shape: Shape,
    /// World pose of the shape's frame.
    pub pose: Isometry3<f64>,
}

/// Axis-aligned workspace bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower corner.
    pub min: Vector3<f64>,
    /// Upper corner.
    pub max: Vector3<f64>,
}

/// Planner settings read from the model's `<custom>` section (command-line flags override them).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ModelSettings {
    /// `bfa_cell`: grid cell size in metres.
    pub cell: Option<f64>,
    /// `bfa_bounds`: workspace bounds.
    pub bounds: Option<Bounds>,
}

/// Everything the planner needs to know about a model.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The MJCF model name (`<mujoco model=...>`).
    pub model_name: String,
    /// sha256 of the MJCF file's bytes (hex).
    pub model_sha256: String,
    /// Planar or spatial.
    pub dim: Dim,
    /// The manipulators, in MJCF order.
    pub manipulators: Vec<Manipulator>,
    /// The static obstacles, in MJCF order.
    pub obstacles: Vec<Obstacle>,
    /// Settings from `<custom>`.
    pub settings: ModelSettings,
    /// Size of MuJoCo's qpos vector.
    pub nq: usize,
    /// MuJoCo qpos at the `start` keyframe.
    pub start_qpos: Vec<f64>,
    /// MuJoCo qpos at the `goal` keyframe.
    pub goal_qpos: Vec<f64>,
    /// Names of all joints in qpos order (a plan records them so it cannot be replayed on
    /// another model by mistake).
    pub joint_names: Vec<String>,
}

impl Scene {
    /// Total number of arms over all manipulators.
    pub fn total_arms(&self) -> usize {
        self.manipulators.iter().map(|m| m.arms.len()).sum()
    }
}
