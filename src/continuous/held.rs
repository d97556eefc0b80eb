//! Closed chains of a held work-piece fitted together with the work-piece's pose
//! ([`project_held`]): every chain projected onto its grasp point, and the pose refined by a
//! compass search where a chain pinned at both ends would bow out.

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

use super::project_closed;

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
    // The fit at `iso`. With `below` = (deviation, residual): `None` as soon as a chain
    // leaves the worst deviation not below the first or the residual above the second (both
    // only grow chain by chain, so such a fit could not be taken; the chains after it are
    // not fitted).
    let eval = |iso: &Isometry3<f64>, below: Option<(f64, f64)>| -> Option<HeldFit> {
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
            if let Some((dev, res)) = below
                && !(fit.deviation < dev && fit.residual <= res)
            {
                return None;
            }
            fit.chains.push(p);
        }
        Some(fit)
    };
    let at = |x: &[f64; 4]| -> Isometry3<f64> {
        let t = iso.translation.vector + Vector3::new(x[0], x[1], x[2]);
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), x[3]) * iso.rotation;
        Isometry3::from_parts(Translation3::from(t), r)
    };
    let mut best = eval(&iso, None).expect("nothing is rejected");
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
                // Taken only where it lowers the worst deviation, leaves the tips as close
                // as the grid pose does, and is clear.
                let below = (best.deviation - 1e-12, grid_pose.0.max(1e-9));
                if let Some(f) = eval(&at(&y), Some(below))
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

#[cfg(test)]
mod tests {
    use super::*;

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

    /// The compass search's early rejection (a fit stops at the chain that shows it cannot be
    /// taken) takes the same poses as fitting every chain of every candidate: two and three
    /// chains pinned at both ends, bowed by random length errors, some poses refused by the
    /// clearance test, against the plain search written out here.
    #[test]
    fn stopping_a_fit_at_its_first_failing_chain_takes_the_same_poses() {
        use rand::{Rng, SeedableRng};
        let plain = |chains: &[HeldChain],
                     iso: Isometry3<f64>,
                     cell: f64,
                     freedom: PoseFreedom,
                     clear: &dyn Fn(&Isometry3<f64>) -> bool| {
            let cheb = |v: Vector3<f64>| v.x.abs().max(v.y.abs()).max(v.z.abs());
            let eval = |iso: &Isometry3<f64>| {
                let (mut res, mut dev, mut out) = (0.0f64, 0.0f64, Vec::new());
                for c in chains {
                    let tip = (iso * Point3::from(c.grasp)).coords;
                    let (p, r) = project_closed(&c.grid, c.base, c.lengths, false, tip, 0.5 * cell);
                    res = res.max(r);
                    for (a, b) in p.iter().zip(&c.grid).skip(1) {
                        dev = dev.max(cheb(a - b));
                    }
                    out.push(p);
                }
                (*iso, out, res, dev)
            };
            let mut best = eval(&iso);
            let grid_res = best.2;
            let bound = [freedom.shift, freedom.shift, freedom.shift, freedom.turn];
            let (mut x, mut size) = ([0.0f64; 4], 0.5);
            if best.3 <= cell {
                return best;
            }
            while size > 1.0 / 64.0 {
                let mut moved = false;
                for (i, &b) in bound.iter().enumerate() {
                    for sign in [1.0, -1.0] {
                        let mut y = x;
                        y[i] = (y[i] + sign * size * b).clamp(-b, b);
                        if y[i] == x[i] {
                            continue;
                        }
                        let t = iso.translation.vector + Vector3::new(y[0], y[1], y[2]);
                        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), y[3]);
                        let f = eval(&Isometry3::from_parts(t.into(), r * iso.rotation));
                        if f.3 < best.3 - 1e-12 && f.2 <= grid_res.max(1e-9) && clear(&f.0) {
                            (best, x, moved) = (f, y, true);
                        }
                    }
                }
                if !moved {
                    size *= 0.5;
                }
                if best.3 <= 0.5 * cell {
                    break;
                }
            }
            best
        };
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let cell = 0.05;
        let freedom = PoseFreedom {
            shift: 0.75 * cell,
            turn: 0.05,
        };
        let clear = |iso: &Isometry3<f64>| (iso.translation.vector.x * 1e4).round() as i64 % 3 != 0;
        let mut refined = 0;
        for case in 0..40 {
            let iso = Isometry3::translation(2.9 + rng.random_range(-0.05..0.05), 0.0, 0.5);
            let count = 2 + case % 2;
            let data: Vec<(_, Vec<Vector3<f64>>, [f64; 3], _)> = (0..count)
                .map(|m| {
                    let angle = m as f64 * std::f64::consts::TAU / count as f64;
                    let grasp = Vector3::new(0.1 * angle.cos(), 0.1 * angle.sin(), 0.0);
                    let tip = (iso * Point3::from(grasp)).coords;
                    let base = tip - Vector3::new(2.9, 0.3 * angle.sin(), 0.5);
                    let grid = (0..4)
                        .map(|k| base + (tip - base) * (k as f64 / 3.0))
                        .collect();
                    let arm = (tip - base).norm() / 3.0;
                    let lengths = [0, 1, 2].map(|_| arm * (1.0 + rng.random_range(0.002..0.012)));
                    (base, grid, lengths, grasp)
                })
                .collect();
            let chains: Vec<HeldChain> = (data.iter())
                .map(|(base, grid, lengths, grasp)| HeldChain {
                    base: *base,
                    lengths,
                    grid: grid.clone(),
                    grasp: *grasp,
                })
                .collect();
            let got = project_held(&chains, iso, false, cell, freedom, &clear);
            let want = plain(&chains, iso, cell, freedom, &clear);
            assert_eq!(got.iso, want.0, "case {case}");
            assert_eq!(got.chains, want.1, "case {case}");
            assert_eq!(
                (got.residual, got.deviation),
                (want.2, want.3),
                "case {case}"
            );
            refined += usize::from(got.iso != iso);
        }
        assert!(
            refined >= 10,
            "the search moved the pose in {refined} of 40 cases"
        );
    }
}
