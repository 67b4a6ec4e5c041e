//! Each service's quality of service must be what `docs/wire.md` says, since another language's process opening a
//! service with other limits is refused by iceoryx2.

#![allow(clippy::expect_used)]

/// The quality-of-service rows `docs/wire.md` must contain: each service's limits as `open` creates it.
fn qos_rows() -> Vec<String> {
    use iceoryx2::prelude::PortFactory;
    use ipc_services::open;
    use ipc_wire::ServiceNames;

    let root = tempfile::tempdir().expect("a root folder");
    let prefix = format!("tpqos{}_", std::process::id());
    let root_str = format!("{}/", root.path().display());
    let node = open::node(&prefix, Some(&root_str), "wire-qos").expect("a node");
    let names = ServiceNames::new("qos");
    let request_response = |c: &iceoryx2::service::static_config::request_response::StaticConfig| {
        format!(
            "max_servers {}, max_clients {}, max_nodes {}, max_active_requests_per_client {}, \
             max_response_buffer_size {}",
            c.max_servers(),
            c.max_clients(),
            c.max_nodes(),
            c.max_active_requests_per_client(),
            c.max_response_buffer_size()
        )
    };
    let eval = open::eval(&node, &names, 0).expect("eval");
    let eval_row = format!("| `twin/<instance>/eval` | {} |", request_response(eval.static_config()));
    let bridge_exec = open::bridge_exec(&node, &names).expect("bridge exec");
    let bridge_exec_row = format!("| `bridge/exec` | {} |", request_response(bridge_exec.static_config()));
    let commands = open::planner_commands(&node, &names).expect("planner commands");
    let commands_row = format!("| `planner/command` | {} |", request_response(commands.static_config()));
    let event_settings = |c: &iceoryx2::service::static_config::event::StaticConfig| {
        format!(
            "max_notifiers {}, max_listeners {}, max_nodes {}, event_id_max_value {}",
            c.max_notifiers(),
            c.max_listeners(),
            c.max_nodes(),
            c.event_id_max_value()
        )
    };
    let event_row = |name: &str| event_settings(open::event(&node, name).expect("event").static_config());
    let events = [names.eval_requested(0), names.eval_answered(), names.announced()].map(|n| event_row(&n));
    assert!(events.iter().all(|e| *e == events[0]), "every event service has the same settings: {events:?}");
    let events_row = format!("| `twin/<instance>/eval/requested`, `twin/answered`, `twin/announced` | {} |", events[0]);
    let bridge_event_row =
        |name: &str| event_settings(open::bridge_event(&node, name).expect("bridge event").static_config());
    let bridge_events = [names.bridge_requested(), names.bridge_answered()].map(|n| bridge_event_row(&n));
    assert!(bridge_events[0] == bridge_events[1], "both bridge events have the same settings: {bridge_events:?}");
    let bridge_events_row = format!("| `bridge/exec/requested`, `bridge/answered` | {} |", bridge_events[0]);
    let pubsub = |c: &iceoryx2::service::static_config::publish_subscribe::StaticConfig| {
        format!(
            "history_size {}, subscriber_max_buffer_size {}, max_publishers {}, max_subscribers {}, max_nodes {}",
            c.history_size(),
            c.subscriber_max_buffer_size(),
            c.max_publishers(),
            c.max_subscribers(),
            c.max_nodes()
        )
    };
    let announce = open::announcements(&node, &names).expect("announcements");
    let status = open::status(&node, &names).expect("status");
    let timing = open::timing(&node, &names).expect("timing");
    let bridge_status = open::bridge_status(&node, &names).expect("bridge status");
    let rows = vec![
        eval_row,
        events_row,
        format!("| `twin/announce` | {} |", pubsub(announce.static_config())),
        format!("| `planner/status` | {} |", pubsub(status.static_config())),
        commands_row,
        bridge_exec_row,
        bridge_events_row,
        format!("| `bridge/timing` | {} |", pubsub(timing.static_config())),
        format!("| `bridge/status` | {} |", pubsub(bridge_status.static_config())),
    ];
    drop((eval, bridge_exec, commands, announce, status, timing, bridge_status, node));
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    rows
}

#[test]
fn docs_wire_md_gives_every_services_quality_of_service() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/wire.md");
    let doc = std::fs::read_to_string(&path).expect("docs/wire.md exists");
    let missing: Vec<String> = qos_rows().into_iter().filter(|row| !doc.contains(row.as_str())).collect();
    assert!(missing.is_empty(), "docs/wire.md must contain, verbatim:\n\n{}", missing.join("\n"));
}
