//! `launch --live [ADDR]`: a Foxglove WebSocket server with the channels of `run.mcap` while the
//! run goes, the log time of each tick broadcast as the server's time so that the app's timeline
//! follows.
//!
//! It stays off the tick path: the tick loop hands each frame to [`Live::offer`], which returns at
//! once when no client is connected and otherwise clones the frame into a bounded queue with
//! `try_send` (a full queue loses the frame, it never waits). One thread of its own (a
//! single-threaded tokio runtime, SIGINT, SIGTERM and SIGHUP blocked so that they reach the tick
//! loop)
//! encodes the frames and serves the clients ([`super::ws`]: a bounded backlog per client that
//! drops its oldest, a ping every second, a client that answers none for 5 s dropped).
//!
//! At the end of the run the launcher writes the run folder first, then calls [`Live::finish`]:
//! the run's end is logged on `/log`, every reading client gets the rest of its backlog (the last
//! tick with it) and the close, and the server stops. That takes at most [`STOP_LIMIT`] whatever
//! the clients do, and SIGINT or SIGTERM cut it short.
//!
//! The server is ours rather than the Foxglove SDK's (0.30): the SDK's accepts only the
//! subprotocols `foxglove.sdk.v1`/`v1.1`, waits without limit for a client that does not read
//! (at the stop too), and its stop can drop the messages still queued for a client. The SDK
//! still encodes every message and schema.

use super::ws::{self, Hub};
use super::{Encoder, Message};
use crate::run_folder::recording::{FrameRecord, Header};
use crate::run_folder::tables::Summary;
use std::cell::{Cell, RefCell};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, oneshot};

/// Where `--live` listens when given no address.
pub const DEFAULT_LIVE_ADDR: &str = "127.0.0.1:8765";
/// Frames waiting for the live thread; more are dropped.
pub const QUEUE_FRAMES: usize = 64;
/// The longest [`Live::finish`] takes, whatever the clients do.
pub const STOP_LIMIT: Duration = Duration::from_secs(1);
/// Of that, how long the last frame may wait for room in a full queue.
const LAST_FRAME_WAIT: Duration = Duration::from_millis(200);
/// The live thread's own bound on closing its clients (each has [`ws::CLOSE_GRACE`]).
const CLOSE_LIMIT: Duration = Duration::from_millis(600);

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("`--live {value}`: {why}")]
    Address { value: String, why: String },
    #[error("`--live {addr}`: cannot listen there: {source}")]
    Bind { addr: String, source: std::io::Error },
    #[error("`--live {addr}`: cannot start the live view's thread: {source}")]
    Thread { addr: String, source: std::io::Error },
}

/// Splits `HOST:PORT` (`[v6]:PORT` for IPv6); port 0 lets the system choose.
pub fn parse_addr(value: &str) -> Result<(String, u16), LiveError> {
    let bad = |why: &str| LiveError::Address { value: value.into(), why: why.into() };
    let (host, port) = value.rsplit_once(':').ok_or_else(|| bad("not HOST:PORT (for example 127.0.0.1:8765)"))?;
    let host = host.strip_prefix('[').and_then(|h| h.strip_suffix(']')).unwrap_or(host);
    if host.is_empty() {
        return Err(bad("the host is empty (for example 127.0.0.1:8765)"));
    }
    let port = port.parse::<u16>().map_err(|_| bad(&format!("the port `{port}` is not a number 0 to 65535")))?;
    Ok((host.to_string(), port))
}

/// The live view of a run, or nothing (without `--live`).
#[derive(Default)]
pub struct Live {
    inner: Option<Running>,
}

struct Running {
    frames: Option<mpsc::Sender<FrameRecord>>,
    /// The run's summary (or none) for the end lines; sent after the last frame.
    stop: Option<oneshot::Sender<Option<Summary>>>,
    /// Says the live thread is done (or gone).
    done: std::sync::mpsc::Receiver<()>,
    thread: Option<JoinHandle<()>>,
    /// Clients connected (the hub keeps it).
    clients: Arc<AtomicUsize>,
    port: u16,
    /// Frames handed to the live thread.
    queued: Cell<u64>,
    /// Frames offered while the queue was full.
    dropped: Cell<u64>,
    /// The latest frame the full queue refused, until a later one gets in: sent at the end, so
    /// that the last tick is never lost.
    missed: RefCell<Option<FrameRecord>>,
}

impl Live {
    /// Starts the server on `addr` (nothing without one) for the run with `header`, listening
    /// before it returns, so that a busy address fails before the run starts. Prints where to
    /// connect.
    pub fn start(addr: Option<&str>, header: &Header) -> Result<Self, LiveError> {
        let Some(value) = addr else { return Ok(Self::default()) };
        let (host, port) = parse_addr(value)?;
        let bind = |source| LiveError::Bind { addr: value.into(), source };
        let listener = std::net::TcpListener::bind((host.as_str(), port)).map_err(bind)?;
        listener.set_nonblocking(true).map_err(bind)?;
        let port = listener.local_addr().map_err(bind)?.port();
        let thread_err = |source| LiveError::Thread { addr: value.into(), source };
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(thread_err)?;
        let (frames_tx, frames_rx) = mpsc::channel(QUEUE_FRAMES);
        let (stop_tx, stop_rx) = oneshot::channel();
        let (done_tx, done) = std::sync::mpsc::sync_channel(1);
        let clients = Arc::new(AtomicUsize::new(0));
        let hub = Arc::new(Hub::new(clients.clone(), &header.started_at));
        let encoder = Encoder::new(header);
        let thread =
            ipc::spawn_without_termination_signals(std::thread::Builder::new().name("live".into()), move || {
                rt.block_on(serve(listener, hub, encoder, frames_rx, stop_rx));
                // Whatever client task is left (the stop's bounds passed) ends with the runtime.
                drop(rt);
                let _ = done_tx.send(());
            })
            .map_err(thread_err)?;
        let shown = if host.contains(':') { format!("[{host}]") } else { host };
        crate::say!("live view: ws://{shown}:{port} (Foxglove: Open connection → Foxglove WebSocket)");
        let running = Running {
            frames: Some(frames_tx),
            stop: Some(stop_tx),
            done,
            thread: Some(thread),
            clients,
            port,
            queued: Cell::new(0),
            dropped: Cell::new(0),
            missed: RefCell::new(None),
        };
        Ok(Self { inner: Some(running) })
    }

    /// Hands tick `rec` to the live thread; never blocks. Without a client it only reads the
    /// count of clients.
    pub fn offer(&self, rec: &FrameRecord) {
        let Some(r) = &self.inner else { return };
        let Some(tx) = &r.frames else { return };
        if r.clients.load(Ordering::Relaxed) == 0 {
            return;
        }
        match tx.try_send(rec.clone()) {
            Ok(()) => {
                r.queued.set(r.queued.get() + 1);
                r.missed.replace(None);
            }
            Err(mpsc::error::TrySendError::Full(rec)) => {
                r.dropped.set(r.dropped.get() + 1);
                r.missed.replace(Some(rec));
            }
            Err(mpsc::error::TrySendError::Closed(_)) => {}
        }
    }

    /// The port the server listens on.
    pub fn port(&self) -> Option<u16> {
        self.inner.as_ref().map(|r| r.port)
    }

    /// Frames handed to the live thread so far.
    pub fn queued(&self) -> u64 {
        self.inner.as_ref().map_or(0, |r| r.queued.get())
    }

    /// Frames lost so far because the live thread was behind.
    pub fn dropped(&self) -> u64 {
        self.inner.as_ref().map_or(0, |r| r.dropped.get())
    }

    /// Ends the live view after the run (its files written): the last frame if the queue had
    /// refused it, the run's end on `/log` (with `summary`), every reading client's backlog and
    /// close; then the server stops. Returns within [`STOP_LIMIT`] whatever the clients do, or
    /// at once on SIGINT/SIGTERM (the thread, if not done, ends with the process).
    pub fn finish(mut self, summary: Option<&Summary>) {
        self.stop(summary.cloned());
    }

    fn stop(&mut self, summary: Option<Summary>) {
        let Some(mut r) = self.inner.take() else { return };
        let start = Instant::now();
        if let (Some(tx), Some(mut rec)) = (&r.frames, r.missed.take()) {
            // The clients were connected when it was offered: it is theirs, it waits (a little).
            loop {
                match tx.try_send(rec) {
                    Ok(()) => break,
                    Err(mpsc::error::TrySendError::Full(back)) if start.elapsed() < LAST_FRAME_WAIT => {
                        rec = back;
                        std::thread::sleep(Duration::from_millis(1));
                    }
                    Err(_) => break,
                }
            }
        }
        // The live thread reads every frame, then the summary.
        r.frames = None;
        if let Some(stop) = r.stop.take() {
            let _ = stop.send(summary);
        }
        loop {
            match r.done.recv_timeout(Duration::from_millis(10)) {
                Ok(()) | Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => {
                    if let Some(t) = r.thread.take() {
                        let _ = t.join();
                    }
                    return;
                }
                Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {}
            }
            if ipc::termination_requested() {
                return;
            }
            if start.elapsed() >= STOP_LIMIT {
                eprintln!("launch: the live view did not stop within {STOP_LIMIT:?}; it ends with the launcher");
                return;
            }
        }
    }
}

impl Drop for Live {
    /// A live view not finished (the run failed before its end) stops the same way, without the
    /// end lines.
    fn drop(&mut self) {
        self.stop(None);
    }
}

/// The live thread: accepts clients and sends them each frame until the queue closes, serves on
/// until the launcher says stop (it writes the run folder meanwhile), then logs the run's end and
/// closes every client, within [`CLOSE_LIMIT`].
async fn serve(
    listener: std::net::TcpListener,
    hub: Arc<Hub>,
    mut encoder: Encoder,
    mut frames: mpsc::Receiver<FrameRecord>,
    mut stop: oneshot::Receiver<Option<Summary>>,
) {
    let Ok(listener) = tokio::net::TcpListener::from_std(listener) else { return };
    let mut clients = tokio::task::JoinSet::new();
    let mut frames_open = true;
    let mut messages: Vec<Message> = Vec::new();
    let summary = loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                // At most MAX_CONNECTIONS at once, handshakes pending included: the rest is
                // closed at once, so that no client load takes the descriptors the run needs
                // for its files and children.
                Ok((stream, addr)) if clients.len() < ws::MAX_CONNECTIONS => {
                    clients.spawn(ws::serve(stream, addr, hub.clone()));
                }
                Ok((stream, _)) => drop(stream),
                // Out of file descriptors, say: try again a little later.
                Err(_) => tokio::time::sleep(Duration::from_millis(20)).await,
            },
            frame = frames.recv(), if frames_open => match frame {
                Some(rec) => {
                    hub.time(encoder.log_time(rec.tick));
                    encoder.frame(&rec, &mut messages);
                    messages.drain(..).for_each(|m| hub.publish(&m));
                }
                None => frames_open = false,
            },
            summary = &mut stop, if !frames_open => break summary.ok().flatten(),
            Some(_) = clients.join_next(), if !clients.is_empty() => {}
        }
    };
    drop(listener);
    if let Some(s) = summary {
        encoder.end(&s).iter().for_each(|m| hub.publish(m));
    }
    hub.close();
    let _ = tokio::time::timeout(CLOSE_LIMIT, async { while clients.join_next().await.is_some() {} }).await;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run_folder::recording::test_header;

    #[test]
    fn addresses_parse_or_say_why_not() {
        assert_eq!(parse_addr("127.0.0.1:8765").unwrap(), ("127.0.0.1".into(), 8765));
        assert_eq!(parse_addr("[::1]:0").unwrap(), ("::1".into(), 0));
        for (bad, why) in
            [("8765", "HOST:PORT"), (":80", "host is empty"), ("localhost:http", "`http`"), ("h:70000", "70000")]
        {
            let e = parse_addr(bad).unwrap_err().to_string();
            assert!(e.contains(why) && e.contains(bad), "{bad}: {e}");
        }
    }

    #[test]
    fn a_busy_address_fails_at_start_naming_it() {
        let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = taken.local_addr().unwrap().to_string();
        let err = Live::start(Some(&addr), &test_header()).err().expect("the address is taken");
        assert!(matches!(err, LiveError::Bind { .. }), "{err:?}");
        assert!(err.to_string().contains(&addr), "{err}");
    }

    #[test]
    fn without_a_client_nothing_is_queued_and_the_stop_is_quick() {
        let h = test_header();
        let live = Live::start(Some("127.0.0.1:0"), &h).unwrap();
        assert!(live.port().is_some_and(|p| p != 0));
        for k in 0..(2 * QUEUE_FRAMES as u64) {
            live.offer(&crate::viz::tests::record_of(&h.scenario, k));
        }
        assert_eq!((live.queued(), live.dropped()), (0, 0));
        let start = Instant::now();
        live.finish(None);
        assert!(start.elapsed() < STOP_LIMIT, "{:?}", start.elapsed());
    }

    /// A client that subscribes to everything and never reads, its socket full (its writer stuck);
    /// one that opens a TCP connection and says nothing: the stop still takes less than its
    /// limit, though both connected less than [`ws::READING_WITHIN`] ago (so count as reading and
    /// get the close grace).
    #[test]
    fn clients_that_do_nothing_do_not_hold_the_stop() {
        use std::io::Write as _;
        use std::os::fd::AsRawFd;
        let h = test_header();
        let live = Live::start(Some("127.0.0.1:0"), &h).unwrap();
        let port = live.port().unwrap();
        let _silent = std::net::TcpStream::connect(("127.0.0.1", port)).unwrap();
        let url = format!("ws://127.0.0.1:{port}");
        let mut req = tungstenite::client::IntoClientRequest::into_client_request(url).unwrap();
        req.headers_mut().insert("Sec-WebSocket-Protocol", "foxglove.websocket.v1".parse().unwrap());
        let (mut ws, res) = tungstenite::connect(req).unwrap();
        assert_eq!(res.headers()["Sec-WebSocket-Protocol"], "foxglove.websocket.v1");
        let subs: Vec<_> = (1..=5).map(|id| serde_json::json!({"id": id, "channelId": id})).collect();
        let sub = serde_json::json!({"op": "subscribe", "subscriptions": subs}).to_string();
        ws.send(tungstenite::Message::Text(sub.into())).unwrap();
        if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
            s.flush().unwrap();
            let size: libc::c_int = 2048;
            // SAFETY: our own socket's descriptor, and a c_int option value of its size.
            unsafe {
                libc::setsockopt(
                    s.as_raw_fd(),
                    libc::SOL_SOCKET,
                    libc::SO_RCVBUF,
                    (&size as *const libc::c_int).cast(),
                    std::mem::size_of::<libc::c_int>() as libc::socklen_t,
                )
            };
        }
        let clients = || live.inner.as_ref().map_or(0, |r| r.clients.load(Ordering::Relaxed));
        assert!(super::super::tests::wait_until(Duration::from_secs(5), || clients() == 1));
        // About 3 kB a tick: 400 ticks are far more than the client's socket and our send buffer
        // hold (offered until that many got in, however slow the live thread is).
        let offering = Instant::now();
        let mut k = 0;
        while live.queued() < 400 && offering.elapsed() < Duration::from_secs(20) {
            live.offer(&crate::viz::tests::record_of(&h.scenario, k));
            k += 1;
            std::thread::sleep(Duration::from_micros(500));
        }
        assert!(live.queued() >= 400, "{} queued", live.queued());
        let start = Instant::now();
        live.finish(None);
        assert!(start.elapsed() < STOP_LIMIT, "{:?}", start.elapsed());
        drop(ws);
    }
}
