//! A peer built against an older wire layout meets the service under the same name: iceoryx2 compares the message
//! types' names and sizes, so the open is refused, and the error says why, instead of either side reading the
//! other's bytes by its own layout.

#![allow(clippy::expect_used)]

use iceoryx2::prelude::*;
use ipc_services::open;
use ipc_wire::{EvalRequest, ServiceNames};

/// `EvalResult` as version 1 had it: 680 bytes, no interaction set.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("twinplan.EvalResult.v1")]
#[repr(C)]
struct EvalResultV1 {
    bytes: [u64; 85],
}

#[test]
fn a_peer_with_the_older_eval_result_is_refused_with_the_reason() {
    let root = tempfile::tempdir().expect("a root folder");
    let prefix = format!("tpold{}_", std::process::id());
    let root_str = format!("{}/", root.path().display());
    let node = open::node(&prefix, Some(&root_str), "old-layout").expect("a node");
    let names = ServiceNames::new("old");
    let service = ServiceName::new(&names.eval(0)).expect("a service name");
    // The older simulator came first and created the service with its own result type.
    let old = node
        .service_builder(&service)
        .request_response::<EvalRequest, EvalResultV1>()
        .max_servers(2)
        .max_clients(4)
        .max_nodes(8)
        .max_active_requests_per_client(4)
        .max_response_buffer_size(4)
        .create()
        .expect("the older peer's service");
    let Err(refused) = open::eval(&node, &names, 0) else { panic!("today's types are refused on the older service") };
    assert_eq!(refused.why, open::OTHER_TYPES, "{refused}");
    assert!(refused.to_string().contains(&names.eval(0)), "the error names the service: {refused}");
    drop(old);
}
