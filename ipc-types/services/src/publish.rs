//! A daemon's latest status, published from a thread with a node of its own.
//!
//! iceoryx2 hands a late subscriber the history only when the publisher next looks at its connections, and a
//! daemon's work loop can sit for seconds on one call (a long twin episode, a skill on a slow robot, a controller
//! that hangs). So the loop only writes its latest value, and this thread publishes it whenever it changed and looks
//! at its connections every period: `twinplan status` answers whatever the loop is waiting on.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;
use std::time::Duration;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe;

use crate::open::{self, Node, ServiceError};

/// Where and as what the thread publishes.
#[derive(Debug, Clone)]
pub struct Publishing {
    pub prefix: String,
    pub root: Option<String>,
    /// The thread's node (a daemon's status node: `twinplan status` lists its role once).
    pub node_name: &'static str,
    /// The service's name, for the log.
    pub service_name: String,
    pub every: Duration,
}

/// The publishing thread: it ends when this is dropped.
#[derive(Debug)]
pub struct LatestPublisher {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl LatestPublisher {
    /// Opens the service on a node of its own inside the thread (iceoryx2's ipc ports stay on the thread that made
    /// them) and publishes `message(latest)` each time its sequence changes; whether opening worked comes back
    /// before this returns.
    pub fn start<T, M>(
        publishing: Publishing,
        open_service: impl FnOnce(&Node) -> Result<publish_subscribe::PortFactory<ipc::Service, M, ()>, ServiceError>
        + Send
        + 'static,
        latest: Arc<Mutex<T>>,
        message: impl Fn(&T) -> (u64, M) + Send + 'static,
    ) -> Result<LatestPublisher, ServiceError>
    where
        T: Send + 'static,
        M: std::fmt::Debug + Copy + ZeroCopySend + 'static,
    {
        let stop = Arc::new(AtomicBool::new(false));
        let (ready_sender, ready) = std::sync::mpsc::channel::<Result<(), ServiceError>>();
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("status".into())
                .spawn(move || {
                    let Publishing { prefix, root, node_name, service_name: name, every } = publishing;
                    let opened = open::node(&prefix, root.as_deref(), node_name).and_then(|node| {
                        let service = open_service(&node)?;
                        let publisher =
                            service.publisher_builder().create().map_err(open::failure("publisher", &name))?;
                        Ok((node, service, publisher))
                    });
                    let (_node, _service, publisher) = match opened {
                        Ok(ports) => {
                            let _ = ready_sender.send(Ok(()));
                            ports
                        }
                        Err(e) => {
                            let _ = ready_sender.send(Err(e));
                            return;
                        }
                    };
                    let mut sent = None;
                    while !stop.load(Ordering::Relaxed) {
                        // The latest value is plain data, whole even if a writer panicked.
                        let (sequence, sample) = message(&latest.lock().unwrap_or_else(PoisonError::into_inner));
                        if sent != Some(sequence) {
                            match publisher.send_copy(sample) {
                                Ok(_) => sent = Some(sequence),
                                Err(e) => tracing::warn!(error = ?e, service = %name, "cannot publish the status"),
                            }
                        }
                        if let Err(e) = publisher.update_connections() {
                            tracing::warn!(error = ?e, service = %name, "cannot reach the status subscribers");
                        }
                        std::thread::sleep(every);
                    }
                })
                .map_err(|e| ServiceError::new("thread", "status", e))?
        };
        let started = LatestPublisher { stop, thread: Some(thread) };
        match ready.recv() {
            Ok(Ok(())) => Ok(started),
            Ok(Err(e)) => Err(e),
            Err(e) => Err(ServiceError::new("thread", "status", e)),
        }
    }
}

impl Drop for LatestPublisher {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take()
            && thread.join().is_err()
        {
            tracing::warn!("the status thread panicked");
        }
    }
}
