//! The floor of one step of the unshortened plan ([`Checker::settle`]): how close the plan
//! itself comes, in that step, to the obstacles and between arms, at the harness's spacing.

use super::{Checker, Need, Rates};
use crate::continuous::forward;

/// One gap a floor is the least of, with the rate at which it may change along the step
/// (metres per unit of the way).
#[derive(Clone, Copy)]
enum Gap {
    /// Arm `.1` of manipulator `.0` (a free one) from the obstacles (the arm's rate).
    Obstacles(usize, usize),
    /// Arm pair `p` of the checker's pairs (its pair rate).
    Pair(usize),
    /// The work-piece from the arms that may touch it (twice the fastest rate).
    WpArms,
    /// The moving work-piece from the obstacles (the fastest rate).
    Piece,
}

/// A gap at a measured sample: its value (or a lower bound of it), and for an arm's gap from
/// the obstacles the arm's speed there (metres per unit of the way; 0 for the other gaps).
type At = (f64, f64);

/// A gap still to be looked at inside a stretch of samples: its index in the step's gaps and
/// what was measured at the stretch's two ends.
type Ends = (usize, At, At);

impl Checker<'_> {
    /// The floor of the step from `a` to `b`: `margins`, or, where the straight check at the
    /// margins does not pass, the least of every gap (less a hair) over the samples at
    /// 0, 1/n, ..., 1 of the way, n such that no arm point moves more than the sample length
    /// between two.
    ///
    /// Branch and bound over the samples ([`least_over`]): a stretch between two measured
    /// samples is split (its middle sample measured) only for the gaps that could come below
    /// their floor so far inside it, given what they are at its ends and how fast they can
    /// change (an arm against the obstacles: its own rate, and its speed at each end). So the
    /// floor is the least over every sample, with fewer of them measured: on fig. 6 at
    /// 15 cm, 4,810 configurations for the 30 steps that come closer than the margins
    /// (20,510 with the rates alone), against 32,767 when every sample was asked whether a
    /// gap might be near the floor; at 60 cm 504 (4,267).
    pub(super) fn step_floor(&self, a: &[f64], b: &[f64], margins: Need) -> Need {
        if self.straight_ok(a, b, margins) {
            return margins;
        }
        self.least_over_samples(a, b, margins)
    }

    /// The least of every gap (less a hair) and `margins` over the samples of the step from
    /// `a` to `b` ([`Checker::step_floor`]), by branch and bound.
    fn least_over_samples(&self, a: &[f64], b: &[f64], margins: Need) -> Need {
        let rates = self.rates(a, b);
        let fastest = rates.fastest();
        let n = ((fastest / self.sample_len).ceil() as usize).clamp(1, 100_000);
        let wp = self.wp.as_ref();
        let mans = &self.inp.scene.manipulators;
        let mut gaps: Vec<Gap> = (mans.iter().enumerate())
            .filter(|&(mi, _)| self.free[mi])
            .flat_map(|(mi, m)| (0..m.arms.len()).map(move |k| Gap::Obstacles(mi, k)))
            .collect();
        gaps.extend((0..self.pairs.len()).map(Gap::Pair));
        if wp.is_some_and(|w| !w.pairs.is_empty()) {
            gaps.push(Gap::WpArms);
        }
        if wp.is_some_and(|w| w.moves) {
            gaps.push(Gap::Piece);
        }
        let rate = |g: Gap| match g {
            Gap::Obstacles(mi, k) => rates.arms[mi][k],
            Gap::Piece => fastest,
            Gap::Pair(p) => rates.pairs[p],
            Gap::WpArms => 2.0 * fastest,
        };
        let floor = |need: &Need, g: Gap| match g {
            Gap::Obstacles(..) => need.obstacle,
            Gap::Pair(_) | Gap::WpArms => need.arms,
            Gap::Piece => need.piece,
        };
        // Whether gap `i` surely keeps above its floor inside a stretch of `span` (a fraction
        // of the way) between two measured samples: falling at its rate from both ends, or,
        // for an arm against the obstacles, moving from each end at its speed there
        // (`ChainTravel::room_fraction`, the straight check's own bound, which holds either
        // way along the line).
        let keeps = |need: &Need, i: usize, (g0, v0): At, (g1, v1): At, span: f64| {
            let low = floor(need, gaps[i]) + 2e-9;
            if (g0 + g1 - rate(gaps[i]) * span) / 2.0 >= low {
                return true;
            }
            match gaps[i] {
                Gap::Obstacles(mi, k) if g0 >= low && g1 >= low => {
                    let chain = &rates.chains[mi];
                    chain.room_fraction(k, v0, g0 - low) + chain.room_fraction(k, v1, g1 - low)
                        >= span
                }
                _ => false,
            }
        };
        let mut need = margins;
        let measure = |need: &mut Need, s: usize, which: &[usize]| {
            self.measure((a, b, n), (s, &rates), (&gaps, which), need)
        };
        least_over((n, gaps.len()), keeps, measure, &mut need);
        need
    }

    /// The gaps `which` (indices in `gaps`) at sample `s` of `n` from `a` to `b`, each
    /// lowering its floor in `need` (less a hair): exact values, or for the obstacles a lower
    /// bound (exact where it may come below the floor).
    fn measure(
        &self,
        (a, b, n): (&[f64], &[f64], usize),
        (s, rates): (usize, &Rates),
        (gaps, which): (&[Gap], &[usize]),
        need: &mut Need,
    ) -> Vec<At> {
        let q = if s == 0 {
            a.to_vec()
        } else {
            self.at(a, b, s as f64 / n as f64)
        };
        let mans = &self.inp.scene.manipulators;
        let (pts, quats): (Vec<_>, Vec<_>) = mans.iter().map(|m| forward(m, &q)).unzip();
        // Every arm's speed here, per manipulator, when one is needed.
        let mut speeds: Vec<Option<Vec<f64>>> = vec![None; mans.len()];
        (which.iter())
            .map(|&i| match gaps[i] {
                Gap::Obstacles(mi, k) => {
                    let (least, lower) = self.obstacle_gaps(&pts, (mi, k), need.obstacle);
                    need.obstacle = need.obstacle.min(least - 1e-9);
                    let v = speeds[mi]
                        .get_or_insert_with(|| rates.chains[mi].speeds_at(&pts[mi], &quats[mi]));
                    (lower, v[k])
                }
                Gap::Pair(p) => {
                    let g = self.pair_gap(&pts, p);
                    need.arms = need.arms.min(g - 1e-9);
                    (g, 0.0)
                }
                Gap::WpArms => {
                    let w = self
                        .wp
                        .as_ref()
                        .expect("a work-piece gap has its work-piece");
                    let g = self.wp_arm_gap(w, &q, &pts);
                    need.arms = need.arms.min(g - 1e-9);
                    (g, 0.0)
                }
                Gap::Piece => {
                    let w = self
                        .wp
                        .as_ref()
                        .expect("a work-piece gap has its work-piece");
                    let g = w.obstacle_gap(&w.iso(&q), self.inp.obstacles, need.piece + 1.0);
                    need.piece = need.piece.min(g - 1e-9);
                    (g, 0.0)
                }
            })
            .collect()
    }
}

/// Branch and bound over the samples 0..=n of a step for `count` gaps: every gap measured at
/// both ends, then a stretch between two measured samples split (its middle sample measured,
/// `measure(state, s, which)` returning what it finds of the gaps `which` at sample `s` and
/// lowering their floors in `state`) for the gaps that could come below their floor so far
/// inside it: the others are those `keeps(state, i, end, end, span)` proves to stay above it
/// over the stretch (`span` a fraction of the way, the whole step being one). Every sample
/// whose gap could lower a floor by more than a hair is measured.
fn least_over<S>(
    (n, count): (usize, usize),
    keeps: impl Fn(&S, usize, At, At, f64) -> bool,
    mut measure: impl FnMut(&mut S, usize, &[usize]) -> Vec<At>,
    state: &mut S,
) {
    let all: Vec<usize> = (0..count).collect();
    let first = measure(state, 0, &all);
    let last = measure(state, n, &all);
    let ends: Vec<Ends> = (all.iter().zip(first.iter().zip(&last)))
        .map(|(&i, (&g0, &g1))| (i, g0, g1))
        .collect();
    // Depth first, the earlier half first.
    let mut stack = vec![(0, n, ends)];
    while let Some((s0, s1, ends)) = stack.pop() {
        if s1 - s0 < 2 {
            continue;
        }
        let span = (s1 - s0) as f64 / n as f64;
        let due: Vec<Ends> = (ends.into_iter())
            .filter(|&(i, g0, g1)| !keeps(state, i, g0, g1, span))
            .collect();
        if due.is_empty() {
            continue;
        }
        let mid = (s0 + s1) / 2;
        let which: Vec<usize> = due.iter().map(|d| d.0).collect();
        let at_mid = measure(state, mid, &which);
        let halves = |left: bool| -> Vec<Ends> {
            (due.iter().zip(&at_mid))
                .map(|(&(i, g0, g1), &gm)| if left { (i, g0, gm) } else { (i, gm, g1) })
                .collect()
        };
        stack.push((mid, s1, halves(false)));
        stack.push((s0, mid, halves(true)));
    }
}

#[cfg(test)]
mod tests {
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    use super::super::super::ShortenInputs;
    use super::*;
    use crate::clearance::Obstacles;
    use crate::grid::Grid;

    /// On random steps of fig. 6's chain by its corridor, with margins wide enough that most
    /// steps come closer, the branch and bound finds what measuring every gap exactly at
    /// every sample finds.
    #[test]
    fn the_floor_is_the_least_gap_over_every_sample() {
        let scene = crate::mjcf::bundled_scene("fig6_corridor_18arms_gap20");
        let obstacles = Obstacles::new(&scene.obstacles);
        let grid = Grid {
            origin: nalgebra::Vector3::zeros(),
            cell: 0.05,
            dims: [1, 1, 1],
        };
        let inp = ShortenInputs {
            scene: &scene,
            grid: &grid,
            obstacles: &obstacles,
            margin: 0.1,
            arm_margin: Some(0.02),
            held: &[],
            shorten: true,
            limits: (1.0, 2.0),
            pose_turn: None,
        };
        let checker = Checker::free(&inp);
        let margins = checker.margins();
        let mut rng = StdRng::seed_from_u64(0xf1_0012);
        let mut lowered = 0;
        for _ in 0..40 {
            let a: Vec<f64> = (scene.start_qpos.iter())
                .map(|&x| x + rng.random_range(-0.4..0.4))
                .collect();
            let b: Vec<f64> = a.iter().map(|&x| x + rng.random_range(-0.5..0.5)).collect();
            let got = checker.least_over_samples(&a, &b, margins);
            let rates = checker.rates(&a, &b);
            let n = ((rates.fastest() / checker.sample_len).ceil() as usize).clamp(1, 100_000);
            let mut want = margins;
            for s in 0..=n {
                let q = if s == 0 {
                    a.clone()
                } else {
                    checker.at(&a, &b, s as f64 / n as f64)
                };
                let pts = checker.points(&q);
                let arms = &scene.manipulators[0].arms;
                for (k, arm) in arms.iter().enumerate() {
                    for i in 0..obstacles.len() {
                        let d = obstacles.capsule_signed_distance(
                            &pts[0][k],
                            &pts[0][k + 1],
                            arm.radius,
                            i,
                        );
                        want.obstacle = want.obstacle.min(d - 1e-9);
                    }
                }
                for p in 0..checker.pairs.len() {
                    want.arms = want.arms.min(checker.pair_gap(&pts, p) - 1e-9);
                }
            }
            lowered += usize::from(want != margins);
            // Exact but for a gap within a hair of the floor, which only a full measure sees.
            assert!(
                (got.obstacle - want.obstacle).abs() <= 1e-9,
                "{got:?} {want:?}"
            );
            assert!((got.arms - want.arms).abs() <= 1e-9, "{got:?} {want:?}");
            assert_eq!(got.piece, want.piece);
        }
        assert!(
            lowered >= 10,
            "only {lowered} of 40 steps come closer than the margins"
        );
    }

    /// Gaps shaped as dips anywhere along the step (V shapes at their full rate, waves
    /// slower), several at once: the branch and bound finds each one's least sample, as
    /// measuring every sample does, and measures few of them.
    #[test]
    fn branch_and_bound_finds_every_dip() {
        let mut rng = StdRng::seed_from_u64(0xb0_0b0e);
        let (mut measured, mut samples) = (0, 0);
        for _ in 0..300 {
            let n = rng.random_range(1..2000);
            let count = rng.random_range(1..6);
            let gaps: Vec<(f64, f64, f64, bool)> = (0..count)
                .map(|_| {
                    let (low, at, rate) = (
                        rng.random_range(-0.1..0.1),
                        rng.random_range(0.0..1.0),
                        rng.random_range(0.0..3.0),
                    );
                    (low, at, rate, rng.random_bool(0.5))
                })
                .collect();
            let value = |i: usize, s: usize| {
                let (low, at, rate, wave) = gaps[i];
                let f = s as f64 / n as f64;
                if wave {
                    low + rate / 7.0 * (1.0 - (7.0 * (f - at)).cos())
                } else {
                    low + rate * (f - at).abs()
                }
            };
            let start = 0.05;
            let mut floors = vec![start; count];
            least_over(
                (n, count),
                |fl: &Vec<f64>, i, (g0, _), (g1, _), span| {
                    (g0 + g1 - gaps[i].2 * span) / 2.0 >= fl[i] + 2e-9
                },
                |fl: &mut Vec<f64>, s, which| {
                    measured += which.len();
                    (which.iter())
                        .map(|&i| {
                            let g = value(i, s);
                            fl[i] = fl[i].min(g);
                            (g, 0.0)
                        })
                        .collect()
                },
                &mut floors,
            );
            samples += (n + 1) * count;
            for (i, &got) in floors.iter().enumerate() {
                let want = (0..=n).map(|s| value(i, s)).fold(start, f64::min);
                assert!(
                    got - want <= 2e-9,
                    "gap {i} of {gaps:?}, n {n}: {got} {want}"
                );
                assert!(got >= want);
            }
        }
        assert!(measured * 10 < samples, "{measured} of {samples} measured");
    }
}
