//! How every process opens the services: one definition of each service's quality of service.
//!
//! iceoryx2 fixes a service's limits when the first process creates it and refuses an opener that asks for more,
//! so the planner, the simulators and any tool must ask for exactly the same settings. They all come through here.

use iceoryx2::node::Node as IoxNode;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};

use super::names::ServiceNames;
use super::{EvalRequest, EvalResult, PlannerStatus, SimAnnouncement};

pub type Node = IoxNode<ipc::Service>;
pub type EvalService = request_response::PortFactory<ipc::Service, EvalRequest, (), EvalResult, ()>;
pub type EventService = event::PortFactory<ipc::Service>;
pub type AnnouncementService = publish_subscribe::PortFactory<ipc::Service, SimAnnouncement, ()>;
pub type StatusService = publish_subscribe::PortFactory<ipc::Service, PlannerStatus, ()>;

/// The most simulators one cell's set may run (instance numbers below this; they are also event ids).
pub const MAX_SIMULATORS: u32 = 32;
/// Requests the planner keeps in flight to one simulator.
pub const MAX_PENDING_PER_SIMULATOR: usize = 4;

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

/// A `map_err` adapter: `port.create().map_err(failure("listener", &name))?`.
pub fn failure<'a, E: std::fmt::Debug>(what: &'static str, name: &'a str) -> impl FnOnce(E) -> ServiceError + 'a {
    move |e| ServiceError::new(what, name, e)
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

fn service_name(name: &str) -> Result<ServiceName, ServiceError> {
    ServiceName::new(name).map_err(|e| ServiceError::new("service name", name, e))
}

/// Simulator `instance`'s evaluation service.
pub fn eval(node: &Node, names: &ServiceNames, instance: u32) -> Result<EvalService, ServiceError> {
    let name = names.eval(instance);
    node.service_builder(&service_name(&name)?)
        .request_response::<EvalRequest, EvalResult>()
        // A restarted simulator may come up before the dead one is cleaned away.
        .max_servers(2)
        .max_clients(4)
        .max_nodes(8)
        .max_active_requests_per_client(MAX_PENDING_PER_SIMULATOR)
        .max_response_buffer_size(MAX_PENDING_PER_SIMULATOR)
        .open_or_create()
        .map_err(|e| ServiceError::new("service", &name, e))
}

/// An event service of the set (requested, answered, announced).
pub fn event(node: &Node, name: &str) -> Result<EventService, ServiceError> {
    node.service_builder(&service_name(name)?)
        .event()
        .max_notifiers(MAX_SIMULATORS as usize + 4)
        .max_listeners(4)
        .max_nodes(MAX_SIMULATORS as usize + 8)
        .event_id_max_value(MAX_SIMULATORS as usize + 1)
        .open_or_create()
        .map_err(|e| ServiceError::new("service", name, e))
}

/// Simulators' announcements; history keeps one per simulator for a planner that starts later.
pub fn announcements(node: &Node, names: &ServiceNames) -> Result<AnnouncementService, ServiceError> {
    let name = names.announcements();
    node.service_builder(&service_name(&name)?)
        .publish_subscribe::<SimAnnouncement>()
        .history_size(MAX_SIMULATORS as usize)
        .subscriber_max_buffer_size(MAX_SIMULATORS as usize)
        .max_publishers(MAX_SIMULATORS as usize + 4)
        .max_subscribers(8)
        .max_nodes(MAX_SIMULATORS as usize + 8)
        .open_or_create()
        .map_err(|e| ServiceError::new("service", &name, e))
}

/// The planner's status, history 1: a late subscriber sees the latest.
pub fn status(node: &Node, names: &ServiceNames) -> Result<StatusService, ServiceError> {
    let name = names.status();
    node.service_builder(&service_name(&name)?)
        .publish_subscribe::<PlannerStatus>()
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .max_publishers(2)
        .max_subscribers(16)
        .max_nodes(20)
        .open_or_create()
        .map_err(|e| ServiceError::new("service", &name, e))
}
