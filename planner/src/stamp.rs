//! Versions of what the learner knows, for the caches derived from it.
//!
//! A cache built from the twin's answers, the flags or the measured times (the model strategy's state graph) must
//! be rebuilt whenever any of them changes, whatever the change: a count is not a version (clearing one flag and
//! setting another keeps the count). Each mutation takes a fresh [`Stamp`] from one process-wide counter, so a
//! stamp names one content: a clone keeps its stamp (same content), a roll-back to an earlier clone brings its
//! stamp back, and no later change can ever reuse a stamp. Stamps are not saved: a state read from a snapshot
//! gets fresh ones. They take no part in equality (two states that hold the same are equal, whatever their
//! history) and decide nothing the learning does.

use std::sync::atomic::{AtomicU64, Ordering};

static NEXT: AtomicU64 = AtomicU64::new(1);

/// The version of one piece of knowledge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Stamp(u64);

impl Stamp {
    /// A stamp no content had before.
    pub fn fresh() -> Stamp {
        Stamp(NEXT.fetch_add(1, Ordering::Relaxed))
    }
}

impl Default for Stamp {
    fn default() -> Stamp {
        Stamp::fresh()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stamp_is_new_and_a_copy_keeps_its_stamp() {
        let (a, b) = (Stamp::fresh(), Stamp::default());
        assert_ne!(a, b);
        let copy = a;
        assert_eq!(copy, a);
    }
}
