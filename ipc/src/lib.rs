//! The iceoryx2 layer of the system: domains (one iceoryx2 prefix per run, [`domain`]), the service
//! names ([`names`]), the run's event kind and the nodes of it ([`kind`]), channels ([`channel`]),
//! the run's configuration blackboard ([`board`]) and joining a run through it ([`join`]), the
//! nodes of a domain and their files ([`registry`]), locks of unique roles ([`lock`]), waits
//! ([`wait`], what they end with: [`wake`]) and the process's termination request
//! ([`termination`]); a realtime process's locked memory ([`realtime`]); iceoryx2's errors
//! ([`error`]) and configuration ([`service`]). The plant, the agents, the launcher and the bridge
//! open iceoryx2 only through here. Events are unix datagram sockets (iceoryx2's default) or futex
//! words ([`futex_event`], [`FutexIpc`]), chosen per run. This file only names the modules and
//! hands their items on: every module imports from the modules below it, never from here.
//!
//! ```
//! use ipc::Domain;
//!
//! // A run's domain is its iceoryx2 prefix: runs in two domains never see each other.
//! let d = Domain::new("lab-2").unwrap();
//! assert_eq!(d.prefix(), "iox2_lab-2.");
//! // A name that could be mistaken for a path or another domain's prefix is refused, named.
//! let e = Domain::new("../x").unwrap_err();
//! assert!(e.to_string().contains("../x"), "{e}");
//! ```

pub mod board;
pub mod channel;
pub mod cli;
pub mod domain;
pub mod error;
pub mod futex_event;
pub mod futex_service;
pub mod join;
pub mod kind;
pub mod lock;
pub mod names;
pub mod realtime;
pub mod registry;
pub mod service;
mod sys;
pub mod termination;
pub mod wait;
pub mod wake;

pub use board::*;
pub use channel::*;
pub use domain::{DEFAULT_DOMAIN, Domain, InvalidDomain};
pub use error::{IoxCause, IpcError, iox};
pub use futex_service::FutexIpc;
pub use join::{JOIN_TIMEOUT, join};
pub use kind::{EventKind, IpcNode, UnknownEventKind, node};
pub use lock::*;
pub use registry::*;
pub use service::{Ipc, config};
pub use sys::{host_name, monotonic_ns, process_alive, sleep_until_ns};
pub use termination::{
    catch_termination, spawn_without_termination_signals, termination_count, termination_requested, termination_signal,
};
pub use wait::*;
pub use wake::{Wake, interrupted, node_waited};
