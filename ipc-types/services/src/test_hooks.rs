//! Fault injection for the cross-process tests: a role ends at a chosen point of its work, as a kill there would
//! end it, so that a test can place a crash exactly instead of aiming a signal by timing.
//!
//! A hook is armed by an environment variable `TWINPLAN_TEST_...` and only in a build made for tests: the cargo
//! feature `test-hooks` (which the tests' build enables through the `twinplan-tests` crate) compiles them in; in
//! any other build [`armed`] is `None` without looking at the environment, so no variable can change what a
//! release binary does. Most hooks fire once per data folder: a marker file remembers that it fired, so the
//! restarted role carries on.

use std::path::Path;

/// The value of the test hook `variable`, when hooks are compiled in and it is set.
#[cfg(feature = "test-hooks")]
pub fn armed(variable: &str) -> Option<String> {
    std::env::var(variable).ok()
}

/// The value of the test hook `variable`: never, in a build without the `test-hooks` feature.
#[cfg(not(feature = "test-hooks"))]
pub fn armed(_variable: &str) -> Option<String> {
    None
}

/// The test hook `variable` as a number.
pub fn armed_number(variable: &str) -> Option<u64> {
    armed(variable).and_then(|v| v.parse::<u64>().ok())
}

/// Whether the hook `variable` fires now: it is armed with N, `count()` (evaluated only when armed) has reached N,
/// and `marker` does not exist yet (it is created).
pub fn fires(variable: &str, count: impl FnOnce() -> u64, marker: &Path) -> bool {
    let Some(at) = armed_number(variable) else {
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

/// What a simulator does, by test hook, when it is asked one particular skill evaluation: `TWINPLAN_TEST_SIM_CRASH_ON`
/// and `TWINPLAN_TEST_SIM_PANIC_ON` hold `STATE:SKILL` (the state as a hexadecimal bitmask, the skill as its part
/// id), e.g. `0x3f:6`. Every time, not once: the simulator that is restarted dies again on the same request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimFault {
    /// The process dies by SIGSEGV, as a segfault in a dependency would kill it.
    Crash,
    /// The evaluation panics, as a library's bug inside it would.
    Panic,
}

/// The fault armed for the skill evaluation (`state`, `skill`), if any.
pub fn sim_fault(state: u128, skill: u8) -> Option<SimFault> {
    let matches = |variable: &str| armed(variable).and_then(|v| parse_pair(&v)) == Some((state, skill));
    if matches("TWINPLAN_TEST_SIM_CRASH_ON") {
        Some(SimFault::Crash)
    } else if matches("TWINPLAN_TEST_SIM_PANIC_ON") {
        Some(SimFault::Panic)
    } else {
        None
    }
}

/// `STATE:SKILL` as written in a hook's variable.
fn parse_pair(text: &str) -> Option<(u128, u8)> {
    let (state, skill) = text.trim().split_once(':')?;
    let state = u128::from_str_radix(state.trim_start_matches("0x"), 16).ok()?;
    Some((state, skill.parse().ok()?))
}

/// Ends the process by SIGSEGV with the default action (no handler of ours or of the runtime runs), as a fault in
/// a dependency's native code would.
#[cfg(feature = "test-hooks")]
pub fn die_by_segfault(where_: &str) -> ! {
    tracing::warn!(at = where_, "test hook: dying by SIGSEGV");
    // Resets SIGSEGV to its default action and raises it: the process ends as a segfault ends it.
    let _ = signal_hook::low_level::emulate_default_handler(signal_hook::consts::SIGSEGV);
    std::process::abort()
}

/// Without the `test-hooks` feature no hook is armed, so this is never reached; it still ends the process.
#[cfg(not(feature = "test-hooks"))]
pub fn die_by_segfault(where_: &str) -> ! {
    tracing::error!(at = where_, "a test hook fired in a build without test hooks");
    std::process::abort()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sim_fault_names_one_state_and_skill() {
        assert_eq!(parse_pair("0x3f:6"), Some((0x3f, 6)));
        assert_eq!(parse_pair("0:0"), Some((0, 0)));
        assert_eq!(parse_pair("3f"), None);
        assert_eq!(parse_pair("0x3f:x"), None);
    }

    #[cfg(not(feature = "test-hooks"))]
    #[test]
    fn without_the_feature_no_variable_arms_a_hook() {
        assert_eq!(armed("PATH"), None, "the environment is not even read");
        assert_eq!(sim_fault(0, 0), None);
    }
}
