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

use nalgebra::{DMatrix, DVector, Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use crate::scene::{JointKind, Manipulator, Workpiece};

/// Exact-length joint positions close to `grid` (base first), with the base pinned at
/// `base`. `planar` keeps the chain in the plane z = base.z. First the least-squares fit; when
/// some joint is farther than `good_enough` from its grid point in some coordinate (the grid's
/// Chebyshev metric), the fit is repeated inside a box: least squares with a stiff penalty on
/// every coordinate that is more than `good_enough` off, which moves the sum of squares only
/// where the box needs it. When that box cannot be met, it widens half-way to the deviation
/// reached, a few times; the fit with the smallest worst deviation is kept.
pub fn project(
    grid: &[Vector3<f64>],
    base: Vector3<f64>,
    lengths: &[f64],
    planar: bool,
    good_enough: f64,
) -> Vec<Vector3<f64>> {
    project_weighted(grid, base, lengths, planar, good_enough, false)
}

/// Weight of the box penalty against the least-squares terms of [`fit`]: a coordinate that
/// least squares alone would pull a distance x out of the box ends up about x / 10^6 out.
const BOX_PENALTY: f64 = 1e6;
/// Box widenings of [`project_weighted`] when a box cannot be met.
const BOX_ROUNDS: usize = 6;

/// [`project`], optionally with the tip pinned (`pinned`: the tip's target `grid[N]` gets a
/// very large weight, above the box penalty's, and does not count in the box or the worst
/// deviation, so the boxed rounds work on the joints between the two pinned ends).
fn project_weighted(
    grid: &[Vector3<f64>],
    base: Vector3<f64>,
    lengths: &[f64],
    planar: bool,
    good_enough: f64,
    pinned: bool,
) -> Vec<Vector3<f64>> {
    let n = lengths.len();
    let last = if pinned { n - 1 } else { n };
    let tip_weight = 1e6;
    assert_eq!(grid.len(), n + 1);
    // Initial directions from the grid attitudes.
    let dirs: Vec<Vector3<f64>> = (0..n)
        .map(|k| {
            let d = grid[k + 1] - grid[k];
            if d.norm() > 0.0 {
                d.normalize()
            } else {
                Vector3::x()
            }
        })
        .collect();
    // Deviation per joint in the grid's metric (Chebyshev: every coordinate within a cell).
    let cheb = |v: Vector3<f64>| v.x.abs().max(v.y.abs()).max(v.z.abs());
    let worst = |p: &[Vector3<f64>]| (1..=last).map(|k| cheb(p[k] - grid[k])).fold(0.0, f64::max);
    let mut w = vec![1.0; n + 1];
    if pinned {
        w[n] = tip_weight;
    }
    let (mut best_dirs, mut best) = fit(grid, base, lengths, planar, dirs, &w, None);
    let mut best_worst = worst(&best);
    if best_worst <= good_enough {
        return best;
    }
    // Least squares spreads the length errors but weighs every joint alike: where a straight
    // run of arms is too long on the grid (a diagonal run of 4-cell arms: +0.24 cells per arm),
    // the cheapest fit pulls the joint at the run's end by more than a cell. The box keeps
    // every coordinate of every joint within `bound` and shares the shortening out.
    if pinned {
        w[n] = tip_weight * BOX_PENALTY;
    }
    let mut bound = good_enough;
    for _ in 0..BOX_ROUNDS {
        let (d, p) = fit(
            grid,
            base,
            lengths,
            planar,
            best_dirs.clone(),
            &w,
            Some((bound, BOX_PENALTY, last)),
        );
        let wv = worst(&p);
        if wv < best_worst {
            best_worst = wv;
            best = p;
            best_dirs = d;
        }
        // Met (up to the penalty's give): done. Else no chain near this fit is within the box;
        // widen it half-way to what was reached.
        if wv <= bound * (1.0 + 1e-3) {
            break;
        }
        bound = 0.5 * (bound + wv);
    }
    best
}

/// Exact-length joint positions for a closed chain: like [`project`], with the tip pinned at
/// `tip` (the grasp point). The free fit runs first with the grid tip replaced by `tip`; then
/// damped Gauss-Newton steps of least norm in the arm directions move the tip onto `tip`
/// (the minimal-norm correction disturbs the other joints least). Returns the positions and
/// the remaining tip residual (metres; below 1e-9 unless `tip` is out of reach).
pub fn project_closed(
    grid: &[Vector3<f64>],
    base: Vector3<f64>,
    lengths: &[f64],
    planar: bool,
    tip: Vector3<f64>,
    good_enough: f64,
) -> (Vec<Vector3<f64>>, f64) {
    let n = lengths.len();
    let mut g = grid.to_vec();
    g[n] = tip;
    let p = project_weighted(&g, base, lengths, planar, good_enough, n > 1);
    close_chain(&p, base, lengths, planar, tip)
}

/// One closed chain of a held work-piece, for [`project_held`].
pub struct HeldChain<'a> {
    /// The manipulator's base (world).
    pub base: Vector3<f64>,
    /// Exact arm lengths.
    pub lengths: &'a [f64],
    /// World positions of the chain's grid points, base first, tip last.
    pub grid: Vec<Vector3<f64>>,
    /// The grasp point in the work-piece's frame.
    pub grasp: Vector3<f64>,
}

/// How far [`project_held`] may move the work-piece from its grid pose.
#[derive(Debug, Clone, Copy)]
pub struct PoseFreedom {
    /// Largest shift of the body origin per coordinate (metres); z stays when `planar`.
    pub shift: f64,
    /// Largest turn about world z (radians); 0 keeps the orientation.
    pub turn: f64,
}

/// The closed chains of one plan step, fitted together with the work-piece's pose.
#[derive(Debug, Clone)]
pub struct HeldFit {
    /// The work-piece's pose (the grid pose, or the refined one).
    pub iso: Isometry3<f64>,
    /// Joint positions of every chain (base first), tips on their grasp points.
    pub chains: Vec<Vec<Vector3<f64>>>,
    /// Largest tip residual (metres).
    pub residual: f64,
    /// Largest joint deviation from its grid point, per coordinate (metres), tips included.
    pub deviation: f64,
}

/// Exact-length closed chains for one step of a held work-piece: every chain is projected
/// with [`project_closed`] onto its grasp point at the work-piece pose `iso`. When some joint
/// ends up more than one cell from its grid point (a nearly straight chain pinned at both
/// ends turns the shells' length errors into sideways deviation), the work-piece's pose is
/// refined too: a compass search over the shift of the body origin (within `freedom.shift`
/// per coordinate) and a turn about world z (within `freedom.turn`) minimises the worst
/// joint deviation of all chains together. A refined pose is kept only when it lowers the
/// worst deviation and `clear` accepts it (the caller's exact clearance test of the
/// work-piece with its full margin, so the refined pose is as clear as a grid pose).
pub fn project_held(
    chains: &[HeldChain],
    iso: Isometry3<f64>,
    planar: bool,
    cell: f64,
    freedom: PoseFreedom,
    clear: &dyn Fn(&Isometry3<f64>) -> bool,
) -> HeldFit {
    let cheb = |v: Vector3<f64>| v.x.abs().max(v.y.abs()).max(v.z.abs());
    let eval = |iso: &Isometry3<f64>| -> HeldFit {
        let mut fit = HeldFit {
            iso: *iso,
            chains: Vec::with_capacity(chains.len()),
            residual: 0.0,
            deviation: 0.0,
        };
        for c in chains {
            let tip = (iso * Point3::from(c.grasp)).coords;
            let (p, res) = project_closed(&c.grid, c.base, c.lengths, planar, tip, 0.5 * cell);
            fit.residual = fit.residual.max(res);
            for (a, b) in p.iter().zip(&c.grid).skip(1) {
                fit.deviation = fit.deviation.max(cheb(a - b));
            }
            fit.chains.push(p);
        }
        fit
    };
    let at = |x: &[f64; 4]| -> Isometry3<f64> {
        let t = iso.translation.vector + Vector3::new(x[0], x[1], x[2]);
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), x[3]) * iso.rotation;
        Isometry3::from_parts(Translation3::from(t), r)
    };
    let mut best = eval(&iso);
    if best.deviation <= cell || (freedom.shift <= 0.0 && freedom.turn <= 0.0) {
        return best;
    }
    let grid_pose = (best.residual, best.deviation);
    // Coordinates: shift x, y, z (metres) and turn (radians), scaled so one unit of each
    // moves the work-piece about as much.
    let bound = [
        freedom.shift,
        freedom.shift,
        if planar { 0.0 } else { freedom.shift },
        freedom.turn,
    ];
    let mut x = [0.0f64; 4];
    let mut size = 0.5;
    while size > 1.0 / 64.0 {
        let mut moved = false;
        for (i, &b) in bound.iter().enumerate() {
            if b <= 0.0 {
                continue;
            }
            for sign in [1.0, -1.0] {
                let mut y = x;
                y[i] = (y[i] + sign * size * b).clamp(-b, b);
                if y[i] == x[i] {
                    continue;
                }
                let f = eval(&at(&y));
                if f.deviation < best.deviation - 1e-12
                    && f.residual <= grid_pose.0.max(1e-9)
                    && clear(&f.iso)
                {
                    best = f;
                    x = y;
                    moved = true;
                }
            }
        }
        if !moved {
            size *= 0.5;
        }
        if best.deviation <= 0.5 * cell {
            break;
        }
    }
    best
}

/// Move the tip of the exact-length chain `pts` onto `tip` by least-norm damped Gauss-Newton
/// steps over the arm directions; returns the chain and the remaining residual.
pub fn close_chain(
    pts: &[Vector3<f64>],
    base: Vector3<f64>,
    lengths: &[f64],
    planar: bool,
    tip: Vector3<f64>,
) -> (Vec<Vector3<f64>>, f64) {
    let n = lengths.len();
    let mut dirs: Vec<Vector3<f64>> = (0..n)
        .map(|k| {
            let d = pts[k + 1] - pts[k];
            if d.norm() > 0.0 {
                d.normalize()
            } else {
                Vector3::x()
            }
        })
        .collect();
    let chain = |dirs: &[Vector3<f64>]| chain_points(base, lengths, dirs);
    let rows = if planar { 2 } else { 3 };
    let per = if planar { 1 } else { 2 };
    let mut cur = chain(&dirs);
    let mut res = (tip - cur[n]).norm();
    let mut kicks = 2;
    for _ in 0..100 {
        if res < 1e-12 {
            break;
        }
        let basis = tangent_basis(&dirs, planar);
        let np = per * n;
        let mut jac = DMatrix::<f64>::zeros(rows, np);
        for j in 0..n {
            for b in 0..per {
                let col = lengths[j] * basis[j][b];
                for i in 0..rows {
                    jac[(i, per * j + b)] = col[i];
                }
            }
        }
        let r = tip - cur[n];
        let rv = DVector::from_iterator(rows, (0..rows).map(|i| r[i]));
        let jjt = &jac * jac.transpose();
        let mut improved = false;
        let mut lambda = 1e-9;
        for _ in 0..12 {
            let mut a = jjt.clone();
            for i in 0..rows {
                a[(i, i)] += lambda;
            }
            let Some(y) = a.cholesky().map(|c| c.solve(&rv)) else {
                lambda = (lambda * 100.0).max(1e-6);
                continue;
            };
            let step = jac.transpose() * y;
            let trial = turn(&dirs, &basis, step.as_slice(), per);
            let tp = chain(&trial);
            let tr = (tip - tp[n]).norm();
            if tr < res {
                dirs = trial;
                cur = tp;
                res = tr;
                improved = true;
                break;
            }
            lambda = (lambda * 100.0).max(1e-6);
        }
        if !improved {
            // A straight chain (or straight run of arms) pointing at `tip` cannot shorten
            // to first order: every column of the Jacobian is across it. Bend it slightly
            // (alternating turns) and go on; at most a few times.
            if kicks == 0 {
                break;
            }
            kicks -= 1;
            let step: Vec<f64> = (0..per * n)
                .map(|i| if (i / per) % 2 == 0 { 0.02 } else { -0.02 })
                .collect();
            dirs = turn(&dirs, &basis, &step, per);
            cur = chain(&dirs);
            res = (tip - cur[n]).norm();
        }
    }
    (cur, res)
}

/// Joint positions of the chain from `base` with arm directions `dirs` (unit) and `lengths`.
fn chain_points(base: Vector3<f64>, lengths: &[f64], dirs: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    let mut p = vec![base];
    for k in 0..lengths.len() {
        p.push(p[k] + lengths[k] * dirs[k]);
    }
    p
}

/// Arm directions turned by `step` (`per` tangent coordinates per arm), renormalised.
fn turn(
    dirs: &[Vector3<f64>],
    basis: &[[Vector3<f64>; 2]],
    step: &[f64],
    per: usize,
) -> Vec<Vector3<f64>> {
    (0..dirs.len())
        .map(|j| {
            let mut u = dirs[j];
            for b in 0..per {
                u += step[per * j + b] * basis[j][b];
            }
            u.normalize()
        })
        .collect()
}

/// Tangent directions of every unit arm direction: one (in the plane) for planar chains, two
/// for spatial ones (the second is zero for planar chains).
fn tangent_basis(dirs: &[Vector3<f64>], planar: bool) -> Vec<[Vector3<f64>; 2]> {
    dirs.iter()
        .map(|u| {
            if planar {
                [Vector3::new(-u.y, u.x, 0.0), Vector3::zeros()]
            } else {
                let a = if u.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                let e1 = u.cross(&a).normalize();
                [e1, u.cross(&e1)]
            }
        })
        .collect()
}

/// Damped Gauss-Newton (Levenberg-Marquardt) over the arm directions, minimising
/// `sum_k w[k] * |p_k - grid_k|^2`, plus, with a box `Some((bound, weight, last))`,
/// `weight * sum_(k <= last, i) max(0, |p_ki - grid_ki| - bound)^2`: a quadratic penalty on
/// every coordinate of joints 1..=last that leaves the box of half-width `bound` around its
/// grid point. Returns the directions and the joint positions.
fn fit(
    grid: &[Vector3<f64>],
    base: Vector3<f64>,
    lengths: &[f64],
    planar: bool,
    mut dirs: Vec<Vector3<f64>>,
    w: &[f64],
    boxed: Option<(f64, f64, usize)>,
) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let n = lengths.len();
    let chain = |dirs: &[Vector3<f64>]| chain_points(base, lengths, dirs);
    let over = |d: f64| match boxed {
        Some((b, _, _)) if d.abs() > b => d - b * d.signum(),
        _ => 0.0,
    };
    let (pen, boxed_last) = boxed.map_or((0.0, 0), |(_, p, l)| (p, l));
    let cost = |p: &[Vector3<f64>]| -> f64 {
        (1..=n)
            .map(|k| {
                let d = p[k] - grid[k];
                let outside = if k <= boxed_last {
                    d.iter().map(|&x| over(x).powi(2)).sum::<f64>()
                } else {
                    0.0
                };
                w[k] * d.norm_squared() + pen * outside
            })
            .sum()
    };
    let per = if planar { 1 } else { 2 };
    let mut lambda = 1e-3;
    let mut pts = chain(&dirs);
    let mut c = cost(&pts);
    for _ in 0..30 {
        // Tangent basis per arm.
        let basis = tangent_basis(&dirs, planar);
        // Residual r = p - grid (3n), Jacobian d p_k / d param_(j, b) = L_j * e_(j, b), j <= k.
        // With a box, rows 3n.. are the penalty residuals sqrt(pen) * over(d) (active ones).
        let m = if boxed.is_some() { 6 * n } else { 3 * n };
        let np = per * n;
        let mut jac = DMatrix::<f64>::zeros(m, np);
        let mut r = DVector::<f64>::zeros(m);
        let sp = pen.sqrt();
        for k in 1..=n {
            let sw = w[k].sqrt();
            let d = pts[k] - grid[k];
            for i in 0..3 {
                r[3 * (k - 1) + i] = sw * d[i];
            }
            // Coordinates outside the box (their penalty rows are active).
            let active = [0, 1, 2].map(|i| k <= boxed_last && over(d[i]) != 0.0);
            for i in (0..3).filter(|&i| active[i]) {
                r[3 * n + 3 * (k - 1) + i] = sp * over(d[i]);
            }
            for j in 0..k {
                for b in 0..per {
                    let col = lengths[j] * basis[j][b];
                    for i in 0..3 {
                        jac[(3 * (k - 1) + i, per * j + b)] = sw * col[i];
                        if active[i] {
                            jac[(3 * n + 3 * (k - 1) + i, per * j + b)] = sp * col[i];
                        }
                    }
                }
            }
        }
        let jt = jac.transpose();
        let g = &jt * &r;
        if g.norm() < 1e-13 {
            break;
        }
        let h = &jt * &jac;
        let mut improved = false;
        for _ in 0..10 {
            let mut a = h.clone();
            for i in 0..np {
                a[(i, i)] += lambda * (1.0 + h[(i, i)]);
            }
            let Some(step) = a.cholesky().map(|ch| ch.solve(&(-&g))) else {
                lambda *= 10.0;
                continue;
            };
            let trial = turn(&dirs, &basis, step.as_slice(), per);
            let tp = chain(&trial);
            let tc = cost(&tp);
            if tc < c {
                dirs = trial;
                pts = tp;
                let gain = c - tc;
                c = tc;
                lambda = (lambda * 0.3).max(1e-9);
                improved = gain > 1e-16;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (dirs, pts)
}

/// Turns exact joint positions of one manipulator into its qpos coordinates, step by step.
pub struct QposTracker<'a> {
    man: &'a Manipulator,
    /// Previous hinge angles (planar) or world orientations of the arm bodies (spatial).
    prev_angles: Vec<f64>,
    prev_quats: Vec<UnitQuaternion<f64>>,
    prev_dirs: Vec<Vector3<f64>>,
    rest_angles: Vec<f64>,
}

impl<'a> QposTracker<'a> {
    /// Start from the manipulator's `start` keyframe: `start_qpos` is the model's full qpos at
    /// that keyframe.
    pub fn new(man: &'a Manipulator, start_qpos: &[f64]) -> Self {
        let n = man.arms.len();
        // Rest world orientation of each arm body (all joints at qpos0).
        let mut w = man.base_parent_quat;
        let mut rest_angles = Vec::with_capacity(n);
        for a in &man.arms {
            w *= a.body_quat;
            let d = w * a.local_vector;
            rest_angles.push(d.y.atan2(d.x));
        }
        let prev_angles = man.arms.iter().map(|a| start_qpos[a.qpos_adr]).collect();
        let prev_dirs = (0..n)
            .map(|k| (man.start[k + 1] - man.start[k]).normalize())
            .collect();
        QposTracker {
            man,
            prev_angles,
            prev_quats: man.start_body_quats.clone(),
            prev_dirs,
            rest_angles,
        }
    }

    /// Write the joint coordinates for exact positions `pts` (base first) into `qpos`.
    pub fn write(&mut self, pts: &[Vector3<f64>], qpos: &mut [f64]) {
        let man = self.man;
        match man.kind {
            JointKind::Hinge { sign } => {
                let mut prev_rel = 0.0;
                for (k, a) in man.arms.iter().enumerate() {
                    let d = pts[k + 1] - pts[k];
                    let rel = d.y.atan2(d.x) - self.rest_angles[k];
                    let dq = sign * (rel - prev_rel);
                    prev_rel = rel;
                    let q = a.qpos0[0] + dq;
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

/// Write into `q[i..i + 4]` the slerp (shortest way round) of the quaternions (w x y z) at
/// `a[i..]` and `b[i..]`.
fn slerp_into(q: &mut [f64], a: &[f64], b: &[f64], i: usize, t: f64) {
    let quat = |v: &[f64]| {
        UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            v[i],
            v[i + 1],
            v[i + 2],
            v[i + 3],
        ))
    };
    let (qa, qb) = (quat(a), quat(b));
    let qb = if qa.coords.dot(&qb.coords) < 0.0 {
        UnitQuaternion::new_unchecked(-qb.into_inner())
    } else {
        qb
    };
    let c = qa.slerp(&qb, t).quaternion().coords;
    q[i..i + 4].copy_from_slice(&[c[3], c[0], c[1], c[2]]);
}

/// Forward kinematics without MuJoCo: the joint positions (base first, tip last) and the
/// world orientation of every arm body of `man` at the model configuration `qpos`. Follows
/// MuJoCo's convention: a body's frame is its parent's, then its `pos`/`quat`, then the joint
/// rotation (hinge: about its axis by `qpos - qpos0`; ball: the qpos quaternion).
pub fn forward(man: &Manipulator, qpos: &[f64]) -> (Vec<Vector3<f64>>, Vec<UnitQuaternion<f64>>) {
    let mut pts = vec![man.base];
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_has_exact_lengths_and_stays_near_a_straight_grid_chain() {
        // 18 arms of 0.2 m whose grid offsets are all 0.02 m too long, in a straight line:
        // the worst case for errors that would accumulate arm by arm.
        let n = 18;
        let lengths = vec![0.2; n];
        let grid: Vec<Vector3<f64>> = (0..=n)
            .map(|k| Vector3::new(0.22 * k as f64, 0.0, 0.0))
            .collect();
        let p = project(&grid, Vector3::zeros(), &lengths, true, 0.0);
        for k in 0..n {
            assert!(((p[k + 1] - p[k]).norm() - 0.2).abs() < 1e-12);
        }
        // Straight is optimal here; the tip can only be 18 * 0.02 short. No better fit exists,
        // but no joint is worse than that.
        assert!((p[n] - grid[n]).norm() <= 0.36 + 1e-9);
    }

    #[test]
    fn projection_of_a_bent_chain_spreads_the_error() {
        // Zig-zag chain with lengths alternately 3% long and short: errors cancel.
        let n = 18;
        let lengths = vec![0.5; n];
        let mut grid = vec![Vector3::zeros()];
        for k in 0..n {
            let l = if k % 2 == 0 { 0.515 } else { 0.485 };
            let a: f64 = if k % 2 == 0 { 0.3 } else { -0.3 };
            let last = grid[k];
            grid.push(last + l * Vector3::new(a.cos(), a.sin(), 0.0));
        }
        let p = project(&grid, Vector3::zeros(), &lengths, true, 0.0);
        let worst = (0..=n).map(|k| (p[k] - grid[k]).norm()).fold(0.0, f64::max);
        assert!(worst < 0.03, "worst joint deviation {worst}");
    }

    /// fig6_corridor_18arms_gap60, step 62 (cell 5 cm, 18 arms of 4 cells): eight arms
    /// straight along +x, then a straight diagonal run of seven (-3, -3) offsets, each 0.243
    /// cells longer than its arm, folding back from joint 8, then three tip arms.
    fn fold_onto_a_long_diagonal_run() -> (Vec<Vector3<f64>>, Vec<f64>, f64) {
        let cell = 0.05;
        let g: [[i32; 2]; 19] = [
            [2, 40],
            [6, 40],
            [10, 40],
            [14, 40],
            [18, 40],
            [22, 40],
            [26, 40],
            [30, 40],
            [34, 40],
            [31, 37],
            [28, 34],
            [25, 31],
            [22, 28],
            [19, 25],
            [16, 22],
            [13, 19],
            [9, 18],
            [5, 17],
            [2, 20],
        ];
        let grid = g
            .iter()
            .map(|p| cell * Vector3::new(f64::from(p[0]), f64::from(p[1]), 0.0))
            .collect();
        (grid, vec![4.0 * cell; 18], cell)
    }

    #[test]
    fn a_fold_onto_a_too_long_diagonal_run_stays_within_a_cell_per_coordinate() {
        // Least squares pulls joint 8 (the fold) 1.11 cells off in y to shorten the run.
        let (grid, lengths, cell) = fold_onto_a_long_diagonal_run();
        let cheb = |v: Vector3<f64>| v.x.abs().max(v.y.abs()).max(v.z.abs());
        let worst = |p: &[Vector3<f64>]| {
            (1..p.len())
                .map(|k| cheb(p[k] - grid[k]) / cell)
                .fold(0.0, f64::max)
        };
        let plain = project(&grid, grid[0], &lengths, true, f64::INFINITY);
        assert!(
            worst(&plain) > 1.1,
            "least squares alone: {}",
            worst(&plain)
        );
        let p = project(&grid, grid[0], &lengths, true, 0.5 * cell);
        for k in 0..lengths.len() {
            assert!(((p[k + 1] - p[k]).norm() - lengths[k]).abs() < 1e-12);
            assert!(p[k + 1].z == 0.0);
        }
        // The run from joint 8 to joint 15 is 7 * 3 * sqrt(2) = 29.70 cells on the grid and
        // at most 28 cells long in fact; each of its ends can shorten it by at most sqrt(2)
        // cells per cell of deviation: no exact chain is better than 1.70 / (2 sqrt(2)) = 0.60.
        let w = worst(&p);
        assert!((0.6..=0.7).contains(&w), "worst deviation {w} cells");
        // The same chain upright in space (x, y) -> (x, 0, y), fitted as a spatial chain:
        // the box works on all three coordinates; leaving the plane does not beat the bound.
        let up: Vec<Vector3<f64>> = grid.iter().map(|g| Vector3::new(g.x, 0.0, g.y)).collect();
        let q = project(&up, up[0], &lengths, false, 0.5 * cell);
        for k in 0..lengths.len() {
            assert!(((q[k + 1] - q[k]).norm() - lengths[k]).abs() < 1e-12);
        }
        let w = (1..q.len())
            .map(|k| cheb(q[k] - up[k]) / cell)
            .fold(0.0, f64::max);
        assert!(
            (0.6..=0.7).contains(&w),
            "spatial: worst deviation {w} cells"
        );
    }

    /// A straight grid chain of three 1 m arms whose grasp point lies 2 cm short of the grid
    /// tip: pinned at both ends, the exact chain must bow out sideways (more than a cell);
    /// moving the work-piece by 2 cm straightens it.
    fn bowed() -> (Vec<Vector3<f64>>, [f64; 3]) {
        let grid = (0..4).map(|k| Vector3::new(k as f64, 0.0, 0.0)).collect();
        (grid, [1.0; 3])
    }

    #[test]
    fn a_pinned_chain_that_bows_out_is_straightened_by_moving_the_work_piece() {
        let (grid, lengths) = bowed();
        let chain = HeldChain {
            base: Vector3::zeros(),
            lengths: &lengths,
            grid,
            grasp: Vector3::zeros(),
        };
        let cell = 0.05;
        let iso = Isometry3::translation(2.98, 0.0, 0.0);
        let fixed = PoseFreedom {
            shift: 0.0,
            turn: 0.0,
        };
        let free = PoseFreedom {
            shift: 0.75 * cell,
            turn: 0.1,
        };
        let at_grid = project_held(
            std::slice::from_ref(&chain),
            iso,
            true,
            cell,
            fixed,
            &|_| true,
        );
        assert!(at_grid.deviation > cell, "{}", at_grid.deviation);
        assert_eq!(at_grid.iso, iso);
        let refined = project_held(std::slice::from_ref(&chain), iso, true, cell, free, &|_| {
            true
        });
        assert!(refined.deviation <= cell, "{}", refined.deviation);
        assert!(refined.residual < 1e-9);
        let shift = refined.iso.translation.vector - iso.translation.vector;
        assert!(shift.amax() <= 0.75 * cell + 1e-12, "{shift:?}");
        let p = &refined.chains[0];
        for k in 0..3 {
            assert!(((p[k + 1] - p[k]).norm() - 1.0).abs() < 1e-9);
        }
        assert!((p[3] - refined.iso.translation.vector).norm() < 1e-9);
        // A pose the clearance test rejects is never taken.
        let blocked = project_held(std::slice::from_ref(&chain), iso, true, cell, free, &|_| {
            false
        });
        assert_eq!(blocked.iso, iso);
        assert_eq!(blocked.deviation, at_grid.deviation);
    }
}
