//! The live view's WebSocket side: the Foxglove WebSocket protocol, version 1
//! (<https://github.com/foxglove/ws-protocol>), as much of it as a read-only server needs, with
//! the limits that keep the launcher free of its clients.
//!
//! A client that offers the subprotocol `foxglove.sdk.v1` or `foxglove.websocket.v1` (the same
//! protocol under its old name) is accepted; one that offers neither gets HTTP 400. It then gets
//! `serverInfo` (capability `time`) and `advertise` (the five channels, ids 1 to 5, schemas
//! inline), may `subscribe` and `unsubscribe`, and gets `messageData` for its subscriptions and
//! `time` for every tick.
//!
//! Each client has a backlog of [`BACKLOG`] messages that drops its oldest when full (the live
//! thread never waits for a client), a WebSocket ping every [`PING_EVERY`], and is dropped when it
//! has answered none for [`STALE_AFTER`]: a ping is answered only once everything sent before it
//! has been read, so such a client has read nothing for that long. When the server stops, a
//! client that answered a ping within [`READING_WITHIN`] gets the rest of its backlog and the close
//! handshake, for at most [`CLOSE_GRACE`]; any other is closed at once.

use super::{Message, Topic};
use futures_util::{SinkExt, StreamExt};
use std::collections::VecDeque;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;
use tokio::net::TcpStream;
use tokio::sync::{Notify, watch};
use tokio::time::Instant;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::protocol::WebSocketConfig;
use tokio_tungstenite::tungstenite::{self, Message as WsMessage};

/// The subprotocols accepted, in the order preferred when a client offers both.
pub const SUBPROTOCOLS: [&str; 2] = ["foxglove.sdk.v1", "foxglove.websocket.v1"];
/// Messages waiting for one client; past this the oldest is dropped.
pub const BACKLOG: usize = 1024;
/// How often each client is pinged.
pub const PING_EVERY: Duration = Duration::from_secs(1);
/// A client that answered no ping for this long is dropped.
pub const STALE_AFTER: Duration = Duration::from_secs(5);
/// At the stop, a client that answered a ping within this long counts as reading.
pub const READING_WITHIN: Duration = Duration::from_secs(2);
/// At the stop, how long a reading client gets for the rest of its backlog and the close.
pub const CLOSE_GRACE: Duration = Duration::from_millis(500);
/// The kernel send buffer asked for each client's socket (Linux doubles it). Left alone, on
/// loopback it grows to about 4 MB for a client that does not read: a minute of data, stale by
/// the time it is read. Kept small, what a slow client has not taken waits in its backlog, which
/// drops the oldest first.
pub const SEND_BUFFER: usize = 128 * 1024;
/// How long a new connection may take to complete the WebSocket handshake.
pub const HANDSHAKE_LIMIT: Duration = Duration::from_secs(5);
/// The most connections the live view holds at once, those still in their handshake included;
/// one more is closed as soon as it is accepted. Far below a process's usual 1024 descriptors.
pub const MAX_CONNECTIONS: usize = 64;
/// How often a client's watch looks at it.
const WATCH_EVERY: Duration = Duration::from_millis(50);
/// The read buffer of a connection.
const READ_BUFFER: usize = 4096;
/// The largest message or frame a client may send (subscriptions are small).
const MAX_CLIENT_MESSAGE: usize = 1 << 20;

/// The subprotocol to answer with, from the `Sec-WebSocket-Protocol` values a client offered
/// (each a comma-separated list); `None` when it offered none of [`SUBPROTOCOLS`].
pub fn choose_subprotocol<'a>(offered: impl IntoIterator<Item = &'a str>) -> Option<&'static str> {
    let offered: Vec<&str> = offered.into_iter().flat_map(|v| v.split(',')).map(str::trim).collect();
    SUBPROTOCOLS.into_iter().find(|p| offered.contains(p))
}

/// The handshake's answer: the chosen subprotocol in the response, or HTTP 400 saying what to offer.
fn negotiate(req: &Request, mut res: Response, chosen: &mut Option<&'static str>) -> Result<Response, ErrorResponse> {
    let offered = req.headers().get_all("sec-websocket-protocol").iter().filter_map(|v| v.to_str().ok());
    match choose_subprotocol(offered) {
        Some(p) => {
            res.headers_mut().insert("sec-websocket-protocol", HeaderValue::from_static(p));
            *chosen = Some(p);
            Ok(res)
        }
        None => {
            let why = format!("offer the WebSocket subprotocol {} or {}\n", SUBPROTOCOLS[0], SUBPROTOCOLS[1]);
            let mut refused = ErrorResponse::new(Some(why));
            *refused.status_mut() = StatusCode::BAD_REQUEST;
            Err(refused)
        }
    }
}

/// What waits in a client's backlog.
#[derive(Debug, Clone)]
pub enum Out {
    /// A message on a channel (shared by every client that gets it).
    Data { topic: Topic, log_time_ns: u64, data: Arc<[u8]> },
    /// The server's time, ns.
    Time(u64),
}

/// One connected client: its backlog, subscriptions and liveness.
pub struct Conn {
    backlog: Mutex<VecDeque<Out>>,
    ready: Notify,
    /// The subscription id of each channel the client subscribed to, by [`Topic::index`].
    subs: Mutex<[Option<u32>; Topic::ALL.len()]>,
    /// When the client last answered a ping (at first: when it connected).
    answered: Mutex<Instant>,
    /// The payload of the last ping sent: only a pong that carries it answers (an unsolicited
    /// pong, or one of an older ping, does not keep a client that reads nothing attached).
    pinged: Mutex<[u8; 8]>,
    /// Pings sent, for the next payload.
    pings: AtomicU64,
    /// Messages dropped from the backlog because it was full.
    dropped: AtomicU64,
}

fn locked<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    // Nothing panics while holding these locks; a poisoned one still holds consistent data.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Conn {
    fn new() -> Self {
        Self {
            backlog: Mutex::new(VecDeque::new()),
            ready: Notify::new(),
            subs: Mutex::new([None; Topic::ALL.len()]),
            answered: Mutex::new(Instant::now()),
            pinged: Mutex::new([0xff; 8]),
            pings: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
        }
    }

    fn subscribed(&self, t: Topic) -> bool {
        locked(&self.subs)[t.index()].is_some()
    }

    /// Adds `out` to the backlog, dropping the oldest message when it is full.
    fn push(&self, out: Out) {
        {
            let mut q = locked(&self.backlog);
            if q.len() >= BACKLOG {
                q.pop_front();
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
            q.push_back(out);
        }
        self.ready.notify_one();
    }

    fn pop(&self) -> Option<Out> {
        locked(&self.backlog).pop_front()
    }

    /// `out` as the protocol's binary message; `None` for a channel the client is not
    /// subscribed to (any more).
    fn frame(&self, out: &Out) -> Option<WsMessage> {
        match out {
            Out::Data { topic, log_time_ns, data } => {
                let sub = locked(&self.subs)[topic.index()]?;
                let mut b = Vec::with_capacity(13 + data.len());
                b.push(1);
                b.extend_from_slice(&sub.to_le_bytes());
                b.extend_from_slice(&log_time_ns.to_le_bytes());
                b.extend_from_slice(data);
                Some(WsMessage::binary(b))
            }
            Out::Time(t) => {
                let mut b = Vec::with_capacity(9);
                b.push(2);
                b.extend_from_slice(&t.to_le_bytes());
                Some(WsMessage::binary(b))
            }
        }
    }

    /// A text message from the client: `subscribe` and `unsubscribe` are heeded, anything else
    /// (this server offers no other capability) is ignored.
    fn on_text(&self, text: &str) {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else { return };
        let mut subs = locked(&self.subs);
        match v["op"].as_str() {
            Some("subscribe") => {
                for s in v["subscriptions"].as_array().into_iter().flatten() {
                    let id = s["id"].as_u64().and_then(|id| u32::try_from(id).ok());
                    let channel = s["channelId"].as_u64().and_then(|c| usize::try_from(c).ok());
                    if let (Some(id), Some(slot)) = (id, channel.and_then(|c| c.checked_sub(1)))
                        && let Some(sub) = subs.get_mut(slot)
                    {
                        *sub = Some(id);
                    }
                }
            }
            Some("unsubscribe") => {
                for id in v["subscriptionIds"].as_array().into_iter().flatten().filter_map(|i| i.as_u64()) {
                    subs.iter_mut().filter(|s| s.is_some_and(|s| u64::from(s) == id)).for_each(|s| *s = None);
                }
            }
            _ => {}
        }
    }

    /// A pong came with `payload`: the answer to the last ping, or nothing.
    fn ponged(&self, payload: &[u8]) {
        if payload == locked(&self.pinged).as_slice() {
            *locked(&self.answered) = Instant::now();
        }
    }

    /// The payload of the next ping: its number, never the same twice in a session.
    fn next_ping(&self) -> [u8; 8] {
        let p = self.pings.fetch_add(1, Ordering::Relaxed).to_le_bytes();
        *locked(&self.pinged) = p;
        p
    }

    /// How long since the client last answered a ping.
    fn silent_for(&self) -> Duration {
        locked(&self.answered).elapsed()
    }
}

/// The connected clients, and what every client is sent on connecting.
pub struct Hub {
    clients: Mutex<Vec<Arc<Conn>>>,
    /// How many clients completed the handshake (read by the tick loop, on another thread).
    count: Arc<AtomicUsize>,
    /// Set once when the server stops.
    closing: watch::Sender<bool>,
    /// `serverInfo` and `advertise`.
    hello: [String; 2],
}

impl Hub {
    /// A hub whose count of clients is `count`; `session` tells a client that reconnects to
    /// another run to forget the last one.
    pub fn new(count: Arc<AtomicUsize>, session: &str) -> Self {
        let info = serde_json::json!({
            "op": "serverInfo",
            "name": "formation",
            "capabilities": ["time"],
            "supportedEncodings": [],
            "metadata": {},
            "sessionId": session,
        });
        Self {
            clients: Mutex::new(Vec::new()),
            count,
            closing: watch::Sender::new(false),
            hello: [info.to_string(), advertise()],
        }
    }

    /// Sends `m` to every client subscribed to its channel.
    pub fn publish(&self, m: &Message) {
        let clients = locked(&self.clients);
        let mut shared: Option<Arc<[u8]>> = None;
        for c in clients.iter().filter(|c| c.subscribed(m.topic)) {
            let data = shared.get_or_insert_with(|| Arc::from(m.data.as_slice())).clone();
            c.push(Out::Data { topic: m.topic, log_time_ns: m.log_time_ns, data });
        }
    }

    /// Sends the server's time to every client.
    pub fn time(&self, t_ns: u64) {
        locked(&self.clients).iter().for_each(|c| c.push(Out::Time(t_ns)));
    }

    /// Tells every client that the server stops: each takes the rest of its backlog and closes.
    pub fn close(&self) {
        self.closing.send_replace(true);
        locked(&self.clients).iter().for_each(|c| c.ready.notify_one());
    }

    fn is_closing(&self) -> bool {
        *self.closing.borrow()
    }

    fn add(&self, c: Arc<Conn>) {
        let mut clients = locked(&self.clients);
        clients.push(c);
        self.count.store(clients.len(), Ordering::Relaxed);
    }

    fn remove(&self, c: &Arc<Conn>) {
        let mut clients = locked(&self.clients);
        clients.retain(|x| !Arc::ptr_eq(x, c));
        self.count.store(clients.len(), Ordering::Relaxed);
    }
}

/// `advertise`: the five channels, ids 1 to 5 in [`Topic::ALL`]'s order, each with its schema
/// inline (protobuf descriptors in base64, JSON Schemas as text).
fn advertise() -> String {
    use base64::Engine as _;
    let channels: Vec<_> = Topic::ALL
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let schema = t.schema();
            let (name, encoding, data) = match &schema {
                Some(s) if s.encoding == "protobuf" => {
                    (s.name.as_str(), s.encoding.as_str(), base64::engine::general_purpose::STANDARD.encode(&s.data))
                }
                Some(s) => (s.name.as_str(), s.encoding.as_str(), String::from_utf8_lossy(&s.data).into_owned()),
                None => ("", "", String::new()),
            };
            serde_json::json!({
                "id": i + 1,
                "topic": t.name(),
                "encoding": t.message_encoding(),
                "schemaName": name,
                "schemaEncoding": encoding,
                "schema": data,
            })
        })
        .collect();
    serde_json::json!({"op": "advertise", "channels": channels}).to_string()
}

/// How a client's session ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ended {
    /// The client closed the connection (or it broke), or it answered our close.
    Closed,
    /// Writing to it failed.
    WriteFailed,
    /// It answered no ping for [`STALE_AFTER`].
    Stale,
    /// The server stopped and the client was not reading, or did not finish within [`CLOSE_GRACE`].
    CutAtStop,
}

/// Serves one connection from handshake to close; returns at once when the server stops during
/// the handshake.
pub async fn serve(stream: TcpStream, addr: SocketAddr, hub: Arc<Hub>) {
    // Both only tune the socket; it works without them.
    let _ = stream.set_nodelay(true);
    let _ = socket2::SockRef::from(&stream).set_send_buffer_size(SEND_BUFFER);
    let mut closing = hub.closing.subscribe();
    let mut chosen = None;
    // A small read buffer: tungstenite zeroes it on every read attempt (128 KiB by default, a
    // large part of the live thread's time), and a client sends only small messages.
    let config = WebSocketConfig::default()
        .read_buffer_size(READ_BUFFER)
        .max_message_size(Some(MAX_CLIENT_MESSAGE))
        .max_frame_size(Some(MAX_CLIENT_MESSAGE));
    let handshake = tokio_tungstenite::accept_hdr_async_with_config(
        stream,
        |req: &Request, res: Response| negotiate(req, res, &mut chosen),
        Some(config),
    );
    let ws = tokio::select! {
        r = tokio::time::timeout(HANDSHAKE_LIMIT, handshake) => match r {
            Ok(Ok(ws)) => ws,
            _ => return,
        },
        _ = closing.wait_for(|c| *c) => return,
    };
    let protocol = chosen.unwrap_or(SUBPROTOCOLS[0]);
    crate::say!("live view: client {addr} connected ({protocol})");
    let conn = Arc::new(Conn::new());
    hub.add(conn.clone());
    let ended = session(ws, &conn, &hub).await;
    hub.remove(&conn);
    let dropped = conn.dropped.load(Ordering::Relaxed);
    let lost = if dropped > 0 { format!("; {dropped} messages dropped from its full backlog") } else { String::new() };
    match ended {
        Ended::Stale => crate::say!(
            "live view: client {addr} dropped: it answered no ping for {} s, so it read nothing{lost}",
            STALE_AFTER.as_secs()
        ),
        Ended::WriteFailed => crate::say!("live view: client {addr} dropped: the connection broke{lost}"),
        Ended::Closed | Ended::CutAtStop if dropped > 0 => crate::say!("live view: client {addr} left{lost}"),
        Ended::Closed | Ended::CutAtStop => {}
    }
}

/// The connection after the handshake: a writer (hello, then the backlog and pings, then the
/// close), a reader (subscriptions, pongs, the client's close) and a watch (liveness and the
/// stop), until the first of them ends. A writer stuck on a client that does not read holds
/// nothing up: the watch ends the session, and with it the socket.
async fn session(ws: tokio_tungstenite::WebSocketStream<TcpStream>, conn: &Conn, hub: &Hub) -> Ended {
    let (sink, mut source) = ws.split();
    let writer = write(sink, conn, hub);
    let reader = async {
        // Until the client's close has been read (tungstenite answers it) or the connection breaks.
        while let Some(Ok(msg)) = source.next().await {
            match msg {
                WsMessage::Text(text) => conn.on_text(&text),
                WsMessage::Pong(payload) => conn.ponged(&payload),
                _ => {}
            }
        }
    };
    let watch = async {
        let mut closing_since = None;
        loop {
            tokio::time::sleep(WATCH_EVERY).await;
            let silent = conn.silent_for();
            if hub.is_closing() {
                let since = *closing_since.get_or_insert_with(Instant::now);
                if silent > READING_WITHIN || since.elapsed() > CLOSE_GRACE {
                    return Ended::CutAtStop;
                }
            } else if silent > STALE_AFTER {
                return Ended::Stale;
            }
        }
    };
    tokio::select! {
        r = writer => {
            let Err(_) = r;
            Ended::WriteFailed
        }
        () = reader => Ended::Closed,
        e = watch => e,
    }
}

/// The writer of a session: hello, then the backlog and the pings as they come, then (once the
/// server stops) what is left of the backlog and the close; it never ends by itself.
async fn write(
    mut sink: futures_util::stream::SplitSink<tokio_tungstenite::WebSocketStream<TcpStream>, WsMessage>,
    conn: &Conn,
    hub: &Hub,
) -> Result<std::convert::Infallible, tungstenite::Error> {
    for text in &hub.hello {
        sink.feed(WsMessage::text(text.clone())).await?;
    }
    sink.flush().await?;
    let mut next_ping = Instant::now() + PING_EVERY;
    loop {
        // Read before draining: what was queued before the stop is sent before the close.
        let closing = hub.is_closing();
        let mut wrote = false;
        while let Some(out) = conn.pop() {
            if let Some(msg) = conn.frame(&out) {
                sink.feed(msg).await?;
                wrote = true;
            }
        }
        if wrote {
            sink.flush().await?;
        }
        if closing {
            sink.send(WsMessage::Close(None)).await?;
            // The reader ends the session when the client answers the close.
            return std::future::pending().await;
        }
        if Instant::now() >= next_ping {
            sink.send(WsMessage::Ping(conn.next_ping().to_vec().into())).await?;
            next_ping = Instant::now() + PING_EVERY;
        }
        tokio::select! {
            () = conn.ready.notified() => {}
            () = tokio::time::sleep_until(next_ping) => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_names_of_the_protocol_are_accepted_and_nothing_else() {
        assert_eq!(choose_subprotocol(["foxglove.websocket.v1"]), Some("foxglove.websocket.v1"));
        assert_eq!(choose_subprotocol(["foxglove.sdk.v1"]), Some("foxglove.sdk.v1"));
        // Both offered (in one header or two, in any order): the SDK's name.
        assert_eq!(choose_subprotocol(["foxglove.websocket.v1, foxglove.sdk.v1"]), Some("foxglove.sdk.v1"));
        assert_eq!(choose_subprotocol(["foxglove.websocket.v1", "foxglove.sdk.v1"]), Some("foxglove.sdk.v1"));
        assert_eq!(choose_subprotocol(["x, foxglove.websocket.v1 ,y"]), Some("foxglove.websocket.v1"));
        // The schema-table protocol, and prefixes, are not ours.
        for no in ["foxglove.sdk.v1.1", "foxglove.sdk.v2", "foxglove.websocket.v1.1", "foxglove", ""] {
            assert_eq!(choose_subprotocol([no]), None, "{no}");
        }
        assert_eq!(choose_subprotocol([]), None);
    }

    #[test]
    fn subscriptions_pick_what_is_sent_and_the_backlog_drops_its_oldest() {
        let c = Conn::new();
        c.on_text(r#"{"op":"subscribe","subscriptions":[{"id":7,"channelId":1},{"id":9,"channelId":5},{"id":1,"channelId":6}]}"#);
        assert!(c.subscribed(Topic::Tf) && c.subscribed(Topic::Log) && !c.subscribed(Topic::Errors));
        let data: Arc<[u8]> = Arc::from(&b"abc"[..]);
        let out = Out::Data { topic: Topic::Tf, log_time_ns: 0x0102, data: data.clone() };
        let WsMessage::Binary(b) = c.frame(&out).unwrap() else { panic!() };
        assert_eq!(&b[..], &[1, 7, 0, 0, 0, 2, 1, 0, 0, 0, 0, 0, 0, b'a', b'b', b'c']);
        let WsMessage::Binary(b) = c.frame(&Out::Time(5)).unwrap() else { panic!() };
        assert_eq!(&b[..], &[2, 5, 0, 0, 0, 0, 0, 0, 0]);
        c.on_text(r#"{"op":"unsubscribe","subscriptionIds":[7]}"#);
        assert!(c.frame(&out).is_none() && c.subscribed(Topic::Log));
        c.on_text("not json");
        for k in 0..(BACKLOG as u64 + 3) {
            c.push(Out::Time(k));
        }
        assert_eq!(c.dropped.load(Ordering::Relaxed), 3);
        assert!(matches!(c.pop(), Some(Out::Time(3))));
    }

    #[test]
    fn the_advertisement_has_every_channel_with_its_schema() {
        let v: serde_json::Value = serde_json::from_str(&advertise()).unwrap();
        assert_eq!(v["op"], "advertise");
        let ch = v["channels"].as_array().unwrap();
        let topics: Vec<_> = ch.iter().map(|c| c["topic"].as_str().unwrap()).collect();
        assert_eq!(topics, ["/tf", "/formation", "/errors", "/wheels", "/log"]);
        assert_eq!(ch[0]["schemaName"], "foxglove.FrameTransforms");
        assert_eq!(
            (ch[0]["encoding"].as_str(), ch[0]["schemaEncoding"].as_str()),
            (Some("protobuf"), Some("protobuf"))
        );
        use base64::Engine as _;
        let fds = base64::engine::general_purpose::STANDARD.decode(ch[0]["schema"].as_str().unwrap()).unwrap();
        assert!(!fds.is_empty());
        assert_eq!((ch[2]["encoding"].as_str(), ch[2]["schemaEncoding"].as_str()), (Some("json"), Some("jsonschema")));
        assert_eq!(ch[2]["schema"], super::super::encode::ERRORS_SCHEMA);
        assert_eq!(ch.iter().map(|c| c["id"].as_u64().unwrap()).collect::<Vec<_>>(), [1, 2, 3, 4, 5]);
    }
}
