//! `launch --live [ADDR]`: a Foxglove WebSocket server with the channels of `run.mcap` while the
//! run goes, the simulation time broadcast so that the app's timeline follows.
//!
//! It stays off the tick path: the tick loop hands each frame to [`Live::offer`], which returns at
//! once when no client is connected and otherwise clones the frame into a bounded queue with
//! `try_send` (a full queue loses the frame, it never waits). One thread of its own runs the
//! server (a single-threaded tokio runtime) and encodes and logs the frames; the SDK gives each
//! client a bounded backlog that drops its oldest messages, so a slow client only loses messages.

use super::Channels;
use crate::run_folder::recording::FrameRecord;
use foxglove::websocket::Capability;
use foxglove::{Context, FoxgloveError, WebSocketServerHandle};
use scenario::Scenario;
use std::cell::Cell;
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use tokio::sync::mpsc;

/// Where `--live` listens when given no address.
pub const DEFAULT_LIVE_ADDR: &str = "127.0.0.1:8765";
/// Frames waiting for the live thread; more are dropped.
pub const QUEUE_FRAMES: usize = 64;
/// How long the server may take to start listening.
const START_TIMEOUT: Duration = Duration::from_secs(10);

/// Why the live view could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error("`--live {value}`: {why}")]
    Address { value: String, why: String },
    #[error("`--live {addr}`: cannot listen there: {source}")]
    Bind { addr: String, source: std::io::Error },
    #[error("`--live {addr}`: cannot start the WebSocket server: {source}")]
    Server { addr: String, source: FoxgloveError },
    #[error("`--live {addr}`: cannot start the live view's thread: {source}")]
    Thread { addr: String, source: std::io::Error },
    #[error("`--live {addr}`: the WebSocket server did not start within {waited:?}")]
    Timeout { addr: String, waited: Duration },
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
    tx: Option<mpsc::Sender<FrameRecord>>,
    server: Option<Arc<WebSocketServerHandle>>,
    thread: Option<JoinHandle<()>>,
    /// Frames handed to the live thread.
    queued: Cell<u64>,
    /// Frames offered while the queue was full.
    dropped: Cell<u64>,
}

type Ready = Result<Arc<WebSocketServerHandle>, LiveError>;

impl Live {
    /// Starts the server on `addr` (nothing without one) and returns once it listens, so that a
    /// busy address fails before the run starts. Prints where to connect.
    pub fn start(addr: Option<&str>, scenario: &Scenario) -> Result<Self, LiveError> {
        let Some(value) = addr else { return Ok(Self::default()) };
        let (host, port) = parse_addr(value)?;
        let (tx, rx) = mpsc::channel(QUEUE_FRAMES);
        let (ready_tx, ready_rx) = std::sync::mpsc::sync_channel::<Ready>(1);
        let scenario = scenario.clone();
        let h = host.clone();
        let thread = std::thread::Builder::new()
            .name("live".into())
            .spawn(move || serve(&h, port, &scenario, rx, ready_tx))
            .map_err(|source| LiveError::Thread { addr: value.into(), source })?;
        let server = match ready_rx.recv_timeout(START_TIMEOUT) {
            Ok(Ok(server)) => server,
            Ok(Err(e)) => {
                let _ = thread.join();
                return Err(e);
            }
            Err(_) => return Err(LiveError::Timeout { addr: value.into(), waited: START_TIMEOUT }),
        };
        let shown = if host.contains(':') { format!("[{host}]") } else { host };
        crate::say!("live view: ws://{shown}:{} (Foxglove: Open connection → Foxglove WebSocket)", server.port());
        let running = Running {
            tx: Some(tx),
            server: Some(server),
            thread: Some(thread),
            queued: Cell::new(0),
            dropped: Cell::new(0),
        };
        Ok(Self { inner: Some(running) })
    }

    /// Hands tick `rec` to the live thread; never blocks. Without a client it only reads the
    /// server's client count.
    pub fn offer(&self, rec: &FrameRecord) {
        let Some(r) = &self.inner else { return };
        let (Some(server), Some(tx)) = (&r.server, &r.tx) else { return };
        if server.client_count() == 0 {
            return;
        }
        match tx.try_send(rec.clone()) {
            Ok(()) => r.queued.set(r.queued.get() + 1),
            Err(_) => r.dropped.set(r.dropped.get() + 1),
        }
    }

    /// The port the server listens on.
    pub fn port(&self) -> Option<u16> {
        self.inner.as_ref().and_then(|r| r.server.as_ref()).map(|s| s.port())
    }

    /// Frames handed to the live thread so far.
    pub fn queued(&self) -> u64 {
        self.inner.as_ref().map_or(0, |r| r.queued.get())
    }

    /// Frames lost so far because the live thread was behind.
    pub fn dropped(&self) -> u64 {
        self.inner.as_ref().map_or(0, |r| r.dropped.get())
    }
}

impl Drop for Live {
    /// Lets the live thread send what is queued, stop the server and end.
    fn drop(&mut self) {
        if let Some(mut r) = self.inner.take() {
            r.server = None;
            r.tx = None;
            if let Some(t) = r.thread.take() {
                let _ = t.join();
            }
        }
    }
}

/// The live thread: starts the server, reports, then logs each frame until the queue closes.
fn serve(
    host: &str,
    port: u16,
    scenario: &Scenario,
    mut rx: mpsc::Receiver<FrameRecord>,
    ready: std::sync::mpsc::SyncSender<Ready>,
) {
    let addr = format!("{host}:{port}");
    let rt = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
        Ok(rt) => rt,
        Err(source) => {
            let _ = ready.send(Err(LiveError::Thread { addr, source }));
            return;
        }
    };
    rt.block_on(async move {
        let ctx = Context::new();
        let started = match Channels::new(&ctx, scenario) {
            Ok(channels) => {
                let server = ctx
                    .websocket_server()
                    .name("formation")
                    .bind(host, port)
                    .capabilities([Capability::Time])
                    .start()
                    .await;
                server.map(|s| (channels, Arc::new(s)))
            }
            Err(e) => Err(e),
        };
        let (mut channels, server) = match started {
            Ok(s) => s,
            Err(FoxgloveError::Bind(source)) => {
                let _ = ready.send(Err(LiveError::Bind { addr, source }));
                return;
            }
            Err(source) => {
                let _ = ready.send(Err(LiveError::Server { addr, source }));
                return;
            }
        };
        if ready.send(Ok(server.clone())).is_err() {
            return;
        }
        while let Some(rec) = rx.recv().await {
            let t = super::encode::log_time_ns(rec.tick, scenario.rate_hz);
            server.broadcast_time(t);
            channels.log(&rec);
        }
        if let Ok(server) = Arc::try_unwrap(server) {
            server.stop().wait().await;
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let err = Live::start(Some(&addr), &Scenario::default_scenario()).err().expect("the address is taken");
        assert!(matches!(err, LiveError::Bind { .. }), "{err:?}");
        assert!(err.to_string().contains(&addr), "{err}");
    }

    #[test]
    fn without_a_client_nothing_is_queued() {
        let s = Scenario::default_scenario();
        let live = Live::start(Some("127.0.0.1:0"), &s).unwrap();
        assert!(live.port().is_some_and(|p| p != 0));
        for k in 0..(2 * QUEUE_FRAMES as u64) {
            live.offer(&crate::viz::tests::record_of(&s, k));
        }
        assert_eq!((live.queued(), live.dropped()), (0, 0));
    }
}
