//! The Zenoh side of the bridge: the key file, the session settings (TCP or TLS endpoints given on the
//! command line only, no scouting, user/password authentication, the lease) and the key
//! expressions the two hosts share.

use crate::BridgeError;
use std::path::{Path, PathBuf};
use std::time::Duration;
use zenoh::Wait;

/// The link lease unless `--lease` says otherwise: a peer that has sent nothing for this long is
/// taken for gone (its liveliness tokens with it). Keep-alives go out four times per lease.
pub const DEFAULT_LEASE: Duration = Duration::from_secs(3);
/// The shortest and longest `--lease`.
pub const LEASE_RANGE_S: (f64, f64) = (0.2, 60.0);
/// How long the run's host gives an incoming link to complete Zenoh's handshake (two round trips
/// between two bridges): a connection that says nothing holds a place no longer than this.
pub const ACCEPT_TIMEOUT: Duration = Duration::from_secs(2);
/// How many incoming handshakes may be under way at once. Zenoh's default (100, each held up to
/// 10 s) let anyone who reaches the port block every join with 150 idle connections; with these
/// values one must hold over a thousand connections at every instant.
pub const ACCEPT_PENDING: usize = 1024;
/// How long a joining bridge waits for one handshake to complete before it tries again.
pub const OPEN_TIMEOUT: Duration = Duration::from_secs(4);
/// The largest message a bridge takes in (Zenoh's `transport/link/rx/max_message_size`, on both
/// sides): a message that arrives in fragments is dropped once its fragments pass this, so no
/// peer makes a bridge hold more for it. Zenoh's default, 1 GiB, let a key holder's 100 MB
/// message raise the serving bridge's peak memory by over 200 MB. The largest message of the
/// run, the run's host's answer with a run of 16 robots and 120 edges, is under 4 KiB
/// (a unit test computes it); one batch of Zenoh's (64 KiB) is never cut shorter than this.
pub const MAX_MESSAGE: usize = 64 * 1024;

/// A key file: one line `USER:PASSWORD` (Zenoh's user/password dictionary format), readable by its
/// owner only.
#[derive(Debug, Clone)]
pub struct KeyFile {
    pub path: PathBuf,
    pub user: String,
    pub password: String,
}

impl KeyFile {
    /// Reads and checks `--key-file` ([`scenario::credentials::read_key_file`]).
    pub fn load(path: &Path) -> Result<Self, BridgeError> {
        let c = scenario::credentials::read_key_file(path)?;
        Ok(Self { path: path.to_path_buf(), user: c.user, password: c.password })
    }

    /// HMAC-SHA3-256 of `message` under the password: how the serving bridge proves to a joining
    /// one that it holds this host's key (Zenoh's user/password check goes one way only).
    pub fn proof(&self, message: &[u8]) -> Vec<u8> {
        proof(&self.password, message)
    }
}

/// HMAC-SHA3-256 of `message` under `password`.
pub fn proof(password: &str, message: &[u8]) -> Vec<u8> {
    use hmac::Mac;
    // new_from_slice accepts keys of any length for HMAC; it cannot fail here.
    match hmac::Hmac::<sha3::Sha3_256>::new_from_slice(password.as_bytes()) {
        Ok(mut mac) => {
            mac.update(message);
            mac.finalize().into_bytes().to_vec()
        }
        Err(_) => Vec::new(),
    }
}

/// Checks `--listen`/`--connect`: `tcp/HOST:PORT` or `tls/HOST:PORT` with an explicit port.
pub fn check_endpoint(flag: &'static str, value: &str) -> Result<(), BridgeError> {
    let bad = |why: &str| BridgeError::Endpoint { flag, value: value.into(), why: why.into() };
    let rest = value
        .strip_prefix("tcp/")
        .or_else(|| value.strip_prefix("tls/"))
        .ok_or_else(|| bad("only TCP and TLS endpoints are used: tcp/ADDR:PORT or tls/ADDR:PORT"))?;
    let addr = rest.split(['#', '?']).next().unwrap_or("");
    let port = addr.rsplit_once(':').map(|(_, p)| p).ok_or_else(|| bad("it has no :PORT"))?;
    match port.parse::<u16>() {
        Ok(p) if p > 0 => Ok(()),
        _ => Err(bad("the port must be 1 to 65535")),
    }
}

/// Checks `--lease` (seconds).
pub fn check_lease(value: f64) -> Result<Duration, BridgeError> {
    if value.is_finite() && (LEASE_RANGE_S.0..=LEASE_RANGE_S.1).contains(&value) {
        Ok(Duration::from_secs_f64(value))
    } else {
        Err(BridgeError::Lease { value, min: LEASE_RANGE_S.0, max: LEASE_RANGE_S.1 })
    }
}

/// Checks `--host`: it goes into key expressions and lock files.
pub fn check_host(value: &str) -> Result<(), BridgeError> {
    let ok = !value.is_empty()
        && value.len() <= 64
        && value.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-' || b == b'.');
    if ok { Ok(()) } else { Err(BridgeError::Host { value: value.into() }) }
}

/// This host's name as the bridge uses it: the system's, with unusable characters replaced.
pub fn default_host() -> String {
    let h: String = ipc::host_name()
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' { c } else { '_' })
        .take(64)
        .collect();
    if h.is_empty() { "host".into() } else { h }
}

/// Which side of the link a bridge is.
#[derive(Debug, Clone)]
pub enum Side {
    /// The run's host: a Zenoh router listening on these endpoints.
    Serve { listen: Vec<String> },
    /// An agents' host: a Zenoh client of the run's host.
    Join { connect: Vec<String> },
}

/// The Zenoh configuration of a bridge that holds a key file (either side).
pub fn zenoh_config(side: &Side, key: &KeyFile, lease: Duration) -> Result<zenoh::Config, BridgeError> {
    let usrpwd = serde_json::json!({
        "user": key.user,
        "password": key.password,
        "dictionary_file": key.path.display().to_string(),
    });
    config(side, usrpwd, lease)
}

/// The Zenoh configuration of a bridge, with `usrpwd` as Zenoh's user/password section.
pub fn config(side: &Side, usrpwd: serde_json::Value, lease: Duration) -> Result<zenoh::Config, BridgeError> {
    let lease_ms = lease.as_millis().max(1) as u64;
    let unicast = match side {
        Side::Serve { .. } => serde_json::json!({
            "accept_timeout": ACCEPT_TIMEOUT.as_millis() as u64,
            "accept_pending": ACCEPT_PENDING,
        }),
        Side::Join { .. } => serde_json::json!({ "open_timeout": OPEN_TIMEOUT.as_millis() as u64 }),
    };
    let (mode, connect, listen) = match side {
        Side::Serve { listen } => {
            ("router", Vec::new(), listen.iter().map(|l| crate::tls::listen_endpoint(l)).collect())
        }
        Side::Join { connect } => ("client", connect.clone(), Vec::new()),
    };
    let json = serde_json::json!({
        "mode": mode,
        "connect": {
            "endpoints": connect,
            // One try per open (the joining bridge retries itself, to tell a refused key from an
            // absent listener); once connected, Zenoh re-connects quickly after a loss.
            "timeout_ms": 0,
            "exit_on_failure": true,
            "retry": { "period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2 },
        },
        "listen": { "endpoints": listen },
        "scouting": { "multicast": { "enabled": false }, "gossip": { "enabled": false } },
        "transport": {
            "unicast": unicast,
            "link": {
                "tx": { "lease": lease_ms, "keep_alive": 4 },
                "rx": { "max_message_size": MAX_MESSAGE },
            },
            "auth": { "usrpwd": usrpwd },
        },
    });
    let mut cfg = zenoh::Config::default();
    for (k, v) in json.as_object().into_iter().flatten() {
        cfg.insert_json5(k, &v.to_string())
            .map_err(|e| BridgeError::Zenoh { what: format!("configuration `{k}`"), detail: e.to_string() })?;
    }
    Ok(cfg)
}

/// Opens the session once.
pub fn open(cfg: zenoh::Config) -> Result<zenoh::Session, BridgeError> {
    zenoh::open(cfg).wait().map_err(|e| BridgeError::Zenoh { what: "open the session".into(), detail: e.to_string() })
}

/// Whether something accepts TCP connections at a `tcp/ADDR:PORT` or `tls/ADDR:PORT` endpoint
/// (to tell a listener that refused the key from no listener at all).
pub fn tcp_reachable(endpoint: &str) -> bool {
    use std::net::ToSocketAddrs;
    let rest = endpoint.strip_prefix("tcp/").or_else(|| endpoint.strip_prefix("tls/"));
    let Some(addr) = rest.and_then(|r| r.split(['#', '?']).next()) else {
        return false;
    };
    let addr = addr.trim_start_matches('[').replace("]:", ":");
    let Ok(mut addrs) = addr.to_socket_addrs().or_else(|_| addr.as_str().to_socket_addrs()) else {
        return false;
    };
    addrs.any(|a| std::net::TcpStream::connect_timeout(&a, Duration::from_millis(500)).is_ok())
}

/// What the run's host hands one joining bridge's session with the run's description: an
/// instance id, unique per session (a host is its name plus this id, so two hosts of one name
/// never mistake each other), and a secret that only that session received (a query's reply goes
/// to the querier alone). Every robot the session drives is bound to it: its tokens, commands,
/// sensing samples and the run's end carry a tag under the secret, which no other session, even
/// one holding the same key file, can forge.
#[derive(Clone, PartialEq, Eq)]
pub struct Bind {
    pub instance: u64,
    pub secret: [u8; 32],
}

impl std::fmt::Debug for Bind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Bind({})", keys::instance(self.instance))
    }
}

/// The length of a joining bridge's nonce, which its question for the run begins with.
pub const NONCE: usize = 16;

/// The length of what precedes the run's description in the run's host's answer: the session's
/// bind (instance and secret), then the secret of the run's host's own bind.
pub const ANSWER_HEAD: usize = 8 + 32 + 32;

/// The body of the run's host's answer to one joining session (what its proof covers):
/// `instance ‖ secret ‖ owner secret ‖ description`.
pub fn answer_body(bind: &Bind, owner: &Bind, info: &[u8]) -> Vec<u8> {
    [&bind.instance.to_le_bytes()[..], &bind.secret, &owner.secret, info].concat()
}

/// An answer's body read back: the session's bind, the run's host's owner secret and the
/// description; `None` when it is shorter than [`ANSWER_HEAD`].
pub fn parse_answer_body(body: &[u8]) -> Option<(Bind, [u8; 32], &[u8])> {
    let (head, info) = body.split_at_checked(ANSWER_HEAD)?;
    let instance = u64::from_le_bytes(head[..8].try_into().ok()?);
    let secret: [u8; 32] = head[8..40].try_into().ok()?;
    let owner: [u8; 32] = head[40..].try_into().ok()?;
    Some((Bind { instance, secret }, owner, info))
}

/// The length of a tag.
pub const TAG: usize = 16;

impl Bind {
    /// A fresh instance and secret from the kernel's random source.
    pub fn fresh() -> Self {
        let mut bytes = [0u8; 40];
        random(&mut bytes);
        let mut id = [0u8; 8];
        id.copy_from_slice(&bytes[..8]);
        let mut secret = [0u8; 32];
        secret.copy_from_slice(&bytes[8..]);
        // 0 stands for no instance nowhere, but keep ids non-zero all the same.
        Self { instance: u64::from_le_bytes(id).max(1), secret }
    }

    /// HMAC-SHA3-256 under the secret of `parts` (each length-prefixed), cut to [`TAG`] bytes.
    pub fn tag(&self, parts: &[&[u8]]) -> [u8; TAG] {
        use hmac::Mac;
        let mut out = [0u8; TAG];
        if let Ok(mut mac) = hmac::Hmac::<sha3::Sha3_256>::new_from_slice(&self.secret) {
            for p in parts {
                mac.update(&(p.len() as u64).to_le_bytes());
                mac.update(p);
            }
            out.copy_from_slice(&mac.finalize().into_bytes()[..TAG]);
        }
        out
    }

    /// `payload ‖ tag(key, payload)`.
    pub fn seal(&self, key: &str, payload: &[u8]) -> Vec<u8> {
        let mut v = payload.to_vec();
        v.extend_from_slice(&self.tag(&[key.as_bytes(), payload]));
        v
    }

    /// The payload of a sealed message on `key`, if its tag is ours (compared in constant time).
    pub fn open<'a>(&self, key: &str, sealed: &'a [u8]) -> Option<&'a [u8]> {
        let (payload, tag) = sealed.split_at_checked(sealed.len().checked_sub(TAG)?)?;
        let want = self.tag(&[key.as_bytes(), payload]);
        let diff = want.iter().zip(tag).fold(0u8, |d, (a, b)| d | (a ^ b));
        (diff == 0).then_some(payload)
    }

    /// The tag of an owner token under the run's host's own bind, whose secret every joined
    /// session receives with the run's description: the run's host's word that session
    /// `instance` drives robot `id` (every bridge checks it before it holds that robot's lock).
    pub fn owner_tag(&self, id: u32, host: &str, instance: u64, pid: u32) -> String {
        hex(&self.tag(&[b"owner", &id.to_le_bytes(), host.as_bytes(), &instance.to_le_bytes(), &pid.to_le_bytes()])
            [..8])
    }

    /// The tag of an agent token (robot and pid), as its key carries it.
    pub fn token_tag(&self, id: u32, pid: u32) -> String {
        hex(&self.tag(&[b"agent", &id.to_le_bytes(), &pid.to_le_bytes()])[..8])
    }
}

/// Lower-case hexadecimal.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Fills `buf` from the kernel's random source (a clock-derived fallback if getrandom fails).
pub fn random(buf: &mut [u8]) {
    let mut filled = 0;
    while filled < buf.len() {
        // SAFETY: getrandom writes at most `buf.len() - filled` bytes into the rest of our buffer.
        let got = unsafe { libc::getrandom(buf[filled..].as_mut_ptr().cast(), buf.len() - filled, 0) };
        if got <= 0 {
            break;
        }
        filled += got as usize;
    }
    if filled < buf.len() {
        let seed = ipc::monotonic_ns() ^ (u64::from(std::process::id()) << 40);
        for (i, b) in buf.iter_mut().enumerate().skip(filled) {
            *b = (seed.rotate_left(i as u32 * 7) as u8) ^ (i as u8);
        }
    }
}

/// Raises this process's soft limit of open files towards `want` (within the hard limit), so that
/// [`ACCEPT_PENDING`] pending handshakes cannot exhaust it.
pub fn raise_open_files(want: u64) {
    let mut lim = libc::rlimit { rlim_cur: 0, rlim_max: 0 };
    // SAFETY: getrlimit writes one rlimit into `lim`, which lives for the call.
    if unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut lim) } != 0 || lim.rlim_cur >= want {
        return;
    }
    lim.rlim_cur = want.min(lim.rlim_max);
    // SAFETY: setrlimit reads one rlimit from `lim`; lowering or raising the soft limit within the
    // hard one has no other effect on this process.
    let _ = unsafe { libc::setrlimit(libc::RLIMIT_NOFILE, &lim) };
}

/// The key expressions the hosts share. A host appears in them as `<name>/<instance>` (the
/// instance in 16 hexadecimal digits), so hosts of one name stay apart.
pub mod keys {
    /// Queryable of the serving bridge: the run's description.
    pub const RUN: &str = "formation/run";
    /// An instance id as keys carry it.
    pub fn instance(id: u64) -> String {
        format!("{id:016x}")
    }
    fn parse_instance(s: &str) -> Option<u64> {
        (s.len() == 16).then(|| u64::from_str_radix(s, 16).ok()).flatten()
    }
    /// Liveliness token of the serving bridge: `formation/run/<host>/<instance>`.
    pub fn run_token(host: &str, instance: u64) -> String {
        format!("formation/run/{host}/{}", self::instance(instance))
    }
    pub const RUN_TOKENS: &str = "formation/run/**";
    /// The end of the run for one joining session (payload: why, sealed under its bind).
    pub fn end(instance: u64) -> String {
        format!("formation/end/{}", self::instance(instance))
    }
    /// Liveliness token of a live agent: `formation/agent/<id>/<host>/<instance>/<pid>/<tag>`,
    /// the tag under the bind of the session that declares it.
    pub fn agent_token(id: u32, host: &str, bind: &super::Bind, pid: u32) -> String {
        format!("formation/agent/{id}/{host}/{}/{pid}/{}", instance(bind.instance), bind.token_tag(id, pid))
    }
    pub const AGENT_TOKENS: &str = "formation/agent/**";
    /// Liveliness token of the run's host for each robot driven now, wherever it is driven:
    /// `formation/owner/<id>/<host>/<instance>/<pid>/<tag>`, the tag under the run's host's own
    /// bind ([`super::Bind::owner_tag`]). The joining bridges hold robot locks by these alone.
    pub fn owner_token(owner: &super::Bind, id: u32, host: &str, instance: u64, pid: u32) -> String {
        let tag = owner.owner_tag(id, host, instance, pid);
        format!("formation/owner/{id}/{host}/{}/{pid}/{tag}", self::instance(instance))
    }
    pub const OWNER_TOKENS: &str = "formation/owner/**";
    /// Robot `id`'s sensing samples for the session `instance` that drives it, from the run's
    /// host (sealed under that session's bind).
    pub fn sensing(id: u32, instance: u64) -> String {
        format!("formation/sensing/{id}/{}", self::instance(instance))
    }
    /// Every robot's sensing samples for session `instance`.
    pub fn sensing_for(instance: u64) -> String {
        format!("formation/sensing/*/{}", self::instance(instance))
    }
    /// Robot `id`'s commands from `host` (sealed under its bind).
    pub fn command(id: u32, host: &str, instance: u64) -> String {
        format!("formation/command/{id}/{host}/{}", self::instance(instance))
    }
    pub const COMMANDS: &str = "formation/command/**";

    /// An agent token's key, parsed.
    #[derive(Debug, Clone, PartialEq, Eq)]
    pub struct AgentKey {
        pub id: u32,
        pub host: String,
        pub instance: u64,
        pub pid: u32,
        pub tag: String,
    }

    pub fn parse_agent(key: &str) -> Option<AgentKey> {
        parse_token("formation/agent/", key)
    }

    /// An owner token's key, parsed (the same parts as an agent token's).
    pub fn parse_owner(key: &str) -> Option<AgentKey> {
        parse_token("formation/owner/", key)
    }

    fn parse_token(prefix: &str, key: &str) -> Option<AgentKey> {
        let mut parts = key.strip_prefix(prefix)?.split('/');
        let id = parts.next()?.parse().ok()?;
        let host = parts.next()?.to_string();
        let instance = parse_instance(parts.next()?)?;
        let pid = parts.next()?.parse().ok()?;
        let tag = parts.next()?.to_string();
        parts.next().is_none().then_some(AgentKey { id, host, instance, pid, tag })
    }

    /// `(id, host, instance)` of a command's key.
    pub fn parse_command(key: &str) -> Option<(u32, String, u64)> {
        let mut parts = key.strip_prefix("formation/command/")?.split('/');
        let id = parts.next()?.parse().ok()?;
        let host = parts.next()?.to_string();
        let instance = parse_instance(parts.next()?)?;
        parts.next().is_none().then_some((id, host, instance))
    }

    /// `(id, instance)` of a sensing key.
    pub fn parse_sensing(key: &str) -> Option<(u32, u64)> {
        let (id, instance) = key.strip_prefix("formation/sensing/")?.split_once('/')?;
        Some((id.parse().ok()?, parse_instance(instance)?))
    }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_must_be_tcp_or_tls_with_a_port() {
        assert!(check_endpoint("--listen", "tcp/127.0.0.1:7447").is_ok());
        assert!(check_endpoint("--listen", "tcp/[::1]:7447").is_ok());
        assert!(check_endpoint("--connect", "tls/localhost:7447").is_ok());
        for bad in ["udp/127.0.0.1:7447", "tcp/127.0.0.1", "tcp/127.0.0.1:0", "127.0.0.1:7447", "tls/h", "quic/h:1"] {
            let e = check_endpoint("--connect", bad).unwrap_err().to_string();
            assert!(e.contains("--connect") && e.contains(bad), "{e}");
        }
    }

    #[test]
    fn keys_parse_back() {
        let bind = Bind::fresh();
        let a = keys::parse_agent(&keys::agent_token(2, "b.lan", &bind, 77)).unwrap();
        assert_eq!((a.id, a.host.as_str(), a.instance, a.pid), (2, "b.lan", bind.instance, 77));
        assert_eq!(a.tag, bind.token_tag(2, 77));
        assert_eq!(keys::parse_command(&keys::command(3, "b", 9)), Some((3, "b".into(), 9)));
        assert_eq!(keys::parse_sensing(&keys::sensing(4, 10)), Some((4, 10)));
        assert_eq!(keys::parse_agent("formation/agent/x/b/0000000000000001/1/t"), None);
        assert_eq!(keys::parse_agent("formation/agent/2/b/1/1/t"), None, "an instance has 16 digits");
        assert_eq!(keys::parse_command("formation/command/2/b"), None);
        let owner = Bind::fresh();
        let o = keys::parse_owner(&keys::owner_token(&owner, 3, "a", 5, 6)).unwrap();
        assert_eq!((o.id, o.host.as_str(), o.instance, o.pid), (3, "a", 5, 6));
        assert_eq!(o.tag, owner.owner_tag(3, "a", 5, 6));
        assert_ne!(o.tag, owner.owner_tag(3, "a", 5, 7));
        assert_ne!(o.tag, Bind::fresh().owner_tag(3, "a", 5, 6));
    }

    #[test]
    fn an_answer_body_reads_back() {
        let (bind, owner) = (Bind::fresh(), Bind::fresh());
        let body = answer_body(&bind, &owner, b"description");
        let (b, o, info) = parse_answer_body(&body).unwrap();
        assert_eq!((b, o, info), (bind, owner.secret, &b"description"[..]));
        assert!(parse_answer_body(&body[..ANSWER_HEAD - 1]).is_none());
    }

    #[test]
    fn sealed_messages_open_only_under_their_bind_and_key() {
        let (a, b) = (Bind::fresh(), Bind::fresh());
        assert_ne!(a, b);
        let sealed = a.seal("k/1", b"payload");
        assert_eq!(a.open("k/1", &sealed), Some(&b"payload"[..]));
        assert_eq!(b.open("k/1", &sealed), None, "another session's secret");
        assert_eq!(a.open("k/2", &sealed), None, "another key");
        let mut bent = sealed.clone();
        bent[0] ^= 1;
        assert_eq!(a.open("k/1", &bent), None, "a changed payload");
        assert_eq!(a.open("k/1", &sealed[..TAG - 1]), None, "shorter than a tag");
        assert_ne!(a.token_tag(2, 7), a.token_tag(3, 7));
    }

    #[test]
    fn the_run_hosts_accept_limits_are_set() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("key");
        std::fs::write(&p, "formation:0123456789abcdef\n").unwrap();
        let key = KeyFile { path: p, user: "formation".into(), password: "0123456789abcdef".into() };
        let side = Side::Serve { listen: vec!["tcp/127.0.0.1:7447".into()] };
        let cfg = zenoh_config(&side, &key, DEFAULT_LEASE).unwrap();
        assert_eq!(cfg.get_json("transport/unicast/accept_pending").unwrap(), ACCEPT_PENDING.to_string());
        assert_eq!(cfg.get_json("transport/unicast/accept_timeout").unwrap(), "2000");
        // The rest of the section keeps Zenoh's defaults.
        assert_eq!(cfg.get_json("transport/unicast/max_sessions").unwrap(), "1000");
        let join = zenoh_config(&Side::Join { connect: vec!["tcp/127.0.0.1:7447".into()] }, &key, DEFAULT_LEASE);
        assert_eq!(join.unwrap().get_json("transport/unicast/open_timeout").unwrap(), "4000");
    }

    /// The run's host's answer (proof, head and description) for the largest run: 16 robots,
    /// every edge, host and domain names of the longest.
    fn largest_answer() -> usize {
        let mut config = scenario::Scenario::default_scenario().run_config(1);
        config.robot_count = messages::MAX_ROBOTS as u32;
        config.edge_count = messages::MAX_EDGES as u32;
        let info = crate::wire::RunInfo {
            host: "h".repeat(64),
            instance: 1,
            domain: "d".repeat(ipc::Domain::MAX_LEN),
            remote: (2..=messages::MAX_ROBOTS as u32).collect(),
            config,
            restart: crate::agents::Restart {
                policy: scenario::RestartPolicy::Always,
                max_restarts: 1,
                backoff: Duration::from_millis(100),
            },
        };
        proof("p", b"").len() + ANSWER_HEAD + info.encode().len()
    }

    #[test]
    fn the_largest_message_fits_the_limit_on_both_sides() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("key");
        std::fs::write(&p, "formation:0123456789abcdef\n").unwrap();
        let key = KeyFile { path: p, user: "formation".into(), password: "0123456789abcdef".into() };
        for side in [Side::Serve { listen: vec!["tcp/127.0.0.1:7447".into()] }, Side::Join { connect: vec![] }] {
            let cfg = zenoh_config(&side, &key, DEFAULT_LEASE).unwrap();
            assert_eq!(cfg.get_json("transport/link/rx/max_message_size").unwrap(), MAX_MESSAGE.to_string());
        }
        // About 2 KiB since the description is bincode (varint counts and ids).
        let largest = largest_answer();
        assert!(largest > 1500 && largest * 8 < MAX_MESSAGE, "{largest} bytes");
        // And the description within what a joining bridge reads of one.
        assert!(largest < crate::wire::MAX_RUN_INFO, "{largest} bytes");
    }

    #[test]
    fn leases_in_range_only() {
        assert_eq!(check_lease(3.0).unwrap(), Duration::from_secs(3));
        assert!(check_lease(0.0).is_err() && check_lease(f64::NAN).is_err() && check_lease(100.0).is_err());
    }
}
