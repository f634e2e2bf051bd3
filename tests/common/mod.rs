//! What several test files share: random designs, the binary and the checks of its runs
//! ([`cli`]), the GPU and its comparison with the CPU ([`gpu`]), the near test against every
//! sub-point ([`near`]), and readers of the exported files ([`files`]).
//!
//! Each test binary compiles this module and uses part of it: what one leaves unused is not
//! dead code.
#![allow(dead_code)]

pub mod cli;
pub mod files;
pub mod gpu;
pub mod near;

/// A deterministic pseudo-random generator (SplitMix64), so that sampled designs and points are
/// the same on every run and failures can be reproduced.
pub struct Rng(pub u64);

impl Rng {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn next(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    /// One of the values lo, lo + step, ..., hi.
    pub fn step(&mut self, lo: f64, hi: f64, step: f64) -> f64 {
        let n = ((hi - lo) / step).round() as u64 + 1;
        lo + step * (self.next_u64() % n) as f64
    }
    /// True once in `n`.
    pub fn one_in(&mut self, n: u64) -> bool {
        self.next_u64().is_multiple_of(n)
    }
    /// One of `xs`.
    pub fn pick<'a>(&mut self, xs: &[&'a str]) -> &'a str {
        xs[(self.next_u64() % xs.len() as u64) as usize]
    }
}

/// `count` designs of `make` from the seed `seed`, each named by its index.
pub fn draw(
    make: fn(&mut Rng) -> dexmap::design::Design,
    seed: u64,
    count: usize,
) -> Vec<dexmap::design::Design> {
    let mut rng = Rng(seed);
    (0..count)
        .map(|i| {
            let mut d = make(&mut rng);
            d.name = format!("{}-{i}", d.name);
            d
        })
        .collect()
}

/// A rotary delta over wide ranges around the preset: R ∈ [100, 300], r ∈ [0, 100],
/// L ∈ [150, 400], ℓ ∈ [1.5, 3.5]·L, θ_min ∈ [−60, 0]°, θ_max ∈ [45, 110]°, η ∈ [15, 45]°.
pub fn random_delta(rng: &mut Rng) -> dexmap::design::Design {
    let arm = rng.range(150.0, 400.0);
    dexmap::design::Design::rotary_delta(
        "random",
        rng.range(100.0, 300.0),
        rng.range(0.0, 100.0),
        arm,
        rng.range(1.5, 3.5) * arm,
        rng.range(-60.0, 0.0),
        rng.range(45.0, 110.0),
        rng.range(15.0, 45.0),
    )
    .unwrap()
}

/// A random design over docs/model.md §7's ranges (b < a, Δd = 2, η = 20°), one in five with
/// θ ≠ 0; it may not be assembled.
pub fn random_section7(rng: &mut Rng, name: &str) -> dexmap::design::Design {
    let a = rng.range(0.5, 4.0);
    let b = rng.range(0.5, a.max(0.51));
    let l = rng.range(1.0, 4.0);
    let alpha = rng.range(0.0, 105.0);
    let theta = if rng.next() < 0.2 {
        rng.range(-30.0, 30.0)
    } else {
        0.0
    };
    dexmap::design::Design::from_ratios(name, a, b, l, alpha, theta, 2.0, 20.0).unwrap()
}
