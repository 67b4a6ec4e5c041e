//! One evaluation's failure stays one evaluation's outcome: a panic inside the physics libraries (parry's EPA
//! indexing out of bounds on a part 1e308 m wide, for one) or a non-finite number in the result becomes `error`,
//! with evidence naming the stage the evaluation was in and the panic's message, instead of ending the process.
//!
//! The twin holds nothing between evaluations (every world is built afresh from the immutable cell), so nothing
//! a panic interrupted can be seen by the next evaluation: catching it is sound. A process-wide panic hook,
//! installed once, records the message and the place of a panic raised on a thread that is inside an evaluation
//! and keeps it off stderr (the caller logs the outcome as one line); any other panic goes to the hook before it.

use std::cell::{Cell, RefCell};
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;
use std::time::{Duration, Instant};

/// The time bound of one evaluation: far above any evaluation of a plausible cell (milliseconds), so that it never
/// decides a real outcome and the twin stays deterministic in practice; what makes a cell run this long (millions of
/// depth samples on a huge part) is an `error`, not a hang.
pub const TIME_BOUND: Duration = Duration::from_secs(20);

/// Where an evaluation is: what a panic or a non-finite value is reported against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stage {
    /// Building the fixed world of the state.
    Scene,
    /// Checking the part's initial pose against the world.
    InitialPose,
    /// Checking reach and the time of each segment.
    ReachAndTimes,
    /// Sweeping the gripper along segment `j`.
    Gripper(usize),
    /// Sweeping the carried part along segment `j`.
    Carried(usize),
    /// The fingers closing at waypoint `j`.
    Closing(usize),
    /// The fingers opening at waypoint `j`.
    Opening(usize),
    /// The insertion along the release segment `j` and the settling after it (rapier).
    Settling(usize),
    /// Comparing the rest pose with the goal after the release at waypoint `j`.
    Goal(usize),
    /// A transit's reach, time and sweep.
    Transit,
}

impl Stage {
    /// The segment a stage is on, for the evidence.
    pub(crate) fn segment(self) -> Option<usize> {
        match self {
            Stage::Gripper(j) | Stage::Carried(j) | Stage::Settling(j) => Some(j),
            _ => None,
        }
    }

    /// The waypoint a stage is at, for the evidence.
    pub(crate) fn waypoint(self) -> Option<usize> {
        match self {
            Stage::Closing(j) | Stage::Opening(j) | Stage::Goal(j) => Some(j),
            _ => None,
        }
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stage::Scene => f.write_str("building the scene"),
            Stage::InitialPose => f.write_str("checking the initial pose"),
            Stage::ReachAndTimes => f.write_str("checking reach and segment times"),
            Stage::Gripper(j) => write!(f, "sweeping the gripper along segment {j}"),
            Stage::Carried(j) => write!(f, "sweeping the carried part along segment {j}"),
            Stage::Closing(j) => write!(f, "closing the fingers at waypoint {j}"),
            Stage::Opening(j) => write!(f, "opening the fingers at waypoint {j}"),
            Stage::Settling(j) => write!(f, "simulating the insertion on segment {j} and the settling"),
            Stage::Goal(j) => write!(f, "checking the rest pose after the release at waypoint {j}"),
            Stage::Transit => f.write_str("sweeping the transit"),
        }
    }
}

thread_local! {
    /// Whether this thread is inside a guarded evaluation (the hook then records instead of printing).
    static INSIDE: Cell<bool> = const { Cell::new(false) };
    /// The last panic recorded on this thread inside an evaluation: its message and where it was raised.
    static LAST: RefCell<Option<String>> = const { RefCell::new(None) };
    /// When the evaluation on this thread must have ended, and whether it ran past it.
    static DEADLINE: Cell<Option<Instant>> = const { Cell::new(None) };
    static TIMED_OUT: Cell<Option<Duration>> = const { Cell::new(None) };
}

/// The loops of an evaluation (depth samples, simulation steps) ask this between steps: past the time bound, the
/// evaluation stops with an error.
pub(crate) fn in_time() -> Result<(), String> {
    match DEADLINE.with(Cell::get) {
        Some(deadline) if Instant::now() > deadline => {
            TIMED_OUT.with(|t| t.set(Some(BOUND.with(Cell::get))));
            Err("the evaluation ran past its time bound".into())
        }
        _ => Ok(()),
    }
}

/// Whether the evaluation just caught ran past its time bound (and which bound).
pub(crate) fn timed_out() -> Option<Duration> {
    TIMED_OUT.with(Cell::get)
}

thread_local! {
    static BOUND: Cell<Duration> = const { Cell::new(TIME_BOUND) };
}

static HOOK: Once = Once::new();

fn install_hook() {
    HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if INSIDE.with(Cell::get) {
                let message = payload_text(info.payload()).unwrap_or("a panic without a message").to_string();
                let place = info.location().map(|l| format!(" ({}:{})", short_path(l.file()), l.line()));
                LAST.with(|last| *last.borrow_mut() = Some(format!("{message}{}", place.unwrap_or_default())));
            } else {
                previous(info);
            }
        }));
    });
}

/// A panic's message, when it has one (`&str` or `String`, as `panic!` makes them).
fn payload_text(payload: &(dyn std::any::Any + Send)) -> Option<&str> {
    payload.downcast_ref::<&str>().copied().or_else(|| payload.downcast_ref::<String>().map(String::as_str))
}

/// A dependency's source path from the crate's own folder on (`parry3d-f64-0.31.1/src/query/epa/epa3.rs`): the
/// folder the build fetched it into says nothing to an operator.
fn short_path(file: &str) -> &str {
    const SOURCES: &str = "/registry/src/";
    match file.find(SOURCES) {
        Some(at) => {
            let rest = &file[at + SOURCES.len()..];
            rest.split_once('/').map_or(rest, |(_, crate_path)| crate_path)
        }
        None => file,
    }
}

/// Runs `f`; a panic inside it becomes `Err(message)` (with its place when the hook saw it). `bound` is its time
/// bound ([`in_time`]).
pub(crate) fn catch<T>(bound: Duration, f: impl FnOnce() -> T) -> Result<T, String> {
    install_hook();
    let outer = INSIDE.with(|inside| inside.replace(true));
    LAST.with(|last| last.borrow_mut().take());
    BOUND.with(|b| b.set(bound));
    TIMED_OUT.with(|t| t.set(None));
    let outer_deadline = DEADLINE.with(|d| d.replace(Instant::now().checked_add(bound)));
    let result = panic::catch_unwind(AssertUnwindSafe(f));
    DEADLINE.with(|d| d.set(outer_deadline));
    INSIDE.with(|inside| inside.set(outer));
    result.map_err(|payload| {
        LAST.with(|last| last.borrow_mut().take())
            .unwrap_or_else(|| payload_text(&*payload).unwrap_or("a panic without a message").to_string())
    })
}

/// The first non-finite number among `values` (named), if any.
pub(crate) fn first_non_finite<'a>(values: impl IntoIterator<Item = (&'a str, f64)>) -> Option<(&'a str, f64)> {
    values.into_iter().find(|(_, v)| !v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_inside_is_caught_with_its_message_and_place() {
        let caught = catch(TIME_BOUND, || -> u32 { panic!("index out of bounds: the len is 3 but the index is 3") });
        let message = caught.err().unwrap_or_default();
        assert!(message.starts_with("index out of bounds: the len is 3"), "{message}");
        assert!(message.contains("guard.rs:"), "the place is named: {message}");
        assert_eq!(catch(TIME_BOUND, || 7), Ok(7));
    }

    #[test]
    fn a_loop_past_the_time_bound_stops() {
        let run = catch(Duration::from_millis(20), || {
            loop {
                in_time()?;
                std::thread::sleep(Duration::from_millis(5));
            }
        });
        assert_eq!(run, Ok(Err::<(), String>("the evaluation ran past its time bound".into())));
        assert_eq!(timed_out(), Some(Duration::from_millis(20)));
        assert_eq!(in_time(), Ok(()), "no bound outside an evaluation");
    }

    #[test]
    fn a_dependencys_path_starts_at_its_crate() {
        let file = "/home/u/.cargo/registry/src/some-index-0123/parry3d-f64-0.31.1/src/query/epa/epa3.rs";
        assert_eq!(short_path(file), "parry3d-f64-0.31.1/src/query/epa/epa3.rs");
        assert_eq!(short_path("twin-sim/src/sweep.rs"), "twin-sim/src/sweep.rs");
    }
}
