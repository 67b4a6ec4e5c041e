//! An isolated iceoryx2 world per test: a unique prefix and root folder, removed afterwards.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

static NEXT: AtomicUsize = AtomicUsize::new(0);

/// A prefix and root folder no other test or run uses; its files are removed on drop.
#[derive(Debug)]
pub struct IpcWorld {
    pub prefix: String,
    pub root: PathBuf,
    pub dir: PathBuf,
}

impl IpcWorld {
    pub fn new(test: &str) -> IpcWorld {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let prefix = format!("tp{}_{n}_", std::process::id());
        let dir = std::env::temp_dir().join(format!("twinplan-test-{prefix}{test}"));
        let root = dir.join("iceoryx2");
        std::fs::create_dir_all(&root).unwrap_or_else(|e| panic!("cannot create {}: {e}", root.display()));
        IpcWorld { prefix, root, dir }
    }

    /// The root folder as iceoryx2 wants it (with a trailing slash).
    pub fn root_str(&self) -> String {
        format!("{}/", self.root.display())
    }

    /// The environment a twinplan process of this world needs.
    pub fn env(&self) -> Vec<(&'static str, String)> {
        vec![("TWINPLAN_IPC_PREFIX", self.prefix.clone()), ("TWINPLAN_IPC_ROOT", self.root_str())]
    }

    /// Runs an operator command (`binary args`) against this world's process set, with `--format json`: its exit
    /// code, stdout and stderr.
    pub fn operator(&self, binary: &str, args: &[&str]) -> (Option<i32>, String, String) {
        let out = std::process::Command::new(binary)
            .args(args)
            .args(["--ipc-prefix", &self.prefix, "--format", "json"])
            .env("TWINPLAN_IPC_ROOT", self.root_str())
            .env_remove("TWINPLAN_CELL")
            .output()
            .unwrap_or_else(|e| panic!("cannot start {binary}: {e}"));
        let text = |b: &[u8]| String::from_utf8_lossy(b).into_owned();
        (out.status.code(), text(&out.stdout), text(&out.stderr))
    }

    /// A file in this test's folder.
    pub fn path(&self, name: &str) -> PathBuf {
        self.dir.join(name)
    }
}

impl Drop for IpcWorld {
    fn drop(&mut self) {
        // Shared memory ignores the root folder: it lives in /dev/shm under the prefix.
        if let Ok(entries) = std::fs::read_dir("/dev/shm") {
            for entry in entries.flatten() {
                if entry.file_name().to_string_lossy().starts_with(&self.prefix) {
                    let _ = std::fs::remove_file(entry.path());
                }
            }
        }
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// A planner-side caller of one simulator's evaluation service, for tests that check the simulator itself.
pub mod caller {
    use std::time::{Duration, Instant};

    use iceoryx2::port::client::Client;
    use iceoryx2::port::listener::Listener;
    use iceoryx2::port::notifier::Notifier;
    use iceoryx2::prelude::*;
    use ipc_services::open::{self, EvalService, EventService, Node};
    use ipc_wire::{EVENT_REQUEST, EvalRequest, EvalResult, ServiceNames};

    /// Sends requests to simulator `instance` and waits for the answers, without spinning.
    pub struct EvalCaller {
        _node: Node,
        _eval: EvalService,
        _events: (EventService, EventService),
        client: Client<ipc::Service, EvalRequest, (), EvalResult, ()>,
        notifier: Notifier<ipc::Service>,
        listener: Listener<ipc::Service>,
    }

    impl std::fmt::Debug for EvalCaller {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            f.write_str("EvalCaller")
        }
    }

    impl EvalCaller {
        pub fn new(world: &super::IpcWorld, cell_name: &str, instance: u32) -> EvalCaller {
            let names = ServiceNames::new(cell_name);
            let root = world.root_str();
            let node = open::node(&world.prefix, Some(&root), "test-caller").unwrap_or_else(|e| panic!("{e}"));
            let eval = open::eval(&node, &names, instance).unwrap_or_else(|e| panic!("{e}"));
            let client = eval.client_builder().create().unwrap_or_else(|e| panic!("client: {e:?}"));
            let requested = open::event(&node, &names.eval_requested(instance)).unwrap_or_else(|e| panic!("{e}"));
            let notifier = requested.notifier_builder().create().unwrap_or_else(|e| panic!("notifier: {e:?}"));
            let answered = open::event(&node, &names.eval_answered()).unwrap_or_else(|e| panic!("{e}"));
            let listener = answered.listener_builder().create().unwrap_or_else(|e| panic!("listener: {e:?}"));
            EvalCaller { _node: node, _eval: eval, _events: (requested, answered), client, notifier, listener }
        }

        /// Sends `request` and waits up to `limit` for its answer.
        pub fn call(&self, request: EvalRequest, limit: Duration) -> Option<EvalResult> {
            let pending = self.client.send_copy(request).unwrap_or_else(|e| panic!("send: {e:?}"));
            let _ = self.notifier.notify_with_custom_event_id(EventId::new(EVENT_REQUEST));
            let deadline = Instant::now() + limit;
            loop {
                if let Ok(Some(response)) = pending.receive() {
                    return Some(*response.payload());
                }
                let now = Instant::now();
                if now >= deadline {
                    return None;
                }
                // Wakes on the simulator's "answered" event, or after a short wait if the event was missed.
                let _ = self.listener.timed_wait(|_| {}, (deadline - now).min(Duration::from_millis(100)));
            }
        }
    }
}
