//! The serve loop every request-answering daemon runs: wake when a client says a request is waiting, or on a
//! periodic tick, do one turn of work, and end on a termination request.
//!
//! The tick matters as much as the notification: a notification can be lost (a client that died between its
//! request and its notify, a listener created after the notify), and the tick bounds how long a request can wait
//! then; the daemons also do their periodic work (re-announcing, keeping the controller connected, refreshing
//! the status) once per turn. Each turn tells systemd's watchdog the daemon is alive.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;

use crate::open::{ServiceError, failure};
use crate::supervision;

/// Runs `turn` now and after every wake-up (a notification on `listener`, named `listener_name` in errors, or
/// `tick` passing) until a termination request; then tells systemd the daemon is stopping and returns. An error
/// of the WaitSet or of a turn ends the loop with that error.
pub fn serve_until_terminated<E: From<ServiceError>>(
    listener: &Listener<ipc::Service>,
    listener_name: &str,
    tick: Duration,
    mut turn: impl FnMut() -> Result<(), E>,
) -> Result<(), E> {
    let waitset = WaitSetBuilder::new().create::<ipc::Service>().map_err(failure("waitset", listener_name))?;
    let _wake = waitset.attach_notification(listener).map_err(failure("waitset attach", listener_name))?;
    let _tick = waitset.attach_interval(tick).map_err(failure("waitset interval", listener_name))?;
    loop {
        supervision::alive();
        turn()?;
        let run = waitset
            .wait_and_process_once_with_timeout(
                |_| {
                    // Empty the listener; each turn drains the requests themselves either way.
                    let _ = listener.try_wait(|_| {});
                    CallbackProgression::Continue
                },
                tick,
            )
            .map_err(failure("waitset wait", listener_name))?;
        // `Interrupt` is any signal cutting the wait short, a SIGCONT after a SIGSTOP included: a wake-up. A
        // SIGTERM or SIGINT among them is seen as `TerminationRequest` by the next wait, before it blocks.
        if run == WaitSetRunResult::TerminationRequest {
            supervision::stopping();
            return Ok(());
        }
    }
}
