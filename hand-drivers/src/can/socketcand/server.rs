//! [`SocketcandServer`]: a [`VirtualCanBus`] served over TCP in socketcand raw mode.
//!
//! One accept thread; per client a session thread (handshake, commands, injection) and,
//! once in raw mode, a forwarder thread (bus frames to TCP). Each client is its own
//! node on the bus, so it does not get its own frames back, like a SocketCAN raw socket.

use std::prelude::rust_2024::*;

use core::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use core::time::Duration;
use std::io::{self, Read, Write};
use std::net::{Ipv4Addr, Shutdown, SocketAddr, TcpListener, TcpStream};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{SystemTime, UNIX_EPOCH};

use embedded_can::nb::Can as _;

use super::wire::{self, Command, MessageSplitter};
use crate::can::virtual_bus::{VirtualCanBus, VirtualCanError, VirtualCanNode, VirtualCanSender};
use crate::can::{CanInterface as _, Frame as _};

/// socketcand's default address (`src/socketcand.h`: port 29536), on loopback.
pub const DEFAULT_ADDR: SocketAddr =
    SocketAddr::new(core::net::IpAddr::V4(Ipv4Addr::LOCALHOST), 29536);
/// Pause after the raw-mode `< ok >` before the first frame, so a client that reads
/// each handshake reply with one `recv` (python-can) never sees them coalesced.
pub const RAWMODE_PAUSE: Duration = Duration::from_millis(50);
/// How often idle forwarders check for shutdown.
const FORWARD_WAIT: Duration = Duration::from_millis(50);
/// A client that accepts no bytes for this long is disconnected.
const WRITE_TIMEOUT: Duration = Duration::from_secs(5);
/// Frames written per TCP write at most.
const BATCH: usize = 64;
/// socketcand's error class for bus-off (`CAN_ERR_BUSOFF`).
const CAN_ERR_BUSOFF: &str = "040";

struct Shared {
    bus: VirtualCanBus,
    bus_name: String,
    stop: AtomicBool,
    connected: AtomicUsize,
    streaming: AtomicUsize,
    sessions: Mutex<Vec<(TcpStream, JoinHandle<()>)>>,
}

fn lock<T>(mutex: &Mutex<T>) -> MutexGuard<'_, T> {
    mutex.lock().unwrap_or_else(PoisonError::into_inner)
}

/// A socketcand-protocol server for one virtual bus; runs until [`Self::stop`] or drop.
pub struct SocketcandServer {
    local_addr: SocketAddr,
    shared: Arc<Shared>,
    accept: Option<JoinHandle<()>>,
}

impl core::fmt::Debug for SocketcandServer {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("SocketcandServer")
            .field("local_addr", &self.local_addr)
            .field("bus_name", &self.shared.bus_name)
            .field("clients", &self.clients())
            .finish()
    }
}

impl SocketcandServer {
    /// Listen on `addr` ([`DEFAULT_ADDR`]; port 0 picks a free port) and serve `bus`
    /// under the name `bus_name` (what clients pass to `< open NAME >`).
    pub fn start(bus: VirtualCanBus, addr: SocketAddr, bus_name: &str) -> io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        let local_addr = listener.local_addr()?;
        let shared = Arc::new(Shared {
            bus,
            bus_name: bus_name.into(),
            stop: AtomicBool::new(false),
            connected: AtomicUsize::new(0),
            streaming: AtomicUsize::new(0),
            sessions: Mutex::new(Vec::new()),
        });
        let accept_shared = Arc::clone(&shared);
        let accept = std::thread::Builder::new()
            .name("socketcand-accept".into())
            .spawn(move || accept_loop(&listener, &accept_shared))?;
        Ok(Self {
            local_addr,
            shared,
            accept: Some(accept),
        })
    }

    /// The bound address (with the real port when started on port 0).
    pub fn local_addr(&self) -> SocketAddr {
        self.local_addr
    }

    /// TCP clients connected now.
    pub fn clients(&self) -> usize {
        self.shared.connected.load(Ordering::Acquire)
    }

    /// Clients in raw mode past the handshake pause, receiving bus frames.
    pub fn streaming_clients(&self) -> usize {
        self.shared.streaming.load(Ordering::Acquire)
    }

    /// Close every connection and stop listening.
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        let Some(accept) = self.accept.take() else {
            return;
        };
        self.shared.stop.store(true, Ordering::Release);
        let mut wake = self.local_addr;
        if wake.ip().is_unspecified() {
            wake.set_ip(core::net::IpAddr::V4(Ipv4Addr::LOCALHOST));
        }
        // Unblock `accept`; if the connect fails the listener is already gone.
        drop(TcpStream::connect_timeout(&wake, Duration::from_secs(1)));
        let _ = accept.join();
        let sessions = core::mem::take(&mut *lock(&self.shared.sessions));
        for (stream, handle) in sessions {
            let _ = stream.shutdown(Shutdown::Both);
            let _ = handle.join();
        }
    }
}

impl Drop for SocketcandServer {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn accept_loop(listener: &TcpListener, shared: &Arc<Shared>) {
    for (number, connection) in listener.incoming().enumerate() {
        if shared.stop.load(Ordering::Acquire) {
            return;
        }
        let Ok(stream) = connection else {
            // Out of descriptors or a connection reset before accept: back off briefly.
            std::thread::sleep(Duration::from_millis(10));
            continue;
        };
        let Ok(handle_stream) = stream.try_clone() else {
            continue;
        };
        let session_shared = Arc::clone(shared);
        let spawned = std::thread::Builder::new()
            .name(format!("socketcand-client-{number}"))
            .spawn(move || Session::run(stream, &session_shared, number));
        if let Ok(handle) = spawned {
            let mut sessions = lock(&shared.sessions);
            sessions.retain(|(_, handle)| !handle.is_finished());
            sessions.push((handle_stream, handle));
        }
    }
}

/// Counts a client while it exists.
struct Counted<'a>(&'a AtomicUsize);

impl<'a> Counted<'a> {
    fn new(counter: &'a AtomicUsize) -> Self {
        counter.fetch_add(1, Ordering::AcqRel);
        Self(counter)
    }
}

impl Drop for Counted<'_> {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::AcqRel);
    }
}

struct Session {
    writer: Arc<Mutex<TcpStream>>,
    shared: Arc<Shared>,
    number: usize,
    /// The node, until raw mode hands it to the forwarder.
    node: Option<VirtualCanNode>,
    sender: Option<VirtualCanSender>,
    forwarder: Option<JoinHandle<()>>,
    closing: Arc<AtomicBool>,
}

impl Session {
    fn run(mut stream: TcpStream, shared: &Arc<Shared>, number: usize) {
        let _connected = Counted::new(&shared.connected);
        let setup = stream
            .set_nodelay(true)
            .and_then(|()| stream.set_write_timeout(Some(WRITE_TIMEOUT)))
            .and_then(|()| stream.try_clone());
        let Ok(writer) = setup else { return };
        let mut session = Session {
            writer: Arc::new(Mutex::new(writer)),
            shared: Arc::clone(shared),
            number,
            node: None,
            sender: None,
            forwarder: None,
            closing: Arc::new(AtomicBool::new(false)),
        };
        if session.reply("< hi >").is_ok() {
            session.serve(&mut stream);
        }
        session.closing.store(true, Ordering::Release);
        let _ = stream.shutdown(Shutdown::Both);
        if let Some(forwarder) = session.forwarder.take() {
            let _ = forwarder.join();
        }
    }

    fn serve(&mut self, stream: &mut TcpStream) {
        let mut splitter = MessageSplitter::new();
        let mut buf = [0u8; 1024];
        loop {
            let n = match stream.read(&mut buf) {
                Ok(0) => return,
                Ok(n) => n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(_) => return,
            };
            splitter.push(buf.get(..n).unwrap_or_default());
            while let Some(message) = splitter.next_message() {
                let handled = match message {
                    Ok(text) => self.handle(&text),
                    Err(e) => self.reply_error(&e.to_string()).map(|()| true),
                };
                if !matches!(handled, Ok(true)) || self.closing.load(Ordering::Acquire) {
                    return;
                }
            }
        }
    }

    /// One command; `Ok(false)` ends the session.
    fn handle(&mut self, text: &str) -> io::Result<bool> {
        let command = match wire::parse_command(text) {
            Ok(command) => command,
            Err(e) => return self.reply_error(&e.to_string()).map(|()| true),
        };
        match (command, &self.sender) {
            (Command::Echo, _) => self.reply("< echo >")?,
            (Command::Open(_), Some(_)) => self.reply_error("a bus is already open")?,
            (Command::Open(name), None) if name == self.shared.bus_name => {
                match self.shared.bus.attach() {
                    Ok(node) => {
                        self.sender = Some(node.sender());
                        self.node = Some(node);
                        self.reply("< ok >")?;
                    }
                    Err(e) => {
                        self.reply_error(&e.to_string())?;
                        return Ok(false);
                    }
                }
            }
            (Command::Open(_), None) => {
                // socketcand refuses unknown buses this way and closes the connection.
                self.reply("< error could not open bus >")?;
                return Ok(false);
            }
            (_, None) => {
                self.reply_error("no bus is open: send an open message (open NAME) first")?
            }
            (Command::RawMode, Some(_)) => self.enter_raw_mode()?,
            (Command::Send(frame), Some(sender)) => {
                if let Err(e) = sender.transmit(&frame) {
                    self.reply_error(&e.to_string())?;
                }
            }
        }
        Ok(true)
    }

    fn enter_raw_mode(&mut self) -> io::Result<()> {
        let Some(mut node) = self.node.take() else {
            return self.reply("< ok >"); // already in raw mode
        };
        // Frames that arrived in BCM mode are not forwarded.
        while node.receive().is_ok() {}
        self.reply("< ok >")?;
        std::thread::sleep(RAWMODE_PAUSE);
        let forwarder = Forwarder {
            node,
            writer: Arc::clone(&self.writer),
            shared: Arc::clone(&self.shared),
            closing: Arc::clone(&self.closing),
        };
        self.forwarder = Some(
            std::thread::Builder::new()
                .name(format!("socketcand-fwd-{}", self.number))
                .spawn(move || forwarder.run())?,
        );
        Ok(())
    }

    /// Each reply is its own TCP write (TCP_NODELAY is on).
    fn reply(&self, text: &str) -> io::Result<()> {
        lock(&self.writer).write_all(text.as_bytes())
    }

    fn reply_error(&self, text: &str) -> io::Result<()> {
        let mut out = String::new();
        wire::write_error(&mut out, text);
        self.reply(&out)
    }
}

fn unix_time() -> Duration {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default()
}

struct Forwarder {
    node: VirtualCanNode,
    writer: Arc<Mutex<TcpStream>>,
    shared: Arc<Shared>,
    closing: Arc<AtomicBool>,
}

impl Forwarder {
    fn run(mut self) {
        // Part of the virtual bus: as the virtual devices, run above ordinary load when
        // the host allows it, so a busy machine does not make the bus stall.
        crate::realtime::try_boost_current_thread(crate::realtime::VIRTUAL_DEVICE_PRIORITY);
        let _streaming = Counted::new(&self.shared.streaming);
        let mut out = String::with_capacity(BATCH * 48);
        let mut bus_off = false;
        while !self.closing.load(Ordering::Acquire) && !self.shared.stop.load(Ordering::Acquire) {
            out.clear();
            match self.node.wait_for_frame(FORWARD_WAIT) {
                Ok(false) => continue,
                Ok(true) => bus_off = false,
                Err(VirtualCanError::BusOff) if !bus_off => {
                    bus_off = true;
                    let time = unix_time();
                    out.push_str("< error ");
                    out.push_str(CAN_ERR_BUSOFF);
                    out.push_str(&format!(
                        " {}.{:06} >",
                        time.as_secs(),
                        time.subsec_micros()
                    ));
                }
                Err(_) => {
                    std::thread::sleep(FORWARD_WAIT);
                    continue;
                }
            }
            for _ in 0..BATCH {
                let Ok(frame) = self.node.receive() else {
                    break;
                };
                // socketcand does not forward remote frames.
                if !frame.is_remote_frame() {
                    wire::write_frame(&mut out, &frame, unix_time());
                }
            }
            if !out.is_empty() && lock(&self.writer).write_all(out.as_bytes()).is_err() {
                self.closing.store(true, Ordering::Release);
                let _ = lock(&self.writer).shutdown(Shutdown::Both);
            }
        }
    }
}
