//! The Zenoh side of the bridge: the key file, the session settings (TCP endpoints given on the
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
/// The shortest password a key file may hold.
pub const MIN_PASSWORD: usize = 16;

/// A key file: one line `USER:PASSWORD` (Zenoh's user/password dictionary format), readable by its
/// owner only.
#[derive(Debug, Clone)]
pub struct KeyFile {
    pub path: PathBuf,
    pub user: String,
    pub password: String,
}

impl KeyFile {
    /// Reads and checks `--key-file`.
    pub fn load(path: &Path) -> Result<Self, BridgeError> {
        use std::os::unix::fs::PermissionsExt;
        let bad = |why: String| BridgeError::KeyFile { path: path.display().to_string(), why };
        let meta = std::fs::metadata(path).map_err(|e| bad(e.to_string()))?;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(bad(format!("its mode is {mode:03o}; it holds a secret, so allow its owner only (chmod 600)")));
        }
        let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
        let lines: Vec<&str> = text.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
        let [line] = lines.as_slice() else {
            return Err(bad(format!("it must hold one line USER:PASSWORD, it holds {}", lines.len())));
        };
        let (user, password) = line.split_once(':').ok_or_else(|| bad("the line is not USER:PASSWORD".into()))?;
        let (user, password) = (user.trim(), password.trim());
        if user.is_empty() || !user.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-') {
            return Err(bad(format!("USER `{user}` must be 1 or more of A-Z a-z 0-9 _ -")));
        }
        if password.len() < MIN_PASSWORD || password.chars().any(char::is_whitespace) {
            return Err(bad(format!("PASSWORD must be at least {MIN_PASSWORD} characters without spaces")));
        }
        Ok(Self { path: path.to_path_buf(), user: user.into(), password: password.into() })
    }

    /// HMAC-SHA3-256 of `message` under the password: how the serving bridge proves to a joining
    /// one that it holds the same key (Zenoh's user/password check goes one way only).
    pub fn proof(&self, message: &[u8]) -> Vec<u8> {
        use hmac::Mac;
        // new_from_slice accepts keys of any length for HMAC; it cannot fail here.
        match hmac::Hmac::<sha3::Sha3_256>::new_from_slice(self.password.as_bytes()) {
            Ok(mut mac) => {
                mac.update(message);
                mac.finalize().into_bytes().to_vec()
            }
            Err(_) => Vec::new(),
        }
    }
}

/// Checks `--listen`/`--connect`: `tcp/HOST:PORT` with an explicit port.
pub fn check_endpoint(flag: &'static str, value: &str) -> Result<(), BridgeError> {
    let bad = |why: &str| BridgeError::Endpoint { flag, value: value.into(), why: why.into() };
    let rest = value.strip_prefix("tcp/").ok_or_else(|| bad("only TCP endpoints are used: tcp/ADDR:PORT"))?;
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

/// The Zenoh configuration of a bridge.
pub fn zenoh_config(side: &Side, key: &KeyFile, lease: Duration) -> Result<zenoh::Config, BridgeError> {
    let lease_ms = lease.as_millis().max(1) as u64;
    let (mode, connect, listen) = match side {
        Side::Serve { listen } => ("router", Vec::new(), listen.clone()),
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
            "link": { "tx": { "lease": lease_ms, "keep_alive": 4 } },
            "auth": { "usrpwd": {
                "user": key.user,
                "password": key.password,
                "dictionary_file": key.path.display().to_string(),
            } },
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

/// Whether something accepts TCP connections at a `tcp/ADDR:PORT` endpoint (to tell a listener
/// that refused the key from no listener at all).
pub fn tcp_reachable(endpoint: &str) -> bool {
    use std::net::ToSocketAddrs;
    let Some(addr) = endpoint.strip_prefix("tcp/").and_then(|r| r.split(['#', '?']).next()) else {
        return false;
    };
    let addr = addr.trim_start_matches('[').replace("]:", ":");
    let Ok(mut addrs) = addr.to_socket_addrs().or_else(|_| addr.as_str().to_socket_addrs()) else {
        return false;
    };
    addrs.any(|a| std::net::TcpStream::connect_timeout(&a, Duration::from_millis(500)).is_ok())
}

/// The key expressions the hosts share.
pub mod keys {
    /// Queryable of the serving bridge: the run's description.
    pub const RUN: &str = "formation/run";
    /// Liveliness token of the serving bridge: `formation/run/<host>`.
    pub fn run_token(host: &str) -> String {
        format!("formation/run/{host}")
    }
    pub const RUN_TOKENS: &str = "formation/run/*";
    /// The end of the run (payload: why), from the serving bridge.
    pub const END: &str = "formation/end";
    /// Liveliness token of a live agent: `formation/agent/<id>/<host>/<pid>`.
    pub fn agent_token(id: u32, host: &str, pid: u32) -> String {
        format!("formation/agent/{id}/{host}/{pid}")
    }
    pub const AGENT_TOKENS: &str = "formation/agent/**";
    /// Robot `id`'s sensing samples, from the serving bridge.
    pub fn sensing(id: u32) -> String {
        format!("formation/sensing/{id}")
    }
    pub const SENSING: &str = "formation/sensing/*";
    /// Robot `id`'s commands from `host`.
    pub fn command(id: u32, host: &str) -> String {
        format!("formation/command/{id}/{host}")
    }
    pub const COMMANDS: &str = "formation/command/*/*";

    /// `(id, host, pid)` of an agent token's key.
    pub fn parse_agent(key: &str) -> Option<(u32, String, u32)> {
        let mut parts = key.strip_prefix("formation/agent/")?.split('/');
        let id = parts.next()?.parse().ok()?;
        let host = parts.next()?.to_string();
        let pid = parts.next()?.parse().ok()?;
        parts.next().is_none().then_some((id, host, pid))
    }

    /// `(id, host)` of a command's key.
    pub fn parse_command(key: &str) -> Option<(u32, String)> {
        let (id, host) = key.strip_prefix("formation/command/")?.split_once('/')?;
        Some((id.parse().ok()?, host.to_string()))
    }

    /// The robot id of a sensing key.
    pub fn parse_sensing(key: &str) -> Option<u32> {
        key.strip_prefix("formation/sensing/")?.parse().ok()
    }
}

#[cfg(test)]
// Tests: a failed unwrap is a failed test, with its message.
#[allow(clippy::unwrap_used, clippy::expect_used)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_must_be_tcp_with_a_port() {
        assert!(check_endpoint("--listen", "tcp/127.0.0.1:7447").is_ok());
        assert!(check_endpoint("--listen", "tcp/[::1]:7447").is_ok());
        for bad in ["udp/127.0.0.1:7447", "tcp/127.0.0.1", "tcp/127.0.0.1:0", "127.0.0.1:7447"] {
            let e = check_endpoint("--connect", bad).unwrap_err().to_string();
            assert!(e.contains("--connect") && e.contains(bad), "{e}");
        }
    }

    #[test]
    fn key_files_are_one_private_line_with_a_long_password() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let write = |name: &str, text: &str, mode: u32| {
            let p = dir.path().join(name);
            std::fs::write(&p, text).unwrap();
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(mode)).unwrap();
            p
        };
        let good = write("good", "formation:0123456789abcdef\n", 0o600);
        let k = KeyFile::load(&good).unwrap();
        assert_eq!((k.user.as_str(), k.password.as_str()), ("formation", "0123456789abcdef"));
        assert_ne!(k.proof(b"x"), k.proof(b"y"));
        for (name, text, mode, says) in [
            ("open", "formation:0123456789abcdef\n", 0o644, "chmod 600"),
            ("short", "formation:short\n", 0o600, "at least 16"),
            ("two", "a:0123456789abcdef\nb:0123456789abcdef\n", 0o600, "one line"),
            ("colon", "formation0123456789abcdef\n", 0o600, "USER:PASSWORD"),
        ] {
            let e = KeyFile::load(&write(name, text, mode)).unwrap_err().to_string();
            assert!(e.contains(says) && e.contains(name), "{name}: {e}");
        }
    }

    #[test]
    fn keys_parse_back() {
        assert_eq!(keys::parse_agent(&keys::agent_token(2, "b.lan", 77)), Some((2, "b.lan".into(), 77)));
        assert_eq!(keys::parse_command(&keys::command(3, "b")), Some((3, "b".into())));
        assert_eq!(keys::parse_sensing(&keys::sensing(4)), Some(4));
        assert_eq!(keys::parse_agent("formation/agent/x/b/1"), None);
    }

    #[test]
    fn leases_in_range_only() {
        assert_eq!(check_lease(3.0).unwrap(), Duration::from_secs(3));
        assert!(check_lease(0.0).is_err() && check_lease(f64::NAN).is_err() && check_lease(100.0).is_err());
    }
}
