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
    /// The held work-piece, if the model has one.
    pub workpiece: Option<Workpiece>,
    /// Locus and attitude constraints (`<custom>` text entries `bfa_constraint_*`).
    pub constraints: Vec<Constraint>,
    /// Which pairs of arms MuJoCo lets collide.
    pub arm_contacts: ArmContacts,
}

impl Scene {
    /// Total number of arms over all manipulators.
    pub fn total_arms(&self) -> usize {
        self.manipulators.iter().map(|m| m.arms.len()).sum()
    }

    /// The index of arm `k` (0-based) of manipulator `mi` among all arms, manipulators in
    /// scene order (the index [`ArmContacts`] uses).
    pub fn arm_index(&self, mi: usize, k: usize) -> usize {
        self.manipulators[..mi]
            .iter()
            .map(|m| m.arms.len())
            .sum::<usize>()
            + k
    }
}

/// The pairs of arm geoms that MuJoCo's contact filter lets collide: `contype`/`conaffinity`
/// bits, `<contact><exclude>` body pairs and the parent-child filter (which drops the two
/// arms that meet at a joint). Arms are numbered over all manipulators in scene order
/// ([`Scene::arm_index`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ArmContacts {
    /// The pairs `(a, b)`, `a < b`, sorted.
    pub pairs: Vec<(usize, usize)>,
    /// The pairs `(arm, geom)` of an arm and a work-piece geom (index in
    /// [`Workpiece::geoms`]) that may collide, sorted.
    pub workpiece: Vec<(usize, usize)>,
}

impl ArmContacts {
    /// Every pair MuJoCo's defaults let collide (all bits set, no exclusions): any two arms
    /// except the two that meet at a joint.
    pub fn defaults(manipulators: &[Manipulator]) -> ArmContacts {
        let mut owner = Vec::new();
        for (mi, m) in manipulators.iter().enumerate() {
            owner.extend((0..m.arms.len()).map(|k| (mi, k)));
        }
        let mut pairs = Vec::new();
        for a in 0..owner.len() {
            for b in a + 1..owner.len() {
                let ((ma, ka), (mb, kb)) = (owner[a], owner[b]);
                if ma != mb || kb > ka + 1 {
                    pairs.push((a, b));
                }
            }
        }
        ArmContacts {
            pairs,
            workpiece: Vec::new(),
        }
    }

    /// Whether arms `a` and `b` (either order) may collide.
    pub fn may_touch(&self, a: usize, b: usize) -> bool {
        self.pairs.binary_search(&(a.min(b), a.max(b))).is_ok()
    }

    /// Whether arm `a` and work-piece geom `g` may collide.
    pub fn may_touch_workpiece(&self, a: usize, g: usize) -> bool {
        self.workpiece.binary_search(&(a, g)).is_ok()
    }
}

/// A geom of the work-piece, in the work-piece body's frame.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkpieceGeom {
    /// MJCF geom name.
    pub name: String,
    /// Its shape (as for obstacles).
    pub shape: Shape,
    /// Pose of the shape's frame in the work-piece body's frame.
    pub local: Isometry3<f64>,
}

impl Shape {
    /// The radius of its bounding sphere about its frame's origin (0 for a half-space).
    pub fn extent(&self) -> f64 {
        match *self {
            Shape::Box { half } => half.norm(),
            Shape::Sphere { radius } => radius,
            Shape::Capsule {
                radius,
                half_length,
            } => radius + half_length,
            Shape::Cylinder {
                radius,
                half_length,
            } => (radius * radius + half_length * half_length).sqrt(),
            Shape::HalfSpace => 0.0,
        }
    }
}

/// One grasp: a `connect` equality between a manipulator's tip and the work-piece.
#[derive(Debug, Clone, PartialEq)]
pub struct Grasp {
    /// Index of the manipulator in [`Scene::manipulators`].
    pub manipulator: usize,
    /// Name of the equality (or `equality#<id>`).
    pub equality: String,
    /// The grasp point in the work-piece body's frame.
    pub local: Vector3<f64>,
}

/// A held work-piece: a body with a free joint, held by `connect` grasps (point grasps with a
/// free wrist, the paper's model).
#[derive(Debug, Clone, PartialEq)]
pub struct Workpiece {
    /// Body name.
    pub body: String,
    /// Free joint name.
    pub joint: String,
    /// Address of the free joint's 7 coordinates (position, then quaternion w x y z) in qpos.
    pub qpos_adr: usize,
    /// Collidable geoms.
    pub geoms: Vec<WorkpieceGeom>,
    /// The grasps, in equality order, at most one per manipulator.
    pub grasps: Vec<Grasp>,
    /// World pose of the body at the `start` keyframe.
    pub start: Isometry3<f64>,
    /// World pose of the body at the `goal` keyframe.
    pub goal: Isometry3<f64>,
}

impl Workpiece {
    /// Farthest point of its geoms from the body's origin (bounding spheres).
    pub fn extent(&self) -> f64 {
        self.geoms
            .iter()
            .map(|g| g.local.translation.vector.norm() + g.shape.extent())
            .fold(0.0, f64::max)
    }
}

/// An axis-aligned region (planar regions span the plane's height).
pub type Region = Bounds;

impl Bounds {
    /// Whether `p` lies inside (bounds included; z ignored when `planar`).
    pub fn contains(&self, p: &Vector3<f64>, planar: bool) -> bool {
        let n = if planar { 2 } else { 3 };
        (0..n).all(|i| p[i] >= self.min[i] - 1e-12 && p[i] <= self.max[i] + 1e-12)
    }
}

/// A direction requirement of an arm constraint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DirectionRule {
    /// The arm is parallel to this unit axis (either way).
    Axis(Vector3<f64>),
    /// The arm points along this unit direction.
    Direction(Vector3<f64>),
}

/// What a work-piece constraint allows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OrientationRule {
    /// The start orientation only.
    Fixed,
    /// Spatial: no roll or pitch (rotation about the vertical only). Planar: always true.
    Level,
    /// Planar: rotation from the start orientation within `[lo, hi]` radians.
    Angle { lo: f64, hi: f64 },
}

/// A locus or attitude constraint (paper Fig. 7), applied by removing attitudes (or
/// work-piece poses) that break it, so plans obey it by construction.
#[derive(Debug, Clone, PartialEq)]
pub enum Constraint {
    /// While arm `arm` (1-based) of manipulator `manipulator` (index) has its own joint inside
    /// `when`, its upper end must lie in `end_in` and its direction must obey `direction`
    /// within `tolerance` radians.
    Arm {
        /// Label (the text entry's name).
        label: String,
        /// Manipulator index.
        manipulator: usize,
        /// Arm, 1-based.
        arm: usize,
        /// Where the constraint applies (the arm's lower joint); `None`: everywhere.
        when: Option<Region>,
        /// Locus of the arm's upper end.
        end_in: Option<Region>,
        /// Direction rule.
        direction: Option<DirectionRule>,
        /// Angular tolerance of the direction rule (radians).
        tolerance: f64,
    },
    /// While the work-piece's reference point is inside `when`, its orientation obeys `rule`.
    Workpiece {
        /// Label.
        label: String,
        /// Where it applies; `None`: everywhere.
        when: Option<Region>,
        /// The rule.
        rule: OrientationRule,
    },
}

impl Constraint {
    /// The label (name of the `<custom>` text entry).
    pub fn label(&self) -> &str {
        match self {
            Constraint::Arm { label, .. } | Constraint::Workpiece { label, .. } => label,
        }
    }

    /// For an arm constraint on (`manipulator`, `arm`): whether the attitude from `lower` to
    /// `upper` is allowed. Other constraints allow everything.
    pub fn allows_attitude(
        &self,
        manipulator: usize,
        arm: usize,
        lower: &Vector3<f64>,
        upper: &Vector3<f64>,
        planar: bool,
    ) -> bool {
        let Constraint::Arm {
            manipulator: m,
            arm: a,
            when,
            end_in,
            direction,
            tolerance,
            ..
        } = self
        else {
            return true;
        };
        if *m != manipulator || *a != arm {
            return true;
        }
        if let Some(w) = when
            && !w.contains(lower, planar)
        {
            return true;
        }
        if let Some(e) = end_in
            && !e.contains(upper, planar)
        {
            return false;
        }
        if let Some(rule) = direction {
            let d = upper - lower;
            let n = d.norm();
            if n == 0.0 {
                return false;
            }
            let cos = match rule {
                DirectionRule::Axis(u) => (d.dot(u) / n).abs(),
                DirectionRule::Direction(u) => d.dot(u) / n,
            };
            if cos < tolerance.cos() - 1e-12 {
                return false;
            }
        }
        true
    }
}
