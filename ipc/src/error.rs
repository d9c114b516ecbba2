//! What can go wrong talking to iceoryx2 ([`IpcError`]), and the one way this crate turns an
//! iceoryx2 error into it ([`iox`]).

use crate::domain::Domain;
use messages::launch_to_all::{EventKind, UnknownEventKind};

/// The cause of an iceoryx2 failure: iceoryx2's own error value.
pub type IoxCause = Box<dyn std::error::Error + Send + Sync + 'static>;

/// What went wrong talking to iceoryx2.
#[derive(Debug, thiserror::Error)]
pub enum IpcError {
    /// An iceoryx2 call failed; `what` says which, `source` why.
    #[error("cannot {what}: {source}")]
    Iceoryx {
        what: String,
        #[source]
        source: IoxCause,
    },
    /// A run of no robots has no command services.
    #[error("a run needs at least one robot")]
    NoRobots,
    /// The run uses events this process cannot speak.
    #[error("the run in domain `{domain}` uses {kind} events, which this process cannot speak: {why}")]
    EventKind { domain: Domain, kind: EventKind, why: String },
    /// The run says an event kind this build does not know.
    #[error("the run in domain `{domain}`: {source}")]
    UnknownEventKind {
        domain: Domain,
        #[source]
        source: UnknownEventKind,
    },
    /// A futex listener was to be attached to a WaitSet.
    #[error("a futex-event listener has no file descriptor and cannot be attached to a WaitSet")]
    NotMultiplexable,
    /// A file of the domain (an agent lock) could not be used.
    #[error("cannot {what} {path}: {source}")]
    File {
        what: &'static str,
        path: String,
        #[source]
        source: std::io::Error,
    },
}

/// The iceoryx2 error `e` of the call described by `what` ("open service `formation/tick`").
pub fn iox<E: std::error::Error + Send + Sync + 'static>(what: impl Into<String>) -> impl FnOnce(E) -> IpcError {
    let what = what.into();
    move |e| IpcError::Iceoryx { what, source: Box::new(e) }
}
