//! The Zenoh bridge: carries one run between hosts. On the run's host (`serve`) it listens for
//! joining bridges, describes the run to them, forwards each remote agent's sensing samples and
//! publishes its commands into the run's domain, standing in for the agent there (a node
//! `agent-<id>`, a subscriber on its sensing channel, its lock). On an agents' host (`join`) it
//! writes the run's configuration into its own domain for the unchanged agents, forwards their
//! samples both ways and announces them with Zenoh liveliness tokens. iceoryx2 stays zero-copy
//! inside each host; only the bridge speaks Zenoh.
//!
//! ```
//! use bridge::net::check_endpoint;
//!
//! // Only TCP and TLS endpoints with an explicit port; anything else is refused, naming the flag.
//! assert!(check_endpoint("--listen", "tls/0.0.0.0:7447").is_ok());
//! let e = check_endpoint("--connect", "udp/10.0.0.2:7447").unwrap_err();
//! assert!(e.to_string().contains("--connect") && e.to_string().contains("udp/10.0.0.2:7447"), "{e}");
//! ```

pub mod access;
pub mod agents;
pub mod domain;
pub mod handshake;
pub mod join;
pub mod linger;
pub mod net;
pub mod serve;
pub mod tls;
pub mod tokens;
pub mod wire;

use ipc::InvalidDomain;
use ipc::IpcError;
use std::time::Duration;

/// Why a bridge stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    #[error(transparent)]
    Credentials(#[from] scenario::credentials::CredentialsError),
    #[error("`{flag} {value}`: {why}")]
    Endpoint { flag: &'static str, value: String, why: String },
    #[error("`--lease {value}`: the lease must be {min} to {max} s")]
    Lease { value: f64, min: f64, max: f64 },
    #[error("`--host {value}`: use 1 to 64 of the characters A-Z a-z 0-9 _ - .")]
    Host { value: String },
    #[error("`--serve {id}`: the run has robots 1 to {count}")]
    BadServe { id: u32, count: u32 },
    #[error("`--agent {id}`: the run has robots 1 to {count}")]
    BadAgent { id: u32, count: u32 },
    #[error(
        "`--agent {id}`: agent {id} is already running ({holder}); two controllers must never drive one robot, so this bridge starts none"
    )]
    AgentRunning { id: u32, holder: ipc::LockHolder },
    #[error(transparent)]
    Domain(#[from] InvalidDomain),
    #[error(transparent)]
    Ipc(#[from] IpcError),
    #[error("zenoh: {what}: {detail}")]
    Zenoh { what: String, detail: String },
    #[error(
        "the bridge at {endpoint} refused this bridge's handshake at its proof of the key: either the key is not one it takes (both hosts must use the same --key-file, or this host's line of the run's --users file), or it has as many sessions open as it takes (Zenoh's max_sessions; its log says `refused: as many sessions open`)"
    )]
    KeyRefused { endpoint: String },
    #[error("the bridge at {endpoint} did not prove that it holds this key file's key: {why}")]
    ServerUnproven { endpoint: String, why: String },
    #[error(
        "the run's host at {endpoint} did not complete the handshake within {} s: it takes TCP connections but closed ours or did not answer (too many handshakes pending there, or not a bridge)",
        waited.as_secs_f64()
    )]
    HandshakeIncomplete { endpoint: String, waited: Duration },
    #[error(
        "the run's host at {endpoint} did not complete the TLS and Zenoh handshakes within {} s: its certificate must be signed by the CA of --tls-ca and name the address connected to, and with --mtls there this host's --tls-cert must be signed by that CA too (Zenoh does not say which failed)",
        waited.as_secs_f64()
    )]
    TlsIncomplete { endpoint: String, waited: Duration },
    #[error("no bridge answered at {endpoints} within {waited:?} (is `launch --remote` running there?)")]
    NotReached { endpoints: String, waited: Duration },
    #[error("the run's description from {endpoint} is not valid: {source}")]
    BadRun {
        endpoint: String,
        #[source]
        source: wire::WireError,
    },
    #[error("no run is live in domain `{domain}` (waited {waited:?} for its launcher)")]
    NoRun { domain: String, waited: Duration },
    #[error("domain `{domain}` is in use: node `{node}` (pid {pid}) is alive there; choose another --domain")]
    DomainBusy { domain: String, node: String, pid: u32 },
    #[error("a bridge is already running in domain `{domain}` ({holder}); one domain has one bridge")]
    Duplicate { domain: String, holder: ipc::LockHolder },
}

/// Takes the domain's bridge lock (one bridge per domain), or says who holds it.
pub fn lock_bridge(domain: &ipc::Domain) -> Result<ipc::RoleLock, BridgeError> {
    ipc::lock_role(domain, ipc::UniqueRole::Bridge)?
        .map_err(|holder| BridgeError::Duplicate { domain: domain.to_string(), holder })
}

impl BridgeError {
    /// Bad input (exit 2) rather than a failure (exit 1).
    pub fn is_usage(&self) -> bool {
        matches!(
            self,
            Self::Credentials(_)
                | Self::Endpoint { .. }
                | Self::Lease { .. }
                | Self::Host { .. }
                | Self::BadServe { .. }
                | Self::BadAgent { .. }
                | Self::Domain(_)
        )
    }
}
