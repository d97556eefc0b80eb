//! Where a joint can be: the points a level is restricted to ([`Within`]), the joint sets of
//! the base-rooted tower ([`joint_sets`]), the reach of the tip-rooted tower's arms
//! ([`reach`]), the bitsets over grid indices they are kept in, and the points of a new
//! level that may hold components there ([`candidates`]).

use rayon::prelude::*;

use super::level::{ArmSpace, Level};
use crate::grid::{Grid, Point, Shell, add, sub};

/// The points where a joint can be.
pub(super) enum Within {
    /// Within `radius` cells of `base`.
    Disc { base: Point, radius: f64 },
    /// The points of a bitset over grid indices.
    Set(Vec<u64>),
}

impl Within {
    /// Whether the grid point `p`, at grid index `i`, is one of them.
    #[inline]
    pub(super) fn contains(&self, i: usize, p: Point) -> bool {
        match self {
            Within::Disc { base, radius } => {
                let d = sub(p, *base);
                ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64) <= radius * radius
            }
            Within::Set(bits) => has_bit(bits, i),
        }
    }
}

/// Bit `i` of a bitset.
#[inline]
fn has_bit(bits: &[u64], i: usize) -> bool {
    bits[i / 64] >> (i % 64) & 1 == 1
}

/// Set bit `i` of a bitset.
#[inline]
pub(super) fn set_bit(bits: &mut [u64], i: usize) {
    bits[i / 64] |= 1 << (i % 64);
}

/// Bitwise or of two bitsets of the same length.
fn or_bits(mut a: Vec<u64>, b: Vec<u64>) -> Vec<u64> {
    for (x, y) in a.iter_mut().zip(b) {
        *x |= y;
    }
    a
}

/// Where each joint can be at all: `w[0]` is the base; `w[j]` holds `x + d` for every `x` in
/// `w[j - 1]` and every offset `d` of arm `j` with `(x, d)` clear (bitsets over grid indices,
/// joints `0..arms.len()`). Every configuration with clear attitudes has joint `j` in `w[j]`,
/// so a level restricted to them loses nothing; in passages, most of the reach of the arms
/// below lies behind obstacles.
pub(super) fn joint_sets(grid: &Grid, arms: &[ArmSpace], base: usize) -> Vec<Vec<u64>> {
    reach_sets(grid, &arms[..arms.len().saturating_sub(1)], base)
}

/// [`joint_sets`] through the tip: `w[j]` for joints `0..=arms.len()` (the last the tip's).
pub(super) fn reach_sets(grid: &Grid, arms: &[ArmSpace], base: usize) -> Vec<Vec<u64>> {
    let words = grid.len().div_ceil(64);
    let mut w = vec![vec![0u64; words]];
    set_bit(&mut w[0], base);
    for arm in arms {
        let prev = w.last().expect("non-empty");
        let points: Vec<usize> = (0..grid.len()).filter(|&i| has_bit(prev, i)).collect();
        // A clear attitude ends inside the grid, where the offset's index step is exact.
        let steps: Vec<isize> = arm.shell.steps(grid);
        let next = points
            .par_chunks(64)
            .fold(
                || vec![0u64; words],
                |mut m, chunk| {
                    for &x in chunk {
                        for (w, &bits) in arm.table.words(x).iter().enumerate() {
                            let mut b = bits;
                            while b != 0 {
                                let k = w * 64 + b.trailing_zeros() as usize;
                                b &= b - 1;
                                set_bit(&mut m, x.wrapping_add_signed(steps[k]));
                            }
                        }
                    }
                    m
                },
            )
            .reduce(|| vec![0u64; words], or_bits);
        w.push(next);
    }
    w
}

/// Reach of the arms from the base, in cells: `r[k]` bounds how far joint `k` can be from the
/// base (sum of the longest shell offsets of arms `1..=k`).
pub(super) fn reach(arms: &[ArmSpace]) -> Vec<f64> {
    let mut r = vec![0.0f64; arms.len() + 1];
    for (k, arm) in arms.iter().enumerate() {
        let far = arm
            .shell
            .offsets
            .iter()
            .map(|d| ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) as f64).sqrt())
            .fold(0.0, f64::max);
        r[k + 1] = r[k] + far;
    }
    r
}

/// The points `within` that may hold components at level k-1: those with a level-k node
/// on their shell, and `x_start`. In grid order.
///
/// Over a set of points (the fixed-base tower's joint sets) each point looks for a node on
/// its shell and stops at the first; over a disc (the cooperative tip tower) each node marks
/// the points whose shell holds it (the shell is symmetric: `x = pos u - d` for a node `u`
/// and an offset `d`).
pub(super) fn candidates(
    grid: &Grid,
    pts: &[Point],
    shell: &Shell,
    above: &Level,
    within: &Within,
    x_start: usize,
) -> Vec<usize> {
    let v = grid.len();
    if let Within::Set(w) = within {
        // Few points where the joint can be (the fixed-base tower): look from each of them
        // for a node on its shell, which inside the occupied region is found at once.
        let mut c: Vec<usize> = (0..v)
            .into_par_iter()
            .filter(|&x| {
                has_bit(w, x) && {
                    let p = pts[x];
                    shell.offsets.iter().any(|d| {
                        let q = add(p, *d);
                        grid.contains(q) && !above.nodes_at(grid.index(q)).is_empty()
                    })
                }
            })
            .collect();
        if let Err(at) = c.binary_search(&x_start) {
            c.insert(at, x_start);
        }
        return c;
    }
    let occupied: Vec<usize> = (0..v).filter(|&i| !above.nodes_at(i).is_empty()).collect();
    let mut marks: Vec<u64> = if occupied.len() == v {
        // Every point holds a node (the top level): every point `within` with a shell
        // offset inside the grid.
        let mut m = vec![0u64; v.div_ceil(64)];
        for (i, p) in pts.iter().enumerate() {
            if within.contains(i, *p) && shell.offsets.iter().any(|d| grid.contains(add(*p, *d))) {
                set_bit(&mut m, i);
            }
        }
        m
    } else {
        occupied
            .par_chunks(256)
            .fold(
                || vec![0u64; v.div_ceil(64)],
                |mut m, chunk| {
                    for &o in chunk {
                        let p = pts[o];
                        for d in &shell.offsets {
                            let q = sub(p, *d);
                            if grid.contains(q) {
                                let i = grid.index(q);
                                if within.contains(i, q) {
                                    set_bit(&mut m, i);
                                }
                            }
                        }
                    }
                    m
                },
            )
            .reduce(|| vec![0u64; v.div_ceil(64)], or_bits)
    };
    set_bit(&mut marks, x_start);
    (0..v).filter(|&i| has_bit(&marks, i)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tower::Tower;
    use crate::tower::testkit::{Instance, free_space, withins};
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// The joint sets are exactly the ends of the clear chains from the base, found here by
    /// enumerating every chain.
    #[test]
    fn joint_sets_are_the_ends_of_clear_chains() {
        let mut rng = StdRng::seed_from_u64(11);
        for _ in 0..12 {
            let inst = Instance::random(&mut rng, [6, 5, 1], 3..=3, 6);
            let arms = inst.arms();
            let base = inst.grid.index(inst.base);
            let w = joint_sets(&inst.grid, &arms, base);
            assert_eq!(w.len(), arms.len());
            let mut ends = vec![base];
            for (j, set) in w.iter().enumerate() {
                let mut want = vec![false; inst.grid.len()];
                for &e in &ends {
                    want[e] = true;
                }
                for (i, &w) in want.iter().enumerate() {
                    assert_eq!(has_bit(set, i), w, "joint {j}, point {i}");
                }
                let arm = &arms[j];
                let mut next: Vec<usize> = Vec::new();
                for &x in &ends {
                    for (k, d) in arm.shell.offsets.iter().enumerate() {
                        if arm.table.clear(x, k) {
                            next.push(inst.grid.index(add(inst.grid.point(x), *d)));
                        }
                    }
                }
                next.sort_unstable();
                next.dedup();
                ends = next;
            }
        }
    }

    /// A disc holds the points within its radius and no others; a set holds its bits.
    #[test]
    fn within_contains_its_points() {
        let grid = free_space([7, 6, 1]);
        let mut rng = StdRng::seed_from_u64(5);
        let mut bits = vec![0u64; grid.len().div_ceil(64)];
        let mut want = vec![false; grid.len()];
        for (i, w) in want.iter_mut().enumerate() {
            if rng.random_bool(0.3) {
                set_bit(&mut bits, i);
                *w = true;
            }
        }
        let set = Within::Set(bits);
        let disc = Within::Disc {
            base: [3, 2, 0],
            radius: 2.5,
        };
        for (i, p) in grid.points().into_iter().enumerate() {
            assert_eq!(set.contains(i, p), want[i]);
            let (dx, dy) = (f64::from(p[0] - 3), f64::from(p[1] - 2));
            assert_eq!(disc.contains(i, p), dx.hypot(dy) <= 2.5, "{p:?}");
        }
    }

    /// The reach adds up the longest offset of every arm.
    #[test]
    fn reach_sums_the_longest_offsets() {
        let mut rng = StdRng::seed_from_u64(3);
        let inst = Instance::random(&mut rng, [6, 6, 1], 3..=3, 0);
        let arms = inst.arms();
        let r = reach(&arms);
        assert_eq!(r[0], 0.0);
        for k in 1..=arms.len() {
            let step = r[k] - r[k - 1];
            assert!((step - arms[k - 1].shell.longest()).abs() < 1e-12);
        }
    }

    /// The candidates are the points `within` with a node of the level above on their
    /// shell, and the start's point, in grid order.
    #[test]
    fn candidates_are_the_points_with_a_node_on_their_shell() {
        let mut rng = StdRng::seed_from_u64(33);
        for round in 0..12 {
            let dims = if round % 2 == 1 { [4, 4, 3] } else { [7, 6, 1] };
            let inst = Instance::random(&mut rng, dims, 2..=2, 5);
            let tower = Tower::build(&inst.grid, inst.arms(), &inst.start, u64::MAX, |_| {})
                .expect("the start is clear");
            let (grid, pts) = (&inst.grid, inst.grid.points());
            for k in 1..tower.levels.len() {
                let (above, shell) = (&tower.levels[k], tower.arms[k - 1].shell);
                let x_start = rng.random_range(0..grid.len());
                for within in withins(&mut rng, grid, inst.base) {
                    let want: Vec<usize> = (0..grid.len())
                        .filter(|&x| {
                            x == x_start
                                || within.contains(x, pts[x])
                                    && shell.offsets.iter().any(|d| {
                                        let q = add(pts[x], *d);
                                        grid.contains(q)
                                            && !above.nodes_at(grid.index(q)).is_empty()
                                    })
                        })
                        .collect();
                    assert_eq!(candidates(grid, &pts, shell, above, &within, x_start), want);
                }
            }
        }
    }
}
