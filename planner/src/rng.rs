//! The one generator behind every random choice of a run.
//!
//! ChaCha8 seeded from the run's seed. Its whole state (seed, stream and position) is 49 bytes, serialised with
//! the learning state, so a snapshot restored later continues with exactly the draws it would have made.

use rand::rngs::ChaCha8Rng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The generator of one run.
#[derive(PartialEq, Eq)]
pub struct SeededRng(ChaCha8Rng);

// chacha20 does not derive Clone (a cloned generator repeats its draws); a learning state is cloned on purpose,
// for snapshots and what-if runs, so the copy goes through the generator's saved state.
impl Clone for SeededRng {
    fn clone(&self) -> SeededRng {
        SeededRng::from_state(&self.state())
    }
}

impl SeededRng {
    pub fn from_seed(seed: u64) -> SeededRng {
        SeededRng(ChaCha8Rng::seed_from_u64(seed))
    }

    /// A uniform draw in `[0, 1)` from the top 53 bits of one word.
    pub fn unit(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// True with probability `p`; draws nothing when `p <= 0`, so that an ε of 0 leaves the sequence of
    /// tie-breaking draws untouched.
    pub fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.unit() < p
    }

    /// A uniform index below `n` (0 when `n` is 0 or 1, without drawing).
    pub fn below(&mut self, n: usize) -> usize {
        if n <= 1 {
            return 0;
        }
        // Rejection sampling keeps every index exactly equally likely.
        let n64 = n as u64;
        let zone = u64::MAX - (u64::MAX % n64);
        loop {
            let x = self.0.next_u64();
            if x < zone {
                return (x % n64) as usize;
            }
        }
    }

    /// A uniformly chosen item, or None from an empty slice.
    pub fn choose<T: Copy>(&mut self, items: &[T]) -> Option<T> {
        if items.is_empty() { None } else { items.get(self.below(items.len())).copied() }
    }

    /// The generator's whole state.
    pub fn state(&self) -> [u8; 49] {
        self.0.serialize_state()
    }

    pub fn from_state(state: &[u8; 49]) -> SeededRng {
        SeededRng(ChaCha8Rng::deserialize_state(state))
    }

    /// How many 32-bit words have been drawn.
    pub fn position(&self) -> u128 {
        self.0.get_word_pos()
    }
}

impl std::fmt::Debug for SeededRng {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SeededRng(at word {})", self.position())
    }
}

impl Serialize for SeededRng {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let hex: String = self.state().iter().map(|b| format!("{b:02x}")).collect();
        serializer.serialize_str(&hex)
    }
}

impl<'de> Deserialize<'de> for SeededRng {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<SeededRng, D::Error> {
        let hex = String::deserialize(deserializer)?;
        let bytes: Option<Vec<u8>> = (0..hex.len())
            .step_by(2)
            .map(|i| hex.get(i..i + 2).and_then(|pair| u8::from_str_radix(pair, 16).ok()))
            .collect();
        let state: [u8; 49] = bytes
            .and_then(|b| b.try_into().ok())
            .ok_or_else(|| serde::de::Error::custom("a generator state is 98 hex digits"))?;
        Ok(SeededRng::from_state(&state))
    }
}

/// A seed for stream `stream` of `seed` (SplitMix64 of both): the runs of an experiment, and the planner's and
/// the robot's generators within a run, draw from unrelated streams of one `--seed`.
pub fn derive_seed(seed: u64, stream: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9e37_79b9_7f4a_7c15).wrapping_add(0x6a09_e667_f3bc_c909);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The seeds of run `run` of an experiment seeded `seed`. `twinplan run --seed S` is run 0 of
/// `twinplan experiment --seed S`: its planner learns from `learning` and its controller simulator draws its noise
/// from `robot_noise`, so that the process set and the in-process experiment meet the same robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RunSeeds {
    pub run: u64,
    pub learning: u64,
    pub robot_noise: u64,
}

impl RunSeeds {
    pub fn of(seed: u64, run: u64) -> RunSeeds {
        let r = derive_seed(seed, run);
        RunSeeds { run: r, learning: derive_seed(r, 1), robot_noise: derive_seed(r, 2) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_restored_state_continues_the_same_draws() {
        let mut a = SeededRng::from_seed(42);
        for _ in 0..17 {
            a.unit();
        }
        let json = serde_json::to_string(&a).unwrap();
        let mut b: SeededRng = serde_json::from_str(&json).unwrap();
        let from_a: Vec<usize> = (0..50).map(|_| a.below(9)).collect();
        let from_b: Vec<usize> = (0..50).map(|_| b.below(9)).collect();
        assert_eq!(from_a, from_b);
        assert!(serde_json::from_str::<SeededRng>("\"00ff\"").is_err());
    }

    #[test]
    fn below_covers_every_index_and_zero_probability_draws_nothing() {
        let mut rng = SeededRng::from_seed(1);
        let mut seen = [0usize; 5];
        for _ in 0..1000 {
            seen[rng.below(5)] += 1;
        }
        assert!(seen.iter().all(|&n| n > 150), "{seen:?}");
        let before = rng.position();
        assert!(!rng.chance(0.0));
        assert_eq!(rng.below(1), 0);
        assert_eq!(rng.position(), before);
    }

    #[test]
    fn derived_seeds_differ_per_stream() {
        assert_ne!(derive_seed(1, 0), derive_seed(1, 1));
        assert_ne!(derive_seed(1, 0), derive_seed(2, 0));
        assert_eq!(derive_seed(5, 3), derive_seed(5, 3));
    }
}
