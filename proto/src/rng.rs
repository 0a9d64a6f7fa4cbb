//! The project's one seeded random number generator.
//!
//! xoshiro256++ seeded through SplitMix64. It is written here rather than taken from `rand`
//! on purpose: a seed in a scenario file or on the command line must give the same plan and
//! the same simulated run on every machine and after every dependency upgrade, and `rand`'s
//! value streams have changed between major versions. For the same reason [`Rng::normal`]
//! computes its logarithm and cosine with `libm` (a port of musl's, the same bits on every
//! target) rather than the platform's `ln`/`cos`, whose last bit may differ between C
//! libraries; `sqrt` is correctly rounded everywhere (IEEE 754). Known-answer tests pin the
//! streams.

/// A small, fast, deterministic PRNG (xoshiro256++). Not for cryptography.
#[derive(Clone, Debug)]
pub struct Rng {
    s: [u64; 4],
}

fn splitmix64(x: &mut u64) -> u64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl Rng {
    /// A generator for `seed`; equal seeds give equal streams.
    pub fn new(seed: u64) -> Rng {
        let mut x = seed;
        Rng {
            s: [
                splitmix64(&mut x),
                splitmix64(&mut x),
                splitmix64(&mut x),
                splitmix64(&mut x),
            ],
        }
    }
    /// An independent generator derived from this seed and a stream number, for giving each
    /// component of a run (camera noise, initial pose, planner) its own stream.
    pub fn derive(seed: u64, stream: u64) -> Rng {
        Rng::new(seed ^ stream.wrapping_mul(0xD6E8_FEB8_6659_FD93).rotate_left(17))
    }
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = (s[0].wrapping_add(s[3])).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
    /// Uniform integer in [0, n); `n` must be positive.
    pub fn below(&mut self, n: u64) -> u64 {
        assert!(n > 0, "Rng::below needs n > 0");
        // Lemire's multiply-shift; the bias is below 2^-64 · n, negligible here.
        ((self.next_u64() as u128 * n as u128) >> 64) as u64
    }
    /// Standard normal sample (Box–Muller, the cosine branch; two uniforms per sample), the
    /// same bits on every platform (`libm`).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.next_f64(); // (0, 1]
        let u2 = self.next_f64();
        (-2.0 * libm::log(u1)).sqrt() * libm::cos(std::f64::consts::TAU * u2)
    }
    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.next_f64() < p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream() {
        let mut a = Rng::new(7);
        let mut b = Rng::new(7);
        let mut c = Rng::new(8);
        let va: Vec<u64> = (0..8).map(|_| a.next_u64()).collect();
        let vb: Vec<u64> = (0..8).map(|_| b.next_u64()).collect();
        let vc: Vec<u64> = (0..8).map(|_| c.next_u64()).collect();
        assert_eq!(va, vb);
        assert_ne!(va, vc);
    }

    #[test]
    fn uniform_and_normal_moments() {
        let mut r = Rng::new(1);
        let n = 100_000;
        let (mut s, mut s2, mut m) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let u = r.next_f64();
            assert!((0.0..1.0).contains(&u));
            m += u;
            let z = r.normal();
            s += z;
            s2 += z * z;
        }
        let n = n as f64;
        assert!((m / n - 0.5).abs() < 0.01);
        assert!((s / n).abs() < 0.02);
        assert!((s2 / n - 1.0).abs() < 0.03);
        for _ in 0..1000 {
            assert!(r.below(5) < 5);
        }
    }
}

/// Known answers: the streams of seed 42, pinned bit for bit. Checked independently with a
/// Python transcription of SplitMix64 + xoshiro256++ (Vigna's reference algorithm) and
/// Box–Muller over the C library's `log`/`cos`, which agree here to the last bit. A change of
/// any of these values changes every seeded plan and run: it must be deliberate.
#[cfg(test)]
mod known_answers {
    use super::*;

    #[test]
    fn next_u64_of_seed_42() {
        let mut r = Rng::new(42);
        let v: Vec<u64> = (0..4).map(|_| r.next_u64()).collect();
        assert_eq!(
            v,
            [
                15_021_278_609_987_233_951,
                5_881_210_131_331_364_753,
                18_149_643_915_985_481_100,
                12_933_668_939_759_105_464
            ]
        );
    }

    #[test]
    fn uniform_of_seed_42() {
        let mut r = Rng::new(42);
        let v: Vec<u64> = (0..4).map(|_| r.next_f64().to_bits()).collect();
        // 0.8143051451229099, 0.3188210400616611, 0.9838941681774888, 0.7011355981347556
        assert_eq!(
            v,
            [
                4_605_509_828_241_559_245,
                4_599_414_989_186_784_204,
                4_607_037_350_363_628_701,
                4_604_490_487_582_268_166
            ]
        );
    }

    #[test]
    fn normal_of_seed_42() {
        let mut r = Rng::new(42);
        let v: Vec<u64> = (0..6).map(|_| r.normal().to_bits()).collect();
        // −0.7689930538210061, −0.8684461074702454, −1.5109749830006707,
        // −0.4087085854552936, 0.6234300868627343, 0.7528964489229345
        assert_eq!(
            v,
            [
                13_828_473_730_061_329_790,
                13_829_369_523_532_040_934,
                13_832_855_682_397_830_682,
                13_824_406_296_105_320_059,
                4_603_790_578_559_049_548,
                4_604_956_707_878_912_211
            ]
        );
    }

    #[test]
    fn derived_stream_and_below() {
        let mut r = Rng::derive(42, 3);
        assert_eq!(r.next_u64(), 16_831_089_298_195_720_824);
        let v: Vec<u64> = (0..4).map(|_| r.below(10)).collect();
        assert_eq!(v, [7, 1, 4, 9]);
    }
}
