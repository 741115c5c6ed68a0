//! Helpers for the unit tests.

/// A reproducible stream of numbers uniform in [0, 1) from `seed` (Knuth's MMIX linear
/// congruential generator, the top 53 bits): test clouds and jitters without a dependency.
pub fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    }
}
