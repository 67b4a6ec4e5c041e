//! What a twinplan process needs of the machine it runs on, beside the descriptions in `ipc-types`.
//!
//! `ipc-types` says what crosses a process boundary (the cell, the ids, the outcomes, the messages' layouts) and
//! does nothing with it. This crate is where those messages meet iceoryx2: [`open`] creates or opens every service
//! with the one quality of service all processes must agree on, and [`serve`] runs the loop every daemon answers
//! its requests in. Beside it sits the rest of a daemon role's
//! contract with its host: systemd's readiness and watchdog ([`supervision`]), one role per data folder
//! ([`data_lock`]), and the fault-injection hooks of the cross-process tests ([`test_hooks`], compiled in only with
//! the `test-hooks` feature). The learning core and the twin library depend on `ipc-types` alone, so the compiler
//! keeps the transport out of them.

pub mod data_lock;
pub mod open;
pub mod publish;
pub mod serve;
pub mod supervision;
pub mod test_hooks;
