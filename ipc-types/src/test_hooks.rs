//! Fault injection for the cross-process tests: a role ends at a chosen point of its work, as a kill there would
//! end it, so that a test can place a crash exactly instead of aiming a signal by timing.
//!
//! A hook is armed by an environment variable `TWINPLAN_TEST_...=N` and fires once per data folder: a marker file
//! remembers that it fired, so the restarted role carries on. Unset, a hook costs one environment look-up.

use std::path::Path;

/// Whether the hook `variable` fires now: it is armed with N, `count()` (evaluated only when armed) has reached N,
/// and `marker` does not exist yet (it is created).
pub fn fires(variable: &str, count: impl FnOnce() -> u64, marker: &Path) -> bool {
    let Some(at) = std::env::var(variable).ok().and_then(|v| v.parse::<u64>().ok()) else {
        return false;
    };
    if marker.exists() || count() < at {
        return false;
    }
    if let Err(e) = std::fs::File::create(marker).and_then(|f| f.sync_all()) {
        tracing::warn!(marker = %marker.display(), error = %e, "test hook: cannot write its marker; not firing");
        return false;
    }
    true
}

/// Ends the process at once, as SIGKILL would: no destructor, no clean-up, no answer still to be sent. The exit
/// status is the shell's for a killed process (128 + 9).
pub fn exit_as_killed(where_: &str) -> ! {
    tracing::warn!(at = where_, "test hook: ending the process as a kill would");
    std::process::exit(137)
}
