//! The simulator's IO: four TCP listeners, a reader and a writer thread per connection, and a ticker that advances
//! the controller clock and sends what is due.
//!
//! Everything shared sits behind one mutex: the virtual robot, every connection's session and its bounded send
//! queue. A reader decodes what its client sent and answers under the lock; the ticker (every millisecond) moves the
//! controller clock to `time_scale` times the wall time since start, hands the robot's events to the sessions
//! (RTDE edge packages, primary robot messages, run-log lines, connection drops) and sends the periodic RTDE and
//! robot state packages. A writer only writes its queue: a client that does not drain its connection fills the
//! queue and is dropped, as a controller drops a slow RTDE client. Connections per interface are bounded, and so
//! is every buffer. [`ControllerSim::shutdown`] (or the stop flag, which [`stop_on_signals`] sets on SIGTERM and
//! SIGINT) ends every thread within a fraction of a second.

use std::collections::BTreeMap;
use std::io::{self, Read, Write};
use std::net::{Shutdown, TcpListener, TcpStream};
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use ipc_types::Cell;

use crate::dashboard_session;
use crate::faults::{Fault, Interface};
use crate::outgoing::Outgoing;
use crate::primary_session::{Port, PrimarySession};
use crate::robot::{EventKind, RobotConfig, VirtualRobot};
use crate::rtde_session::{InputOwners, RtdeSession};
use crate::run_log::RunLog;
use ur_proto::address::{AddressError, ControllerAddress};
use ur_proto::dashboard::{self, LineFramer, Reply};
use ur_proto::framing::FrameBuffer;
use ur_proto::rtde::{self, TextLevel, TextMessage};

/// Concurrent connections per interface; more are accepted and closed at once.
pub const MAX_CONNECTIONS: usize = 8;
/// Packages queued for one connection before the client counts as not reading.
pub const SEND_QUEUE: usize = 4096;
/// Robot state packages per second on the primary and secondary interfaces.
pub const STATE_RATE: f64 = 10.0;
const TICK: Duration = Duration::from_millis(1);
const POLL: Duration = Duration::from_millis(50);

/// Where to listen: a host and four ports, 0 for "any free port".
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ListenAddress(pub ControllerAddress);

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("--listen {0:?}: give HOST (UR's standard ports), HOST:0 (free ports) or a ur:// address (0: a free port)")]
    BadListen(String),
    #[error("--listen: {0}")]
    BadAddress(#[from] AddressError),
    #[error("--time-scale {0}: give a positive number")]
    BadTimeScale(f64),
    #[error("cannot listen on {address} for the {interface} interface: {source}")]
    Bind { interface: &'static str, address: String, source: io::Error },
    #[error("cannot create the run log {path}: {source}")]
    Log { path: PathBuf, source: io::Error },
}

impl FromStr for ListenAddress {
    type Err = SimError;

    fn from_str(s: &str) -> Result<ListenAddress, SimError> {
        if s.starts_with("ur://") {
            return Ok(ListenAddress(s.parse()?));
        }
        if s.parse::<std::net::Ipv6Addr>().is_ok() {
            return Ok(ListenAddress(format!("ur://[{s}]").parse()?));
        }
        let (host, free) = match s.rsplit_once(':') {
            Some((h, "0")) => (h, true),
            Some((h, _)) if !h.contains(':') || h.ends_with(']') => return Err(SimError::BadListen(s.to_string())),
            _ => (s, false),
        };
        let mut a: ControllerAddress = format!("ur://{host}").parse()?;
        if free {
            (a.dashboard, a.primary, a.secondary, a.rtde) = (0, 0, 0, 0);
        }
        Ok(ListenAddress(a))
    }
}

/// Everything a simulator run needs.
#[derive(Debug, Clone)]
pub struct SimConfig {
    pub listen: ListenAddress,
    /// How many times faster than wall time the controller clock runs.
    pub time_scale: f64,
    pub seed: u64,
    /// Seeds the timing noise on its own; None derives it from `seed`.
    pub noise_seed: Option<u64>,
    pub noise_sigma: f64,
    pub faults: Vec<Fault>,
    /// The run log (JSON lines), if any.
    pub log: Option<PathBuf>,
    pub cell: Arc<Cell>,
    /// When parts with a `present_input` reach their kits.
    pub arrivals: crate::kits::Arrivals,
}

/// Stops the simulator when the process gets SIGTERM or SIGINT.
pub fn stop_on_signals(flag: &Arc<AtomicBool>) -> io::Result<()> {
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(flag))?;
    }
    Ok(())
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Dashboard,
    Primary,
    Secondary,
    Rtde,
}

impl Kind {
    fn name(self) -> &'static str {
        match self {
            Kind::Dashboard => "Dashboard",
            Kind::Primary => "primary",
            Kind::Secondary => "secondary",
            Kind::Rtde => "RTDE",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

#[derive(Debug)]
enum Session {
    Dashboard,
    Primary(PrimarySession),
    Rtde(RtdeSession),
}

#[derive(Debug)]
struct Conn {
    kind: Kind,
    stream: TcpStream,
    tx: SyncSender<Outgoing>,
    session: Session,
    next_state: f64,
}

#[derive(Debug)]
struct Clock {
    start: Instant,
    scale: f64,
}

impl Clock {
    fn wall(&self) -> f64 {
        self.start.elapsed().as_secs_f64()
    }

    fn controller(&self) -> f64 {
        self.wall() * self.scale
    }
}

#[derive(Debug)]
struct Shared {
    robot: VirtualRobot,
    clock: Clock,
    log: Option<RunLog>,
    conns: BTreeMap<u64, Conn>,
    owners: InputOwners,
    next_id: u64,
    made: [u64; 4],
}

impl Shared {
    fn send(&mut self, id: u64, o: Outgoing) {
        let Some(c) = self.conns.get(&id) else { return };
        match c.tx.try_send(o) {
            Ok(()) | Err(TrySendError::Disconnected(_)) => {}
            Err(TrySendError::Full(_)) => {
                tracing::warn!("controller-sim: the {} client {id} is not reading; dropping it", c.kind.name());
                c.stream.shutdown(Shutdown::Both).ok();
            }
        }
    }

    /// Advances the robot to now and tells everyone what happened.
    fn pump(&mut self) {
        let now = self.clock.controller();
        self.robot.advance_to(now);
        for e in self.robot.drain_events() {
            match &e.kind {
                EventKind::Record(r) => {
                    if let Some(log) = &mut self.log
                        && let Err(err) = log.append(r)
                    {
                        tracing::warn!("controller-sim: cannot write the run log: {err}");
                    }
                }
                EventKind::DropConnections => {
                    for c in self.conns.values() {
                        c.stream.shutdown(Shutdown::Both).ok();
                    }
                }
                _ => {}
            }
            let ids: Vec<u64> = self.conns.keys().copied().collect();
            for id in ids {
                let out: Vec<Outgoing> = match self.conns.get_mut(&id).map(|c| &mut c.session) {
                    Some(Session::Rtde(s)) if e.kind.is_edge() => s.edge(&e.snapshot),
                    Some(Session::Primary(s)) => s.event(&e).into_iter().collect(),
                    _ => Vec::new(),
                };
                out.into_iter().for_each(|o| self.send(id, o));
            }
        }
    }

    /// The periodic packages.
    fn tick(&mut self) {
        self.pump();
        let wall = self.clock.wall();
        let snapshot = self.robot.snapshot();
        let ids: Vec<u64> = self.conns.keys().copied().collect();
        for id in ids {
            let Some(c) = self.conns.get_mut(&id) else { continue };
            let out: Vec<Outgoing> = match &mut c.session {
                Session::Rtde(s) => s.due(wall, &snapshot),
                Session::Primary(s) if wall >= c.next_state => {
                    c.next_state =
                        if c.next_state + 1.0 / STATE_RATE < wall { wall } else { c.next_state } + 1.0 / STATE_RATE;
                    vec![s.state(&snapshot)]
                }
                _ => Vec::new(),
            };
            out.into_iter().for_each(|o| self.send(id, o));
        }
    }
}

/// A running simulator.
#[derive(Debug)]
pub struct ControllerSim {
    address: ControllerAddress,
    stop: Arc<AtomicBool>,
    shared: Arc<Mutex<Shared>>,
    threads: Arc<Mutex<Vec<JoinHandle<()>>>>,
}

fn lock(shared: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // A panic in one connection's thread must not take the others down: the state it guards stays consistent
    // between calls, so a poisoned lock is still usable.
    shared.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn bind_host(host: &str) -> &str {
    host.strip_prefix('[').and_then(|h| h.strip_suffix(']')).unwrap_or(host)
}

impl ControllerSim {
    /// Binds the four ports and starts serving.
    pub fn start(config: SimConfig) -> Result<ControllerSim, SimError> {
        if !(config.time_scale.is_finite() && config.time_scale > 0.0) {
            return Err(SimError::BadTimeScale(config.time_scale));
        }
        let want = &config.listen.0;
        let mut listeners = Vec::new();
        let mut address = want.clone();
        for (kind, port) in [
            (Kind::Dashboard, want.dashboard),
            (Kind::Primary, want.primary),
            (Kind::Secondary, want.secondary),
            (Kind::Rtde, want.rtde),
        ] {
            let host = bind_host(&want.host);
            let bind_err =
                |source| SimError::Bind { interface: kind.name(), address: format!("{host}:{port}"), source };
            let l = TcpListener::bind((host, port)).map_err(bind_err)?;
            let bound = l.local_addr().map_err(bind_err)?.port();
            l.set_nonblocking(true).map_err(bind_err)?;
            match kind {
                Kind::Dashboard => address.dashboard = bound,
                Kind::Primary => address.primary = bound,
                Kind::Secondary => address.secondary = bound,
                Kind::Rtde => address.rtde = bound,
            }
            listeners.push((kind, l));
        }
        let log = match &config.log {
            Some(path) => Some(RunLog::create(path).map_err(|source| SimError::Log { path: path.clone(), source })?),
            None => None,
        };
        let robot = VirtualRobot::new(&RobotConfig {
            cell: Arc::clone(&config.cell),
            seed: config.seed,
            noise_seed: config.noise_seed,
            noise_sigma: config.noise_sigma,
            faults: config.faults.clone(),
            arrivals: config.arrivals,
        });
        let shared = Arc::new(Mutex::new(Shared {
            robot,
            clock: Clock { start: Instant::now(), scale: config.time_scale },
            log,
            conns: BTreeMap::new(),
            owners: InputOwners::default(),
            next_id: 1,
            made: [0; 4],
        }));
        let sim = ControllerSim {
            address,
            stop: Arc::new(AtomicBool::new(false)),
            shared,
            threads: Arc::new(Mutex::new(Vec::new())),
        };
        for (kind, listener) in listeners {
            let (stop, shared, threads) = (Arc::clone(&sim.stop), Arc::clone(&sim.shared), Arc::clone(&sim.threads));
            sim.spawn(move || accept_loop(kind, listener, &stop, &shared, &threads));
        }
        let (stop, shared) = (Arc::clone(&sim.stop), Arc::clone(&sim.shared));
        sim.spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                lock(&shared).tick();
                std::thread::sleep(TICK);
            }
        });
        Ok(sim)
    }

    fn spawn(&self, f: impl FnOnce() + Send + 'static) {
        let handle = std::thread::spawn(f);
        self.threads.lock().unwrap_or_else(std::sync::PoisonError::into_inner).push(handle);
    }

    /// The address clients connect to (with the ports actually bound).
    pub fn address(&self) -> &ControllerAddress {
        &self.address
    }

    /// Setting it stops the simulator.
    pub fn stop_flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.stop)
    }

    /// The controller clock now.
    pub fn controller_time(&self) -> f64 {
        lock(&self.shared).clock.controller()
    }

    /// Blocks until the stop flag is set, then stops.
    pub fn wait(self) {
        while !self.stop.load(Ordering::Relaxed) {
            std::thread::sleep(POLL);
        }
        self.shutdown();
    }

    /// Stops every thread and closes every connection.
    pub fn shutdown(self) {
        drop(self);
    }
}

impl Drop for ControllerSim {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        {
            let mut s = lock(&self.shared);
            s.pump();
            for c in s.conns.values() {
                c.stream.shutdown(Shutdown::Both).ok();
            }
        }
        // Threads started while joining (a last connection) are joined too.
        loop {
            let handles: Vec<JoinHandle<()>> =
                std::mem::take(&mut *self.threads.lock().unwrap_or_else(std::sync::PoisonError::into_inner));
            if handles.is_empty() {
                break;
            }
            for h in handles {
                h.join().ok();
            }
        }
    }
}

fn accept_loop(
    kind: Kind,
    listener: TcpListener,
    stop: &Arc<AtomicBool>,
    shared: &Arc<Mutex<Shared>>,
    threads: &Arc<Mutex<Vec<JoinHandle<()>>>>,
) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => {
                let (stop, shared) = (Arc::clone(stop), Arc::clone(shared));
                let handle = std::thread::spawn(move || serve(kind, stream, &stop, &shared));
                threads.lock().unwrap_or_else(std::sync::PoisonError::into_inner).push(handle);
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => std::thread::sleep(Duration::from_millis(5)),
            Err(_) => std::thread::sleep(POLL),
        }
    }
}

fn writer(mut stream: TcpStream, rx: Receiver<Outgoing>, stop: &AtomicBool) {
    loop {
        match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(Outgoing::Bytes(b)) => {
                if stream.write_all(&b).is_err() {
                    break;
                }
            }
            Ok(Outgoing::BytesThenClose(b)) => {
                stream.write_all(&b).ok();
                break;
            }
            Ok(Outgoing::Close) | Err(RecvTimeoutError::Disconnected) => break,
            Err(RecvTimeoutError::Timeout) => {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
            }
        }
    }
    stream.shutdown(Shutdown::Both).ok();
}

/// Registers a connection; None if its interface has all the connections it may have.
fn register(kind: Kind, stream: &TcpStream, shared: &Mutex<Shared>) -> Option<(u64, Receiver<Outgoing>)> {
    let mut s = lock(shared);
    if s.conns.values().filter(|c| c.kind == kind).count() >= MAX_CONNECTIONS {
        return None;
    }
    let id = s.next_id;
    s.next_id += 1;
    s.made[kind.index()] += 1;
    let ordinal = s.made[kind.index()];
    let (tx, rx) = sync_channel(SEND_QUEUE);
    let now = s.clock.controller();
    let mut greeting = Vec::new();
    let session = match kind {
        Kind::Dashboard => {
            greeting.push(Outgoing::Bytes(format!("{}\n", dashboard::GREETING).into_bytes()));
            Session::Dashboard
        }
        Kind::Primary | Kind::Secondary => {
            let port = if kind == Kind::Primary { Port::Primary } else { Port::Secondary };
            let mut p = PrimarySession::new(port, s.robot.faults().stream_fault(Interface::Primary, ordinal));
            greeting.push(p.greeting(now));
            Session::Primary(p)
        }
        Kind::Rtde => Session::Rtde(RtdeSession::new(id, s.robot.faults().stream_fault(Interface::Rtde, ordinal))),
    };
    let stream = stream.try_clone().ok()?;
    let next_state = s.clock.wall();
    s.conns.insert(id, Conn { kind, stream, tx, session, next_state });
    greeting.into_iter().for_each(|o| s.send(id, o));
    Some((id, rx))
}

fn serve(kind: Kind, stream: TcpStream, stop: &Arc<AtomicBool>, shared: &Arc<Mutex<Shared>>) {
    stream.set_nonblocking(false).ok();
    stream.set_nodelay(true).ok();
    stream.set_read_timeout(Some(Duration::from_millis(100))).ok();
    stream.set_write_timeout(Some(Duration::from_secs(2))).ok();
    let Some((id, rx)) = register(kind, &stream, shared) else {
        stream.shutdown(Shutdown::Both).ok();
        return;
    };
    let writer_thread = match stream.try_clone() {
        Ok(w) => {
            let stop = Arc::clone(stop);
            Some(std::thread::spawn(move || writer(w, rx, &stop)))
        }
        Err(_) => None,
    };
    let mut reader = stream;
    let mut buf = [0u8; 4096];
    let mut lines = LineFramer::new();
    // The rest of one maximal package and one whole read.
    let mut frames = FrameBuffer::new(rtde::MAX_PACKAGE_LEN + buf.len());
    while !stop.load(Ordering::Relaxed) {
        let n = match reader.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => continue,
            Err(_) => break,
        };
        let keep = match kind {
            Kind::Dashboard => on_dashboard(id, &buf[..n], &mut lines, shared),
            Kind::Primary | Kind::Secondary => on_script(id, &buf[..n], shared),
            Kind::Rtde => on_rtde(id, &buf[..n], &mut frames, shared),
        };
        if !keep {
            break;
        }
    }
    {
        let mut s = lock(shared);
        s.conns.remove(&id);
        s.owners.release(id);
    }
    // The writer sends what is still queued (a last reply), then closes.
    if let Some(w) = writer_thread {
        w.join().ok();
    }
    reader.shutdown(Shutdown::Both).ok();
}

fn on_dashboard(id: u64, bytes: &[u8], lines: &mut LineFramer, shared: &Mutex<Shared>) -> bool {
    let mut s = lock(shared);
    for line in lines.push(bytes) {
        s.pump();
        let (reply, close) = match line {
            Ok(l) => dashboard_session::handle(&l, &mut s.robot),
            Err(e) => (Reply::Text(format!("could not understand: '{e}'")), false),
        };
        s.pump();
        s.send(id, Outgoing::Bytes(reply.to_line().into_bytes()));
        if close {
            s.send(id, Outgoing::Close);
            return false;
        }
    }
    true
}

fn on_script(id: u64, bytes: &[u8], shared: &Mutex<Shared>) -> bool {
    let mut s = lock(shared);
    let chunks = match s.conns.get_mut(&id).map(|c| &mut c.session) {
        Some(Session::Primary(p)) => p.on_bytes(bytes),
        _ => return false,
    };
    for chunk in chunks {
        s.pump();
        match chunk {
            Ok(c) => s.robot.submit(c),
            Err(e) => s.robot.garbled(&e.to_string()),
        }
        s.pump();
    }
    true
}

fn rtde_error(message: String) -> Outgoing {
    let mut message = message;
    message.truncate(255);
    let t = TextMessage { message, source: "controller-sim".into(), level: TextLevel::Error };
    rtde::Reply::Text(t).encode().map_or(Outgoing::Close, Outgoing::Bytes)
}

fn on_rtde(id: u64, bytes: &[u8], frames: &mut FrameBuffer, shared: &Mutex<Shared>) -> bool {
    let mut s = lock(shared);
    if let Err(e) = frames.push(bytes) {
        s.send(id, rtde_error(e.to_string()));
        s.send(id, Outgoing::Close);
        return false;
    }
    loop {
        let frame = match frames.next_frame(rtde::frame_len) {
            Ok(Some(f)) => f,
            Ok(None) => return true,
            Err(e) => {
                // The stream cannot be resynchronised: say why and hang up.
                s.send(id, rtde_error(e.to_string()));
                s.send(id, Outgoing::Close);
                return false;
            }
        };
        let request = match rtde::decode_request(&frame) {
            Ok(r) => r,
            Err(e) => {
                s.send(id, rtde_error(e.to_string()));
                continue;
            }
        };
        s.pump();
        let wall = s.clock.wall();
        let shared = &mut *s;
        let out = match shared.conns.get_mut(&id).map(|c| &mut c.session) {
            Some(Session::Rtde(r)) => r.on_request(request, &mut shared.robot, &mut shared.owners, wall),
            _ => return false,
        };
        out.into_iter().for_each(|o| s.send(id, o));
        s.pump();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn listen_addresses() {
        let a: ListenAddress = "127.0.0.1:0".parse().unwrap();
        assert_eq!((a.0.host.as_str(), a.0.dashboard, a.0.rtde), ("127.0.0.1", 0, 0));
        let b: ListenAddress = "127.0.0.9".parse().unwrap();
        assert!(b.0.is_standard());
        let c: ListenAddress = "ur://127.0.0.9?dashboard=0&primary=0&secondary=0".parse().unwrap();
        assert_eq!((c.0.dashboard, c.0.rtde), (0, 30004));
        let d: ListenAddress = "[::1]:0".parse().unwrap();
        assert_eq!((d.0.host.as_str(), d.0.primary), ("[::1]", 0));
        let e: ListenAddress = "::1".parse().unwrap();
        assert_eq!(e.0.host, "[::1]");
        assert!(matches!("127.0.0.1:5000".parse::<ListenAddress>(), Err(SimError::BadListen(_))));
        assert!("ur://x?rtde=x".parse::<ListenAddress>().is_err());
    }
}
