//! Exact joint positions to MuJoCo qpos and back: [`QposTracker`] (hinge angles unwrapped
//! step to step, ball-joint quaternions carried by the minimal rotation, limited ones as a
//! swing after the start's twist), [`interpolate_qpos`]
//! between two configurations, and [`forward`] kinematics without MuJoCo.

use nalgebra::{UnitQuaternion, Vector3};

use crate::scene::{JointKind, Manipulator, Workpiece};

/// Turns exact joint positions of one manipulator into its qpos coordinates, step by step.
pub struct QposTracker<'a> {
    man: &'a Manipulator,
    /// Previous hinge angles (planar) or world orientations of the arm bodies (spatial).
    prev_angles: Vec<f64>,
    prev_quats: Vec<UnitQuaternion<f64>>,
    prev_dirs: Vec<Vector3<f64>>,
    rest_angles: Vec<f64>,
    /// Per arm: the start keyframe's twist it keeps (a limited ball joint of a chain straight
    /// at rest, see [`HingeRanges`]), else `None`: carried by the minimal rotation from the
    /// previous step.
    swing: Vec<Option<UnitQuaternion<f64>>>,
}

impl<'a> QposTracker<'a> {
    /// Start from the manipulator's `start` keyframe: `start_qpos` is the model's full qpos at
    /// that keyframe.
    pub fn new(man: &'a Manipulator, start_qpos: &[f64]) -> Self {
        let n = man.arms.len();
        let rest_angles = rest_angles(man);
        let prev_angles = man.arms.iter().map(|a| start_qpos[a.qpos_adr]).collect();
        let prev_dirs = (0..n)
            .map(|k| (man.start[k + 1] - man.start[k]).normalize())
            .collect();
        let ball_ranges = man.kind == JointKind::Ball && HingeRanges::new(man).is_some();
        QposTracker {
            man,
            prev_angles,
            prev_quats: man.start_body_quats.clone(),
            prev_dirs,
            rest_angles,
            swing: (man.arms.iter().zip(start_twists(man)))
                .map(|(a, t)| (ball_ranges && a.range.is_some()).then_some(t))
                .collect(),
        }
    }

    /// Write the joint coordinates for exact positions `pts` (base first) into `qpos`.
    pub fn write(&mut self, pts: &[Vector3<f64>], qpos: &mut [f64]) {
        let man = self.man;
        match man.kind {
            JointKind::Hinge { sign } => {
                let mut prev_rel = 0.0;
                for (k, a) in man.arms.iter().enumerate() {
                    let (q, rel) = hinge_value(
                        a.qpos0[0],
                        sign,
                        self.rest_angles[k],
                        prev_rel,
                        &(pts[k + 1] - pts[k]),
                    );
                    prev_rel = rel;
                    // Unwrap to the representative nearest the previous step.
                    let p = self.prev_angles[k];
                    let two_pi = std::f64::consts::TAU;
                    let q = q + two_pi * ((p - q) / two_pi).round();
                    self.prev_angles[k] = q;
                    qpos[a.qpos_adr] = q;
                }
            }
            JointKind::Ball => {
                let mut parent = man.base_parent_quat;
                for (k, a) in man.arms.iter().enumerate() {
                    let d = (pts[k + 1] - pts[k]).normalize();
                    if let Some(twist) = self.swing[k] {
                        // The minimal rotation from the rest direction, in the parent's frame
                        // (a limited joint never turns a half turn), after the start's twist.
                        let frame = parent * a.body_quat;
                        let local = frame.inverse() * d;
                        let q = UnitQuaternion::rotation_between(&a.local_vector, &local)
                            .unwrap_or_default()
                            * twist;
                        let c = q.quaternion().coords; // (i, j, k, w)
                        qpos[a.qpos_adr] = c[3];
                        qpos[a.qpos_adr + 1] = c[0];
                        qpos[a.qpos_adr + 2] = c[1];
                        qpos[a.qpos_adr + 3] = c[2];
                        let w = frame * q;
                        self.prev_quats[k] = w;
                        self.prev_dirs[k] = d;
                        parent = w;
                        continue;
                    }
                    let turn = UnitQuaternion::rotation_between(&self.prev_dirs[k], &d)
                        .unwrap_or_else(|| {
                            // Antiparallel (a half turn in one step cannot come from a grid
                            // path, but stay total): turn about any perpendicular axis.
                            let a = if d.x.abs() < 0.9 {
                                Vector3::x()
                            } else {
                                Vector3::y()
                            };
                            UnitQuaternion::from_axis_angle(
                                &nalgebra::Unit::new_normalize(d.cross(&a)),
                                std::f64::consts::PI,
                            )
                        });
                    let w = turn * self.prev_quats[k];
                    // Exact direction: correct the residual of the carried orientation.
                    let got = w * a.local_vector.normalize();
                    let fix = UnitQuaternion::rotation_between(&got, &d).unwrap_or_default();
                    let w = fix * w;
                    let q = (parent * a.body_quat).inverse() * w;
                    let c = q.quaternion().coords; // (i, j, k, w)
                    qpos[a.qpos_adr] = c[3];
                    qpos[a.qpos_adr + 1] = c[0];
                    qpos[a.qpos_adr + 2] = c[1];
                    qpos[a.qpos_adr + 3] = c[2];
                    self.prev_quats[k] = w;
                    self.prev_dirs[k] = d;
                    parent = w;
                }
            }
        }
    }
}

/// The world direction angle (about z) of every arm at the reference configuration (all
/// joints at qpos0) of a planar hinged manipulator.
fn rest_angles(man: &Manipulator) -> Vec<f64> {
    let mut w = man.base_parent_quat;
    man.arms
        .iter()
        .map(|a| {
            w *= a.body_quat;
            let d = w * a.local_vector;
            d.y.atan2(d.x)
        })
        .collect()
}

/// Per arm of a spatial chain, the twist of its ball joint at the start keyframe: the part of
/// the joint's rotation about the arm's rest axis (`q = swing * twist`, the swing about an axis
/// across it). The identity where the start orientations are not known.
fn start_twists(man: &Manipulator) -> Vec<UnitQuaternion<f64>> {
    let quats = &man.start_body_quats;
    if man.kind != JointKind::Ball || quats.len() != man.arms.len() {
        return vec![UnitQuaternion::identity(); man.arms.len()];
    }
    let mut parent = man.base_parent_quat;
    (man.arms.iter().zip(quats))
        .map(|(a, w)| {
            let q = (parent * a.body_quat).inverse() * w;
            parent = *w;
            let axis = a.local_vector.normalize();
            let c = q.quaternion();
            let along = axis * c.imag().dot(&axis);
            let t = nalgebra::Quaternion::new(c.w, along.x, along.y, along.z);
            if t.norm() < 1e-9 {
                UnitQuaternion::identity()
            } else {
                UnitQuaternion::from_quaternion(t)
            }
        })
        .collect()
}

/// Whether a spatial chain is straight at rest: every arm's rest direction in its parent's
/// frame (`body_quat * local_vector`) along the parent arm's `local_vector`.
pub fn straight_at_rest(man: &Manipulator) -> bool {
    man.arms.windows(2).all(|w| {
        let (below, arm) = (&w[0], &w[1]);
        (arm.body_quat * arm.local_vector).angle(&below.local_vector) < 1e-6
    })
}

/// A limited joint's coordinate as its range measures it, in qpos `q` at `adr`, and how far
/// past `[lo, hi]` it is (negative inside): a hinge's value, a ball joint's rotation angle
/// (MuJoCo's, against `hi`).
pub fn range_measure(kind: JointKind, [lo, hi]: [f64; 2], q: &[f64], adr: usize) -> (f64, f64) {
    match kind {
        JointKind::Hinge { .. } => (q[adr], (lo - q[adr]).max(q[adr] - hi)),
        JointKind::Ball => {
            let v = (q[adr + 1] * q[adr + 1] + q[adr + 2] * q[adr + 2] + q[adr + 3] * q[adr + 3])
                .sqrt();
            let angle = 2.0 * v.atan2(q[adr].abs());
            (angle, angle - hi)
        }
    }
}

/// A planar hinge's value (up to a whole turn) for an arm along `d`, with its reference
/// value `qpos0`, axis sign `sign`, rest direction angle `rest` and the arm below turned by
/// `prev_rel` from its rest; and this arm's turn from its rest.
fn hinge_value(qpos0: f64, sign: f64, rest: f64, prev_rel: f64, d: &Vector3<f64>) -> (f64, f64) {
    let rel = d.y.atan2(d.x) - rest;
    (qpos0 + sign * (rel - prev_rel), rel)
}

/// The ranges of a planar hinged manipulator's limited joints, tested on joint positions (the
/// planner's grid configurations): whether an arm's hinge can take a value inside its range,
/// up to whole turns (the continuous plan unwraps hinge values step to step from the start
/// keyframe, so a walk whose every step is inside keeps its values inside).
///
/// Ball joints too, where the chain is straight at rest (every arm's rest direction in its
/// parent's frame along the parent arm, [`straight_at_rest`]): a limited ball joint is written
/// as the swing from its rest direction after the start keyframe's twist ([`QposTracker`]),
/// so its rotation angle, what MuJoCo's range bounds, grows with the angle between its arm and
/// the arm below alone (the base's rest direction for the first arm): a test on two
/// directions.
#[derive(Debug, Clone)]
pub struct HingeRanges {
    rest: Vec<f64>,
    qpos0: Vec<f64>,
    sign: f64,
    ranges: Vec<Option<[f64; 2]>>,
    /// Ball joints: the world rest direction of the first arm (`None` for hinges).
    ball_rest: Option<Vector3<f64>>,
    /// Ball joints: per arm, `cos(τ/2)` of the start keyframe's twist `τ` that it keeps.
    twist_cos: Vec<f64>,
}

impl HingeRanges {
    /// `None` unless `man` has a limited joint and is a planar hinged manipulator, or a
    /// spatial one straight at rest.
    pub fn new(man: &Manipulator) -> Option<HingeRanges> {
        let ranges: Vec<Option<[f64; 2]>> = man.arms.iter().map(|a| a.range).collect();
        if !ranges.iter().any(Option::is_some) {
            return None;
        }
        match man.kind {
            JointKind::Hinge { sign } => Some(HingeRanges {
                rest: rest_angles(man),
                qpos0: man.arms.iter().map(|a| a.qpos0[0]).collect(),
                sign,
                ranges,
                ball_rest: None,
                twist_cos: Vec::new(),
            }),
            JointKind::Ball => straight_at_rest(man).then(|| {
                let a = &man.arms[0];
                HingeRanges {
                    rest: Vec::new(),
                    qpos0: Vec::new(),
                    sign: 1.0,
                    ranges,
                    twist_cos: start_twists(man).iter().map(|t| t.w.abs()).collect(),
                    ball_rest: Some(
                        (man.base_parent_quat * a.body_quat * a.local_vector).normalize(),
                    ),
                }
            }),
        }
    }

    /// Whether arm `k`'s (0-based) hinge is limited.
    pub fn limited(&self, k: usize) -> bool {
        self.ranges[k].is_some()
    }

    /// Whether arm `k` (0-based) along `d`, the arm below it along `below` (`None` for the
    /// first arm), has a hinge value inside its range shrunk by `shrink` radians at both ends
    /// (up to whole turns). Always true for an unlimited joint.
    pub fn allows(
        &self,
        k: usize,
        below: Option<&Vector3<f64>>,
        d: &Vector3<f64>,
        shrink: f64,
    ) -> bool {
        let Some([lo, hi]) = self.ranges[k] else {
            return true;
        };
        if let Some(rest) = &self.ball_rest {
            // The joint turns by the bend after the kept twist: cos(θ/2) = cos(α/2) cos(τ/2).
            let bend = below.unwrap_or(rest).angle(d);
            let angle = 2.0
                * ((bend / 2.0).cos() * self.twist_cos[k])
                    .clamp(-1.0, 1.0)
                    .acos();
            return angle <= hi - shrink;
        }
        let prev_rel = below.map_or(0.0, |b| b.y.atan2(b.x) - self.rest[k - 1]);
        let (q, _) = hinge_value(self.qpos0[k], self.sign, self.rest[k], prev_rel, d);
        let (lo, hi) = (lo + shrink, hi - shrink);
        let two_pi = std::f64::consts::TAU;
        // The representative of q at or above lo.
        let q = q + two_pi * ((lo - q) / two_pi).ceil();
        q <= hi
    }
}

/// The configuration a fraction `t` of the way from qpos `a` to qpos `b`: hinge angles (and
/// any other scalar coordinate) linearly, ball-joint quaternions by slerp.
pub fn interpolate_qpos(
    manipulators: &[Manipulator],
    workpiece: Option<&Workpiece>,
    a: &[f64],
    b: &[f64],
    t: f64,
) -> Vec<f64> {
    let mut q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + t * (y - x)).collect();
    if let Some(w) = workpiece {
        // Free joint: position linearly (done above), orientation by slerp.
        slerp_into(&mut q, a, b, w.qpos_adr + 3, t);
    }
    for m in manipulators {
        if m.kind == JointKind::Ball {
            for arm in &m.arms {
                slerp_into(&mut q, a, b, arm.qpos_adr, t);
            }
        }
    }
    q
}

/// The unit quaternion at `v[i..i + 4]` (w x y z).
pub fn quat_at(v: &[f64], i: usize) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
        v[i],
        v[i + 1],
        v[i + 2],
        v[i + 3],
    ))
}

/// The quaternions at `a[i..]` and `b[i..]`, the second's sign chosen for the shortest way
/// round between them (as the slerp takes it).
fn shortest_pair(a: &[f64], b: &[f64], i: usize) -> (UnitQuaternion<f64>, UnitQuaternion<f64>) {
    let (qa, qb) = (quat_at(a, i), quat_at(b, i));
    if qa.coords.dot(&qb.coords) < 0.0 {
        (qa, UnitQuaternion::new_unchecked(-qb.into_inner()))
    } else {
        (qa, qb)
    }
}

/// Write into `q[i..i + 4]` the slerp (shortest way round) of the quaternions (w x y z) at
/// `a[i..]` and `b[i..]`.
fn slerp_into(q: &mut [f64], a: &[f64], b: &[f64], i: usize, t: f64) {
    let (qa, qb) = shortest_pair(a, b, i);
    let c = qa.slerp(&qb, t).quaternion().coords;
    q[i..i + 4].copy_from_slice(&[c[3], c[0], c[1], c[2]]);
}

/// How far joint `adr` of a manipulator of `kind` turns from qpos `a` to `b` (radians): a
/// hinge's angle change, a ball joint's rotation between its two quaternions.
pub fn joint_turn(kind: JointKind, adr: usize, a: &[f64], b: &[f64]) -> f64 {
    match kind {
        JointKind::Ball => quat_at(a, adr).angle_to(&quat_at(b, adr)),
        _ => (b[adr] - a[adr]).abs(),
    }
}

/// For every arm of `man`: a bound of how far any of its points travels along the motion
/// from qpos `a` to `b` as [`interpolate_qpos`] makes it (metres). Every joint turns at a
/// constant rate (hinges linearly, ball joints by slerp), and a point is never farther from a
/// joint below it than the chain's length between them, so arm `k` travels at most the sum
/// over the joints `j <= k` of their turn times the chain's length from joint `j` to the
/// arm's far end. (The distance between the two ends is no bound: joints that turn a long
/// way and back bring the arms back near where they started.)
pub fn arm_travel(man: &Manipulator, a: &[f64], b: &[f64]) -> Vec<f64> {
    let c = ChainTravel::new(man, a, b);
    (0..man.arms.len()).map(|k| c.arm(k)).collect()
}

/// [`arm_travel`]'s terms kept per arm, so that the travel of one arm relative to another of
/// the same chain can be read as well ([`ChainTravel::between`]).
#[derive(Debug, Clone, Default)]
pub struct ChainTravel {
    /// `turns[k]`: joint `k`'s turn ([`joint_turn`]).
    turns: Vec<f64>,
    /// `turned[k]`: the turns of joints `0..=k` ([`joint_turn`]), summed.
    turned: Vec<f64>,
    /// `moment[k]`: the sum over joints `j <= k` of the turn times `along[j]`.
    moment: Vec<f64>,
    /// `along[j]`: the chain's length from the base to joint `j` (`along[N]`: to the tip).
    along: Vec<f64>,
    /// Every joint's angular velocity in its arm's frame, per unit of the way (as
    /// [`arm_speeds`] has it), and their lengths summed.
    spins: Vec<Vector3<f64>>,
    total: f64,
    /// `bend[k]`: a bound of how fast the velocity of any point of arm `k` changes (metres per
    /// unit of the way, squared; [`ChainTravel::bend`]).
    bend: Vec<f64>,
    /// `jerk[k]`: a bound of how fast the acceleration of any point of arm `k` changes
    /// ([`ChainTravel::jerk`]; made on the first call: most motions never ask).
    jerk: std::sync::OnceLock<Vec<f64>>,
}

impl ChainTravel {
    /// The terms of `man`'s motion from qpos `a` to `b`.
    pub fn new(man: &Manipulator, a: &[f64], b: &[f64]) -> ChainTravel {
        let n = man.arms.len();
        let mut c = ChainTravel {
            turns: Vec::with_capacity(n),
            turned: Vec::with_capacity(n),
            moment: Vec::with_capacity(n),
            along: Vec::with_capacity(n + 1),
            spins: (man.arms.iter())
                .map(|arm| match man.kind {
                    JointKind::Ball => {
                        let (qa, qb) = shortest_pair(a, b, arm.qpos_adr);
                        (qa.inverse() * qb).scaled_axis()
                    }
                    _ => arm.axis.normalize() * (b[arm.qpos_adr] - a[arm.qpos_adr]),
                })
                .collect(),
            total: 0.0,
            bend: Vec::with_capacity(n),
            jerk: std::sync::OnceLock::new(),
        };
        c.total = c.spins.iter().map(|w| w.norm()).sum();
        let (mut along, mut turned, mut moment) = (0.0, 0.0, 0.0);
        // Running sums of `t_i (T_(<i) + T_(<=i))` and of it times `along[i]` (`bend`).
        let (mut pull, mut pull_moment) = (0.0, 0.0);
        for arm in &man.arms {
            let t = joint_turn(man.kind, arm.qpos_adr, a, b);
            let weight = t * (2.0 * turned + t);
            pull += weight;
            pull_moment += weight * along;
            c.turns.push(t);
            turned += t;
            moment += t * along;
            c.along.push(along);
            along += arm.length;
            c.turned.push(turned);
            c.moment.push(moment);
            c.bend.push(along * pull - pull_moment);
        }
        c.along.push(along);
        c
    }

    /// [`ChainTravel::plane_fraction`]'s bound of how fast the acceleration of a point `P` of
    /// arm `k` changes. The acceleration is `sum_(j <= k) W_(j-1) x u_j + w_j x U_j`
    /// ([`ChainTravel::bend`]: `u_j = w_j x r_j`, `U_j = sum_(j <= i <= k) u_i`), so its rate
    /// is at most `sum_j |W'_(j-1)| |u_j| + |W_(j-1)| |u'_j| + |w'_j| |U_j| + |w_j| |U'_j|`,
    /// with `|w_j| = t_j`, `|W_(j-1)| <= T_(<j)`, `|w'_j| <= T_(<j) t_j`,
    /// `|W'_(j-1)| <= Q_j = sum_(i < j) T_(<i) t_i`, `|r_j| <= L_j = along[k + 1] - along[j]`,
    /// `|U_j| <= S_j = sum_(j <= i <= k) t_i L_i`, `r'_j = W_(j-1) x r_j + U_j`, so
    /// `|u'_j| <= t_j (2 T_(<j) L_j + S_j)` and `|U'_j| <= V_j = sum_(j <= i <= k) |u'_i|`:
    /// `sum_j t_j (Q_j L_j + 2 T_(<j)² L_j + 2 T_(<j) S_j + V_j)`.
    fn jerk_bound(&self, k: usize) -> f64 {
        let end = self.along[k + 1];
        let below = |j: usize| if j == 0 { 0.0 } else { self.turned[j - 1] };
        // From the arm down: the suffix sums S_j and V_j.
        let (mut s, mut v, mut sum) = (0.0, 0.0, 0.0);
        let mut terms = Vec::with_capacity(k + 1);
        for j in (0..=k).rev() {
            let (t, l, tb) = (self.turns[j], end - self.along[j], below(j));
            s += t * l;
            v += t * (2.0 * tb * l + s);
            terms.push((t, l, tb, s, v));
        }
        // From the base up: Q_j.
        let mut q = 0.0;
        for &(t, l, tb, s, v) in terms.iter().rev() {
            sum += t * (q * l + 2.0 * tb * tb * l + 2.0 * tb * s + v);
            q += tb * t;
        }
        sum
    }

    /// A bound of how fast the acceleration of any point of arm `k` changes along the motion
    /// (per unit of the way, cubed; [`ChainTravel::jerk_bound`] has the derivation).
    pub fn jerk(&self, k: usize) -> f64 {
        let n = self.turns.len();
        self.jerk
            .get_or_init(|| (0..n).map(|k| self.jerk_bound(k)).collect())[k]
    }

    /// A bound of how fast the velocity of any point `P` of arm `k` changes along the motion
    /// (per unit of the way). Joint `j` turns at a constant rate in its arm's frame, so its
    /// world angular velocity `w_j` changes as `W_(j-1) x w_j` (`W_(j-1)`: the angular
    /// velocity of the arm below it, the sum of the `w_i`, `i < j`), and
    /// `v(P) = sum_(j <= k) w_j x r_j` (`r_j = P - J_j`) changes as
    /// `sum_j (W_(j-1) x w_j) x r_j + w_j x (W_(j-1) x r_j) + w_j x sum_(j <= i <= k) w_i x r_i`,
    /// whose first two terms are `W_(j-1) x (w_j x r_j)` (Jacobi's identity). With
    /// `|w_i| = t_i` (joint `i`'s turn), `|W_(j-1)| <= T_(<j)` (the turns below `j` summed)
    /// and `|r_i| <= along[k + 1] - along[i]`, the rate is at most
    /// `sum_(i <= k) t_i (T_(<i) + T_(<=i)) (along[k + 1] - along[i])`: never more than
    /// `2 T arm(k)` (`T` the joints' turns summed), [`arm_speeds`]' bound.
    pub fn bend(&self, k: usize) -> f64 {
        self.bend[k]
    }

    /// [`arm_travel`] of arm `k`.
    pub fn arm(&self, k: usize) -> f64 {
        self.turned[k] * self.along[k + 1] - self.moment[k]
    }

    /// A bound of how far any point of arm `hi` travels in the frame of arm `lo` (`lo < hi`),
    /// and so of how much the distance between the two arms changes: only the joints
    /// `lo + 1..=hi` move one against the other, each turning the arm's points about it by
    /// at most the chain's length from it to arm `hi`'s far end (as [`arm_travel`] argues).
    /// Never more than `arm(hi)`, so never more than the two arms' travels summed.
    pub fn between(&self, lo: usize, hi: usize) -> f64 {
        debug_assert!(lo < hi);
        (self.turned[hi] - self.turned[lo]) * self.along[hi + 1]
            - (self.moment[hi] - self.moment[lo])
    }

    /// Every arm's speed at a configuration with joint points `pts` and arm frames `quats`
    /// ([`forward`]): the largest of `|v|` at its two ends, `v(P) = sum_(j <= k) w_j x (P - J_j)`
    /// exactly (the joints' angular velocities in the world frame), as [`arm_speeds`] has it.
    pub fn speeds_at(&self, pts: &[Vector3<f64>], quats: &[UnitQuaternion<f64>]) -> Vec<f64> {
        (self.velocities_at(pts, quats).iter())
            .map(|[a, b]| a.norm().max(b.norm()))
            .collect()
    }

    /// Every arm's two end velocities at a configuration with joint points `pts` and arm
    /// frames `quats` ([`forward`]), per unit of the way: `v(P) = sum_(j <= k) w_j x (P - J_j)`
    /// at the arm's joint and at its far end ([`ChainTravel::speeds_at`] takes their lengths).
    pub fn velocities_at(
        &self,
        pts: &[Vector3<f64>],
        quats: &[UnitQuaternion<f64>],
    ) -> Vec<[Vector3<f64>; 2]> {
        let (mut spin, mut moment) = (Vector3::zeros(), Vector3::zeros());
        (0..self.spins.len())
            .map(|k| {
                let w = quats[k] * self.spins[k];
                spin += w;
                moment += w.cross(&pts[k]);
                let v = |p: &Vector3<f64>| spin.cross(p) - moment;
                [v(&pts[k]), v(&pts[k + 1])]
            })
            .collect()
    }

    /// The acceleration of every joint point (base first, tip last) at a configuration with
    /// joint points `pts` and arm frames `quats` ([`forward`]), per unit of the way squared.
    /// The base stays; arm `k` turns at `W_k = sum_(j <= k) w_j` and its angular velocity
    /// changes at `A_k = A_(k-1) + W_(k-1) x w_k` ([`ChainTravel::bend`]), so as for any rigid
    /// body, `a(J_(k+1)) = a(J_k) + A_k x l + W_k x (W_k x l)`, `l = J_(k+1) - J_k`.
    pub fn accelerations_at(
        &self,
        pts: &[Vector3<f64>],
        quats: &[UnitQuaternion<f64>],
    ) -> Vec<Vector3<f64>> {
        let (mut spin, mut turn_rate, mut acc) =
            (Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
        let mut out = Vec::with_capacity(pts.len());
        out.push(acc);
        for k in 0..self.spins.len() {
            let w = quats[k] * self.spins[k];
            turn_rate += spin.cross(&w);
            spin += w;
            let l = pts[k + 1] - pts[k];
            acc += turn_rate.cross(&l) + spin.cross(&spin.cross(&l));
            out.push(acc);
        }
        out
    }

    /// How far on from a configuration where arm `k` moves at exactly `speed`
    /// ([`ChainTravel::speeds_at`]) the motion surely goes before a point of the arm has
    /// travelled `room` metres: the velocity changes no faster than
    /// [`ChainTravel::bend`]`(k)` per unit of the way, so `h` on the arm has travelled at
    /// most `speed h + bend(k) h² / 2`. Never less than `room / arm(k)`.
    pub fn room_fraction(&self, k: usize, speed: f64, room: f64) -> f64 {
        let travel = self.arm(k);
        let global = room / travel;
        travel_fraction(speed, 0.5 * self.bend[k], room).max(global)
    }

    /// How far on from a configuration, up to `cap`, the motion surely goes before arm `k`
    /// crosses a fixed plane it is on the near side of, given, per end of the arm, its height
    /// above the plane `g`, and its velocity `u` and acceleration `c` along the plane's normal
    /// ([`ChainTravel::velocities_at`], [`ChainTravel::accelerations_at`]). The acceleration
    /// of a point of the arm changes no faster than `jerk(k)` ([`ChainTravel::jerk_bound`]),
    /// so after `h`
    /// an end is at least `g + u h + c h² / 2 - jerk(k) h³ / 6` above the plane (Taylor); the
    /// arm's axis is the segment between its ends, so the whole axis is above while both ends
    /// are. On `[0, H]` that is at least `g + u h - e(H) h²`, `e(H) = max(0, jerk(k) H / 6 -
    /// c / 2)`, positive up to its root `r(H)`: `H` is sure where `r(H) >= H`, and so is
    /// `r(H)` where it is less (`e` grows with `H`). Six halvings of the ratio between the two
    /// (geometric means) come near the largest sure `H`, the cubic's first root.
    pub fn plane_fraction(&self, k: usize, ends: [(f64, f64, f64); 2], cap: f64) -> f64 {
        let jerk = self.jerk(k);
        (ends.iter())
            .map(|&(g, u, c)| {
                if g <= 0.0 {
                    return 0.0;
                }
                // The root of g + u h - e h², where e is the term of h² on [0, H].
                let root = |big: f64| {
                    let e = (jerk * big / 6.0 - 0.5 * c).max(0.0);
                    let den = (u * u + 4.0 * e * g).sqrt() - u;
                    if den > 0.0 {
                        2.0 * g / den
                    } else {
                        f64::INFINITY
                    }
                };
                let mut hi = cap;
                let mut lo = root(hi);
                if lo >= hi {
                    return hi;
                }
                for _ in 0..6 {
                    let mid = (lo * hi).sqrt();
                    let r = root(mid);
                    if r >= mid {
                        lo = mid;
                    } else {
                        (hi, lo) = (mid, lo.max(r));
                    }
                }
                lo
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// How far on a gap of `room` surely stays open where it shrinks by at most
/// `speed h + bend h²` after `h` (one arm: its [`ChainTravel::speeds_at`] and half its
/// [`ChainTravel::bend`]; two arms: both summed): the positive root,
/// `2 room / (speed + sqrt(speed² + 4 bend room))`.
pub fn travel_fraction(speed: f64, bend: f64, room: f64) -> f64 {
    2.0 * room / (speed + (speed * speed + 4.0 * bend * room).sqrt())
}

/// A bound of how far any point of a free-jointed body (a work-piece of extent `extent`
/// about its origin, coordinates at `adr`) travels along the motion from qpos `a` to `b`
/// (metres): its origin's shift plus the extent times its turn (position linearly,
/// orientation by slerp).
pub fn workpiece_travel(a: &[f64], b: &[f64], adr: usize, extent: f64) -> f64 {
    let (ia, ib) = (free_joint_pose(a, adr), free_joint_pose(b, adr));
    (ib.translation.vector - ia.translation.vector).norm()
        + extent * ia.rotation.angle_to(&ib.rotation)
}

/// For every arm of `man`: a bound of how fast any of its points moves along the motion from
/// qpos `a` to `b` as [`interpolate_qpos`] makes it (metres per unit of the way), much
/// tighter than [`arm_travel`] where joints turn against each other. Every joint `j` turns at
/// a constant rate, its angular velocity `w_j` fixed in its arm's frame (a hinge: the axis
/// times its turn; a ball joint: the rotation between its two quaternions, slerp), and a
/// point `P` of arm `k` moves at `v = sum_(j <= k) w_j x (P - J_j)`, exactly, at any
/// configuration: largest at an end of the arm (`v` is affine along it). The motion is cut
/// into pieces over which the joints turn 0.01 rad in all; on a piece of width `h`, `v`
/// differs from its value at the piece's start by at most `h` times a bound of its rate of
/// change, `2 T` times [`arm_travel`] (`T` the joints' total turn: every `w_j` turns with
/// the arms below it, every `P - J_j` with the joints between). The bound is the largest over
/// the pieces, and never more than [`arm_travel`]'s.
pub fn arm_speeds(man: &Manipulator, a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = man.arms.len();
    let chain = ChainTravel::new(man, a, b);
    let loose: Vec<f64> = (0..n).map(|k| chain.arm(k)).collect();
    // Every joint's angular velocity in its arm's frame (per unit of the way).
    let (local, total) = (&chain.spins, chain.total);
    if total == 0.0 {
        return vec![0.0; n];
    }
    let pieces = ((total / 0.01).ceil() as usize).clamp(1, 1024);
    let h = 1.0 / pieces as f64;
    let mans = std::slice::from_ref(man);
    let mut best = vec![0.0_f64; n];
    for p in 0..pieces {
        let q = interpolate_qpos(mans, None, a, b, p as f64 * h);
        let (pts, quats) = forward(man, &q);
        // v(P) = (sum_j w_j) x P - sum_j w_j x J_j over j <= k: running sums.
        let (mut spin, mut moment) = (Vector3::zeros(), Vector3::zeros());
        for k in 0..n {
            let w = quats[k] * local[k];
            spin += w;
            moment += w.cross(&pts[k]);
            let v = |p: &Vector3<f64>| (spin.cross(p) - moment).norm();
            let now = v(&pts[k]).max(v(&pts[k + 1]));
            best[k] = best[k].max(now + h * 2.0 * total * loose[k]);
        }
    }
    (best.iter().zip(&loose)).map(|(&x, &y)| x.min(y)).collect()
}

/// The pose of a free joint's body (a work-piece) from its 7 coordinates at `q[adr..]`:
/// position, then the quaternion w x y z.
pub fn free_joint_pose(q: &[f64], adr: usize) -> nalgebra::Isometry3<f64> {
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(q[adr], q[adr + 1], q[adr + 2]),
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            q[adr + 3],
            q[adr + 4],
            q[adr + 5],
            q[adr + 6],
        )),
    )
}

/// Forward kinematics without MuJoCo: the joint positions (base first, tip last) and the
/// world orientation of every arm body of `man` at the model configuration `qpos`. Follows
/// MuJoCo's convention: a body's frame is its parent's, then its `pos`/`quat`, then the joint
/// rotation (hinge: about its axis by `qpos - qpos0`; ball: the qpos quaternion).
pub fn forward(man: &Manipulator, qpos: &[f64]) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
    let mut pts = Vec::with_capacity(man.arms.len() + 1);
    pts.push(man.base);
    let mut quats = Vec::with_capacity(man.arms.len());
    let mut w = man.base_parent_quat;
    for a in &man.arms {
        let j = match man.kind {
            JointKind::Hinge { .. } => UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(a.axis),
                qpos[a.qpos_adr] - a.qpos0[0],
            ),
            JointKind::Ball => UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                qpos[a.qpos_adr],
                qpos[a.qpos_adr + 1],
                qpos[a.qpos_adr + 2],
                qpos[a.qpos_adr + 3],
            )),
        };
        w = w * a.body_quat * j;
        let last = *pts.last().expect("base");
        pts.push(last + w * a.local_vector);
        quats.push(w);
    }
    (pts, quats)
}
