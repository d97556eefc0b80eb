//! The distance from a segment to a box in closed form (the shortening and the clearance
//! tables ask it for every arm near a box; parry3d's GJK iterates).

use nalgebra::Vector3;

/// Distance from the segment `a`-`b` to the box of half extents `half` centred at the origin,
/// axes aligned (0 where they meet). The squared distance of the point `a + t (b - a)` is
/// convex and quadratic between the parameters where a coordinate crosses a face's plane:
/// its least value on each such piece is at the piece's ends or at the quadratic's minimum.
pub fn segment_box_distance(a: &Vector3<f64>, b: &Vector3<f64>, half: &Vector3<f64>) -> f64 {
    segment_box_nearest(a, b, half).0
}

/// [`segment_box_distance`], and the parameter `t` of a point `a + t (b - a)` of the segment
/// that distance away from the box.
pub fn segment_box_nearest(a: &Vector3<f64>, b: &Vector3<f64>, half: &Vector3<f64>) -> (f64, f64) {
    let d = b - a;
    let mut cuts = [0.0; 8];
    let mut n = 0;
    cuts[n] = 0.0;
    n += 1;
    for k in 0..3 {
        if d[k] != 0.0 {
            for face in [-half[k], half[k]] {
                let t = (face - a[k]) / d[k];
                if t > 0.0 && t < 1.0 {
                    cuts[n] = t;
                    n += 1;
                }
            }
        }
    }
    cuts[n] = 1.0;
    n += 1;
    let cuts = &mut cuts[..n];
    cuts.sort_by(f64::total_cmp);
    // Squared distance of the point at t to the box.
    let at = |t: f64| -> f64 {
        (0..3)
            .map(|k| {
                let x = a[k] + t * d[k];
                let e = (x.abs() - half[k]).max(0.0);
                e * e
            })
            .sum()
    };
    let (mut best, mut best_t) = (at(0.0), 0.0);
    let mut keep = |t: f64| {
        let x = at(t);
        if x < best {
            (best, best_t) = (x, t);
        }
    };
    keep(1.0);
    for w in cuts.windows(2) {
        let (lo, hi) = (w[0], w[1]);
        // On this piece every coordinate is above, below or inside its slab throughout.
        let mid = 0.5 * (lo + hi);
        let (mut num, mut den) = (0.0, 0.0);
        for k in 0..3 {
            let x = a[k] + mid * d[k];
            let face = if x > half[k] {
                half[k]
            } else if x < -half[k] {
                -half[k]
            } else {
                continue;
            };
            num += d[k] * (a[k] - face);
            den += d[k] * d[k];
        }
        if den > 0.0 {
            keep((-num / den).clamp(lo, hi));
        }
        keep(hi);
    }
    (best.sqrt(), best_t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Point3};
    use parry3d_f64::query;
    use parry3d_f64::shape::{Capsule, Cuboid};

    /// The closed form agrees with parry's GJK on random segments and boxes, in every
    /// relative position (apart, crossing a face, an end inside, parallel to a face).
    #[test]
    fn segment_box_distance_matches_parry() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let mut apart = 0;
        for i in 0..20_000 {
            let half = Vector3::new(
                rng.random_range(0.01..1.0),
                rng.random_range(0.01..1.0),
                rng.random_range(0.01..1.0),
            );
            let mut p = || {
                Vector3::new(
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                    rng.random_range(-2.0..2.0),
                )
            };
            let (a, mut b) = (p(), p());
            if i % 4 == 0 {
                // Parallel to a face: one coordinate the same at both ends.
                b[i % 3] = a[i % 3];
            }
            let ours = segment_box_distance(&a, &b, &half);
            let seg = Capsule::new(Point3::from(a), Point3::from(b), 0.0);
            let theirs = query::distance(
                &Isometry3::identity(),
                &seg,
                &Isometry3::identity(),
                &Cuboid::new(half),
            )
            .expect("segment and box");
            assert!(
                (ours - theirs).abs() < 1e-9,
                "{a:?} {b:?} {half:?}: {ours} against parry's {theirs}"
            );
            apart += usize::from(theirs > 0.0);
        }
        assert!(apart > 5_000 && apart < 19_000, "{apart} apart of 20000");
    }
}
