//! The bridge's TCP connections to one UR controller: the only IO of the adapter.
//!
//! One connection per interface, each read by its own thread that always drains it (a controller drops an RTDE
//! client that does not read), decoding into [`LinkEvent`]s on one channel: RTDE samples, the primary interface's
//! messages, and the loss of any connection. Every event carries the generation of the link that produced it, so
//! that a late event of a closed link is never taken for one of the next. Scripts go out on the secondary
//! interface; the Dashboard is asked line by line, synchronously, with a read timeout.

use std::io::{self, BufRead, BufReader, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::sync::mpsc::Sender;
use std::thread::JoinHandle;
use std::time::Duration;

use super::watch::{ControllerMessage, Sample};
use ur_proto::address::ControllerAddress;
use ur_proto::dashboard::{self, Command, Reply};
use ur_proto::framing::FrameBuffer;
use ur_proto::modes::RuntimeState;
use ur_proto::primary::{self, MessageBody, Package};
use ur_proto::rtde::{self, DataPackage, Request};
use ur_proto::rtde_variables::{Value, VarType};
use ur_proto::secondary::encode_program;

/// The RTDE outputs the bridge subscribes to, in recipe order.
pub const RECIPE: [(&str, VarType); 7] = [
    ("timestamp", VarType::Double),
    ("runtime_state", VarType::Uint32),
    ("actual_TCP_pose", VarType::Vector6d),
    ("robot_status_bits", VarType::Uint32),
    ("safety_status_bits", VarType::Uint32),
    ("actual_digital_output_bits", VarType::Uint64),
    ("actual_digital_input_bits", VarType::Uint64),
];

/// Samples per second asked of RTDE (e-Series controllers give up to 500).
pub const RTDE_FREQUENCY: f64 = 125.0;

const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);
/// UR clients wait this long for the Dashboard's greeting, then use the shorter command timeout.
const DASHBOARD_GREETING_TIMEOUT: Duration = Duration::from_secs(10);
const DASHBOARD_TIMEOUT: Duration = Duration::from_secs(5);
const SETUP_TIMEOUT: Duration = Duration::from_secs(5);
const PRIMARY_BUFFER: usize = primary::MAX_PACKAGE_LEN * 2;

#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    Sample(Sample),
    Message(ControllerMessage),
    Lost { interface: &'static str, why: String },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Tagged {
    pub generation: u64,
    pub event: LinkEvent,
}

#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("{interface} at {socket}: {source}")]
    Io { interface: &'static str, socket: String, source: io::Error },
    #[error("{interface} at {socket}: {detail}")]
    Protocol { interface: &'static str, socket: String, detail: String },
}

/// Open connections to one controller.
#[derive(Debug)]
pub struct Link {
    generation: u64,
    address: ControllerAddress,
    streams: Vec<TcpStream>,
    secondary: TcpStream,
    dashboard: BufReader<TcpStream>,
    readers: Vec<JoinHandle<()>>,
}

fn connect(interface: &'static str, socket: &str) -> Result<TcpStream, LinkError> {
    let io = |source| LinkError::Io { interface, socket: socket.to_string(), source };
    let mut last = io::Error::new(io::ErrorKind::NotFound, "the name resolves to no address");
    for addr in socket.to_socket_addrs().map_err(io)? {
        match TcpStream::connect_timeout(&addr, CONNECT_TIMEOUT) {
            Ok(s) => {
                s.set_nodelay(true).map_err(io)?;
                return Ok(s);
            }
            Err(e) => last = e,
        }
    }
    Err(io(last))
}

impl Link {
    /// Connects to every interface, sets up the RTDE recipe and starts the readers.
    pub fn open(address: &ControllerAddress, generation: u64, events: &Sender<Tagged>) -> Result<Link, LinkError> {
        let dashboard_socket = address.socket(address.dashboard);
        let dashboard = connect("dashboard", &dashboard_socket)?;
        let mut dashboard = BufReader::new(dashboard);
        let greeting = read_line(&mut dashboard, DASHBOARD_GREETING_TIMEOUT).map_err(|source| LinkError::Io {
            interface: "dashboard",
            socket: dashboard_socket.clone(),
            source,
        })?;
        if !greeting.starts_with(dashboard::GREETING) {
            return Err(LinkError::Protocol {
                interface: "dashboard",
                socket: dashboard_socket,
                detail: format!("expected the greeting {:?}, got {greeting:?}", dashboard::GREETING),
            });
        }

        let rtde_socket = address.socket(address.rtde);
        let rtde = connect("rtde", &rtde_socket)?;
        let frames = setup_rtde(&rtde).map_err(|detail| LinkError::Protocol {
            interface: "rtde",
            socket: rtde_socket.clone(),
            detail,
        })?;
        let primary_socket = address.socket(address.primary);
        let primary = connect("primary", &primary_socket)?;
        // The controller tells a client only what happens after it is connected: wait for its first package, so
        // that a refusal of the first program is not told before the bridge listens.
        let primary_frames = first_primary_package(&primary).map_err(|detail| LinkError::Protocol {
            interface: "primary",
            socket: primary_socket,
            detail,
        })?;
        let secondary = connect("secondary", &address.socket(address.secondary))?;

        let mut link = Link {
            generation,
            address: address.clone(),
            streams: Vec::new(),
            secondary,
            dashboard,
            readers: Vec::new(),
        };
        let clone = |s: &TcpStream, interface: &'static str, socket: String| {
            s.try_clone().map_err(|source| LinkError::Io { interface, socket, source })
        };
        let rtde_reader = clone(&rtde, "rtde", rtde_socket)?;
        let primary_reader = clone(&primary, "primary", address.socket(address.primary))?;
        let secondary_reader = clone(&link.secondary, "secondary", address.socket(address.secondary))?;
        link.streams = vec![rtde, primary];
        let tx = events.clone();
        link.readers.push(std::thread::spawn(move || read_rtde(rtde_reader, frames, generation, &tx)));
        let tx = events.clone();
        link.readers.push(std::thread::spawn(move || read_primary(primary_reader, primary_frames, generation, &tx)));
        let tx = events.clone();
        link.readers.push(std::thread::spawn(move || drain("secondary", secondary_reader, generation, &tx)));
        Ok(link)
    }

    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// Sends one program on the secondary interface.
    pub fn send_script(&mut self, text: &str) -> Result<(), LinkError> {
        self.secondary.write_all(&encode_program(text)).map_err(|source| LinkError::Io {
            interface: "secondary",
            socket: self.address.socket(self.address.secondary),
            source,
        })
    }

    /// One Dashboard command and its reply.
    pub fn dashboard(&mut self, command: &Command) -> Result<Reply, LinkError> {
        let socket = self.address.socket(self.address.dashboard);
        let io = |source| LinkError::Io { interface: "dashboard", socket: socket.clone(), source };
        self.dashboard.get_mut().write_all(command.to_line().as_bytes()).map_err(io)?;
        let line = read_line(&mut self.dashboard, DASHBOARD_TIMEOUT).map_err(io)?;
        Reply::parse(command, &line).map_err(|e| LinkError::Protocol {
            interface: "dashboard",
            socket: socket.clone(),
            detail: e.to_string(),
        })
    }

    /// A Dashboard action that must succeed.
    pub fn dashboard_action(&mut self, command: &Command) -> Result<(), LinkError> {
        let reply = self.dashboard(command)?;
        if reply.is_success_for(command) {
            return Ok(());
        }
        Err(LinkError::Protocol {
            interface: "dashboard",
            socket: self.address.socket(self.address.dashboard),
            detail: format!("{:?} was refused: {}", command.to_line().trim_end(), reply.to_line().trim_end()),
        })
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        // Shutting the sockets down ends the readers' blocking reads.
        for s in self.streams.iter().chain([&self.secondary, self.dashboard.get_ref()]) {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
        for r in self.readers.drain(..) {
            let _ = r.join();
        }
    }
}

fn read_line(reader: &mut BufReader<TcpStream>, timeout: Duration) -> io::Result<String> {
    reader.get_ref().set_read_timeout(Some(timeout))?;
    let mut line = String::new();
    let n =
        reader.by_ref().take(dashboard::MAX_LINE_LEN as u64).read_line(&mut line).map_err(|e| silent(e, timeout))?;
    if n == 0 {
        return Err(io::Error::new(io::ErrorKind::UnexpectedEof, "the Dashboard closed the connection"));
    }
    Ok(line.trim_end_matches(['\n', '\r']).to_string())
}

/// A read that timed out says so, with the time it waited, rather than as the socket's `EAGAIN` ("Resource
/// temporarily unavailable (os error 11)"); any other error is kept as it is.
fn silent(e: io::Error, waited: Duration) -> io::Error {
    match e.kind() {
        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut => {
            io::Error::new(io::ErrorKind::TimedOut, format!("no answer within {} s", waited.as_secs_f64()))
        }
        _ => e,
    }
}

/// Reads frames until one decodes as a reply other than a data package or a text message.
fn next_reply(stream: &mut TcpStream, frames: &mut FrameBuffer) -> Result<rtde::Reply, String> {
    loop {
        match frames.next_frame(rtde::frame_len) {
            Ok(Some(f)) => match rtde::decode_reply(&f).map_err(|e| e.to_string())? {
                rtde::Reply::Data(_) | rtde::Reply::Text(_) => continue,
                reply => return Ok(reply),
            },
            Ok(None) => {}
            Err(e) => return Err(e.to_string()),
        }
        let mut buf = [0u8; 4096];
        let n = stream.read(&mut buf).map_err(|e| format!("while setting up: {}", silent(e, SETUP_TIMEOUT)))?;
        if n == 0 {
            return Err("the controller closed the connection while setting up".into());
        }
        frames.push(&buf[..n]).map_err(|e| e.to_string())?;
    }
}

fn setup_rtde(stream: &TcpStream) -> Result<FrameBuffer, String> {
    let mut s = stream.try_clone().map_err(|e| e.to_string())?;
    s.set_read_timeout(Some(SETUP_TIMEOUT)).map_err(|e| e.to_string())?;
    let mut frames = FrameBuffer::new(1 << 17);
    let mut ask = |s: &mut TcpStream, r: Request| -> Result<rtde::Reply, String> {
        s.write_all(&r.encode().map_err(|e| e.to_string())?).map_err(|e| e.to_string())?;
        next_reply(s, &mut frames)
    };
    match ask(&mut s, Request::RequestProtocolVersion { version: rtde::PROTOCOL_VERSION })? {
        rtde::Reply::ProtocolVersion { accepted: true } => {}
        other => return Err(format!("protocol version {} refused: {other:?}", rtde::PROTOCOL_VERSION)),
    }
    let variables = RECIPE.iter().map(|(n, _)| n.to_string()).collect();
    match ask(&mut s, Request::SetupOutputs { frequency: RTDE_FREQUENCY, variables })? {
        rtde::Reply::OutputsSetUp { types, .. } => {
            for ((name, want), got) in RECIPE.iter().zip(&types) {
                if *got != rtde::RecipeType::Known(*want) {
                    return Err(format!("output {name} is {} on this controller, not {}", got.name(), want.name()));
                }
            }
        }
        other => return Err(format!("the output recipe was not set up: {other:?}")),
    }
    match ask(&mut s, Request::Start)? {
        rtde::Reply::Started { accepted: true } => {}
        other => return Err(format!("the stream did not start: {other:?}")),
    }
    s.set_read_timeout(None).map_err(|e| e.to_string())?;
    Ok(frames)
}

fn sample(data: &DataPackage) -> Result<Sample, String> {
    let types: Vec<VarType> = RECIPE.iter().map(|(_, t)| *t).collect();
    match data.values(&types).map_err(|e| e.to_string())?.as_slice() {
        [
            Value::Double(t),
            Value::Uint32(runtime),
            Value::Vector6d(tcp),
            Value::Uint32(robot_bits),
            Value::Uint32(safety_bits),
            Value::Uint64(outputs),
            Value::Uint64(inputs),
        ] => {
            if !t.is_finite() || tcp.iter().any(|x| !x.is_finite()) {
                return Err(format!("a data package carries a non-finite value (timestamp {t}, pose {tcp:?})"));
            }
            Ok(Sample {
                t: *t,
                runtime: RuntimeState::from_code(*runtime),
                tcp: *tcp,
                robot_bits: *robot_bits,
                safety_bits: *safety_bits,
                outputs: *outputs,
                inputs: *inputs,
            })
        }
        other => Err(format!("a data package does not match the recipe: {other:?}")),
    }
}

fn send(tx: &Sender<Tagged>, generation: u64, event: LinkEvent) -> bool {
    tx.send(Tagged { generation, event }).is_ok()
}

fn lost(tx: &Sender<Tagged>, generation: u64, interface: &'static str, why: String) {
    send(tx, generation, LinkEvent::Lost { interface, why });
}

fn read_rtde(mut stream: TcpStream, mut frames: FrameBuffer, generation: u64, tx: &Sender<Tagged>) {
    let mut buf = vec![0u8; 1 << 16];
    loop {
        loop {
            let frame = match frames.next_frame(rtde::frame_len) {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(e) => return lost(tx, generation, "rtde", format!("unreadable stream: {e}")),
            };
            // A malformed package ends the connection: the stream's framing can no longer be trusted to match
            // the recipe, and the adapter reconnects.
            let event = match rtde::decode_reply(&frame) {
                Ok(rtde::Reply::Data(d)) => match sample(&d) {
                    Ok(s) => LinkEvent::Sample(s),
                    Err(e) => return lost(tx, generation, "rtde", e),
                },
                Ok(rtde::Reply::Text(t)) => {
                    tracing::info!(source = %t.source, level = ?t.level, message = %t.message, "controller text");
                    continue;
                }
                Ok(other) => {
                    tracing::debug!(reply = ?other, "rtde reply outside set-up");
                    continue;
                }
                Err(e) => return lost(tx, generation, "rtde", format!("undecodable package: {e}")),
            };
            if !send(tx, generation, event) {
                return;
            }
        }
        match stream.read(&mut buf) {
            Ok(0) => return lost(tx, generation, "rtde", "the controller closed the connection".into()),
            Ok(n) => {
                if let Err(e) = frames.push(&buf[..n]) {
                    return lost(tx, generation, "rtde", e.to_string());
                }
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return lost(tx, generation, "rtde", e.to_string()),
        }
    }
}

fn message(body: &MessageBody) -> Option<ControllerMessage> {
    match body {
        MessageBody::Key { title, text, .. } if title == primary::PROGRAM_STARTED => {
            Some(ControllerMessage::ProgramStarted { name: text.clone() })
        }
        MessageBody::Key { title, text, .. } if title == primary::PROGRAM_STOPPED => {
            Some(ControllerMessage::ProgramStopped { name: text.clone() })
        }
        MessageBody::RuntimeException { line, column, text } => {
            Some(ControllerMessage::RuntimeException { line: *line, column: *column, text: text.clone() })
        }
        MessageBody::ErrorCode { code, level, text, .. } => {
            Some(ControllerMessage::Error { code: *code, level: *level, text: text.clone() })
        }
        _ => None,
    }
}

fn first_primary_package(stream: &TcpStream) -> Result<FrameBuffer, String> {
    let mut s = stream.try_clone().map_err(|e| e.to_string())?;
    s.set_read_timeout(Some(SETUP_TIMEOUT)).map_err(|e| e.to_string())?;
    let mut frames = FrameBuffer::new(PRIMARY_BUFFER);
    let mut buf = [0u8; 4096];
    while !frames.has_frame(primary::frame_len).map_err(|e| e.to_string())? {
        let n = s.read(&mut buf).map_err(|e| format!("waiting for the first package: {e}"))?;
        if n == 0 {
            return Err("the controller closed the connection before its first package".into());
        }
        frames.push(&buf[..n]).map_err(|e| e.to_string())?;
    }
    s.set_read_timeout(None).map_err(|e| e.to_string())?;
    Ok(frames)
}

fn read_primary(mut stream: TcpStream, mut frames: FrameBuffer, generation: u64, tx: &Sender<Tagged>) {
    let mut buf = vec![0u8; 1 << 16];
    loop {
        loop {
            let frame = match frames.next_frame(primary::frame_len) {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(e) => return lost(tx, generation, "primary", format!("unreadable stream: {e}")),
            };
            match primary::decode(&frame) {
                Ok(Package::RobotMessage(m)) => {
                    if let Some(event) = message(&m.body)
                        && !send(tx, generation, LinkEvent::Message(event))
                    {
                        return;
                    }
                }
                Ok(_) => {}
                // One bad package is skipped: the length prefix still frames the stream.
                Err(e) => tracing::warn!(error = %e, "skipped an undecodable primary package"),
            }
        }
        match stream.read(&mut buf) {
            Ok(0) => return lost(tx, generation, "primary", "the controller closed the connection".into()),
            Ok(n) => {
                if let Err(e) = frames.push(&buf[..n]) {
                    return lost(tx, generation, "primary", e.to_string());
                }
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return lost(tx, generation, "primary", e.to_string()),
        }
    }
}

/// The secondary interface streams robot state too; the bridge only needs to know the connection is alive.
fn drain(interface: &'static str, mut stream: TcpStream, generation: u64, tx: &Sender<Tagged>) {
    let mut buf = vec![0u8; 1 << 16];
    loop {
        match stream.read(&mut buf) {
            Ok(0) => return lost(tx, generation, interface, "the controller closed the connection".into()),
            Ok(_) => {}
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return lost(tx, generation, interface, e.to_string()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dashboard_that_never_answers_is_told_with_the_time_waited() {
        let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap_or_else(|e| panic!("{e}"));
        let address = listener.local_addr().unwrap_or_else(|e| panic!("{e}"));
        let stream = TcpStream::connect(address).unwrap_or_else(|e| panic!("{e}"));
        // Accepted, and never written to: a server that is there and silent.
        let (_silent, _) = listener.accept().unwrap_or_else(|e| panic!("{e}"));
        let mut reader = BufReader::new(stream);
        let e = read_line(&mut reader, Duration::from_millis(200)).err().unwrap_or_else(|| panic!("no line came"));
        assert_eq!(e.kind(), io::ErrorKind::TimedOut);
        assert_eq!(e.to_string(), "no answer within 0.2 s");
    }
}
