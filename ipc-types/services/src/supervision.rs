//! Telling systemd how a daemon role is doing: `READY=1` once it serves, and `WATCHDOG=1` from its work loop, so
//! that a loop that stops making progress (not only a process that dies) gets the unit restarted.
//!
//! Both are no-ops without `NOTIFY_SOCKET` (a role started by hand or by `twinplan run`). Pings are sent at half
//! the unit's `WatchdogSec=`, from wherever the role's loop passes [`alive`]; a role whose loop can block for a long
//! time (a skill on the robot) says so in its unit's `WatchdogSec=`.
//!
//! `TWINPLAN_TEST_STALL_LOOP_AFTER_MS=N` is a test hook (in builds with the `test-hooks` feature only): after N milliseconds the next [`alive`] blocks forever, so
//! the loop stalls while the process lives, which is what the watchdog must catch.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use sd_notify::NotifyState;

struct Watchdog {
    /// Half of `WatchdogSec=`; None without a watchdog.
    every: Option<Duration>,
    last: Option<Instant>,
    started: Instant,
    stall_after: Option<Duration>,
}

static WATCHDOG: Mutex<Option<Watchdog>> = Mutex::new(None);

fn with_watchdog<R>(f: impl FnOnce(&mut Watchdog) -> R) -> R {
    let mut guard = WATCHDOG.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    let dog = guard.get_or_insert_with(|| Watchdog {
        every: sd_notify::watchdog_enabled().map(|d| d / 2),
        last: None,
        started: Instant::now(),
        stall_after: crate::test_hooks::armed_number("TWINPLAN_TEST_STALL_LOOP_AFTER_MS").map(Duration::from_millis),
    });
    f(dog)
}

fn notify(states: &[NotifyState<'_>]) {
    if let Err(e) = sd_notify::notify(states) {
        tracing::warn!(error = %e, "cannot notify systemd");
    }
}

/// The role serves now: `READY=1` with a one-line status.
pub fn ready(status: &str) {
    with_watchdog(|_| ());
    notify(&[NotifyState::Ready, NotifyState::Status(status)]);
}

/// The role's work loop made progress: a watchdog ping when one is due.
pub fn alive() {
    let stall = with_watchdog(|dog| {
        if dog.stall_after.is_some_and(|after| dog.started.elapsed() >= after) {
            return true;
        }
        let Some(every) = dog.every else { return false };
        if dog.last.is_none_or(|t| t.elapsed() >= every) {
            dog.last = Some(Instant::now());
            notify(&[NotifyState::Watchdog]);
        }
        false
    });
    if stall {
        tracing::warn!("test hook: the work loop stalls here");
        loop {
            std::thread::sleep(Duration::from_secs(3600));
        }
    }
}

/// The role is stopping.
pub fn stopping() {
    notify(&[NotifyState::Stopping]);
}
