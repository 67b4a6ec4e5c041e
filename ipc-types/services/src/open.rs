//! How every process opens the services: one definition of each service's quality of service.
//!
//! iceoryx2 fixes a service's limits when the first process creates it and refuses an opener that asks for more,
//! so the planner, the simulators and any tool must ask for exactly the same settings. They all come through here.

use iceoryx2::node::{Node as IoxNode, NodeView};
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::server::ServerCreateError;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};

use ipc_wire::{
    BridgeReply, BridgeRequest, BridgeStatus, EvalRequest, EvalResult, OperatorReply, OperatorRequest, PlannerStatus,
    ServiceNames, SimAnnouncement, TimingSample,
};

pub type Node = IoxNode<ipc::Service>;
pub type EvalService = request_response::PortFactory<ipc::Service, EvalRequest, (), EvalResult, ()>;
pub type EventService = event::PortFactory<ipc::Service>;
pub type AnnouncementService = publish_subscribe::PortFactory<ipc::Service, SimAnnouncement, ()>;
pub type StatusService = publish_subscribe::PortFactory<ipc::Service, PlannerStatus, ()>;
pub type OperatorService = request_response::PortFactory<ipc::Service, OperatorRequest, (), OperatorReply, ()>;
pub type BridgeExecService = request_response::PortFactory<ipc::Service, BridgeRequest, (), BridgeReply, ()>;
pub type BridgeServer = Server<ipc::Service, BridgeRequest, (), BridgeReply, ()>;
pub type BridgeClient = Client<ipc::Service, BridgeRequest, (), BridgeReply, ()>;
pub type TimingService = publish_subscribe::PortFactory<ipc::Service, TimingSample, ()>;
pub type BridgeStatusService = publish_subscribe::PortFactory<ipc::Service, BridgeStatus, ()>;

/// The most simulators one cell's set may run (instance numbers below this; they are also event ids).
pub const MAX_SIMULATORS: u32 = 32;
/// Requests the planner keeps in flight to one simulator.
pub const MAX_PENDING_PER_SIMULATOR: usize = 4;
/// Requests one caller keeps in flight to the bridge (an execute, and collects or acknowledgements beside it).
pub const MAX_PENDING_PER_BRIDGE_CLIENT: usize = 4;
/// Callers of the bridge at once: the planner and operator commands.
pub const MAX_BRIDGE_CLIENTS: usize = 4;

/// An iceoryx2 call that failed, with the service (or node) it was about.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2 {what} {name:?}: {why}")]
pub struct ServiceError {
    pub what: &'static str,
    pub name: String,
    pub why: String,
}

impl ServiceError {
    pub fn new(what: &'static str, name: &str, why: impl std::fmt::Debug) -> ServiceError {
        ServiceError { what, name: name.to_string(), why: format!("{why:?}") }
    }
}

/// Why a server could not be created.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// A live process already serves the service: for the bridge, another bridge runs for this cell.
    #[error("iceoryx2 service {name:?} already has its {max} server(s): another process serves it")]
    AlreadyServed { name: String, max: usize },
    #[error(transparent)]
    Service(#[from] ServiceError),
}

/// Waits on `listener` up to `timeout`. A signal that cuts the wait short (SIGTERM or SIGINT, whose request the
/// caller's next termination check sees; SIGCONT after a SIGSTOP) is an early wake-up, never an error: only a
/// broken listener is.
pub fn wait_on(
    listener: &iceoryx2::port::listener::Listener<ipc::Service>,
    timeout: std::time::Duration,
    name: &str,
) -> Result<(), ServiceError> {
    match listener.timed_wait(|_| {}, timeout) {
        Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => Ok(()),
        Err(e) => Err(ServiceError::new("wait", name, e)),
    }
}

/// A `map_err` adapter: `port.create().map_err(failure("listener", &name))?`.
pub fn failure<'a, E: std::fmt::Debug>(what: &'static str, name: &'a str) -> impl FnOnce(E) -> ServiceError + 'a {
    move |e| ServiceError::new(what, name, e)
}

/// The folder that holds iceoryx2's files: `root`, or iceoryx2's default.
pub fn root_folder(root: Option<&str>) -> std::path::PathBuf {
    match root {
        Some(root) => root.into(),
        None => Config::default().global.root_path().to_string().into(),
    }
}

/// A node whose every file carries `prefix`, so runs with different prefixes never meet; `root` overrides
/// iceoryx2's root folder (the systemd units use `/run/twinplan/iceoryx2/`).
pub fn node(prefix: &str, root: Option<&str>, name: &str) -> Result<Node, ServiceError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| ServiceError::new("prefix", prefix, e))?;
    if let Some(root) = root {
        let path = Path::new(root.as_bytes()).map_err(|e| ServiceError::new("root path", root, e))?;
        config.global.set_root_path(&path);
    }
    let node_name = NodeName::new(name).map_err(|e| ServiceError::new("node name", name, e))?;
    NodeBuilder::new()
        .config(&config)
        .name(&node_name)
        .create::<ipc::Service>()
        .map_err(|e| ServiceError::new("node", name, e))
}

/// A node of one run, as `twinplan status` lists them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeEntry {
    pub name: String,
    pub pid: i32,
    /// False: its process died without cleaning up (the next process of the run removes it).
    pub alive: bool,
}

/// Every node under `prefix` (and `root`), alive or dead.
pub fn nodes(prefix: &str, root: Option<&str>) -> Result<Vec<NodeEntry>, ServiceError> {
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes()).map_err(|e| ServiceError::new("prefix", prefix, e))?;
    if let Some(root) = root {
        let path = Path::new(root.as_bytes()).map_err(|e| ServiceError::new("root path", root, e))?;
        config.global.set_root_path(&path);
    }
    let mut found = Vec::new();
    IoxNode::<ipc::Service>::list(&config, |state| {
        let (details, alive) = match &state {
            NodeState::Alive(view) => (view.details().clone(), true),
            NodeState::Dead(view) => (view.details().clone(), false),
            _ => (None, false),
        };
        if let Some(d) = details {
            found.push(NodeEntry { name: d.name().to_string(), pid: d.process_id().value(), alive });
        }
        CallbackProgression::Continue
    })
    .map_err(|e| ServiceError::new("node list", prefix, e))?;
    found.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(found)
}

/// Whether the process `pid` still holds a live node under `node`'s configuration: false once it has died (its
/// node is dead, or already cleaned away) or never had one. A node whose state cannot be read counts as alive:
/// only a known death is reported.
pub fn process_alive(node: &Node, pid: u32) -> Result<bool, ServiceError> {
    let mut alive = false;
    IoxNode::<ipc::Service>::list(node.config(), |state| {
        let live = match &state {
            NodeState::Alive(view) => view.id().pid::<ipc::Service>().ok(),
            NodeState::Inaccessible(id) | NodeState::Undefined(id) => id.pid::<ipc::Service>().ok(),
            NodeState::Dead(_) => None,
        };
        if live.is_some_and(|p| i64::from(p.value()) == i64::from(pid)) {
            alive = true;
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| ServiceError::new("node list", "liveness", e))?;
    Ok(alive)
}

/// The latest sample of a history-1 status service (the planner's or the bridge's), waiting up to `wait` for it.
pub fn latest<T: std::fmt::Debug + Copy + ZeroCopySend>(
    subscriber: &iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    wait: std::time::Duration,
) -> Option<T> {
    let deadline = std::time::Instant::now() + wait;
    loop {
        let mut last = None;
        while let Ok(Some(sample)) = subscriber.receive() {
            last = Some(*sample.payload());
        }
        if last.is_some() || std::time::Instant::now() >= deadline {
            return last;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// The planner's latest status under this node's prefix.
pub fn planner_status(
    node: &Node,
    names: &ServiceNames,
    wait: std::time::Duration,
) -> Result<Option<PlannerStatus>, ServiceError> {
    let subscriber =
        status(node, names)?.subscriber_builder().create().map_err(failure("subscriber", &names.status()))?;
    Ok(latest(&subscriber, wait))
}

/// The bridge's latest status under this node's prefix.
pub fn bridge_status_now(
    node: &Node,
    names: &ServiceNames,
    wait: std::time::Duration,
) -> Result<Option<BridgeStatus>, ServiceError> {
    let name = names.bridge_status();
    let subscriber = bridge_status(node, names)?.subscriber_builder().create().map_err(failure("subscriber", &name))?;
    Ok(latest(&subscriber, wait))
}

fn service_name(name: &str) -> Result<ServiceName, ServiceError> {
    ServiceName::new(name).map_err(|e| ServiceError::new("service name", name, e))
}

/// A request-response service's limits, fixed by its creator.
#[derive(Debug, Clone, Copy)]
struct RequestResponseLimits {
    servers: usize,
    clients: usize,
    nodes: usize,
    /// Requests in flight per client, and answers buffered per request.
    in_flight: usize,
}

/// A publish-subscribe service's limits.
#[derive(Debug, Clone, Copy)]
struct PublishSubscribeLimits {
    history: usize,
    buffer: usize,
    publishers: usize,
    subscribers: usize,
    nodes: usize,
}

/// An event service's limits.
#[derive(Debug, Clone, Copy)]
struct EventLimits {
    notifiers: usize,
    listeners: usize,
    nodes: usize,
    max_event_id: usize,
}

fn request_response<Req, Res>(
    node: &Node,
    name: &str,
    l: RequestResponseLimits,
) -> Result<request_response::PortFactory<ipc::Service, Req, (), Res, ()>, ServiceError>
where
    Req: std::fmt::Debug + ZeroCopySend + Copy + 'static,
    Res: std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    node.service_builder(&service_name(name)?)
        .request_response::<Req, Res>()
        .max_servers(l.servers)
        .max_clients(l.clients)
        .max_nodes(l.nodes)
        .max_active_requests_per_client(l.in_flight)
        .max_response_buffer_size(l.in_flight)
        .open_or_create()
        .map_err(|e| {
            use iceoryx2::service::builder::request_response::{
                RequestResponseOpenError as Open, RequestResponseOpenOrCreateError as Either,
            };
            let other_types = matches!(e, Either::RequestResponseOpenError(Open::IncompatibleRequestOrResponseType));
            open_error(name, other_types, e)
        })
}

/// Why a service could not be opened: its message types differ from ours (`OTHER_TYPES`), or iceoryx2's own reason.
fn open_error(name: &str, other_types: bool, why: impl std::fmt::Debug) -> ServiceError {
    if other_types {
        ServiceError { what: "service", name: name.to_string(), why: OTHER_TYPES.to_string() }
    } else {
        ServiceError::new("service", name, why)
    }
}

/// Why a service whose message types differ from ours (by name or size) cannot be opened. iceoryx2 refuses it
/// rather than let either side read the other's bytes by its own layout.
pub const OTHER_TYPES: &str = "the service exists with other message types than this twinplan's (a process of \
    another twinplan version, an older wire layout: docs/wire.md names each type's version); stop that process \
    or give this run another --ipc-prefix";

fn publish_subscribe<T>(
    node: &Node,
    name: &str,
    l: PublishSubscribeLimits,
) -> Result<publish_subscribe::PortFactory<ipc::Service, T, ()>, ServiceError>
where
    T: std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    node.service_builder(&service_name(name)?)
        .publish_subscribe::<T>()
        .history_size(l.history)
        .subscriber_max_buffer_size(l.buffer)
        .max_publishers(l.publishers)
        .max_subscribers(l.subscribers)
        .max_nodes(l.nodes)
        .open_or_create()
        .map_err(|e| {
            use iceoryx2::service::builder::publish_subscribe::{
                PublishSubscribeOpenError as Open, PublishSubscribeOpenOrCreateError as Either,
            };
            let other_types = matches!(e, Either::PublishSubscribeOpenError(Open::IncompatibleTypes));
            open_error(name, other_types, e)
        })
}

fn events(node: &Node, name: &str, l: EventLimits) -> Result<EventService, ServiceError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(l.notifiers)
        .max_listeners(l.listeners)
        .max_nodes(l.nodes)
        .event_id_max_value(l.max_event_id)
        .open_or_create()
        .map_err(|e| ServiceError::new("service", name, e))
}

/// A status service (history 1: a late subscriber sees the latest); a restarted publisher may come up before the
/// dead one is cleaned away.
const STATUS: PublishSubscribeLimits =
    PublishSubscribeLimits { history: 1, buffer: 1, publishers: 2, subscribers: 16, nodes: 20 };

const SIMULATORS: usize = MAX_SIMULATORS as usize;

/// Simulator `instance`'s evaluation service; a restarted simulator may come up before the dead one is cleaned away.
pub fn eval(node: &Node, names: &ServiceNames, instance: u32) -> Result<EvalService, ServiceError> {
    let limits = RequestResponseLimits { servers: 2, clients: 4, nodes: 8, in_flight: MAX_PENDING_PER_SIMULATOR };
    request_response(node, &names.eval(instance), limits)
}

/// An event service of the set (requested, answered, announced).
pub fn event(node: &Node, name: &str) -> Result<EventService, ServiceError> {
    let limits =
        EventLimits { notifiers: SIMULATORS + 4, listeners: 4, nodes: SIMULATORS + 8, max_event_id: SIMULATORS + 1 };
    events(node, name, limits)
}

/// Simulators' announcements; history keeps one per simulator for a planner that starts later.
pub fn announcements(node: &Node, names: &ServiceNames) -> Result<AnnouncementService, ServiceError> {
    let limits = PublishSubscribeLimits {
        history: SIMULATORS,
        buffer: SIMULATORS,
        publishers: SIMULATORS + 4,
        subscribers: 8,
        nodes: SIMULATORS + 8,
    };
    publish_subscribe(node, &names.announcements(), limits)
}

/// The planner's status.
pub fn status(node: &Node, names: &ServiceNames) -> Result<StatusService, ServiceError> {
    publish_subscribe(node, &names.status(), STATUS)
}

/// The planner's operator service: one planner per cell and prefix, a few operator commands at once.
pub fn planner_commands(node: &Node, names: &ServiceNames) -> Result<OperatorService, ServiceError> {
    let limits = RequestResponseLimits { servers: 1, clients: 8, nodes: 16, in_flight: 2 };
    request_response(node, &names.planner_command(), limits)
}

/// The bridge's command service. One server only: a controller has one bridge, and a second must fail to start
/// rather than share the requests (iceoryx2 would deliver each request to both).
pub fn bridge_exec(node: &Node, names: &ServiceNames) -> Result<BridgeExecService, ServiceError> {
    let limits = RequestResponseLimits {
        servers: 1,
        clients: MAX_BRIDGE_CLIENTS,
        nodes: 2 * MAX_BRIDGE_CLIENTS,
        in_flight: MAX_PENDING_PER_BRIDGE_CLIENT,
    };
    request_response(node, &names.bridge_exec(), limits)
}

/// The bridge's side of its command service; `ServeError::AlreadyServed` when another bridge is alive.
pub fn bridge_server(node: &Node, names: &ServiceNames) -> Result<BridgeServer, ServeError> {
    let name = names.bridge_exec();
    let service = bridge_exec(node, names)?;
    match service.server_builder().create() {
        Ok(server) => Ok(server),
        Err(ServerCreateError::ExceedsMaxSupportedServers) => {
            // The server in the way may be a bridge that died without cleaning up (opening cleans dead nodes,
            // but one may have died since): only a server that is still there after a cleanup is a live bridge.
            if service.try_cleanup_dead_nodes().cleanups > 0 {
                match service.server_builder().create() {
                    Ok(server) => return Ok(server),
                    Err(ServerCreateError::ExceedsMaxSupportedServers) => {}
                    Err(e) => return Err(ServiceError::new("server", &name, e).into()),
                }
            }
            Err(ServeError::AlreadyServed { name, max: service.static_config().max_servers() })
        }
        Err(e) => Err(ServiceError::new("server", &name, e).into()),
    }
}

/// A caller's side of the bridge's command service (the planner, or an operator command).
pub fn bridge_client(node: &Node, names: &ServiceNames) -> Result<BridgeClient, ServiceError> {
    let name = names.bridge_exec();
    bridge_exec(node, names)?.client_builder().create().map_err(failure("client", &name))
}

/// An event service of the bridge (`bridge_requested`, `bridge_answered`): callers notify one, the bridge the other.
pub fn bridge_event(node: &Node, name: &str) -> Result<EventService, ServiceError> {
    let limits = EventLimits {
        notifiers: MAX_BRIDGE_CLIENTS,
        listeners: MAX_BRIDGE_CLIENTS,
        nodes: 2 * MAX_BRIDGE_CLIENTS,
        max_event_id: 1,
    };
    events(node, name, limits)
}

/// Completed runs' times, for observers: no history, since nothing may learn from a sample it did not see happen.
pub fn timing(node: &Node, names: &ServiceNames) -> Result<TimingService, ServiceError> {
    let limits = PublishSubscribeLimits { history: 0, buffer: 16, publishers: 2, subscribers: 8, nodes: 10 };
    publish_subscribe(node, &names.timing(), limits)
}

/// The bridge's status.
pub fn bridge_status(node: &Node, names: &ServiceNames) -> Result<BridgeStatusService, ServiceError> {
    publish_subscribe(node, &names.bridge_status(), STATUS)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A prefix and root folder of this test alone; its shared memory is removed on drop.
    struct World {
        prefix: String,
        root: tempfile::TempDir,
    }

    impl World {
        fn new(test: &str) -> World {
            let prefix = format!("tpo{}{test}_", std::process::id());
            World { prefix, root: tempfile::tempdir().unwrap() }
        }

        fn node(&self, name: &str) -> Node {
            node(&self.prefix, Some(&format!("{}/", self.root.path().display())), name).unwrap()
        }
    }

    impl Drop for World {
        fn drop(&mut self) {
            // Shared memory ignores the root folder: it lives in /dev/shm under the prefix.
            if let Ok(entries) = std::fs::read_dir("/dev/shm") {
                for entry in entries.flatten() {
                    if entry.file_name().to_string_lossy().starts_with(&self.prefix) {
                        let _ = std::fs::remove_file(entry.path());
                    }
                }
            }
        }
    }

    #[test]
    fn a_second_bridge_server_is_refused_while_the_first_lives() {
        let world = World::new("bridge2");
        let names = ServiceNames::new("serve");
        let first_node = world.node("bridge-a");
        let second_node = world.node("bridge-b");
        let first = bridge_server(&first_node, &names).unwrap();
        match bridge_server(&second_node, &names) {
            Err(ServeError::AlreadyServed { name, max }) => {
                assert_eq!((name.as_str(), max), ("twinplan/serve/bridge/exec", 1));
            }
            other => panic!("a second server must be refused as AlreadyServed, got {other:?}"),
        }
        // Callers still connect beside the one server.
        let client = bridge_client(&second_node, &names).unwrap();
        drop(first);
        let again = bridge_server(&second_node, &names).unwrap();
        drop((client, again));
    }
}
