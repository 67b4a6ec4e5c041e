//! An evaluation request's round trip through iceoryx2, against a loopback TCP round trip of the same bytes, in
//! one run.
//!
//! Run with `cargo bench -p ipc-services --bench round_trip`. It measures; it asserts nothing. Both sides are set up
//! the way twinplan's processes are: the iceoryx2 server waits on a WaitSet for the "requested" event and answers
//! with an `EvalResult`, the client waits for the "answered" event (no spinning); the TCP server reads the
//! request's 32 bytes and writes the result's 680 bytes on a loopback socket with Nagle off. The server runs on a
//! thread of this process (its own iceoryx2 node), so only transport and wake-up are measured, never simulation.

#![allow(clippy::expect_used)]

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use ipc_services::open;
use ipc_types::{AssemblyState, Evidence, Outcome, PartId};
use ipc_wire::{CellFingerprint, EVENT_REQUEST, EvalQuery, EvalRequest, EvalResult, ServiceNames};

const WARMUP: usize = 500;
const ROUNDS: usize = 5_000;

fn main() {
    let prefix = format!("bench{}_", std::process::id());
    let root = std::env::temp_dir().join(format!("twinplan-bench-{}", std::process::id()));
    let root = format!("{}/", root.display());
    let request =
        EvalRequest::new(1, CellFingerprint(42), EvalQuery::Skill { state: AssemblyState(0b1011), skill: PartId(5) });
    let result = EvalResult::answer(
        &request,
        Outcome::Collision,
        &Evidence::none(),
        1.5,
        ipc_types::AssemblyState::EVERY_PART,
        (1, 0),
    );
    let request_bytes = std::mem::size_of::<EvalRequest>();
    let result_bytes = std::mem::size_of::<EvalResult>();

    let iceoryx2 = iceoryx2_round_trips(&prefix, &root, request, result);
    let tcp = tcp_round_trips(request_bytes, result_bytes);
    cleanup(&prefix, &root);

    println!("round trips: {ROUNDS} after {WARMUP} warm-up, request {request_bytes} B, result {result_bytes} B");
    println!("{:<10} {:>12} {:>12} {:>12}", "transport", "median µs", "p99 µs", "min µs");
    for (name, times) in [("iceoryx2", &iceoryx2), ("tcp", &tcp)] {
        println!("{name:<10} {:>12.1} {:>12.1} {:>12.1}", q(times, 0.5), q(times, 0.99), q(times, 0.0));
    }
    println!("median ratio tcp / iceoryx2: {:.2}", q(&tcp, 0.5) / q(&iceoryx2, 0.5));
}

fn iceoryx2_round_trips(prefix: &str, root: &str, request: EvalRequest, result: EvalResult) -> Vec<f64> {
    let names = ServiceNames::new("bench");
    let (ready_tx, ready_rx) = mpsc::channel();
    let (stop_tx, stop_rx) = mpsc::channel::<()>();
    let server_prefix = prefix.to_string();
    let server_root = root.to_string();
    let server_names = names.clone();
    let server = std::thread::spawn(move || {
        let node = open::node(&server_prefix, Some(&server_root), "bench-server").expect("server node");
        let eval = open::eval(&node, &server_names, 0).expect("eval service");
        let port = eval.server_builder().create().expect("server port");
        let requested = open::event(&node, &server_names.eval_requested(0)).expect("requested");
        let listener = requested.listener_builder().create().expect("listener");
        let answered = open::event(&node, &server_names.eval_answered()).expect("answered");
        let notifier = answered.notifier_builder().create().expect("notifier");
        let waitset = WaitSetBuilder::new().create::<ipc::Service>().expect("waitset");
        let _guard = waitset.attach_notification(&listener).expect("attach");
        ready_tx.send(()).expect("ready");
        loop {
            let run = waitset
                .wait_and_process_once_with_timeout(
                    |_| {
                        let _ = listener.try_wait(|_| {});
                        CallbackProgression::Continue
                    },
                    Duration::from_millis(50),
                )
                .expect("wait");
            while let Some(active) = port.receive().expect("receive") {
                active.send_copy(result).expect("respond");
                let _ = notifier.notify_with_custom_event_id(EventId::new(1));
            }
            if stop_rx.try_recv().is_ok() || matches!(run, WaitSetRunResult::TerminationRequest) {
                break;
            }
        }
    });
    ready_rx.recv().expect("the server starts");
    let node = open::node(prefix, Some(root), "bench-client").expect("client node");
    let eval = open::eval(&node, &names, 0).expect("eval service");
    let client = eval.client_builder().create().expect("client port");
    let requested = open::event(&node, &names.eval_requested(0)).expect("requested");
    let notifier = requested.notifier_builder().create().expect("notifier");
    let answered = open::event(&node, &names.eval_answered()).expect("answered");
    let listener = answered.listener_builder().create().expect("listener");
    let mut times = Vec::with_capacity(ROUNDS);
    for round in 0..WARMUP + ROUNDS {
        let started = Instant::now();
        let pending = client.send_copy(request).expect("send");
        notifier.notify_with_custom_event_id(EventId::new(EVENT_REQUEST)).expect("notify");
        loop {
            if let Some(response) = pending.receive().expect("receive") {
                assert_eq!(response.payload().request_id, request.request_id);
                break;
            }
            listener.timed_wait(|_| {}, Duration::from_millis(100)).expect("wait");
        }
        if round >= WARMUP {
            times.push(started.elapsed().as_secs_f64() * 1e6);
        }
    }
    let _ = stop_tx.send(());
    let _ = notifier.notify_with_custom_event_id(EventId::new(EVENT_REQUEST));
    server.join().expect("the server stops");
    times.sort_by(f64::total_cmp);
    times
}

fn tcp_round_trips(request_bytes: usize, result_bytes: usize) -> Vec<f64> {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind");
    let address = listener.local_addr().expect("address");
    let server = std::thread::spawn(move || {
        let (mut stream, _) = listener.accept().expect("accept");
        stream.set_nodelay(true).expect("nodelay");
        let mut request = vec![0u8; request_bytes];
        let result = vec![7u8; result_bytes];
        while stream.read_exact(&mut request).is_ok() {
            stream.write_all(&result).expect("write");
        }
    });
    let mut stream = TcpStream::connect(address).expect("connect");
    stream.set_nodelay(true).expect("nodelay");
    let request = vec![1u8; request_bytes];
    let mut result = vec![0u8; result_bytes];
    let mut times = Vec::with_capacity(ROUNDS);
    for round in 0..WARMUP + ROUNDS {
        let started = Instant::now();
        stream.write_all(&request).expect("write");
        stream.read_exact(&mut result).expect("read");
        if round >= WARMUP {
            times.push(started.elapsed().as_secs_f64() * 1e6);
        }
    }
    drop(stream);
    server.join().expect("the server stops");
    times.sort_by(f64::total_cmp);
    times
}

fn q(sorted: &[f64], quantile: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * quantile).round() as usize]
}

fn cleanup(prefix: &str, root: &str) {
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(prefix) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    let _ = std::fs::remove_dir_all(root);
}
