//! The Universal Robots adapter behind [`crate::controller::Controller`]: one motion at a time over the codecs of
//! `ur-proto`.
//!
//! [`adapter`] drives a program through the interfaces (secondary for the script, RTDE for the edges and the pose,
//! primary for the reasons, Dashboard for recovery); [`link`] is the only IO (a reader thread per socket that always
//! drains it); [`watch`] is the sans-IO verdict on one program from the events the link delivers.

pub mod adapter;
pub mod link;
pub mod watch;
