//! Grid configurations to exact-length joint positions (DESIGN §5): the least-squares fit
//! over the arm directions, its boxed rounds ([`project`]), and closed chains with the tip
//! pinned ([`project_closed`], [`close_chain`]). See the [parent module](super) for the method.

use nalgebra::{DMatrix, DVector, Vector3};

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
    let mut p = Vec::with_capacity(lengths.len() + 1);
    chain_points_into(base, lengths, dirs, &mut p);
    p
}

/// [`chain_points`] into `p` (its old contents dropped).
fn chain_points_into(
    base: Vector3<f64>,
    lengths: &[f64],
    dirs: &[Vector3<f64>],
    p: &mut Vec<Vector3<f64>>,
) {
    p.clear();
    p.push(base);
    for k in 0..lengths.len() {
        p.push(p[k] + lengths[k] * dirs[k]);
    }
}

/// Arm directions turned by `step` (`per` tangent coordinates per arm), renormalised.
fn turn(
    dirs: &[Vector3<f64>],
    basis: &[[Vector3<f64>; 2]],
    step: &[f64],
    per: usize,
) -> Vec<Vector3<f64>> {
    let mut out = Vec::with_capacity(dirs.len());
    turn_into(dirs, basis, step, per, &mut out);
    out
}

/// [`turn`] into `out` (its old contents dropped).
fn turn_into(
    dirs: &[Vector3<f64>],
    basis: &[[Vector3<f64>; 2]],
    step: &[f64],
    per: usize,
    out: &mut Vec<Vector3<f64>>,
) {
    out.clear();
    out.extend((0..dirs.len()).map(|j| {
        let mut u = dirs[j];
        for b in 0..per {
            u += step[per * j + b] * basis[j][b];
        }
        u.normalize()
    }));
}

/// Tangent directions of every unit arm direction: one (in the plane) for planar chains, two
/// for spatial ones (the second is zero for planar chains).
fn tangent_basis(dirs: &[Vector3<f64>], planar: bool) -> Vec<[Vector3<f64>; 2]> {
    let mut out = Vec::with_capacity(dirs.len());
    tangent_basis_into(dirs, planar, &mut out);
    out
}

/// [`tangent_basis`] into `out` (its old contents dropped).
fn tangent_basis_into(dirs: &[Vector3<f64>], planar: bool, out: &mut Vec<[Vector3<f64>; 2]>) {
    out.clear();
    out.extend(dirs.iter().map(|u| {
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
    }));
}

/// How far `d` lies outside `[-bound, bound]` with a box `Some((bound, _, _))` (signed), else
/// 0 ([`fit`]'s penalty).
fn box_excess(boxed: Option<(f64, f64, usize)>, d: f64) -> f64 {
    match boxed {
        Some((b, _, _)) if d.abs() > b => d - b * d.signum(),
        _ => 0.0,
    }
}

/// [`fit`]'s suffix sums at joint positions `pts`: `weight[k]` and `grad[k]` sum, over the
/// joints past arm k, the weight per coordinate (`w` plus the box penalty where a coordinate
/// is out of the box) and the weighted residuals.
fn suffix_sums(
    (pts, grid, w): (&[Vector3<f64>], &[Vector3<f64>], &[f64]),
    boxed: Option<(f64, f64, usize)>,
    weight: &mut [Vector3<f64>],
    grad: &mut [Vector3<f64>],
) {
    let n = pts.len() - 1;
    let (pen, boxed_last) = boxed.map_or((0.0, 0), |(_, p, l)| (p, l));
    (weight[n], grad[n]) = (Vector3::zeros(), Vector3::zeros());
    for k in (1..=n).rev() {
        let d = pts[k] - grid[k];
        let mut wk = Vector3::repeat(w[k]);
        let mut gk = w[k] * d;
        if k <= boxed_last {
            for i in 0..3 {
                let o = box_excess(boxed, d[i]);
                if o != 0.0 {
                    wk[i] += pen;
                    gk[i] += pen * o;
                }
            }
        }
        weight[k - 1] = weight[k] + wk;
        grad[k - 1] = grad[k] + gk;
    }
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
    let over = |d: f64| box_excess(boxed, d);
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
    let np = per * n;
    let mut lambda = 1e-3;
    let mut pts = chain(&dirs);
    let mut c = cost(&pts);
    // Buffers reused by every round and trial (the same arithmetic as fresh ones).
    let mut basis = Vec::with_capacity(n);
    // weight[k], grad[k]: the suffix sums from joint k + 1 (arm k's far end) on.
    let (mut weight, mut grad) = (vec![Vector3::zeros(); n + 1], vec![Vector3::zeros(); n + 1]);
    let (mut h, mut g) = (DMatrix::<f64>::zeros(np, np), DVector::<f64>::zeros(np));
    let (mut a, mut step) = (DMatrix::<f64>::zeros(np, np), DVector::<f64>::zeros(np));
    let (mut trial, mut tp) = (Vec::with_capacity(n), Vec::with_capacity(n + 1));
    for _ in 0..30 {
        // Tangent basis per arm.
        tangent_basis_into(&dirs, planar, &mut basis);
        // Residual r_k = p_k - grid_k, Jacobian d p_k / d param_(j, b) = L_j * e_(j, b) for
        // j < k: column (j, b) enters the rows of every joint past arm j alike. So the normal
        // equations need only suffix sums over the joints: with weight W_i(m) per coordinate
        // i (w_k plus, with a box, the penalty where coordinate i of joint k is out of it)
        // summed over k >= m, H_(jb, j'b') = sum_i c_jb[i] c_j'b'[i] W_i(max(j, j') + 1), and
        // g_jb = c_jb . G(j + 1), G(m) the suffix sum of the weighted residuals.
        suffix_sums((&pts, grid, w), boxed, &mut weight, &mut grad);
        let col = |j: usize, b: usize| lengths[j] * basis[j][b];
        // (Every entry of `h` and `g` is written below.)
        for j in 0..n {
            for b in 0..per {
                let c = col(j, b);
                g[per * j + b] = c.dot(&grad[j]);
                for j2 in 0..=j {
                    // max(j, j2) = j: the joints past arm j.
                    let wc = weight[j].component_mul(&c);
                    for b2 in 0..per {
                        let v = wc.dot(&col(j2, b2));
                        h[(per * j + b, per * j2 + b2)] = v;
                        h[(per * j2 + b2, per * j + b)] = v;
                    }
                }
            }
        }
        if g.norm() < 1e-13 {
            break;
        }
        let mut improved = false;
        for _ in 0..10 {
            a.copy_from(&h);
            for i in 0..np {
                a[(i, i)] += lambda * (1.0 + h[(i, i)]);
            }
            // The step solves (H + damping) step = -g (`solve_mut` on a copy of -g is what
            // `solve` does); the decomposition hands its matrix back for the next trial.
            let taken = std::mem::replace(&mut a, DMatrix::zeros(0, 0));
            let Some(ch) = taken.cholesky() else {
                a = DMatrix::zeros(np, np);
                lambda *= 10.0;
                continue;
            };
            step.copy_from(&g);
            step.neg_mut();
            ch.solve_mut(&mut step);
            a = ch.unpack();
            turn_into(&dirs, &basis, step.as_slice(), per, &mut trial);
            chain_points_into(base, lengths, &trial, &mut tp);
            let tc = cost(&tp);
            if tc < c {
                std::mem::swap(&mut dirs, &mut trial);
                std::mem::swap(&mut pts, &mut tp);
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
}
