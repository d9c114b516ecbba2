//! Joining a running system knowing only its domain: read the run's configuration from its
//! blackboard ([`crate::board`]), then open a node of the run's event kind ([`crate::kind`]).

use crate::board::read_config;
use crate::domain::Domain;
use crate::error::IpcError;
use crate::kind::{EventKind, IpcNode, node};
use messages::launch_to_all::RunConfig;
use std::time::Duration;

/// How long the plant and an agent wait for a run to appear in their domain.
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(10);

/// Joins the run in `domain` as node `name`: reads the run's configuration from its blackboard
/// (waiting up to `timeout` for a launcher to create it), then returns a node of the run's event
/// kind with it. A run of a kind not in `speaks` is refused with a sentence that names the kind
/// and `why` this process cannot speak it ([`IpcError::EventKind`]). `None` when no run appeared
/// in time (or SIGINT/SIGTERM came first).
pub fn join(
    domain: &Domain,
    name: &str,
    timeout: Duration,
    speaks: &[EventKind],
    why: &str,
) -> Result<Option<(IpcNode, RunConfig)>, IpcError> {
    // The blackboard is the same for both kinds (the storage types of a blackboard do not depend
    // on the event concept): read it with a socket node, then come back with the run's kind.
    let reader = node(domain, name, EventKind::Socket)?;
    let Some(config) = read_config(&reader, timeout)? else { return Ok(None) };
    let kind = config.events().map_err(|e| IpcError::UnknownEventKind { domain: domain.clone(), source: e })?;
    if !speaks.contains(&kind) {
        return Err(IpcError::EventKind { domain: domain.clone(), kind, why: why.to_string() });
    }
    if kind == EventKind::Socket {
        return Ok(Some((reader, config)));
    }
    drop(reader);
    Ok(Some((node(domain, name, kind)?, config)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::board::create_config_board;

    #[test]
    fn a_process_refuses_a_run_of_a_kind_it_cannot_speak_naming_it() {
        let domain = Domain::new(&format!("kind_test_{}", std::process::id())).unwrap();
        let launcher = node(&domain, "launch", EventKind::Futex).unwrap();
        // SAFETY: RunConfig is plain numbers (repr(C)); all zero is a valid value.
        let config: RunConfig = unsafe { std::mem::zeroed() };
        // The board takes the kind from the launcher's node (the socket code 0 here is overruled).
        let board = create_config_board(&launcher, config).unwrap();
        let refused = join(&domain, "bridge", Duration::from_secs(1), &[EventKind::Socket], "it needs a WaitSet");
        let e = refused.unwrap_err().to_string();
        assert_eq!(
            e,
            format!(
                "the run in domain `{domain}` uses futex events, which this process cannot speak: it needs a WaitSet"
            )
        );
        let (joined, read) = join(&domain, "plant", Duration::from_secs(1), &EventKind::ALL, "").unwrap().unwrap();
        assert_eq!(joined.kind(), EventKind::Futex);
        assert_eq!(read.events(), Ok(EventKind::Futex), "the board says the launcher's kind");
        drop((joined, board, launcher));
        let _ = crate::registry::remove_domain_files(&domain);
    }
}
