//! Seeded random number generation: every draw in a run comes from a [`SimRng`] seeded with
//! [`derive_seed`] from the cell seed, so one seed gives one result on every machine.

use rand::SeedableRng;

/// The generator used everywhere in mecbench: xoshiro256++, portable and reproducible across
/// platforms, with a fixed algorithm (unlike `rand`'s `StdRng`/`SmallRng`). It is about four
/// times faster than ChaCha8 here, which matters to SA's 2,000 proposals per call; simulation
/// needs statistical quality, not cryptographic strength.
pub type SimRng = rand_xoshiro::Xoshiro256PlusPlus;

/// SplitMix64 finaliser: a bijective mixer of 64-bit words.
fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Derives a child seed from a parent seed, a stream name and an index, so that independent
/// streams (the GD map, evaluation episodes, the scheduler's draws) never share a sequence.
pub fn derive_seed(parent: u64, stream: &str, index: u64) -> u64 {
    // FNV-1a over the stream name, then mixed with the parent and the index.
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in stream.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01B3);
    }
    mix64(mix64(parent ^ h).wrapping_add(index))
}

/// A generator for the given stream of a parent seed.
pub fn stream_rng(parent: u64, stream: &str, index: u64) -> SimRng {
    SimRng::seed_from_u64(derive_seed(parent, stream, index))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_distinct_and_stable() {
        let a = derive_seed(1, "map", 0);
        assert_eq!(a, derive_seed(1, "map", 0));
        assert_ne!(a, derive_seed(1, "map", 1));
        assert_ne!(a, derive_seed(2, "map", 0));
        assert_ne!(a, derive_seed(1, "eval", 0));
    }
}
