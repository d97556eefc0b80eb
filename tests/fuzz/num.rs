//! The seeded generator and the number perturbations shared by the model and plan mutators.

/// SplitMix64: a tiny generator whose sequence is fixed by this file alone (rand's StdRng
/// may change between rand releases, which would change what a seed replays).
pub struct Rng(u64);

impl Rng {
    /// The generator of case `case` of a run seeded `seed` (cases replay one by one).
    pub fn for_case(seed: u64, case: u64) -> Rng {
        let mut r = Rng(seed ^ case.wrapping_mul(0xA076_1D64_78BD_642F));
        r.next();
        r
    }

    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        ((self.next() >> 11) as f64 / (1u64 << 53) as f64) < p
    }

    /// One element of `items` (not empty).
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// A perturbation of one number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NumOp {
    /// Times 10^k.
    Scale(i32),
    Negate,
    Zero,
    NaN,
    /// +inf or -inf.
    Inf(bool),
    /// An integer perturbation (plan integers: grid points, sizes, indices): the new value.
    Int(i128),
}

/// Exponents for [`NumOp::Scale`]: small ones, and the large ones where squares overflow
/// (1e155 and more) or underflow.
const EXPONENTS: [i32; 16] = [
    1, 2, 3, 6, 9, 20, 100, 155, 160, 200, 300, 308, -1, -3, -155, -300,
];

impl NumOp {
    /// A random perturbation of a real number.
    pub fn random(rng: &mut Rng) -> NumOp {
        match rng.below(10) {
            0..=3 => NumOp::Scale(if rng.chance(0.8) {
                *rng.pick(&EXPONENTS)
            } else {
                rng.below(641) as i32 - 320
            }),
            4 => NumOp::Negate,
            5 => NumOp::Zero,
            6 | 7 => NumOp::NaN,
            _ => NumOp::Inf(rng.chance(0.5)),
        }
    }

    /// A random perturbation of an integer `v` (half of the time a real one instead).
    pub fn random_int(rng: &mut Rng, v: i128) -> NumOp {
        if rng.chance(0.5) {
            return NumOp::random(rng);
        }
        const BIG: [i128; 9] = [
            -1,
            1 << 22,
            i32::MAX as i128,
            i32::MAX as i128 + 1,
            i32::MIN as i128 - 1,
            u32::MAX as i128,
            i64::MAX as i128,
            u64::MAX as i128,
            1 << 40,
        ];
        NumOp::Int(match rng.below(4) {
            0 => v + 1,
            1 => v - 1,
            2 => -v,
            _ => *rng.pick(&BIG),
        })
    }

    /// `x` perturbed (reals).
    pub fn apply(self, x: f64) -> f64 {
        match self {
            NumOp::Scale(k) => {
                // 0 scales to 0: put the magnitude there instead.
                let base = if x == 0.0 { 1.0 } else { x };
                base * 10f64.powi(k)
            }
            NumOp::Negate => -x,
            NumOp::Zero => 0.0,
            NumOp::NaN => f64::NAN,
            NumOp::Inf(neg) => {
                if neg {
                    f64::NEG_INFINITY
                } else {
                    f64::INFINITY
                }
            }
            NumOp::Int(v) => v as f64,
        }
    }
}

/// `x` as MJCF text: plain for ordinary magnitudes, exponent form otherwise, and one of the
/// spellings a C parser takes for the non-finite ones.
pub fn mjcf_text(x: f64, rng: &mut Rng) -> String {
    if x.is_nan() {
        rng.pick(&["nan", "NaN", "-nan", "NAN"]).to_string()
    } else if x.is_infinite() {
        let s = *rng.pick(&["inf", "Infinity", "1e999", "INF"]);
        if x < 0.0 { format!("-{s}") } else { s.into() }
    } else if x != 0.0 && !(1e-4..1e6).contains(&x.abs()) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

/// The JSON spellings of a non-finite number (none is valid JSON; the reader must say so).
pub fn json_nonfinite(x: f64, rng: &mut Rng) -> String {
    if x.is_nan() {
        rng.pick(&["NaN", "nan", "null"]).to_string()
    } else {
        let s = *rng.pick(&["Infinity", "1e999", "inf"]);
        if x < 0.0 { format!("-{s}") } else { s.into() }
    }
}
