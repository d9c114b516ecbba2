//! The two socket transports the benchmark compares iceoryx2 with, carrying the same samples
//! between the same processes: `baseline`, what one would otherwise write by hand (Unix stream
//! sockets carrying length-prefixed bincode messages), and `floor` (Unix datagram sockets, the
//! samples' bytes copied raw: the cost of the wake-ups alone).

use launch::run_folder::codec;
use messages::agent_to_plant::WheelCommand;
use messages::launch_to_plant::Tick;
use messages::plant_to_agent::Sensing;
use messages::plant_to_launch::Frame;
use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::os::fd::{AsRawFd, RawFd};
use std::os::unix::net::{UnixDatagram, UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How the samples of the cycle travel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 shared memory and events (the system), with socket events (the default).
    Iceoryx2,
    /// The same system with futex events (`--events futex`, `ipc::futex_event`).
    Iceoryx2Futex,
    /// Unix stream sockets, length-prefixed bincode.
    Baseline,
    /// Unix datagram sockets, raw bytes.
    Floor,
    /// Raw bytes in shared memory, woken by a futex ([`super::futex`]): the kernel's floor.
    Futex,
}

impl Transport {
    /// The event kind of the system's iceoryx2 ports on this transport (socket for the others,
    /// whose only iceoryx2 port is the launcher's board).
    pub fn event_kind(self) -> ipc::EventKind {
        if self == Self::Iceoryx2Futex { ipc::EventKind::Futex } else { ipc::EventKind::Socket }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Iceoryx2 => "iceoryx2",
            Self::Iceoryx2Futex => "iceoryx2_futex",
            Self::Baseline => "baseline",
            Self::Floor => "floor",
            Self::Futex => "futex_floor",
        }
    }
}

impl std::str::FromStr for Transport {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "iceoryx2" => Ok(Self::Iceoryx2),
            "iceoryx2_futex" => Ok(Self::Iceoryx2Futex),
            "baseline" => Ok(Self::Baseline),
            "floor" => Ok(Self::Floor),
            "futex_floor" => Ok(Self::Futex),
            _ => Err(format!("`{s}` is not a transport: use iceoryx2, iceoryx2_futex, baseline, floor or futex_floor")),
        }
    }
}

/// A process of the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Peer {
    Launch,
    Plant,
    Agent(u32),
}

impl Peer {
    fn code(self) -> u32 {
        match self {
            Peer::Launch => 0,
            Peer::Plant => u32::MAX,
            Peer::Agent(id) => id,
        }
    }

    fn from_code(c: u32) -> Self {
        match c {
            0 => Peer::Launch,
            u32::MAX => Peer::Plant,
            id => Peer::Agent(id),
        }
    }

    fn file(self) -> String {
        match self {
            Peer::Launch => "launch.sock".into(),
            Peer::Plant => "plant.sock".into(),
            Peer::Agent(id) => format!("agent-{id}.sock"),
        }
    }

    /// The peer whose socket file is named `name` (what [`Peer::file`] gives).
    fn from_file(name: &[u8]) -> Option<Self> {
        match name {
            b"launch.sock" => Some(Peer::Launch),
            b"plant.sock" => Some(Peer::Plant),
            _ => {
                let id = name.strip_prefix(b"agent-")?.strip_suffix(b".sock")?;
                std::str::from_utf8(id).ok()?.parse().ok().filter(|id| *id != 0 && *id != u32::MAX).map(Peer::Agent)
            }
        }
    }
}

/// The folder of a domain's sockets: `/tmp/formation-sockets/<domain>/`.
pub fn socket_dir(domain: &ipc::Domain) -> PathBuf {
    std::env::temp_dir().join("formation-sockets").join(domain.as_str())
}

/// One message of the cycle.
// Sent by value on the benchmark's hot path; boxing a sample would allocate per message.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, bincode::Encode, bincode::Decode)]
pub enum Wire {
    /// First message on a stream connection: who is talking (a [`Peer`] code).
    Hello(u32),
    Tick(Tick),
    Sensing(Sensing),
    Command(WheelCommand),
    Frame(Box<Frame>),
}

impl Wire {
    fn tag(&self) -> u32 {
        match self {
            Wire::Hello(_) => 0,
            Wire::Tick(_) => 1,
            Wire::Sensing(_) => 2,
            Wire::Command(_) => 3,
            Wire::Frame(_) => 4,
        }
    }
}

/// A sample that may travel as its raw bytes (the floor transport).
///
/// # Safety
/// Implement it only for `#[repr(C)]` types (1) without implicit padding, so that every byte of a
/// value is initialised, and (2) for which every bit pattern of their size is a valid value (only
/// integers, floats, arrays and structs of such; no `bool`, enum, reference or pointer fields).
pub unsafe trait RawBytes: Copy {}

// SAFETY: each is repr(C) of u64/u32/u8/f64 fields and arrays of such, with explicit `_reserved`
// padding fields (see the message modules), so both conditions hold.
unsafe impl RawBytes for Tick {}
// SAFETY: as above.
unsafe impl RawBytes for Sensing {}
// SAFETY: as above.
unsafe impl RawBytes for WheelCommand {}
// SAFETY: as above.
unsafe impl RawBytes for Frame {}

/// The bytes of a value.
fn raw_bytes<T: RawBytes>(v: &T) -> &[u8] {
    // SAFETY: `T: RawBytes` has every byte initialised; the slice lives as long as `v`.
    unsafe { std::slice::from_raw_parts(v as *const T as *const u8, std::mem::size_of::<T>()) }
}

/// A value from bytes that [`raw_bytes`] gave, if the length fits.
fn from_raw<T: RawBytes>(b: &[u8]) -> Option<T> {
    if b.len() != std::mem::size_of::<T>() {
        return None;
    }
    // SAFETY: the length matches and `T: RawBytes` is valid for any bit pattern; read_unaligned
    // copes with the buffer's alignment.
    Some(unsafe { std::ptr::read_unaligned(b.as_ptr() as *const T) })
}

/// A stream connection carrying `u32` length-prefixed bincode messages.
struct Framed {
    stream: UnixStream,
    peer: Option<Peer>,
    rbuf: Vec<u8>,
    wbuf: Vec<u8>,
}

impl Framed {
    fn new(stream: UnixStream) -> std::io::Result<Self> {
        stream.set_nonblocking(true)?;
        Ok(Self { stream, peer: None, rbuf: Vec::new(), wbuf: Vec::new() })
    }

    fn send(&mut self, msg: &Wire) -> std::io::Result<()> {
        self.wbuf.clear();
        self.wbuf.extend_from_slice(&[0; 4]);
        codec::encode_into(msg, &mut self.wbuf).map_err(std::io::Error::other)?;
        let len = (self.wbuf.len() - 4) as u32;
        self.wbuf[..4].copy_from_slice(&len.to_le_bytes());
        let mut off = 0;
        while off < self.wbuf.len() {
            match self.stream.write(&self.wbuf[off..]) {
                Ok(n) => off += n,
                Err(e) if e.kind() == ErrorKind::WouldBlock => wait_fd(self.stream.as_raw_fd(), libc::POLLOUT, None)?,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }

    /// Reads what is there; returns the complete messages, each with its sender (the peer that
    /// said hello on this connection). `Err(UnexpectedEof)` when closed, once
    /// the messages sent before the close are out (a stop is the last thing a plant sends).
    fn pump(&mut self, out: &mut VecDeque<(Option<Peer>, Wire)>) -> std::io::Result<()> {
        let mut chunk = [0u8; 16 * 1024];
        let mut closed = false;
        loop {
            match self.stream.read(&mut chunk) {
                Ok(0) => {
                    closed = true;
                    break;
                }
                Ok(n) => self.rbuf.extend_from_slice(&chunk[..n]),
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        let mut off = 0;
        while self.rbuf.len() - off >= 4 {
            let len = u32::from_le_bytes([self.rbuf[off], self.rbuf[off + 1], self.rbuf[off + 2], self.rbuf[off + 3]])
                as usize;
            if self.rbuf.len() - off - 4 < len {
                break;
            }
            let (msg, _): (Wire, usize) = codec::decode(&self.rbuf[off + 4..off + 4 + len])
                .map_err(|e| std::io::Error::new(ErrorKind::InvalidData, e))?;
            if let Wire::Hello(code) = msg {
                self.peer = Some(Peer::from_code(code));
            } else {
                out.push_back((self.peer, msg));
            }
            off += 4 + len;
        }
        self.rbuf.drain(..off);
        if closed { Err(ErrorKind::UnexpectedEof.into()) } else { Ok(()) }
    }
}

/// Waits until `fd` is ready for `events` or `timeout` passes. EINTR comes back as `Interrupted`.
fn wait_fd(fd: RawFd, events: libc::c_short, timeout: Option<Duration>) -> std::io::Result<()> {
    let mut p = libc::pollfd { fd, events, revents: 0 };
    let ms = timeout.map_or(-1, |t| t.as_millis().min(i32::MAX as u128) as i32);
    // SAFETY: one valid pollfd.
    if unsafe { libc::poll(&mut p, 1, ms) } < 0 {
        return Err(std::io::Error::last_os_error());
    }
    Ok(())
}

/// The peer whose socket sent a datagram from address `addr` (`len` bytes of it), by its file name.
fn sender_of(addr: &libc::sockaddr_un, len: libc::socklen_t) -> Option<Peer> {
    let path_len = (len as usize).checked_sub(std::mem::offset_of!(libc::sockaddr_un, sun_path))?;
    let path: Vec<u8> = addr.sun_path.iter().take(path_len).map(|c| *c as u8).take_while(|b| *b != 0).collect();
    let name = path.rsplit(|b| *b == b'/').next()?;
    Peer::from_file(name)
}

fn not_a_socket() -> std::io::Error {
    std::io::Error::other("iceoryx2 and futex_floor are not socket transports")
}

/// One process's end of a socket transport.
pub struct Endpoint {
    transport: Transport,
    dir: PathBuf,
    dgram: Option<UnixDatagram>,
    listener: Option<UnixListener>,
    conns: Vec<Framed>,
    /// Messages received, each with its sender as the kernel reports it (the datagram's source
    /// address) or as its connection said hello; `None` when unknown.
    inbox: VecDeque<(Option<Peer>, Wire)>,
    rbuf: Vec<u8>,
}

impl Endpoint {
    /// The plant's end: binds `plant.sock` (datagram) or listens on it (stream).
    pub fn plant(dir: &Path, transport: Transport) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let path = dir.join(Peer::Plant.file());
        let _ = std::fs::remove_file(&path);
        let mut e = Self::empty(dir, transport);
        match transport {
            Transport::Floor => e.dgram = Some(UnixDatagram::bind(&path)?),
            Transport::Baseline => {
                let l = UnixListener::bind(&path)?;
                l.set_nonblocking(true)?;
                e.listener = Some(l);
            }
            Transport::Iceoryx2 | Transport::Iceoryx2Futex | Transport::Futex => return Err(not_a_socket()),
        }
        Ok(e)
    }

    /// The end of the launcher or an agent: binds its own datagram socket, or connects to the
    /// plant's stream socket (retrying up to `timeout` while the plant comes up) and says hello.
    pub fn client(dir: &Path, transport: Transport, me: Peer, timeout: Duration) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let mut e = Self::empty(dir, transport);
        match transport {
            Transport::Floor => {
                let path = dir.join(me.file());
                let _ = std::fs::remove_file(&path);
                e.dgram = Some(UnixDatagram::bind(&path)?);
            }
            Transport::Baseline => {
                let start = Instant::now();
                let stream = loop {
                    match UnixStream::connect(dir.join(Peer::Plant.file())) {
                        Ok(s) => break s,
                        Err(err) if start.elapsed() >= timeout => return Err(err),
                        Err(_) => std::thread::sleep(Duration::from_millis(5)),
                    }
                };
                let mut f = Framed::new(stream)?;
                f.peer = Some(Peer::Plant);
                f.send(&Wire::Hello(me.code()))?;
                e.conns.push(f);
            }
            Transport::Iceoryx2 | Transport::Iceoryx2Futex | Transport::Futex => return Err(not_a_socket()),
        }
        Ok(e)
    }

    fn empty(dir: &Path, transport: Transport) -> Self {
        Self {
            transport,
            dir: dir.into(),
            dgram: None,
            listener: None,
            conns: Vec::new(),
            inbox: VecDeque::new(),
            rbuf: vec![0; 64 * 1024],
        }
    }

    /// Whether `peer` can be sent to now (its socket is bound, or it has said hello).
    pub fn connected(&self, peer: Peer) -> bool {
        match self.transport {
            Transport::Floor => self.dir.join(peer.file()).exists(),
            _ => self.conns.iter().any(|c| c.peer == Some(peer)),
        }
    }

    pub fn send(&mut self, to: Peer, msg: &Wire) -> std::io::Result<()> {
        match self.transport {
            Transport::Floor => {
                let mut buf = Vec::with_capacity(4 + std::mem::size_of::<Frame>());
                buf.extend_from_slice(&msg.tag().to_le_bytes());
                match msg {
                    Wire::Hello(c) => buf.extend_from_slice(&c.to_le_bytes()),
                    Wire::Tick(t) => buf.extend_from_slice(raw_bytes(t)),
                    Wire::Sensing(s) => buf.extend_from_slice(raw_bytes(s)),
                    Wire::Command(c) => buf.extend_from_slice(raw_bytes(c)),
                    Wire::Frame(f) => buf.extend_from_slice(raw_bytes(&**f)),
                }
                let Some(d) = &self.dgram else { return Err(not_a_socket()) };
                d.send_to(&buf, self.dir.join(to.file()))?;
                Ok(())
            }
            _ => match self.conns.iter_mut().find(|c| c.peer == Some(to)) {
                Some(c) => c.send(msg),
                None => Err(std::io::Error::new(ErrorKind::NotConnected, format!("{to:?} is not connected"))),
            },
        }
    }

    /// Blocks until a message may be there or `timeout` passes. `Err(Interrupted)` on a signal.
    pub fn wait(&mut self, timeout: Duration) -> std::io::Result<()> {
        if !self.inbox.is_empty() {
            return Ok(());
        }
        let mut fds: Vec<libc::pollfd> = Vec::new();
        let mut push = |fd: RawFd| fds.push(libc::pollfd { fd, events: libc::POLLIN, revents: 0 });
        if let Some(d) = &self.dgram {
            push(d.as_raw_fd());
        }
        if let Some(l) = &self.listener {
            push(l.as_raw_fd());
        }
        for c in &self.conns {
            push(c.stream.as_raw_fd());
        }
        let ms = timeout.as_millis().min(i32::MAX as u128) as i32;
        let ms = if ms == 0 && !timeout.is_zero() { 1 } else { ms };
        // SAFETY: `fds` holds valid pollfds for the duration of the call.
        if unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, ms) } < 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(())
    }

    /// Reads everything that has arrived, without blocking; accepts new connections. Connections
    /// that closed are dropped.
    pub fn pump(&mut self) -> std::io::Result<()> {
        if let Some(l) = &self.listener {
            loop {
                match l.accept() {
                    Ok((s, _)) => self.conns.push(Framed::new(s)?),
                    Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                    Err(e) => return Err(e),
                }
            }
        }
        if let Some(d) = &self.dgram {
            // The socket stays blocking, so that a send to a full queue (more than
            // net.unix.max_dgram_qlen datagrams waiting) waits; reads here must not.
            loop {
                let mut from = libc::sockaddr_un { sun_family: 0, sun_path: [0; 108] };
                let mut from_len = std::mem::size_of::<libc::sockaddr_un>() as libc::socklen_t;
                // SAFETY: `rbuf` is a valid, writable buffer of its length; `from` is a writable
                // sockaddr_un and `from_len` its size, which the kernel lowers to what it wrote.
                let n = unsafe {
                    libc::recvfrom(
                        d.as_raw_fd(),
                        self.rbuf.as_mut_ptr() as *mut libc::c_void,
                        self.rbuf.len(),
                        libc::MSG_DONTWAIT,
                        &mut from as *mut libc::sockaddr_un as *mut libc::sockaddr,
                        &mut from_len,
                    )
                };
                if n < 0 {
                    let e = std::io::Error::last_os_error();
                    match e.kind() {
                        ErrorKind::WouldBlock => break,
                        ErrorKind::Interrupted => continue,
                        _ => return Err(e),
                    }
                }
                let n = n as usize;
                if n < 4 {
                    continue;
                }
                let tag = u32::from_le_bytes([self.rbuf[0], self.rbuf[1], self.rbuf[2], self.rbuf[3]]);
                let body = &self.rbuf[4..n];
                let msg = match tag {
                    1 => from_raw(body).map(Wire::Tick),
                    2 => from_raw(body).map(Wire::Sensing),
                    3 => from_raw(body).map(Wire::Command),
                    4 => from_raw(body).map(|f| Wire::Frame(Box::new(f))),
                    _ => None,
                };
                let sender = sender_of(&from, from_len);
                self.inbox.extend(msg.map(|m| (sender, m)));
            }
        }
        let inbox = &mut self.inbox;
        self.conns.retain_mut(|c| c.pump(inbox).is_ok());
        Ok(())
    }

    /// The next message received, oldest first.
    pub fn take(&mut self) -> Option<Wire> {
        self.inbox.pop_front().map(|(_, m)| m)
    }

    /// Hands every received message to `f`.
    pub fn drain(&mut self, mut f: impl FnMut(Wire)) -> std::io::Result<()> {
        self.drain_from(|_, m| f(m))
    }

    /// Hands every received message to `f` with its sender (`None` when unknown).
    pub fn drain_from(&mut self, mut f: impl FnMut(Option<Peer>, Wire)) -> std::io::Result<()> {
        self.pump()?;
        while let Some((from, m)) = self.inbox.pop_front() {
            f(from, m);
        }
        Ok(())
    }
}

impl Drop for Endpoint {
    fn drop(&mut self) {
        // Remove the socket file this end bound.
        if let Some(d) = &self.dgram
            && let Ok(addr) = d.local_addr()
            && let Some(p) = addr.as_pathname()
        {
            let _ = std::fs::remove_file(p);
        }
        if self.listener.is_some() {
            let _ = std::fs::remove_file(self.dir.join(Peer::Plant.file()));
        }
    }
}
