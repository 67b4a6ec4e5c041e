//! The two fingerprints of a cell as the wire carries them: the 64-bit truncations of `cell::Fingerprint`, each its
//! own type so that a cell fingerprint cannot be passed where a motion fingerprint (or a request id) is expected.
//! Each is laid out as the `u64` it wraps (`docs/wire.md` lists them as `u64`).

use std::fmt;

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

use ipc_types::cell::Cell;

/// Names what can change a simulated outcome (`Cell::fingerprint`, truncated).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, ZeroCopySend)]
#[repr(C)]
pub struct CellFingerprint(pub u64);

/// Names what can change an execution time (`Cell::motion_fingerprint`, truncated).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, ZeroCopySend)]
#[repr(C)]
pub struct MotionFingerprint(pub u64);

impl CellFingerprint {
    pub fn of(cell: &Cell) -> CellFingerprint {
        CellFingerprint(cell.fingerprint.short())
    }
}

impl MotionFingerprint {
    pub fn of(cell: &Cell) -> MotionFingerprint {
        MotionFingerprint(cell.motion_fingerprint.short())
    }
}

/// 16 hex digits, as every command prints a fingerprint (`Fingerprint::hex16`).
impl fmt::Display for CellFingerprint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

/// 16 hex digits, as every command prints a fingerprint (`Fingerprint::hex16`).
impl fmt::Display for MotionFingerprint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

impl fmt::LowerHex for CellFingerprint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::LowerHex::fmt(&self.0, f)
    }
}

impl fmt::LowerHex for MotionFingerprint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::LowerHex::fmt(&self.0, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_is_laid_out_as_the_u64_it_wraps() {
        assert_eq!(std::mem::size_of::<CellFingerprint>(), std::mem::size_of::<u64>());
        assert_eq!(std::mem::align_of::<CellFingerprint>(), std::mem::align_of::<u64>());
        assert_eq!(std::mem::size_of::<MotionFingerprint>(), std::mem::size_of::<u64>());
        assert_eq!(std::mem::align_of::<MotionFingerprint>(), std::mem::align_of::<u64>());
        assert_eq!(format!("{}", CellFingerprint(0xab)), "00000000000000ab");
        assert_eq!(format!("{:016x}", MotionFingerprint(0xab)), "00000000000000ab");
    }
}
