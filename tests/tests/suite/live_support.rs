//! What the tests of the live view share: a `launch --live` whose stdout lines arrive with the
//! time each was read, a Foxglove WebSocket client, and the check that a run folder is whole.

use foxglove::Decode;
use launch::viz::encode::ErrorsMsg;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tests::*;

const WATCHDOG: Duration = Duration::from_secs(120);

/// A `launch` whose stdout lines arrive with the time each was read.
pub(crate) struct Timed {
    pub(crate) child: Child,
    pub(crate) lines: std::sync::mpsc::Receiver<(Instant, String)>,
    /// Every line so far.
    pub(crate) seen: Vec<(Instant, String)>,
}

impl Drop for Timed {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Timed {
    pub(crate) fn start(args: &[&str], domain: &str) -> Self {
        let mut cmd = Command::new(bin("launch"));
        cmd.args(args).arg("--domain").arg(domain).stdout(Stdio::piped()).stderr(Stdio::null()).stdin(Stdio::null());
        let mut child = cmd.spawn().unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send((Instant::now(), line)).is_err() {
                    break;
                }
            }
        });
        Self { child, lines, seen: Vec::new() }
    }

    /// The first line (from now) for which `pick` holds, and when it came.
    pub(crate) fn wait_for(&mut self, what: &str, mut pick: impl FnMut(&str) -> bool) -> (Instant, String) {
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let (t, line) =
                self.lines.recv_timeout(left).unwrap_or_else(|_| panic!("no line {what}; saw {:?}", self.seen));
            self.seen.push((t, line.clone()));
            if pick(&line) {
                return (t, line);
            }
        }
    }

    /// The `ws://` address the launcher printed first.
    pub(crate) fn url(&mut self) -> String {
        let (_, line) = self.wait_for("with the live address", |l| l.contains("ws://"));
        line.split_whitespace().find(|w| w.starts_with("ws://")).unwrap().to_string()
    }

    /// Waits for the launcher to exit (under the watchdog); its status and when it ended.
    pub(crate) fn exit(&mut self) -> (std::process::ExitStatus, Instant) {
        let start = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                let t = Instant::now();
                // The rest of its output, for the assertions on what it said.
                while let Ok(l) = self.lines.recv_timeout(Duration::from_secs(2)) {
                    self.seen.push(l);
                }
                return (s, t);
            }
            assert!(start.elapsed() < WATCHDOG, "the launcher did not end");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    pub(crate) fn said(&self, what: &str) -> bool {
        self.seen.iter().any(|(_, l)| l.contains(what))
    }
}

pub(crate) type Ws = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

/// A Foxglove client: the channels advertised (id → topic), and what arrived on each.
pub(crate) struct Client {
    pub(crate) ws: Ws,
    pub(crate) topics: BTreeMap<u64, String>,
    /// Per topic: (log time, payload), in the order received.
    pub(crate) got: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
    /// The server times heard.
    pub(crate) times: Vec<u64>,
    /// The server closed the connection (and we answered).
    pub(crate) closed: bool,
}

impl Client {
    /// Connects to `url` offering `protocols` (one `Sec-WebSocket-Protocol` value) and checks the
    /// server answered with `expect`.
    pub(crate) fn connect(url: &str, protocols: &str, expect: &str) -> Self {
        let mut request = tungstenite::client::IntoClientRequest::into_client_request(url).unwrap();
        request.headers_mut().insert("Sec-WebSocket-Protocol", protocols.parse().unwrap());
        let (mut ws, response) = tungstenite::connect(request).unwrap();
        assert_eq!(response.headers()["Sec-WebSocket-Protocol"], expect);
        if let tungstenite::stream::MaybeTlsStream::Plain(s) = ws.get_mut() {
            s.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
        }
        Self { ws, topics: BTreeMap::new(), got: BTreeMap::new(), times: Vec::new(), closed: false }
    }

    /// Reads up to `advertise` and subscribes to every channel (subscription id = channel id).
    pub(crate) fn subscribe_all(&mut self) {
        let deadline = Instant::now() + Duration::from_secs(15);
        while self.topics.is_empty() {
            assert!(Instant::now() < deadline, "no advertise");
            if let Some(tungstenite::Message::Text(text)) = self.read() {
                let v: serde_json::Value = serde_json::from_str(&text).unwrap();
                if v["op"] == "advertise" {
                    for c in v["channels"].as_array().unwrap() {
                        self.topics.insert(c["id"].as_u64().unwrap(), c["topic"].as_str().unwrap().to_string());
                    }
                }
            }
        }
        let subs: Vec<_> = self.topics.keys().map(|id| serde_json::json!({"id": id, "channelId": id})).collect();
        let sub = serde_json::json!({"op": "subscribe", "subscriptions": subs});
        self.ws.send(tungstenite::Message::Text(sub.to_string().into())).unwrap();
    }

    /// One message, or `None` on a read timeout or once closed.
    pub(crate) fn read(&mut self) -> Option<tungstenite::Message> {
        match self.ws.read() {
            Ok(tungstenite::Message::Close(_)) => {
                self.closed = true;
                None
            }
            Ok(m) => Some(m),
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
            {
                None
            }
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                self.closed = true;
                None
            }
            Err(e) => panic!("websocket: {e}"),
        }
    }

    /// Reads everything until the server closes the connection (at most `limit`).
    pub(crate) fn read_until_closed(&mut self, limit: Duration) {
        let deadline = Instant::now() + limit;
        while !self.closed && Instant::now() < deadline {
            match self.read() {
                Some(tungstenite::Message::Binary(b)) if b.first() == Some(&1) => {
                    let sub = u32::from_le_bytes(b[1..5].try_into().unwrap()) as u64;
                    let t = u64::from_le_bytes(b[5..13].try_into().unwrap());
                    let topic = self.topics[&sub].clone();
                    self.got.entry(topic).or_default().push((t, b[13..].to_vec()));
                }
                Some(tungstenite::Message::Binary(b)) if b.first() == Some(&2) => {
                    self.times.push(u64::from_le_bytes(b[1..9].try_into().unwrap()));
                }
                _ => {}
            }
        }
        // Answers the server's close (tungstenite queued the reply), then sees the end.
        while self.read().is_some() {}
        assert!(self.closed, "the server did not close within {limit:?}");
    }

    /// The ticks of the `/errors` messages received.
    pub(crate) fn error_ticks(&self) -> Vec<u64> {
        let errors = self.got.get("/errors").map(Vec::as_slice).unwrap_or_default();
        errors.iter().map(|(_, b)| serde_json::from_slice::<ErrorsMsg>(b).unwrap().tick).collect()
    }

    /// The `/log` messages received.
    pub(crate) fn log_lines(&self) -> Vec<String> {
        let logs = self.got.get("/log").map(Vec::as_slice).unwrap_or_default();
        logs.iter().map(|(_, b)| foxglove::messages::Log::decode(b.as_slice()).unwrap().message).collect()
    }

    /// Stops reading: the socket's receive buffer made small, so that what the server sends
    /// soon fills it and the server's writes block, as with a client that hangs.
    pub(crate) fn stop_reading(&mut self) {
        use std::os::fd::AsRawFd;
        if let tungstenite::stream::MaybeTlsStream::Plain(s) = self.ws.get_mut() {
            let size: libc::c_int = 2048;
            // SAFETY: a valid socket descriptor of ours, and a c_int option value of its size.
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
    }
}

/// Every file of a run folder written, from the recording to the figures' absence (`--no-plots`).
pub(crate) fn assert_run_folder_written(dir: &Path) {
    for name in ["run.bin", "summary.json", "resources.json", "poses.csv", "errors.csv", "edges.csv", "run.mcap"] {
        assert!(dir.join(name).is_file(), "{name} is missing");
    }
    crate::foxglove::check_mcap_against_csvs(dir);
}
